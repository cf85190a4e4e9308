"""JIGSAWS formats: kinematics (76 columns), meta file, and the folder layout.

Layout (one task folder, e.g. ``Suturing/``)::

    video/<Task>_<Trial>_capture1.avi
    kinematics/AllGestures/<Task>_<Trial>.txt    76 whitespace-separated columns per line
    meta_file_<Task>.txt                         tab-separated, empty fields between values

Kinematics columns (1-based as in the JIGSAWS readme): MTM-L 1-19, MTM-R 20-38,
PSM-L 39-57, PSM-R 58-76; each group is xyz (3), rotation matrix (9), translational
velocity (3), rotational velocity (3), gripper angle (1).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

KINEMATIC_COLUMNS = 76
SKILL_CODES = ("N", "I", "E")
VIDEO_SUFFIXES = (".avi", ".mp4", ".mov", ".mkv", ".m4v")
_TRIAL_RE = re.compile(r"^(?P<task>[A-Za-z_]+?)_(?P<surgeon>[A-Z])(?P<num>\d{3})$")
_UNSAFE_RE = re.compile("[\x00-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069]")  # controls, bidi overrides


class InputError(ValueError):
    """Bad input data; the message names the file (and line) and what to do."""


@dataclass(frozen=True)
class MetaRow:
    trial: str  # e.g. Suturing_B001
    skill_level: str  # N / I / E
    grs_total: float
    grs_scores: list[int]  # the six GRS sub-scores


@dataclass(frozen=True)
class VideoSource:
    """A video to ingest, with the JIGSAWS side files that belong to it (if any)."""

    path: Path
    name: str
    task: str | None = None
    trial: str | None = None
    surgeon: str | None = None
    kinematics_path: Path | None = None
    meta: MetaRow | None = None
    meta_error: str | None = None


def parse_kinematics_text(text: str, *, source: str = "<kinematics>") -> np.ndarray:
    """Parse a JIGSAWS kinematics file's text into a ``(rows, 76)`` float64 array."""
    rows: list[list[float]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        parts = line.split()
        if len(parts) != KINEMATIC_COLUMNS:
            raise InputError(
                f"{source}:{lineno}: expected {KINEMATIC_COLUMNS} kinematic columns, found "
                f"{len(parts)} (JIGSAWS kinematics have MTM-L, MTM-R, PSM-L, PSM-R x 19 values); fix "
                "that line or use the trial's file from kinematics/AllGestures"
            )
        values = []
        for col, part in enumerate(parts, start=1):
            try:
                value = float(part)
            except ValueError:
                raise InputError(
                    f"{source}:{lineno}: column {col} is not a number ({part[:20]!r}); "
                    "fix or remove that line"
                ) from None
            if not math.isfinite(value):
                raise InputError(
                    f"{source}:{lineno}: column {col} is {part!r}; kinematics must be finite "
                    "numbers (interpolate or drop the bad rows)"
                )
            values.append(value)
        rows.append(values)
    if not rows:
        raise InputError(
            f"{source}: the kinematics file is empty; copy it again, or remove it to ingest the video "
            "without kinematics"
        )
    return np.asarray(rows, dtype=np.float64)


def load_kinematics(path: Path) -> np.ndarray:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(
            f"{path}: kinematics file is not text (expected 76 numbers per line); copy the trial's "
            "kinematics/AllGestures file again"
        ) from None
    return parse_kinematics_text(text, source=str(path))


def parse_meta_text(text: str, *, source: str = "<meta>") -> tuple[dict[str, MetaRow], list[str]]:
    """Parse a meta file: ``(rows by trial, errors)``; a bad line is an error, not a crash."""
    rows: dict[str, MetaRow] = {}
    errors: list[str] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        fields = [f.strip() for f in line.split("\t") if f.strip()]
        where = f"{source}:{lineno}"
        if len(fields) != 9:
            trial = f" for {fields[0]}" if fields else ""
            errors.append(
                f"{where}: expected 9 tab-separated fields (trial, skill, GRS total, 6 "
                f"sub-scores){trial}, found {len(fields)}; fix that line (fields are separated by tabs)"
            )
            continue
        trial, skill, total, *subs = fields
        if skill not in SKILL_CODES:
            errors.append(f"{where}: unknown skill level {skill!r} for {trial}; use N, I or E")
            rows.pop(trial, None)
            continue
        try:
            grs_total = float(total)
            scores = [int(s) for s in subs]
        except ValueError:
            errors.append(f"{where}: GRS scores of {trial} must be numbers, got {fields[2:]}; fix that line")
            continue
        if any(not 1 <= s <= 5 for s in scores):
            errors.append(f"{where}: GRS sub-scores of {trial} must lie in 1..5, got {scores}; fix that line")
            continue
        rows[trial] = MetaRow(trial=trial, skill_level=skill, grs_total=grs_total, grs_scores=scores)
    return rows, errors


def load_meta(path: Path) -> tuple[dict[str, MetaRow], list[str]]:
    try:
        text = Path(path).read_text(encoding="utf-8")
    except UnicodeDecodeError:
        return {}, [f"{path}: meta file is not UTF-8 text; save it as UTF-8"]
    return parse_meta_text(text, source=str(path))


def unsafe_characters(text: str) -> list[str]:
    """Control and bidirectional-override characters in ``text``, escaped (``"\\n"``, ``"\\u202e"``)."""
    return sorted({ascii(ch)[1:-1] for ch in _UNSAFE_RE.findall(text)})


def check_file_name(path: Path) -> None:
    """Refuse a file name with control or bidi-override characters (it becomes the video name)."""
    bad = unsafe_characters(Path(path).name)
    if bad:
        raise InputError(
            f"{ascii(str(path))}: the file name holds control or text-direction characters "
            f"({', '.join(bad)}); rename the file using letters, digits, spaces, '.', '-' or '_'"
        )


def split_trial(name: str) -> tuple[str | None, str | None, str | None]:
    """``Suturing_B001`` → ``("Suturing", "B", "B001")``; unknown names give Nones."""
    m = _TRIAL_RE.match(name)
    if not m:
        return None, None, None
    return m["task"], m["surgeon"], f"{m['surgeon']}{m['num']}"


def _video_name(path: Path) -> str:
    stem = path.stem
    return re.sub(r"_capture\d+$", "", stem)


def _task_dirs(root: Path) -> list[Path]:
    if (root / "video").is_dir():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "video").is_dir())


def discover(root: Path) -> tuple[list[VideoSource], list[str]]:
    """Find the videos under ``root`` (a JIGSAWS task folder, a dataset root or a plain
    folder of videos, or one video file). Returns ``(sources, errors)``."""
    if "\x00" in str(root):
        raise InputError(f"{ascii(str(root))}: the path contains a NUL byte; pass the folder's real path")
    root = Path(root)
    if not root.exists():
        raise InputError(f"{root} does not exist; pass a JIGSAWS folder, a folder of videos or a video")
    if root.is_file():
        return [VideoSource(path=root, name=_video_name(root))], []
    sources: list[VideoSource] = []
    errors: list[str] = []
    task_dirs = _task_dirs(root)
    if not task_dirs:
        for path in sorted(p for p in root.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES):
            sources.append(VideoSource(path=path, name=_video_name(path)))
        return sources, errors
    for task_dir in task_dirs:
        meta_rows: dict[str, MetaRow] = {}
        meta_errors: list[str] = []
        for meta_path in sorted(task_dir.glob("meta_file_*.txt")):
            rows, errs = load_meta(meta_path)
            meta_rows.update(rows)
            meta_errors.extend(errs)
        errors.extend(meta_errors)
        for path in sorted((task_dir / "video").iterdir()):
            if path.suffix.lower() not in VIDEO_SUFFIXES or "_capture2" in path.stem:
                continue
            name = _video_name(path)
            task, surgeon, trial = split_trial(name)
            kin = task_dir / "kinematics" / "AllGestures" / f"{name}.txt"
            bad_meta = next((e for e in meta_errors if f" {name}" in e or f"{name} " in e), None)
            sources.append(
                VideoSource(
                    path=path, name=name, task=task, trial=trial, surgeon=surgeon,
                    kinematics_path=kin if kin.is_file() else None,
                    meta=meta_rows.get(name), meta_error=bad_meta,
                )
            )
    return sources, errors
