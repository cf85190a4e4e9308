"""From the rendered scene to a recorded frame: what the camera, the light and the codec do.

:class:`Sensor` keeps the per-video state (noise bank, smoke, the previous frame for
interlacing) and turns one instant's foreground layer into a ``(H, W, 3)`` uint8 BGR frame:

1. the static background, shifted by a fraction of a pixel when the camera vibrates;
   tool shadows; the exposure-averaged tools, needle and thread composited over it;
2. clutter glints that flicker; smoke drifting over the view (``tissue``);
3. slow exposure and white-balance drift, a wandering light gradient, frame-to-frame
   flicker and vignetting (one smooth gain map built at 1/8 size);
4. defocus; the capture size (a 320x240 capture is made at half size and upscaled);
   sensor noise; the field of view (letterbox bars, circular field); codec blocking (a JPEG
   pass at the preset's quality); interlacing (odd rows blended with the previous frame's).

The video writer's MJPG compression comes on top, as in the real recordings.
"""

from __future__ import annotations

import cv2
import numpy as np

from labeltool.synth.scene import Scene

_NOISE_MARGIN = 32
_SMOKE_RGB = np.float32([0.82, 0.82, 0.84])


def noise_bank(rng: np.random.Generator, size_wh: tuple[int, int], sigma: float, n: int = 3,
               chroma: float = 0.08) -> np.ndarray:
    """Sensor noise ``(n, H + m, W + m, 3)`` int16 in 8-bit steps (std about ``255 sigma``);
    frames add shifted crops of it. Mostly shared by the three channels (luminance noise:
    video codecs keep little chroma noise), plus ``chroma`` of independent noise."""
    w, h = size_wh
    shape = (n, h + _NOISE_MARGIN, w + _NOISE_MARGIN)
    common = rng.standard_normal(shape, dtype=np.float32)[..., None]
    own = rng.standard_normal(shape + (3,), dtype=np.float32)
    scale = 255.0 * sigma / np.sqrt(1.0 + chroma * chroma)
    return np.rint((common + chroma * own) * scale).astype(np.int16)


class Sensor:
    """Per-video camera and codec state; :meth:`frame` makes one recorded frame."""

    def __init__(self, scene: Scene, rng: np.random.Generator) -> None:
        self.scene = scene
        self.look = scene.look
        self.rng = rng
        w, h = scene.camera.size_wh
        self.size_wh = (w, h)
        s = self.look.capture_scale
        self.capture_wh = (max(16, int(round(w * s))), max(16, int(round(h * s))))
        self.bank = noise_bank(rng, self.capture_wh, self.look.noise_sigma)
        fov = scene.fov if self.capture_wh == (w, h) else cv2.resize(scene.fov, self.capture_wh, interpolation=cv2.INTER_AREA)
        self.fov = None if np.all(fov >= 1.0) else np.repeat(fov[..., None], 3, axis=2).astype(np.float32)
        self.shake_phase = rng.uniform(0, 2 * np.pi, 4)
        self.smoke = None
        if self.look.smoke > 0:
            sw, sh = max(w // 8, 2), max(h // 8, 2)
            field = cv2.GaussianBlur(rng.standard_normal((3 * sh, 3 * sw)).astype(np.float32), (0, 0), 4.0)
            self.smoke = (field - field.min()) / max(float(np.ptp(field)), 1e-6)
            self.smoke_v = rng.uniform(-1.5, 1.5, 2)  # low-res pixels per second
            self.smoke_period = float(rng.uniform(2.0, 6.0))
        self.prev: np.ndarray | None = None

    def _background(self, time_s: float) -> np.ndarray:
        img = self.scene.background
        amp = self.look.shake_px
        if amp <= 0:
            return img.copy()
        p = self.shake_phase
        dx = amp * (0.7 * np.sin(2 * np.pi * 1.3 * time_s + p[0]) + 0.3 * np.sin(2 * np.pi * 7.1 * time_s + p[1]))
        dy = amp * (0.7 * np.sin(2 * np.pi * 0.9 * time_s + p[2]) + 0.3 * np.sin(2 * np.pi * 5.3 * time_s + p[3]))
        m = np.float32([[1, 0, dx], [0, 1, dy]])
        return cv2.warpAffine(img, m, self.size_wh, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)

    def _gain(self, time_s: float) -> np.ndarray:
        look = self.look
        phase = 2 * np.pi * time_s / look.drift_period_s + look.drift_phase
        gain = 1.0 + look.drift_amp * np.sin(phase) + look.tint_amp * np.sin(0.7 * phase + np.array([0.0, 2.1, 4.2]))
        if look.flicker_amp > 0:
            gain = gain * (1.0 + look.flicker_amp * float(np.clip(self.rng.standard_normal(), -2.5, 2.5)))
        tilt_u = float(0.05 * np.sin(0.5 * phase))
        tilt_v = float(0.05 * np.cos(0.37 * phase))
        small = self.scene.vignette_small
        sh, sw = small.shape[:2]
        uu = np.linspace(-0.5, 0.5, sw, dtype=np.float32)[None, :, None]
        vv = np.linspace(-0.5, 0.5, sh, dtype=np.float32)[:, None, None]
        gain_small = small * (1.0 + tilt_u * uu + tilt_v * vv) * gain.astype(np.float32)
        return cv2.resize(gain_small, self.size_wh, interpolation=cv2.INTER_LINEAR)

    def _smoke(self, img: np.ndarray, time_s: float) -> None:
        sh3, sw3 = self.smoke.shape
        sh, sw = sh3 // 3, sw3 // 3
        oy = int(sh + self.smoke_v[1] * time_s * 8) % (2 * sh)
        ox = int(sw + self.smoke_v[0] * time_s * 8) % (2 * sw)
        puff = 0.5 + 0.5 * np.sin(2 * np.pi * time_s / self.smoke_period)
        a_small = np.clip(self.smoke[oy:oy + sh, ox:ox + sw] * 1.6 - 0.4, 0, 1) * (self.look.smoke * puff)
        a = cv2.resize(a_small.astype(np.float32), self.size_wh, interpolation=cv2.INTER_LINEAR)[..., None]
        img *= 1.0 - a
        img += a * _SMOKE_RGB

    def frame(self, shadow: np.ndarray, acc_a: np.ndarray, acc_rgb: np.ndarray, time_s: float) -> np.ndarray:
        """One recorded frame (see the module docstring).

        Args:
            shadow: ``(H, W, 1)`` float32 tool shadow on the surface (``render.shadow_map``).
            acc_a, acc_rgb: ``(H*W,)`` coverage and ``(H*W, 3)`` premultiplied colour of the
                exposure-averaged foreground (tools, needle, thread).
        """
        look, (w, h) = self.look, self.size_wh
        img = self._background(time_s)
        flat = img.reshape(-1, 3)
        shade = shadow.reshape(-1)
        sidx = np.flatnonzero(shade > 1e-3)
        flat[sidx] *= 1.0 - look.shadow_strength * shade[sidx, None]
        idx = np.flatnonzero(acc_a)
        flat[idx] = flat[idx] * (1.0 - acc_a[idx, None]) + acc_rgb[idx]
        if self.scene.glint is not None:
            flick = 1.0 + 0.5 * float(np.clip(self.rng.standard_normal(), -2, 2))
            img += self.scene.glint * (max(flick, 0.0) * look.light_rgb).astype(np.float32)
        if self.smoke is not None:
            self._smoke(img, time_s)
        out = cv2.cvtColor(cv2.convertScaleAbs(cv2.multiply(img, self._gain(time_s), scale=255.0)), cv2.COLOR_RGB2BGR)
        out = cv2.GaussianBlur(out, (0, 0), look.lens_sigma_px)
        if self.capture_wh != (w, h):
            out = cv2.resize(out, self.capture_wh, interpolation=cv2.INTER_AREA)
        cw, ch = self.capture_wh
        k = int(self.rng.integers(0, self.bank.shape[0]))
        dy, dx = (int(v) for v in self.rng.integers(0, _NOISE_MARGIN, 2))
        out = cv2.add(out, self.bank[k, dy:dy + ch, dx:dx + cw], dtype=cv2.CV_8U)
        if self.fov is not None:
            out = cv2.multiply(out, self.fov, dtype=cv2.CV_8U)
        if look.block_quality > 0:
            _, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(look.block_quality)])
            out = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
        if self.capture_wh != (w, h):
            out = cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)
        if look.interlace:
            this = out.copy()
            if self.prev is not None:
                out[1::2] = cv2.addWeighted(out[1::2], 0.5, self.prev[1::2], 0.5, 0.0)
            self.prev = this
        return out
