"""Generate a synthetic JIGSAWS dataset: videos, kinematics, meta file and ground truth.

Output layout (``<Task>`` defaults to ``Suturing``)::

    out_dir/<Task>/video/<Task>_<Trial>_capture1.avi        MJPG, 30 fps, 640x480
    out_dir/<Task>/kinematics/AllGestures/<Task>_<Trial>.txt 76 columns per frame
    out_dir/<Task>/meta_file_<Task>.txt                     trial, skill, GRS total, 6 items
    out_dir/ground_truth/<Task>_<Trial>/                    sidecar, see ground_truth.py
"""

from __future__ import annotations

import os
import re
import threading
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from labeltool.synth.backdrop import build_scene
from labeltool.synth.camera import CameraModel, sample_camera
from labeltool.synth.geometry import ray_capsule_hits, unit
from labeltool.synth.ground_truth import GT_DIRNAME, save_ground_truth
from labeltool.synth.jigsaws_writer import (
    MjpgWriter,
    kinematics_table,
    kinematics_text,
    meta_line,
    round_like_text,
)
from labeltool.synth.presets import DEFAULT_SCENE, SCENE_CHOICES, resolve_scene, sample_look
from labeltool.synth.props import (
    NEEDLE_RADIUS_M,
    ThreadLayout,
    needle_points_held,
    needle_points_on_pad,
    sample_thread_layout,
    thin_objects,
)
from labeltool.synth.render import accumulate, draw_thin, shadow_map, tool_masks, tool_zbuffer
from labeltool.synth.scene import PART_NAMES, Scene, tool_capsules
from labeltool.synth.sensor import Sensor
from labeltool.synth.skill import PROFILES, SURGEONS, sample_grs, skill_of
from labeltool.synth.trajectory import Motion, exit_targets, sample_motion

MAX_TRIALS_PER_SURGEON = 5
_SUB = 8  # motion samples per video frame
_LEAD = 2  # exposure reaches this many samples either side of a frame's instant
_EXTRA_FRAMES = 3  # motion beyond the video, for kinematics files that run longer


def trial_slots(n_videos: int) -> list[tuple[str, int]]:
    """``(surgeon, trial number)`` for ``n_videos`` trials, spread over surgeons first."""
    limit = len(SURGEONS) * MAX_TRIALS_PER_SURGEON
    if not 1 <= n_videos <= limit:
        raise ValueError(f"n_videos must be in 1..{limit} (8 surgeons x 5 trials), got {n_videos}")
    return [(SURGEONS[i % len(SURGEONS)], i // len(SURGEONS) + 1) for i in range(n_videos)]


def _tip_visible(camera: CameraModel, scene: Scene, tip_xyz: np.ndarray, other_caps: np.ndarray) -> bool:
    """Inside the frame and its field of view, and not hidden by the other tool or the pad."""
    w, h = camera.size_wh
    u, v = camera.project(tip_xyz)
    if not (-0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5):
        return False
    if scene.fov[int(round(v)), int(round(u))] < 0.5:
        return False
    ray = unit(tip_xyz)[None, :]
    tol = 0.0005
    pad_t = scene.pad.offset_m / float(ray[0] @ scene.pad.normal_xyz)
    if 0 < pad_t * ray[0, 2] < tip_xyz[2] - tol:
        return False
    for cap in other_caps:
        which, t, _ = ray_capsule_hits(ray, cap[:3], cap[3:6], float(cap[6]))
        if which.size and t[0] * ray[0, 2] < tip_xyz[2] - tol:
            return False
    return True


def _needle_at(motion: Motion, j: int, scene: Scene, needle0: dict) -> np.ndarray:
    holder = int(motion.holder[j])
    if holder >= 0:
        return needle_points_held(motion.tip_xyz[j, holder], motion.rot[j, holder], float(motion.grip_rad[j, holder]),
                                  jaw_length_m=scene.tool_shapes[holder].jaw_length_m)
    ang = needle0.get("angle", 0.0)
    gs, gw = needle0.get("sw", (0.02, -0.01))
    centre = (gs - NEEDLE_RADIUS_M * np.cos(ang), gw - NEEDLE_RADIUS_M * np.sin(ang))
    return needle_points_on_pad(scene.pad, centre, ang)


def _capsules_at(motion: Motion, j: int, scene: Scene) -> np.ndarray:
    return np.stack([
        tool_capsules(motion.tip_xyz[j, k], motion.rot[j, k], float(motion.grip_rad[j, k]), scene.ports_cam_xyz[k],
                      scene.tool_shapes[k])
        for k in (0, 1)
    ])


def _n_exposure_samples(camera: CameraModel, motion: Motion, j: int) -> int:
    """1, 3 or 5 sub-frame renders depending on image-space speed during the exposure.

    The speed is that of the tips and of points 2 cm up the jaw axis (near the wrist),
    which also catches fast wrist rotations.
    """
    disp = 0.0
    for k in (0, 1):
        for back_m in (0.0, 0.02):
            p0 = motion.tip_xyz[j - _LEAD, k] - back_m * motion.rot[j - _LEAD, k, :, 2]
            p1 = motion.tip_xyz[j + _LEAD, k] - back_m * motion.rot[j + _LEAD, k, :, 2]
            d = camera.project(p1) - camera.project(p0)
            if np.all(np.isfinite(d)):
                disp = max(disp, float(np.hypot(*d)))
    return 1 if disp < 4.0 else (3 if disp < 12.0 else 5)


@dataclass(frozen=True)
class _Trial:
    """Everything drawn for one trial before rendering."""

    name: str
    surgeon: str
    skill: str
    camera: CameraModel
    scene: Scene
    thread: ThreadLayout
    motion: Motion
    needle0: dict
    frames_j: np.ndarray  # (F + extra,) motion sample index of each frame's instant
    tip_world: np.ndarray  # (F + extra, 2, 3) rounded like the kinematics text
    rot_world: np.ndarray  # (F + extra, 2, 3, 3)
    grip: np.ndarray  # (F + extra, 2)


def _draw_trial(task: str, surgeon: str, number: int, seed: int, n_frames: int, fps: float,
                size_wh: tuple[int, int], scene_name: str = DEFAULT_SCENE) -> tuple[_Trial, dict[str, np.random.Generator]]:
    """Draw camera, scene and motion; returns the trial and the generators still to use.

    Geometry and motion come from streams that do not depend on the preset, so every preset
    of a seed renders the same trajectories through the same camera; the appearance has its
    own streams (``preset`` picks one for ``mixed``, ``look`` draws it).
    """
    skill = skill_of(surgeon)
    s_idx = SURGEONS.index(surgeon)
    surgeon_rng = np.random.default_rng([seed, s_idx, 7_919])
    names = ("camera", "scene", "motion", "kinematics", "noise", "meta", "preset", "look")
    children = np.random.SeedSequence([seed, s_idx, number]).spawn(len(names))
    rngs = {name: np.random.default_rng(child) for name, child in zip(names, children)}
    camera = sample_camera(surgeon_rng, rngs["camera"], size_wh)
    look = sample_look(resolve_scene(scene_name, rngs["preset"]), rngs["look"])
    scene = build_scene(camera, rngs["scene"], look, rngs["look"])
    thread = replace(sample_thread_layout(rngs["scene"]), rgb=look.thread_rgb)
    targets = exit_targets(camera, scene.pad, scene.ports_cam_xyz)
    motion, needle0 = sample_motion(rngs["motion"], PROFILES[skill], scene.pad, scene.ports_cam_xyz, targets,
                                    n_frames + _EXTRA_FRAMES, fps, sub=_SUB, lead=_LEAD)
    frames_j = _LEAD + _SUB * np.arange(n_frames + _EXTRA_FRAMES)
    # The written kinematics are the truth: round them, then render from exactly those points.
    tip_world = round_like_text(camera.cam_to_world(motion.tip_xyz[frames_j]))
    motion.tip_xyz[frames_j] = camera.world_to_cam(tip_world)
    rot_world = np.einsum("ij,fkjl->fkil", camera.R_world_from_cam, motion.rot[frames_j])
    trial = _Trial(
        name=f"{task}_{surgeon}{number:03d}", surgeon=surgeon, skill=skill, camera=camera, scene=scene,
        thread=thread, motion=motion, needle0=needle0, frames_j=frames_j, tip_world=tip_world,
        rot_world=rot_world, grip=motion.grip_rad[frames_j],
    )
    return trial, rngs


def _render_video(trial: _Trial, path: Path, n_frames: int, fps: float, rng: np.random.Generator,
                  on_frame=None) -> dict[str, np.ndarray]:
    """Render and write the video; returns the per-frame masks, capsules and visibility."""
    camera, scene, motion = trial.camera, trial.scene, trial.motion
    w, h = camera.size_wh
    sensor = Sensor(scene, rng)
    in_view = (scene.fov >= 0.5).reshape(-1)
    masks = np.zeros((n_frames, 2, h, (w + 7) // 8), np.uint8)
    caps_all = np.zeros((n_frames, 2, len(PART_NAMES), 7))
    visible = np.zeros((n_frames, 2), bool)
    path.parent.mkdir(parents=True, exist_ok=True)
    with MjpgWriter(path, fps, (w, h), scene.look.jpeg_quality) as writer:
        for f in range(n_frames):
            j = int(trial.frames_j[f])
            caps = _capsules_at(motion, j, scene)
            caps_all[f] = caps
            acc_a = np.zeros(w * h, np.float32)
            acc_rgb = np.zeros((w * h, 3), np.float32)
            n_sub = _n_exposure_samples(camera, motion, j)
            offsets = np.round(np.linspace(-_LEAD, _LEAD, n_sub)).astype(int) if n_sub > 1 else [0]
            for off in offsets:
                jj = j + int(off)
                zb = tool_zbuffer(scene, caps if off == 0 else _capsules_at(motion, jj, scene))
                lines = thin_objects(_needle_at(motion, jj, scene, trial.needle0), int(motion.passes[jj]),
                                     scene.pad, trial.thread, scene.look.light_cam_xyz)
                thin = draw_thin(scene, lines, zb)
                accumulate(acc_a, acc_rgb, 1.0 / len(offsets), zb, thin)
                if off == 0:
                    masks[f] = np.packbits((tool_masks(zb, thin[0], thin[1]) & in_view).reshape(2, h, w), axis=-1)
            writer.write(sensor.frame(shadow_map(scene, caps), acc_a, acc_rgb, f / fps))
            for k in (0, 1):
                visible[f, k] = _tip_visible(camera, scene, motion.tip_xyz[j, k], caps[1 - k])
            if on_frame is not None:
                on_frame()
    return {"masks_packed": masks, "capsules_cam": caps_all, "visible": visible}


def generate_trial(
    out_dir: Path, task: str, surgeon: str, number: int, index: int, seed: int,
    n_frames: int, fps: float, size_wh: tuple[int, int], scene: str = DEFAULT_SCENE, on_frame=None,
) -> str:
    """Draw, render and write one trial (video, kinematics, ground truth).

    ``index`` is the trial's position in the dataset: every fourth trial (shifted by the
    seed) gets a kinematics file 1-3 rows longer or shorter than its video, as some real
    JIGSAWS trials do. Returns the trial's meta-file line.
    """
    out_dir = Path(out_dir)
    trial, rngs = _draw_trial(task, surgeon, number, seed, n_frames, fps, size_wh, scene)
    delta = 0
    if (index + seed) % 4 == 3:
        delta = int(rngs["kinematics"].choice([-3, -2, -1, 1, 2, 3] if n_frames > 3 else [1, 2, 3]))
    n_rows = n_frames + delta
    table = kinematics_table(trial.tip_world[:n_rows], trial.rot_world[:n_rows], trial.grip[:n_rows], fps,
                             rngs["kinematics"])
    kin_path = out_dir / task / "kinematics" / "AllGestures" / f"{trial.name}.txt"
    kin_path.parent.mkdir(parents=True, exist_ok=True)
    kin_path.write_text(kinematics_text(table), encoding="utf-8")
    video_path = out_dir / task / "video" / f"{trial.name}_capture1.avi"
    rendered = _render_video(trial, video_path, n_frames, fps, rngs["noise"], on_frame)

    camera, scene = trial.camera, trial.scene
    w = camera.size_wh[0]
    tip_cam = trial.motion.tip_xyz[trial.frames_j[:n_frames]]
    present = np.unpackbits(rendered["masks_packed"], axis=-1, count=w).reshape(n_frames, 2, -1).any(axis=-1)
    arrays = dict(
        rendered, tip_xy=camera.project(tip_cam), tip_cam_xyz=tip_cam, tip_world_xyz=trial.tip_world[:n_frames],
        present=present, grip_rad=trial.grip[:n_frames], rot_world=trial.rot_world[:n_frames],
        needle_holder=trial.motion.holder[trial.frames_j[:n_frames]].astype(np.int8),
    )
    pad = scene.pad
    meta = {
        "trial": trial.name, "task": task, "surgeon": surgeon, "skill": trial.skill, "fps": float(fps),
        "size_wh": list(camera.size_wh), "n_frames": n_frames, "n_kinematic_rows": n_rows,
        "camera": camera.to_json(),
        "pad": {"origin_xyz": pad.origin_xyz.tolist(), "e1_xyz": pad.e1_xyz.tolist(), "e2_xyz": pad.e2_xyz.tolist(),
                "normal_xyz": pad.normal_xyz.tolist(), "offset_m": pad.offset_m},
        "ports_cam_xyz": scene.ports_cam_xyz.tolist(),
        "scene": scene.look.scene, "look": scene.look.summary(),
        "tool_shapes": [{"kind": t.kind, "jaw_length_m": t.jaw_length_m, "jaw_radius_m": t.jaw_radius_m,
                         "jaw_tip_radius_m": t.jaw_tip_radius_m} for t in scene.tool_shapes],
        "video": video_path.relative_to(out_dir).as_posix(), "kinematics": kin_path.relative_to(out_dir).as_posix(),
    }
    save_ground_truth(out_dir / GT_DIRNAME / trial.name, meta, arrays)
    return meta_line(trial.name, trial.skill, sample_grs(rngs["meta"], trial.skill))


def generate_dataset(
    out_dir: Path, n_videos: int = 4, seed: int = 0, duration_s: float = 6.0, fps: float = 30.0,
    size_wh: tuple[int, int] = (640, 480), task: str = "Suturing", progress: bool = False,
    *, workers: int | None = None, scene: str = DEFAULT_SCENE,
) -> list[str]:
    """Write ``n_videos`` synthetic JIGSAWS trials under ``out_dir``; returns their names.

    Trials are named ``<task>_<surgeon><number:03d>`` and spread over surgeons B..I first
    (B001, C001, ..., I001, B002, ...). The same ``seed`` gives byte-identical kinematics,
    meta and ground-truth files and pixel-identical videos; a trial does not depend on how
    many others are generated. ``workers`` trials are rendered at once, each in its own
    worker process (default: one per CPU core, at most one per trial; 1 renders here).
    ``scene`` is the look (:mod:`labeltool.synth.presets`): ``jigsaws`` (default),
    ``tissue``, ``boxtrainer``, ``pad`` (the original pink pad) or ``mixed`` (one per video);
    a seed gives the same camera and motion whatever the scene.
    """
    if scene not in SCENE_CHOICES:
        raise ValueError(f"scene must be one of {', '.join(SCENE_CHOICES)}, got {scene!r}")
    if not re.fullmatch(r"[A-Za-z_]+", task or ""):
        raise ValueError(f"task must be letters or underscores like 'Suturing', got {task!r}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    n_frames = int(round(duration_s * fps))
    if n_frames < 1:
        raise ValueError(f"duration_s * fps must give at least one frame, got {duration_s} s at {fps} fps")
    out_dir = Path(out_dir).resolve()
    slots = trial_slots(n_videos)
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    n_workers = min(len(slots), cores) if workers is None else max(1, int(workers))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_frames * len(slots), unit="frame", desc="synth")
    lock = threading.Lock()

    def tick() -> None:
        if bar is not None:
            with lock:
                bar.update(1)

    jobs = [
        {"out_dir": str(out_dir), "task": task, "surgeon": surgeon, "number": number, "index": index,
         "seed": int(seed), "n_frames": n_frames, "fps": float(fps), "size_wh": [int(v) for v in size_wh],
         "scene": scene}
        for index, (surgeon, number) in enumerate(slots)
    ]
    try:
        if n_workers > 1:
            from labeltool.synth.workers import run_in_subprocesses

            lines = run_in_subprocesses(jobs, n_workers, on_frame=tick)
        else:
            lines = [generate_trial(**dict(job, size_wh=tuple(job["size_wh"])), on_frame=tick) for job in jobs]
    finally:
        if bar is not None:
            bar.close()
    by_trial = {line.split("\t", 1)[0]: line for line in lines}
    meta_path = out_dir / task / f"meta_file_{task}.txt"
    meta_path.write_text("".join(by_trial[k] for k in sorted(by_trial)), encoding="utf-8")
    return [f"{task}_{s}{n:03d}" for s, n in slots]
