"""Calling UI handlers without a browser: real ``gr.Request`` objects, the editor's PNG files, the
painter's strokes."""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from labeltool.curate.login import login
from labeltool.store import Store
from labeltool.ui.auth import SESSION_COOKIE
from tests.curate.builders import PASSWORD


def gradio_request(token: str | None) -> Any:
    """A real ``gr.Request`` around a Starlette request carrying the session cookie."""
    import gradio as gr
    from starlette.requests import Request

    headers = [(b"cookie", f"{SESSION_COOKIE}={token}".encode())] if token else []
    scope = {"type": "http", "method": "POST", "path": "/", "query_string": b"", "headers": headers}
    return gr.Request(request=Request(scope))


def request_for(store: Store, name: str, password: str = PASSWORD) -> Any:
    """The request of a freshly logged-in ``name``."""
    return gradio_request(login(store, name, password)[0])


def read_png(path: str) -> np.ndarray:
    """An editor file Gradio was handed, back as RGB or RGBA."""
    import cv2

    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    return img[..., [2, 1, 0, 3]] if img.shape[2] == 4 else img[..., ::-1]


class ImageClick:
    """What ``gr.SelectData`` carries for a click on the Review image: ``index = [x, y]``."""

    def __init__(self, x: float, y: float) -> None:
        self.index = [x, y]


def stroke_json(page: Any, tool: str, mask: np.ndarray, *, version: int | None = None, seq: int = 1) -> str:
    """What the painter sends after a stroke on the frame ``page`` (a PageState) shows: the tool's
    whole mask as run lengths, with the frame and the label version it was painted on."""
    from labeltool.ui.paint import mask_to_runs

    return json.dumps({"video_id": page.video_id, "frame_index": page.frame_index, "frame_id": page.frame_id,
                       "tool": tool, "version": page.versions[tool] if version is None else version,
                       "size_hw": list(mask.shape), "runs": ",".join(map(str, mask_to_runs(mask))), "seq": seq})
