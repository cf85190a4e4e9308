"""The paint editor's wire format: what ``static/painter.js`` is given and what it sends back.

The painter (the Paint tab) is a canvas of our own, not an upload widget: nothing is uploaded.

- **To the page** (:func:`paint_src_html`, into ``#lt-paint-src``): the frame it paints on
  (video, frame index and id, tool, label version, size), the background (the frame with the
  other tool drawn faintly, a JPEG in Gradio's cache) and the tool's mask (a PNG whose alpha is
  the mask). The painter loads them when they change.
- **From the page** (:class:`PaintStroke`, the hidden ``#lt-paint-data`` box): after every
  stroke, the whole mask of the tool as row-major run lengths (background first) with the frame,
  tool and the label version it was painted on, and a sequence number. Each stroke names its
  own frame, so a stroke made just before *next* is saved on the frame it was painted on, and
  the version makes a stroke on a label someone changed meanwhile an edit conflict.
- **Back** (:func:`paint_ack_html`, into ``#lt-paint-ack``): the stroke's sequence number and the
  label version it produced (or that it was not saved), so the painter sends its next stroke
  on the right version and keeps a refused one for **Save**.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from labeltool.record import check_tool

MAX_RUNS = 200_000  # a 640x480 mask of 200,000 runs is noise, not a tool; the body cap stops worse


class PaintError(ValueError):
    """A stroke the server cannot use (the message says what to do)."""


@dataclass(frozen=True)
class PaintStroke:
    """One stroke's result: the tool's whole mask on one frame, and the version it was painted on."""

    video_id: int
    frame_index: int
    frame_id: int
    tool: str
    version: int
    size_hw: tuple[int, int]
    runs: tuple[int, ...]
    seq: int = 0

    @classmethod
    def parse(cls, text: Any) -> PaintStroke:
        """From the JSON the painter sends; raises :class:`PaintError` naming the problem."""
        if not isinstance(text, str) or not text.strip():
            raise PaintError("the editor sent no stroke; paint again")
        try:
            data = json.loads(text)
            runs_text = str(data["runs"])
            runs = tuple(int(r) for r in runs_text.split(",")) if runs_text else ()
            stroke = cls(
                video_id=int(data["video_id"]), frame_index=int(data["frame_index"]), frame_id=int(data["frame_id"]),
                tool=str(data["tool"]), version=int(data["version"]),
                size_hw=(int(data["size_hw"][0]), int(data["size_hw"][1])), runs=runs, seq=int(data.get("seq", 0)),
            )
        except (ValueError, KeyError, TypeError, IndexError):
            raise PaintError("the editor sent a stroke this server cannot read; reload the page and paint again") from None
        check_tool(stroke.tool, PaintError)
        h, w = stroke.size_hw
        if not (0 < h <= 8192 and 0 < w <= 8192):
            raise PaintError(f"the painted mask claims a {w}x{h} frame; reload the frame and paint again")
        if len(runs) > MAX_RUNS:
            raise PaintError(f"the painted mask has {len(runs)} runs (at most {MAX_RUNS}); it is noise, not a tool: "
                             "undo (ctrl+z) and paint again")
        if any(r < 0 for r in runs) or sum(runs) != h * w:
            raise PaintError(f"the painted mask does not cover the {w}x{h} frame exactly; reload the frame and paint again")
        return stroke

    def mask(self) -> np.ndarray:
        """The ``(H, W)`` bool mask the runs describe (row-major, background first)."""
        return runs_to_mask(self.runs, self.size_hw)


def runs_to_mask(runs: tuple[int, ...] | list[int], size_hw: tuple[int, int]) -> np.ndarray:
    h, w = size_hw
    values = np.arange(len(runs)) % 2 == 1
    return np.repeat(values, np.asarray(runs, dtype=np.int64)).reshape(h, w)


def mask_to_runs(mask: np.ndarray) -> list[int]:
    """Row-major run lengths of a bool mask, background first (what the painter sends)."""
    flat = np.asarray(mask, dtype=bool).reshape(-1)
    edges = np.flatnonzero(np.diff(flat.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [flat.size]])
    runs = np.diff(bounds).tolist()
    return ([0] + runs) if flat.size and flat[0] else runs


def file_url(path: str) -> str:
    """The URL under which Gradio serves a file of its cache."""
    return f"/gradio_api/file={path}"


def paint_src_html(*, video_id: int, frame_index: int, frame_id: int, tool: str, version: int,
                   size_hw: tuple[int, int], background: str, mask: str) -> str:
    """What the painter is to show: the frame, the tool, its version and the two images (cache paths)."""
    from html import escape

    h, w = size_hw
    return (f'<div class="lt-paint-src" data-video="{video_id}" data-frame="{frame_index}" data-frame-id="{frame_id}" '
            f'data-tool="{escape(tool)}" data-version="{version}" data-h="{h}" data-w="{w}" '
            f'data-bg="{escape(file_url(background), quote=True)}" data-mask="{escape(file_url(mask), quote=True)}">'
            '</div>')


def paint_ack_html(stroke: PaintStroke, *, version: int | None, saved: bool, error: str = "") -> str:
    """The answer to one stroke: saved (with the version it made) or kept on the page unsaved."""
    from html import escape

    v = stroke.version if version is None else version
    return (f'<div class="lt-paint-ack" data-seq="{stroke.seq}" data-frame-id="{stroke.frame_id}" '
            f'data-tool="{escape(stroke.tool)}" data-version="{v}" data-saved="{int(saved)}" '
            f'data-error="{escape(error, quote=True)}"></div>')
