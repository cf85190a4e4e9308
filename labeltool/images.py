"""Image bytes: JPEG and PNG encoding and decoding, with the channel order in every name.

OpenCV works in BGR; labeltool's arrays are RGB everywhere except straight out of a video
decoder (``cv2.VideoCapture`` gives BGR, which ingest encodes as it is). So the encoders
say what they take: :func:`bgr_to_jpeg` (ingest), :func:`rgb_to_jpeg` and :func:`rgb_to_png`
(the UI's overlays and paint layers, RGB or RGBA), and the decoder says what it gives:
:func:`bytes_to_rgb`. Images are ``(H, W, 3)`` (or ``(H, W, 4)`` RGBA, ``(H, W)`` grey) uint8.
"""

from __future__ import annotations

import numpy as np

STORED_JPEG_QUALITY = 90  # stored frames (ingest): re-encoding decoded video at 90 keeps ~49 dB PSNR of 95, 23 % smaller
SCREEN_JPEG_QUALITY = 88  # frames drawn for the browser


def _encode(ext: str, img: np.ndarray, params: list[int]) -> bytes:
    import cv2

    ok, buf = cv2.imencode(ext, np.ascontiguousarray(img), params)
    if not ok:
        raise ValueError(f"OpenCV could not encode a {img.shape} {img.dtype} image as {ext[1:].upper()}")
    return buf.tobytes()


def bgr_to_jpeg(bgr: np.ndarray, *, quality: int = STORED_JPEG_QUALITY) -> bytes:
    """JPEG bytes of a BGR image (as OpenCV decodes video frames)."""
    import cv2

    return _encode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])


def _swap_red_blue(img: np.ndarray) -> np.ndarray:
    """RGB(A) to BGR(A), as one contiguous copy (OpenCV's swap: ~20x numpy's copy of a reversed view)."""
    import cv2

    arr = np.ascontiguousarray(img)
    return cv2.cvtColor(arr, cv2.COLOR_RGBA2BGRA if arr.shape[2] == 4 else cv2.COLOR_RGB2BGR)


def rgb_to_jpeg(rgb: np.ndarray, *, quality: int = SCREEN_JPEG_QUALITY) -> bytes:
    """JPEG bytes of an RGB image."""
    return bgr_to_jpeg(_swap_red_blue(np.asarray(rgb)), quality=quality)


def rgb_to_png(img: np.ndarray, *, compression: int = 1) -> bytes:
    """Lossless PNG bytes of an RGB, RGBA or grey image (compression 1: fast)."""
    import cv2

    arr = np.asarray(img)
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        arr = _swap_red_blue(arr)
    return _encode(".png", arr, [cv2.IMWRITE_PNG_COMPRESSION, int(compression)])


def bytes_to_rgb(data: bytes) -> np.ndarray | None:
    """``(H, W, 3)`` RGB of JPEG or PNG bytes, ``None`` when they are not a readable image."""
    import cv2

    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    return None if bgr is None else cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
