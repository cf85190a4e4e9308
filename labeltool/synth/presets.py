"""Scene presets and their domain randomisation: what a video looks like, drawn per trial.

Every preset renders the same 3D scene (camera, surface plane, tool trajectories, needle and
thread); a preset only decides the appearance, drawn from its own random stream:

- ``jigsaws`` (default): the JIGSAWS Suturing bench as real frames show it — a white/cream
  circular rubber pad with a raised, scalloped rim, a thin red incision line and pink/red
  dots, on a dark bench with robot parts, an orange foam block at one side and grey
  cables and metal clamps along the top; black shafts (sometimes dark grey or silver) with
  a silver wrist and jaws; a dark thread; warm top light; soft focus, DivX/MJPEG blocking
  (often captured at 320x240 and upscaled), sometimes interlacing.
- ``tissue``: da Vinci on porcine tissue — red/pink mottled tissue with vessels and fat,
  wet specular highlights, smoke, black letterbox bars or a circular laparoscopic field of
  view, grey/black shafts with metal claspers.
- ``boxtrainer``: a box trainer — wood or a foam mat with a skin pad on it, strong
  vignetting, often a circular field of view, neutral LED light.
- ``pad``: the original look (pink foam pad filling the frame, grey metal tools); kept for
  comparisons with earlier figures.

``mixed`` draws one of the four per video. Randomised within every preset: light position,
intensity and white balance, exposure (auto-exposure on the pad for ``jigsaws``), defocus,
sensor noise, compression quality, shaft
colour, jaw shape (needle driver or grasper), vignetting, lighting drift and flicker; per
preset as listed above.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SCENES = ("jigsaws", "tissue", "boxtrainer", "pad")
SCENE_CHOICES = SCENES + ("mixed",)
DEFAULT_SCENE = "jigsaws"
JAW_KINDS = ("needle_driver", "grasper")
SHAFT_KINDS = ("black", "dark_grey", "silver")
FOV_KINDS = ("full", "letterbox", "circle")
_DARK = np.array([0.07, 0.07, 0.075])  # the black clevis of the original look


@dataclass(frozen=True)
class Look:
    """Per-trial appearance (colours linear RGB 0..1; lengths in pixels of the full frame)."""

    scene: str  # the preset that drew it
    surface: str  # "pink_pad", "jigsaws_pad", "tissue", "wood", "foam"
    pad_rgb: np.ndarray  # (3,) albedo of the surface the tools work over
    part_rgb: np.ndarray  # (6, 3) albedo per tool part (shaft, clevis, four jaw pieces)
    shaft: str  # one of SHAFT_KINDS
    shaft_gloss: float  # environment reflection and broad highlight of the shaft (1 = metal)
    jaws: tuple[str, str]  # per tool, one of JAW_KINDS
    thread_rgb: np.ndarray  # (3,)
    light_cam_xyz: np.ndarray  # (3,) point light, camera frame, metres
    light_rgb: np.ndarray  # (3,) colour of the light (white balance)
    exposure: float  # overall gain (with auto_exposure: the gain before the camera adjusts it)
    auto_exposure: float  # target median luminance (0..1) of the work surface; 0 = fixed exposure
    ambient: float  # light floor, relative to the direct light
    noise_sigma: float  # sensor noise std, 0..1 units
    jpeg_quality: int  # the MJPG writer's quality
    block_quality: int  # an extra JPEG pass at this quality (0 = none): codec blocking
    capture_scale: float  # 1.0, or 0.5 for a 320x240 capture upscaled to the frame size
    interlace: bool  # odd rows blended with the previous frame's
    lens_sigma_px: float  # defocus (Gaussian std, pixels)
    drift_amp: float  # relative amplitude of the slow exposure drift
    drift_period_s: float
    drift_phase: float  # radians
    tint_amp: np.ndarray  # (3,) relative per-channel white-balance drift
    flicker_amp: float  # frame-to-frame gain jitter (auto-exposure, lamps)
    shake_px: float  # camera vibration amplitude
    shadow_strength: float  # darkening under a full tool shadow, 0..1
    vignette: float  # fall-off at the frame corners, 0..1
    fov: str  # one of FOV_KINDS
    fov_size: float  # letterbox: bar height / frame height; circle: radius / frame width
    fov_centre_px: np.ndarray  # (2,) circle centre offset from the frame centre
    smoke: float  # peak smoke opacity (0 = none)
    clutter: int  # clutter pieces around the pad (jigsaws)

    @property
    def light_distance_m(self) -> float:
        """Reference light distance (to a pad 0.15 m away) for the inverse-square fall-off."""
        return float(np.linalg.norm(self.light_cam_xyz - np.array([0.0, 0.0, 0.15])))

    def summary(self) -> dict:
        """The drawn choices, JSON-ready (written to the ground-truth sidecar)."""
        return {
            "scene": self.scene, "surface": self.surface, "shaft": self.shaft, "jaws": list(self.jaws),
            "fov": self.fov, "fov_size": round(self.fov_size, 6),
            "fov_centre_px": [round(float(v), 4) for v in self.fov_centre_px],
            "capture_scale": self.capture_scale, "interlace": self.interlace,
            "block_quality": self.block_quality, "jpeg_quality": self.jpeg_quality,
            "lens_sigma_px": round(self.lens_sigma_px, 3), "smoke": round(self.smoke, 3),
        }


def resolve_scene(scene: str, rng: np.random.Generator) -> str:
    """The preset of one video: ``scene`` itself, or a draw for ``mixed``."""
    if scene not in SCENE_CHOICES:
        raise ValueError(f"unknown scene {scene!r}; choose one of {', '.join(SCENE_CHOICES)}")
    return str(rng.choice(SCENES)) if scene == "mixed" else scene


def _shaft(rng: np.random.Generator, p_black: float, p_grey: float) -> dict:
    """Shaft colour (black, dark grey or silver metal) and gloss: Look keyword arguments."""
    kind = str(rng.choice(SHAFT_KINDS, p=[p_black, p_grey, 1.0 - p_black - p_grey]))
    level = {"black": rng.uniform(0.02, 0.045), "dark_grey": rng.uniform(0.07, 0.14),
             "silver": rng.uniform(0.38, 0.52)}[kind]
    gloss = {"black": rng.uniform(0.12, 0.3), "dark_grey": rng.uniform(0.25, 0.5), "silver": 1.0}[kind]
    return {"shaft": kind, "shaft_gloss": float(gloss), "shaft_rgb": np.array([level, level * 1.01, level * 1.04])}


def _parts(shaft_rgb: np.ndarray, metal: float, clevis_rgb: np.ndarray | None = None) -> np.ndarray:
    jaw = np.array([metal, metal * 1.0, metal * 0.98])
    clevis = jaw * 0.92 if clevis_rgb is None else clevis_rgb
    return np.stack([shaft_rgb, clevis, jaw, jaw, jaw, jaw])


def _camera_effects(rng: np.random.Generator) -> dict:
    """Drift and flicker shared by the presets."""
    return {
        "drift_amp": float(rng.uniform(0.03, 0.08)), "drift_period_s": float(rng.uniform(4.0, 12.0)),
        "drift_phase": float(rng.uniform(0, 2 * np.pi)), "tint_amp": rng.uniform(0.005, 0.025, 3),
        "flicker_amp": float(rng.uniform(0.0, 0.03)),
    }


def _pad_look(rng: np.random.Generator) -> Look:
    """The original look, drawn as before: pink pad, grey tools, light next to the lens."""
    pad_rgb = np.array([0.86, 0.62, 0.57]) + rng.uniform(-0.04, 0.04, 3)
    grey = rng.uniform(0.40, 0.52)
    shaft = np.array([grey, grey * 1.01, grey * 1.05])
    return Look(
        scene="pad", surface="pink_pad", pad_rgb=np.clip(pad_rgb, 0, 1),
        part_rgb=np.stack([shaft, _DARK] + [np.minimum(shaft * 1.25, 1.0)] * 4), shaft="silver", shaft_gloss=1.0,
        jaws=("needle_driver", "needle_driver"), thread_rgb=np.array([0.20, 0.12, 0.27]),
        light_cam_xyz=np.array([rng.uniform(-0.015, 0.015), rng.uniform(-0.038, -0.026), -0.005]),
        light_rgb=np.ones(3), exposure=1.0, auto_exposure=0.0, ambient=0.30, noise_sigma=float(rng.uniform(0.007, 0.013)),
        jpeg_quality=int(rng.integers(68, 86)), block_quality=0, capture_scale=1.0, interlace=False,
        lens_sigma_px=float(rng.uniform(0.6, 0.95)), drift_amp=float(rng.uniform(0.03, 0.07)),
        drift_period_s=float(rng.uniform(5.0, 12.0)), drift_phase=float(rng.uniform(0, 2 * np.pi)),
        tint_amp=rng.uniform(0.005, 0.02, 3), flicker_amp=0.0, shake_px=0.0,
        shadow_strength=float(rng.uniform(0.3, 0.45)), vignette=0.28, fov="full", fov_size=0.0,
        fov_centre_px=np.zeros(2), smoke=0.0, clutter=0,
    )


def _jigsaws_look(rng: np.random.Generator) -> Look:
    shaft = _shaft(rng, 0.75, 0.15)
    warm = rng.uniform(0.06, 0.10)
    low_res = bool(rng.random() < 0.5)
    return Look(
        scene="jigsaws", surface="jigsaws_pad",
        pad_rgb=np.array([0.79, 0.775, 0.715]) * rng.uniform(0.97, 1.03) + rng.uniform(-0.006, 0.006, 3),
        part_rgb=_parts(shaft.pop("shaft_rgb"), rng.uniform(0.45, 0.62)), **shaft,
        jaws=tuple(str(v) for v in rng.choice(JAW_KINDS, 2, p=[0.75, 0.25])),
        thread_rgb=np.array([0.04, 0.05, 0.05]) + rng.uniform(0.0, 0.04, 3),
        light_cam_xyz=np.array([rng.uniform(-0.02, 0.02), rng.uniform(-0.07, -0.04), rng.uniform(-0.01, 0.01)]),
        light_rgb=np.array([1.0 + warm, 1.0, 0.95 - 0.5 * warm]), exposure=float(rng.uniform(0.84, 0.94)),
        auto_exposure=float(rng.uniform(0.715, 0.735)),
        ambient=float(rng.uniform(0.20, 0.30)), noise_sigma=float(rng.uniform(0.008, 0.02)),
        jpeg_quality=int(rng.integers(55, 80)), block_quality=int(rng.integers(25, 60)),
        capture_scale=0.5 if low_res else 1.0, interlace=bool(rng.random() < 0.3),
        lens_sigma_px=float(rng.uniform(0.6, 1.0) if low_res else rng.uniform(0.9, 1.8)),
        **_camera_effects(rng), shake_px=float(rng.uniform(0.0, 0.35)),
        shadow_strength=float(rng.uniform(0.35, 0.55)), vignette=float(rng.uniform(0.18, 0.26)),
        fov="full", fov_size=0.0, fov_centre_px=np.zeros(2), smoke=0.0, clutter=int(rng.integers(4, 9)),
    )


def _tissue_look(rng: np.random.Generator) -> Look:
    shaft = _shaft(rng, 0.5, 0.4)
    fov = str(rng.choice(["letterbox", "circle", "full"], p=[0.5, 0.35, 0.15]))
    size = rng.uniform(0.08, 0.14) if fov == "letterbox" else rng.uniform(0.42, 0.56)
    return Look(
        scene="tissue", surface="tissue", pad_rgb=np.array([0.70, 0.26, 0.23]) + rng.uniform(-0.05, 0.05, 3),
        part_rgb=_parts(shaft.pop("shaft_rgb"), rng.uniform(0.45, 0.6)), **shaft,
        jaws=tuple(str(v) for v in rng.choice(JAW_KINDS, 2, p=[0.5, 0.5])),
        thread_rgb=np.array([0.25, 0.18, 0.35]) * rng.uniform(0.4, 1.0),
        light_cam_xyz=np.array([rng.uniform(-0.01, 0.01), rng.uniform(-0.012, 0.012), -0.002]),
        light_rgb=np.array([1.0, 0.97, 0.95]) + rng.uniform(-0.03, 0.03, 3),
        exposure=float(rng.uniform(1.3, 1.7)), auto_exposure=0.0,
        ambient=float(rng.uniform(0.12, 0.22)), noise_sigma=float(rng.uniform(0.006, 0.016)),
        jpeg_quality=int(rng.integers(60, 88)), block_quality=int(rng.integers(35, 75)) if rng.random() < 0.6 else 0,
        capture_scale=1.0, interlace=bool(rng.random() < 0.15), lens_sigma_px=float(rng.uniform(0.6, 1.6)),
        **_camera_effects(rng), shake_px=float(rng.uniform(0.0, 0.6)),
        shadow_strength=float(rng.uniform(0.2, 0.4)), vignette=float(rng.uniform(0.3, 0.55)),
        fov=fov, fov_size=float(size), fov_centre_px=rng.uniform(-12, 12, 2),
        smoke=float(rng.uniform(0.15, 0.45)) if rng.random() < 0.5 else 0.0, clutter=0,
    )


def _boxtrainer_look(rng: np.random.Generator) -> Look:
    shaft = _shaft(rng, 0.5, 0.2)
    fov = "circle" if rng.random() < 0.45 else "full"
    return Look(
        scene="boxtrainer", surface=str(rng.choice(["wood", "foam"])),
        pad_rgb=np.array([0.86, 0.68, 0.58]) + rng.uniform(-0.05, 0.05, 3),
        part_rgb=_parts(shaft.pop("shaft_rgb"), rng.uniform(0.45, 0.62)), **shaft,
        jaws=tuple(str(v) for v in rng.choice(JAW_KINDS, 2, p=[0.6, 0.4])),
        thread_rgb=rng.choice([[0.05, 0.05, 0.06], [0.2, 0.12, 0.3], [0.1, 0.25, 0.5]]).astype(float),
        light_cam_xyz=np.array([rng.uniform(-0.01, 0.01), rng.uniform(-0.03, 0.0), -0.003]),
        light_rgb=np.array([0.97, 1.0, 1.04]) + rng.uniform(-0.04, 0.04, 3),
        exposure=float(rng.uniform(1.1, 1.4)), auto_exposure=0.0,
        ambient=float(rng.uniform(0.15, 0.28)), noise_sigma=float(rng.uniform(0.01, 0.025)),
        jpeg_quality=int(rng.integers(55, 85)), block_quality=int(rng.integers(30, 70)) if rng.random() < 0.7 else 0,
        capture_scale=0.5 if rng.random() < 0.3 else 1.0, interlace=False, lens_sigma_px=float(rng.uniform(0.8, 2.0)),
        **_camera_effects(rng), shake_px=float(rng.uniform(0.0, 0.5)),
        shadow_strength=float(rng.uniform(0.3, 0.5)), vignette=float(rng.uniform(0.4, 0.65)),
        fov=fov, fov_size=float(rng.uniform(0.46, 0.6)), fov_centre_px=rng.uniform(-15, 15, 2),
        smoke=0.0, clutter=0,
    )


_SAMPLERS = {"jigsaws": _jigsaws_look, "tissue": _tissue_look, "boxtrainer": _boxtrainer_look, "pad": _pad_look}


def sample_look(scene: str, rng: np.random.Generator) -> Look:
    """Draw the appearance of one video of preset ``scene`` (one of :data:`SCENES`)."""
    try:
        sampler = _SAMPLERS[scene]
    except KeyError:
        raise ValueError(f"unknown scene {scene!r}; choose one of {', '.join(SCENES)}") from None
    return sampler(rng)
