"""Suturing-like tool motion: scripted phases, minimum-jerk moves, skill-dependent noise.

The planner writes key poses for each tool in pad coordinates ``(s, w, h)`` plus roll,
jaw opening and wrist bend, phase by phase (approach the entry dot, drive the needle, grasp
it at the exit dot, pull, hand over, repeat). Key poses are joined by minimum-jerk segments
on a "plan clock"; hesitations slow that clock smoothly; tremor, slow drift and excursions
out of the view are added on top. Everything is sampled on a fine grid (``sub`` samples per
video frame) so that motion blur can integrate over the exposure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from labeltool.synth.camera import CameraModel
from labeltool.synth.geometry import tool_frames, unit
from labeltool.synth.scene import DOT_S_M, DOT_W_M, Pad
from labeltool.synth.skill import SkillProfile

# Key pose columns.
_S, _W, _H, _ROLL, _GRIP, _BEND = range(6)
_MIN_TIP_H_M = 0.0032
NO_HOLDER = -1


@dataclass(frozen=True)
class Motion:
    """Sampled motion of both tools on a grid of ``N`` instants, ``dt_s`` apart.

    Sample ``j`` is at time ``(j - lead) * dt_s`` seconds from the first video frame.
    Tool axis 0 is the left tool, 1 the right tool; positions are camera frame, metres.
    """

    dt_s: float
    lead: int
    tip_xyz: np.ndarray  # (N, 2, 3) jaw-tip midpoint
    rot: np.ndarray  # (N, 2, 3, 3) tool rotation, columns x (jaw opening), y, z (jaw axis)
    grip_rad: np.ndarray  # (N, 2) jaw opening angle
    holder: np.ndarray  # (N,) int8: which tool holds the needle, -1 = nobody
    passes: np.ndarray  # (N,) int8: index of the last dot pair the needle was pulled through, -1 none


def _min_jerk(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _interpolate(times: np.ndarray, keys: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk interpolation of key rows ``(K, D)`` at plan times ``tau`` -> ``(N, D)``."""
    k = np.clip(np.searchsorted(times, tau, side="right") - 1, 0, len(times) - 1)
    k1 = np.minimum(k + 1, len(times) - 1)
    span = np.maximum(times[k1] - times[k], 1e-9)
    s = np.where(k1 > k, _min_jerk((tau - times[k]) / span), 0.0)
    return keys[k] + s[:, None] * (keys[k1] - keys[k])


def _band_noise(rng: np.random.Generator, n: int, dt_s: float, band_hz: tuple[float, float], dims: int) -> np.ndarray:
    """Unit-RMS noise ``(n, dims)`` limited to ``band_hz``."""
    white = rng.standard_normal((n, dims))
    spec = np.fft.rfft(white, axis=0)
    freq = np.fft.rfftfreq(n, dt_s)
    spec[(freq < band_hz[0]) | (freq > band_hz[1])] = 0.0
    out = np.fft.irfft(spec, n=n, axis=0)
    rms = np.sqrt(np.mean(out * out, axis=0, keepdims=True))
    return out / np.maximum(rms, 1e-12)


def _smooth_window(t: np.ndarray, start: float, hold: float, ramp: float) -> np.ndarray:
    """0 -> 1 over ``ramp`` from ``start``, 1 for ``hold``, back to 0 over ``ramp``."""
    up = _min_jerk((t - start) / ramp)
    down = _min_jerk((t - start - ramp - hold) / ramp)
    return up - down


class _Planner:
    """Appends key poses per tool; both tools share phase boundaries via :meth:`sync`."""

    def __init__(self, rng: np.random.Generator, prof: SkillProfile, start: np.ndarray) -> None:
        self.rng = rng
        self.prof = prof
        self.times: list[list[float]] = [[0.0], [0.0]]
        self.keys: list[list[np.ndarray]] = [[start[0].copy()], [start[1].copy()]]
        self.holder_events: list[tuple[float, int]] = []
        self.pass_events: list[tuple[float, int]] = []

    def now(self, tool: int) -> float:
        return self.times[tool][-1]

    def dur(self, base_s: float) -> float:
        return base_s * self.prof.tempo * float(self.rng.uniform(0.85, 1.15))

    def move(self, tool: int, base_s: float, s=None, w=None, h=None, roll=None, grip=None, bend=None,
             precise: bool = False) -> None:
        prev = self.keys[tool][-1]
        target = prev.copy()
        for col, val in ((_S, s), (_W, w), (_H, h), (_ROLL, roll), (_GRIP, grip), (_BEND, bend)):
            if val is not None:
                target[col] = val
        jit = self.prof.waypoint_jitter_m * (0.4 if precise else 1.0)
        if s is not None or w is not None:
            target[[_S, _W]] += self.rng.normal(0.0, jit, 2)
        if h is not None:
            target[_H] += self.rng.normal(0.0, 0.3 * jit)
        target[_H] = max(target[_H], _MIN_TIP_H_M + 0.001)
        dur = self.dur(base_s)
        t0 = self.now(tool)
        dist = float(np.linalg.norm(target[:3] - prev[:3]))
        if self.prof.overshoot > 0 and dist > 0.004 and self.rng.random() < 0.8:
            over = prev.copy()
            gain = 1.0 + self.prof.overshoot * float(self.rng.uniform(0.5, 1.5))
            over[:3] = prev[:3] + gain * (target[:3] - prev[:3]) + self.rng.normal(0.0, jit, 3) * [1, 1, 0.3]
            over[_H] = max(over[_H], _MIN_TIP_H_M + 0.001)
            over[3:] = target[3:]
            self.times[tool].append(t0 + 0.72 * dur)
            self.keys[tool].append(over)
        self.times[tool].append(t0 + dur)
        self.keys[tool].append(target)

    def hold(self, tool: int, base_s: float) -> None:
        self.times[tool].append(self.now(tool) + self.dur(base_s))
        self.keys[tool].append(self.keys[tool][-1].copy())

    def sync(self) -> float:
        t = max(self.now(0), self.now(1))
        for tool in (0, 1):
            if self.now(tool) < t:
                self.times[tool].append(t)
                self.keys[tool].append(self.keys[tool][-1].copy())
        return t

    def grasp(self, tool: int, base_s: float, s: float, w: float, h: float, **pose) -> None:
        """Approach with open jaws, close; novices sometimes need a second try."""
        self.move(tool, 0.6 * base_s, s=s, w=w, h=h + 0.004, grip=float(self.rng.uniform(0.4, 0.6)), **pose)
        if self.rng.random() < self.prof.regrasp_prob:
            self.move(tool, 0.3 * base_s, h=h, grip=0.15, precise=True)
            self.move(tool, 0.3 * base_s, h=h + 0.003, grip=0.5, precise=True)
        self.move(tool, 0.4 * base_s, s=s, w=w, h=h, grip=0.0, precise=True)


def _plan_suturing(rng: np.random.Generator, prof: SkillProfile, plan_len_s: float) -> tuple[_Planner, dict]:
    """Script phases until the plan clock passes ``plan_len_s``; returns the planner and the needle start."""
    pair = int(rng.integers(0, 4))
    w0 = DOT_W_M[pair]
    start = np.array([
        [-0.030, w0 + 0.008, 0.020, 0.2, 0.0, 0.3],
        [0.029, w0 - 0.006, 0.020, -0.3, 0.0, 0.3],
    ])
    start[:, :3] += rng.normal(0.0, 0.004, (2, 3)) * [1, 1, 0.3]
    p = _Planner(rng, prof, start)
    mode = rng.choice(["pickup", "approach", "handover"], p=[0.4, 0.35, 0.25])
    needle0 = {"on_pad": mode == "pickup", "holder": {"pickup": NO_HOLDER, "approach": 1, "handover": 0}[mode]}
    p.hold(0, float(rng.uniform(0.05, 0.4)))
    p.hold(1, float(rng.uniform(0.05, 0.4)))
    if mode == "pickup":
        ns, nw = float(rng.uniform(0.012, 0.03)), float(w0 + rng.uniform(-0.012, 0.004))
        needle0["sw"] = (ns, nw)
        needle0["angle"] = float(rng.uniform(0, 2 * np.pi))
        p.grasp(1, 1.4, s=ns, w=nw, h=0.0045, roll=0.0, bend=0.55)
        p.holder_events.append((p.now(1), 1))
        p.move(1, 0.6, s=0.026, w=w0 - 0.004, h=0.018, bend=0.35)
        p.sync()
    while p.sync() < plan_len_s:
        w_i = DOT_W_M[pair]
        if mode != "handover":
            # Approach the entry dot with the needle; the left hand waits near the exit.
            p.move(1, 0.9, s=DOT_S_M + 0.007, w=w_i + 0.002, h=0.009, roll=-0.6, grip=0.0, bend=0.4)
            p.move(0, 0.9, s=-0.026, w=w_i + 0.006, h=0.016, roll=0.2, grip=0.0, bend=0.3)
            p.sync()
            # Drive: rotate the wrist so the needle passes under the incision.
            p.move(1, 1.1, s=DOT_S_M - 0.003, w=w_i, h=0.0055, roll=0.9, bend=0.55, precise=True)
            p.hold(0, 0.5)
            p.sync()
            # Grasp the needle tip at the exit dot, then the right hand lets go.
            p.grasp(0, 0.8, s=-DOT_S_M - 0.004, w=w_i + 0.001, h=0.006, roll=0.0, bend=0.45)
            t = p.sync()
            p.holder_events.append((t, 0))
            p.move(1, 0.3, grip=float(rng.uniform(0.35, 0.55)), h=0.009)
            p.sync()
            # Pull the needle and thread out, up and to the left.
            p.move(0, 1.0, s=-0.036, w=w_i + 0.006, h=0.022, roll=-0.4, bend=0.2)
            if rng.random() < prof.cross_prob:
                # The right hand reaches over to tension the thread: the shafts cross.
                p.move(1, 0.8, s=-0.022, w=w_i + 0.014, h=0.024, grip=0.0, bend=0.3)
                p.hold(1, 0.3)
            p.move(1, 1.0, s=0.027, w=w_i - 0.01, h=0.018, grip=0.0, bend=0.3)
            t = p.sync()
            p.pass_events.append((t, pair))
            pair = (pair + 1) % 4
        mode = "run"
        # Hand over to the right hand at the centre; sometimes the instruments cross.
        w_n = DOT_W_M[pair] + 0.004
        cross = rng.random() < prof.cross_prob
        # The right jaws close on the needle just above and beside the left jaws.
        s_l, s_r = (0.008, -0.008) if cross else (-0.002, 0.002)
        p.move(0, 1.0, s=s_l, w=w_n, h=0.017, roll=0.3, bend=0.25)
        p.hold(1, 0.3)
        p.grasp(1, 0.8, s=s_r, w=w_n + 0.001, h=0.021, roll=-0.4, bend=0.3)
        t = p.sync()
        p.holder_events.append((t, 1))
        p.move(0, 0.35, grip=float(rng.uniform(0.35, 0.55)))
        p.move(0, 0.6, s=-0.028, w=w_n - 0.004, h=0.018, grip=0.0)
        p.move(1, 0.6, s=0.026, w=w_n - 0.01, h=0.016)
    return p, needle0


def exit_targets(camera: CameraModel, pad: Pad, ports_xyz: np.ndarray) -> np.ndarray:
    """``(2, 3)`` points on the way from the pad to each port that project well outside the frame.

    A tool that retracts there along its shaft leaves the view entirely.
    """
    w, h = camera.size_wh
    margin = 0.2 * w
    out = []
    for port in ports_xyz:
        for lam in np.linspace(0.05, 0.95, 91):
            p = pad.origin_xyz + lam * (port - pad.origin_xyz)
            u, v = camera.project(p)
            if u < -margin or u > w + margin or v < -margin or v > h + margin:
                break
        out.append(p)
    return np.stack(out)


def sample_motion(
    rng: np.random.Generator, prof: SkillProfile, pad: Pad, ports_xyz: np.ndarray,
    out_of_view_xyz: np.ndarray, n_frames: int, fps: float, sub: int = 8, lead: int = 2,
) -> tuple[Motion, dict]:
    """Sample ``n_frames`` video frames of motion at ``sub`` samples per frame.

    Args:
        out_of_view_xyz: ``(2, 3)`` a point well outside the view for each tool (where
            excursions head), camera frame.
        lead: extra samples before frame 0 (and after the last frame) for motion blur.

    Returns:
        ``(motion, needle_start)``; ``needle_start`` says whether the needle starts on the
        pad (with its ``sw`` position and in-plane ``angle``) and who holds it at first.
    """
    dt = 1.0 / (fps * sub)
    n = n_frames * sub + 2 * lead + 1
    t = (np.arange(n) - lead) * dt
    # Hesitations: the plan clock slows to a stop and restarts smoothly.
    speed = np.ones(n)
    for _ in range(int(rng.poisson(prof.pause_rate_hz * n * dt))):
        ramp = 0.12
        hold = float(rng.uniform(*prof.pause_s))
        speed *= 1.0 - _smooth_window(t, float(rng.uniform(t[0], t[-1])), hold, ramp)
    tau = np.concatenate([[0.0], np.cumsum(speed[1:] * dt)])
    planner, needle0 = _plan_suturing(rng, prof, float(tau[-1]) + 0.5)
    tips = np.empty((n, 2, 3))
    rots = np.empty((n, 2, 3, 3))
    grips = np.empty((n, 2))
    for tool in (0, 1):
        states = _interpolate(np.asarray(planner.times[tool]), np.stack(planner.keys[tool]), tau)
        noise = (prof.tremor_m * _band_noise(rng, n, dt, (3.0, 9.0), 3)
                 + prof.wander_m * _band_noise(rng, n, dt, (0.2, 1.5), 3))
        swh = states[:, :3] + noise * [1.0, 1.0, 0.6]
        swh[:, _H] = np.maximum(swh[:, _H], _MIN_TIP_H_M)
        tip = pad.to_cam(swh)
        # Excursions out of the view: blend towards a point outside the frame.
        for _ in range(int(rng.poisson(prof.exit_rate_hz * n * dt))):
            start = float(rng.uniform(t[0] - 0.5, t[-1]))
            w = _smooth_window(t, start, float(rng.uniform(0.1, 0.6)), float(rng.uniform(0.3, 0.5)))
            target = out_of_view_xyz[tool] + rng.normal(0.0, 0.006, 3)
            tip = tip + w[:, None] * (target - tip) * float(rng.uniform(0.75, 1.0))
        # Wrist roll jitters with the tremor: about 0.06 rad for novices, 0.01 for experts.
        roll = states[:, _ROLL] + 200.0 * prof.tremor_m * _band_noise(rng, n, dt, (0.5, 4.0), 1)[:, 0]
        # The jaws bend from the shaft (port -> tip) towards the pad by the wrist angle.
        shaft = unit(tip - ports_xyz[tool])
        down = unit(-pad.normal_xyz - (shaft @ -pad.normal_xyz)[:, None] * shaft)
        bend = states[:, _BEND:_BEND + 1]
        rots[:, tool] = tool_frames(np.cos(bend) * shaft + np.sin(bend) * down, pad.normal_xyz, roll)
        tips[:, tool] = tip
        grips[:, tool] = np.clip(states[:, _GRIP], 0.0, None)
    holder = np.full(n, needle0["holder"], dtype=np.int8)
    for t_ev, who in planner.holder_events:
        holder[tau >= t_ev] = who
    passes = np.full(n, -1, dtype=np.int8)
    for t_ev, pair in planner.pass_events:
        passes[tau >= t_ev] = pair
    motion = Motion(dt_s=dt, lead=lead, tip_xyz=tips, rot=rots, grip_rad=grips, holder=holder, passes=passes)
    return motion, needle0
