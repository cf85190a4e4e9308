"""The channel order in the encoders' names: RGB(A) in, the same pixels OpenCV writes from BGR(A)."""

from __future__ import annotations

import numpy as np
import pytest

from labeltool.images import SCREEN_JPEG_QUALITY, bgr_to_jpeg, bytes_to_rgb, rgb_to_jpeg, rgb_to_png

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("rgb", [
    RNG.integers(0, 256, (48, 64, 3), dtype=np.uint8),            # contiguous
    RNG.integers(0, 256, (96, 128, 3), dtype=np.uint8)[::2, ::2],  # a strided view (as renderers pass crops)
])
def test_rgb_to_jpeg_is_bgr_to_jpeg_of_the_swapped_channels(rgb):
    assert rgb_to_jpeg(rgb) == bgr_to_jpeg(np.ascontiguousarray(rgb[..., ::-1]), quality=SCREEN_JPEG_QUALITY)


@pytest.mark.parametrize("img", [
    RNG.integers(0, 256, (20, 30, 3), dtype=np.uint8),  # RGB
    RNG.integers(0, 256, (20, 30, 4), dtype=np.uint8),  # RGBA: alpha kept in place
    RNG.integers(0, 256, (20, 30), dtype=np.uint8),     # grey
])
def test_rgb_to_png_is_lossless_in_rgb_order(img):
    import cv2

    back = cv2.imdecode(np.frombuffer(rgb_to_png(img), np.uint8), cv2.IMREAD_UNCHANGED)
    if img.ndim == 3:
        back = cv2.cvtColor(back, cv2.COLOR_BGRA2RGBA if img.shape[2] == 4 else cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(back, img)
    if img.ndim == 3 and img.shape[2] == 3:
        np.testing.assert_array_equal(bytes_to_rgb(rgb_to_png(img)), img)
