"""The learning-curve baseline: a per-pixel random forest on multiscale features (ilastik-style).

scikit-learn ``RandomForestClassifier`` on ``skimage.feature.multiscale_basic_features`` of
the RGB and CIE Lab channels at 320x240 (intensity, edges and texture at the default sigmas 0.5-16), tool
vs background. Training pixels: up to 20,000 per curated frame, half tool half background,
and at most :data:`MAX_PIXELS` in all (60 frames at k = 20 share them: 1,666 each; the
forest's fit grows faster than linearly with the pixels, and ilastik users train on sparse
strokes, not on whole frames).
Left/right: connected parts of the predicted tool mask (resized to the stored size) larger
than 0.08 % of the frame go to the tool on whose half of the frame their centre lies.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

WORK_WH = (320, 240)
PIXELS_PER_FRAME = 20_000
MAX_PIXELS = 100_000


def features(rgb: np.ndarray) -> np.ndarray:
    """``(h, w, F)`` float32 features of a stored-size RGB frame at the work size."""
    from skimage.color import rgb2lab
    from skimage.feature import multiscale_basic_features

    small = cv2.resize(rgb, WORK_WH, interpolation=cv2.INTER_AREA)
    lab = rgb2lab(small).astype(np.float32)
    lab = (lab - np.array([0.0, -128.0, -128.0], np.float32)) / np.array([100.0, 255.0, 255.0], np.float32)
    stack = np.concatenate([small.astype(np.float32) / 255.0, lab], axis=2)
    return multiscale_basic_features(stack, channel_axis=-1).astype(np.float32)


_CACHE: dict[int, np.ndarray] = {}  # evaluation frames' features (float16), reused for every k


def cached_features(frame_id: int, rgb_of) -> np.ndarray:
    if frame_id not in _CACHE:
        _CACHE[frame_id] = features(rgb_of(frame_id)).astype(np.float16)
    return _CACHE[frame_id]


class ForestBaseline:
    def __init__(self, forest, train_s: float) -> None:
        self.forest = forest
        self.train_s = train_s

    @classmethod
    def train(cls, scene, curated: dict[str, list[int]], seed: int = 0) -> ForestBaseline:
        from sklearn.ensemble import RandomForestClassifier

        from labeltool.store.videos import frame_rgb

        rng = np.random.default_rng(seed)
        xs, ys = [], []
        t0 = time.perf_counter()
        n_frames = sum(len(v) for v in curated.values())
        per_frame = min(PIXELS_PER_FRAME, MAX_PIXELS // max(1, n_frames))
        for _, name, frames in scene.videos:
            for j in curated.get(name, []):
                fid, _, src = frames[j]
                feats = features(scene.store.read(lambda s, fid=fid: frame_rgb(s, fid)))
                truth = scene.truth(name, src)
                tool = (truth["left"][0] | truth["right"][0]).astype(np.uint8)
                target = cv2.resize(tool, WORK_WH, interpolation=cv2.INTER_NEAREST).ravel()
                flat = feats.reshape(-1, feats.shape[-1])
                for value in (0, 1):
                    idx = np.flatnonzero(target == value)
                    n = min(len(idx), per_frame // 2)
                    take = rng.choice(idx, size=n, replace=False) if len(idx) else idx
                    xs.append(flat[take])
                    ys.append(np.full(len(take), value, np.uint8))
        forest = RandomForestClassifier(n_estimators=50, max_depth=16, n_jobs=2, random_state=seed)
        forest.fit(np.concatenate(xs), np.concatenate(ys))
        return cls(forest, time.perf_counter() - t0)

    def predict(self, feats: np.ndarray, size_hw: tuple[int, int]) -> dict[str, tuple[np.ndarray | None, tuple | None]]:
        """Per tool ``(mask or None, tip or None)`` from a frame's :func:`features`."""
        from labeltool.propose.tips import mask_to_tip_xy

        h, w = size_hw
        flat = feats.reshape(-1, feats.shape[-1]).astype(np.float32)
        prob = self.forest.predict_proba(flat)[:, 1].reshape(WORK_WH[1], WORK_WH[0])
        tool = cv2.resize(prob.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR) > 0.5
        n, lab, stats, centres = cv2.connectedComponentsWithStats(tool.astype(np.uint8), connectivity=8)
        masks = {"left": np.zeros((h, w), bool), "right": np.zeros((h, w), bool)}
        for i in range(1, n):
            if stats[i, cv2.CC_STAT_AREA] >= 0.0008 * h * w:
                masks["left" if centres[i][0] < w / 2 else "right"] |= lab == i
        return {t: (m if m.any() else None, mask_to_tip_xy(m, t) if m.any() else None) for t, m in masks.items()}
