"""What the browser page holds between events, typed, and converted once at the Gradio boundary.

A page keeps three ``gr.State`` values (held by the server, per browser tab): the frame on
screen (:class:`PageState`), the pending refine points, and the editor's bookkeeping
(:class:`EditorState`: whether the Paint tab is open, how masks are drawn — opacity, contours
only — and the edit a full disk or a read-only database left unsaved, :class:`PendingEdit`). Gradio holds them as plain
dicts (JSON-safe, the same whether they come from the page or through Gradio's API);
:mod:`labeltool.ui.app` turns them into these dataclasses with ``from_value`` before a handler
runs and back with ``to_value`` after it, so handlers only ever see the typed form.

Only *which* frame is shown and the label versions it shows are page state; who the user is
comes from the session cookie on every call, and every value here is checked by the store
again (a forged state reaches nothing the user could not open anyway).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from labeltool.curate.frames import FrameView
from labeltool.record import LabelRecord

DEFAULT_OPACITY = 0.38  # mask fill opacity of the overlays (0: contours only show)
Points = list[list[float]]  # refine clicks ``[x, y, label]`` (label 1 = positive, 0 = negative)


def _int(value: Any, default: int | None = None) -> int | None:
    try:
        return int(value)
    except (TypeError, ValueError):
        return default


@dataclass(frozen=True)
class PageState:
    """The frame on screen and the label versions the page shows (what an edit is checked against)."""

    video_id: int
    frame_index: int
    frame_id: int
    frame_count: int
    versions: dict[str, int] = field(default_factory=dict)
    lane: int = 0
    video_name: str = ""
    timestamp_s: float = 0.0
    source_index: int = 0

    @classmethod
    def of(cls, view: FrameView) -> PageState:
        return cls(
            video_id=view.video_id, frame_index=view.frame_index, frame_id=view.frame_id,
            frame_count=view.frame_count, versions=view.versions, lane=view.lane, video_name=view.video_name,
            timestamp_s=view.timestamp_s, source_index=view.source_index,
        )

    def with_labels(self, labels: dict[str, LabelRecord]) -> PageState:
        """The same frame, showing these labels' versions."""
        return replace(self, versions={**self.versions, **{t: r.version for t, r in labels.items()}})

    @classmethod
    def from_value(cls, value: Any) -> PageState | None:
        """From what Gradio holds (a dict, ``None``, or already a PageState); ``None`` without a frame."""
        if value is None or isinstance(value, PageState):
            return value
        if not isinstance(value, dict) or _int(value.get("video_id")) is None:
            return None
        versions = value.get("versions") if isinstance(value.get("versions"), dict) else {}
        return cls(
            video_id=int(value["video_id"]), frame_index=_int(value.get("frame_index"), 0),
            frame_id=_int(value.get("frame_id"), 0), frame_count=_int(value.get("frame_count"), 0),
            versions={str(t): _int(v, 0) for t, v in versions.items()}, lane=_int(value.get("lane"), 0),
            video_name=str(value.get("video_name") or ""), timestamp_s=float(value.get("timestamp_s") or 0.0),
            source_index=_int(value.get("source_index"), 0),
        )

    def to_value(self) -> dict[str, Any]:
        return {
            "video_id": self.video_id, "frame_index": self.frame_index, "frame_id": self.frame_id,
            "frame_count": self.frame_count, "versions": dict(self.versions), "lane": self.lane,
            "video_name": self.video_name, "timestamp_s": self.timestamp_s, "source_index": self.source_index,
        }


@dataclass(frozen=True)
class PendingEdit:
    """A tip click the storage refused (full disk, read-only database): kept for **Save**."""

    video_id: int
    frame_index: int
    tool: str
    version: int  # the version the tip was set on: a change made meanwhile is a conflict
    tip_xy: tuple[float, float]
    what: str            # how the status line names it, e.g. "Your left tip at (120, 80)"
    kind: str = "tip"

    @property
    def target(self) -> tuple[str, int, int, str]:
        """What the edit is for: a later save of the same target settles it."""
        return (self.kind, self.video_id, self.frame_index, self.tool)

    @classmethod
    def from_value(cls, value: Any) -> PendingEdit | None:
        if value is None or isinstance(value, PendingEdit):
            return value
        if not isinstance(value, dict) or value.get("kind") != "tip" or value.get("tip_xy") is None:
            return None
        video_id, frame_index = _int(value.get("video_id")), _int(value.get("frame_index"))
        if video_id is None or frame_index is None:
            return None
        x, y = value["tip_xy"]
        return cls(video_id=video_id, frame_index=frame_index, tool=str(value.get("tool")),
                   version=_int(value.get("version"), 0), tip_xy=(float(x), float(y)),
                   what=str(value.get("what") or "Your edit"))

    def to_value(self) -> dict[str, Any]:
        return {"kind": self.kind, "video_id": self.video_id, "frame_index": self.frame_index, "tool": self.tool,
                "version": self.version, "tip_xy": list(self.tip_xy), "what": self.what}


@dataclass(frozen=True)
class EditorState:
    """The editor's bookkeeping: Paint tab open or not, how masks are drawn, an unsaved edit."""

    active: bool = False                 # the Paint tab is open: frame changes redraw the editor
    pending: PendingEdit | None = None
    opacity: float = DEFAULT_OPACITY      # fill opacity of the masks in Review (the painter reads the slider)
    contour: bool = False                 # draw masks as outlines only

    def with_active(self, active: bool) -> EditorState:
        return replace(self, active=bool(active))

    def with_pending(self, pending: PendingEdit | None) -> EditorState:
        return replace(self, pending=pending)

    def with_display(self, opacity: Any, contour: Any) -> EditorState:
        """Mask fill opacity (a fraction, clipped to ``[0, 1]``; unreadable: unchanged) and contours-only."""
        try:
            value = float(opacity)
        except (TypeError, ValueError):
            value = self.opacity
        if value != value:  # NaN
            value = self.opacity
        return replace(self, opacity=min(max(value, 0.0), 1.0), contour=bool(contour))

    @classmethod
    def from_value(cls, value: Any) -> EditorState:
        """From what Gradio holds (a dict, ``None``, or already an EditorState)."""
        if isinstance(value, EditorState):
            return value
        if not isinstance(value, dict):
            return cls()
        return cls(active=bool(value.get("active")), pending=PendingEdit.from_value(value.get("pending")),
                   ).with_display(value.get("opacity", DEFAULT_OPACITY), value.get("contour", False))

    def to_value(self) -> dict[str, Any]:
        out: dict[str, Any] = {"active": self.active, "opacity": self.opacity, "contour": self.contour}
        if self.pending is not None:
            out["pending"] = self.pending.to_value()
        return out


def points_from_value(value: Any) -> Points:
    """Refine clicks as ``[[x, y, label], ...]`` (anything else: none)."""
    if not isinstance(value, list):
        return []
    return [[float(p[0]), float(p[1]), int(p[2])] for p in value if isinstance(p, (list, tuple)) and len(p) == 3]


__all__ = ["DEFAULT_OPACITY", "EditorState", "PageState", "PendingEdit", "Points", "points_from_value"]
