"""Builders: curated labels taken from the synthetic ground truth, plus hard mask cases.

``label_store_from_gt``: the ingested synthetic store with every stored frame of every
video labelled from ground truth and accepted (tools not in the frame marked absent), splits
B001/C001 train and D001 val, and these edits on Suturing_B001 (see ``SPECIAL``):

- frame 3 left: a hole punched inside the mask;
- frame 4 left: the mask cut in two parts;
- frame 5 left: a tiny 2-pixel mask;
- frame 6 left: the tip moved outside the mask;
- frame 7 left: accepted with an empty mask (tool decided not there).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from sqlalchemy import select

from labeltool.record import TOOLS, LabelRecord, LabelStatus
from labeltool.store import Store
from labeltool.store.labels import labels_for_frames, save_label
from labeltool.store.models import Frame, Video
from labeltool.store.users import add_user
from labeltool.store.videos import frame_jpeg, get_frame, get_video

SPLITS = {"Suturing_B001": "train", "Suturing_C001": "train", "Suturing_D001": "val"}
SPECIAL = {"hole": (3, "left"), "parts": (4, "left"), "tiny": (5, "left"), "tip_outside": (6, "left"),
           "empty": (7, "left")}
SPECIAL_VIDEO = "Suturing_B001"


def punch_hole(mask: np.ndarray) -> np.ndarray:
    """The mask with a disc removed around its deepest interior pixel (still one component)."""
    padded = np.pad(mask, 1).astype(np.uint8)  # the frame edge counts as outside
    dist = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]
    y, x = np.unravel_index(int(np.argmax(dist)), dist.shape)
    radius = int(dist[y, x]) - 2
    assert radius >= 1, "the tool mask is too thin to punch a hole into"
    out = np.ascontiguousarray(mask, dtype=np.uint8)
    cv2.circle(out, (int(x), int(y)), radius, 0, -1)
    assert n_holes(out) == n_holes(mask) + 1, (y, x, radius, n_holes(mask), n_holes(out), int(mask.sum()), n_parts(mask))
    return out.astype(bool)


def cut_in_two(mask: np.ndarray) -> np.ndarray:
    """The mask with a 3-pixel band removed across its middle, so it has two parts."""
    ys, xs = np.nonzero(mask)
    for axis, centre in ((1, int(np.median(xs))), (0, int(np.median(ys)))):
        out = mask.copy()
        if axis == 1:
            out[:, centre - 1:centre + 2] = False
        else:
            out[centre - 1:centre + 2, :] = False
        n_parts = cv2.connectedComponents(np.ascontiguousarray(out, dtype=np.uint8))[0] - 1
        if n_parts >= 2:
            return out
    raise AssertionError("could not cut the mask in two")


def n_holes(mask: np.ndarray) -> int:
    _c, hierarchy = cv2.findContours(np.ascontiguousarray(mask, dtype=np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    return 0 if hierarchy is None else int((hierarchy[0][:, 3] != -1).sum())


def n_parts(mask: np.ndarray) -> int:
    return cv2.connectedComponents(np.ascontiguousarray(mask, dtype=np.uint8))[0] - 1


def gt_record(gt, source_index: int, k: int, *, status: LabelStatus = LabelStatus.ACCEPTED, **kw) -> LabelRecord:
    """The ground-truth label of tool ``k`` at a native frame (absent when not present)."""
    return gt.label_record(source_index, k, status=status, **kw)


def special_record(kind: str, record: LabelRecord) -> LabelRecord:
    mask = record.mask
    if kind == "hole":
        return record.with_changes(mask=punch_hole(mask))
    if kind == "parts":
        return record.with_changes(mask=cut_in_two(mask))
    if kind == "tiny":
        y, x = (int(v) for v in np.argwhere(mask)[0])
        tiny = np.zeros_like(mask)
        tiny[y, x] = tiny[y, min(x + 1, mask.shape[1] - 1)] = True
        return record.with_changes(mask=tiny)
    if kind == "tip_outside":
        ys, xs = np.nonzero(~mask)
        far = int(np.argmax((ys - np.nonzero(mask)[0].mean()) ** 2 + (xs - np.nonzero(mask)[1].mean()) ** 2))
        return record.with_changes(tip_xy=(float(xs[far]) + 0.25, float(ys[far]) + 0.25))
    if kind == "empty":
        return record.with_changes(mask=np.zeros_like(mask), tip_xy=None, visible=False)
    raise ValueError(kind)


def label_store_from_gt(store: Store, synth_dir: Path, *, videos: dict[str, str] | None = None,
                        special: bool = True) -> None:
    """Accept ground-truth labels for every stored frame of ``videos`` and set their splits."""
    from labeltool.synth import load_ground_truth

    videos = SPLITS if videos is None else videos

    def write(session) -> None:
        user = add_user(session, "curator", "lead", "curator-pass-1")
        for name, split in videos.items():
            video = session.scalar(select(Video).where(Video.name == name))
            video.split = split
            gt = load_ground_truth(synth_dir, video.name)
            frames = session.scalars(select(Frame).where(Frame.video_id == video.id).order_by(Frame.index))
            for frame in frames:
                for k in range(len(TOOLS)):
                    record = gt_record(gt, frame.source_index, k)
                    for kind, (index, tool) in SPECIAL.items():
                        if special and name == SPECIAL_VIDEO and (frame.index, TOOLS[k]) == (index, tool):
                            assert not record.is_empty, f"{kind}: the ground-truth tool is absent there"
                            record = special_record(kind, record)
                    save_label(session, record, frame_id=frame.id, expected_version=0, user_id=user.id,
                               action="accept" if record.status is LabelStatus.ACCEPTED else "absent")

    store.write(write)


def files_bytes(root: Path, *parts: str) -> dict[str, bytes]:
    """``{relative path: bytes}`` of every file under ``root/<part>`` (or ``root``)."""
    base = root.joinpath(*parts)
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(base.rglob("*")) if p.is_file()}


def stored_labels(store, stem: str) -> dict:
    """The store's lane-0 labels of the frame a file stem names, by tool, plus its JPEG."""
    video_name, index = stem.rsplit("_", 1)

    def read(session):
        frame = get_frame(session, get_video(session, video_name).id, int(index))
        labels = labels_for_frames(session, [frame.id])
        return {t: labels[(frame.id, t)] for t in TOOLS if (frame.id, t) in labels}, frame_jpeg(session, frame.id)

    return store.read(read)
