"""Helpers for driving the correction UI in Debian's chromium through Playwright.

Every wait is on page state or on a response, never a fixed time: the frame number on the
page, the status line, the Review image loaded, the painter holding the frame's mask, the
answer to one button's event (:func:`answer_to`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts" / "ui"
VIEWPORT = {"width": 1600, "height": 1000}


def launch(playwright: Any) -> Any:
    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"{CHROMIUM} is missing: install Debian's chromium (make sysdeps / apt-get install chromium)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


def shot(page: Any, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


def login(page: Any, url: str, user: str, password: str) -> None:
    page.goto(f"{url}/")
    page.wait_for_selector("#username")
    page.fill("#username", user)
    page.fill("#password", password)
    page.click("#login-submit")
    page.wait_for_selector("#lt-frameno", timeout=60_000)


def page_opener(browser: Any, url: str, password: str) -> tuple[Callable[[str], Any], Callable[[], None]]:
    """``(open, close)``: ``open(user)`` gives a logged-in page in a fresh browser context; ``close()``
    closes every context opened (a fixture's teardown)."""
    contexts: list[Any] = []

    def _open(user: str) -> Any:
        ctx = browser.new_context(viewport=VIEWPORT)
        contexts.append(ctx)
        page = ctx.new_page()
        login(page, url, user, password)
        return page

    def _close() -> None:
        for ctx in contexts:
            ctx.close()

    return _open, _close


def frame_index(page: Any) -> int:
    return int(page.get_attribute("#lt-frameno", "data-frame"))


def status_text(page: Any) -> str:
    return page.inner_text("#lt-status-box")


def wait_status(page: Any, pattern: str, timeout_ms: int = 20_000) -> str:
    """Wait until the status line matches ``pattern`` (a regex); returns its text."""
    page.wait_for_function(
        "(p) => { const el = document.querySelector('#lt-status-box'); return el && new RegExp(p).test(el.innerText); }",
        arg=pattern, timeout=timeout_ms,
    )
    return status_text(page)


def wait_frame(page: Any, index: int, timeout_ms: int = 20_000) -> None:
    page.wait_for_function(
        "(i) => { const el = document.querySelector('#lt-frameno'); return el && el.dataset.frame == String(i); }",
        arg=index, timeout=timeout_ms,
    )


def jump(page: Any, index: int) -> None:
    box = page.locator("#lt-jump input")
    box.fill(str(index))
    page.click("#lt-jump-go")
    wait_frame(page, index)


def overview_point(page: Any, x: float, y: float, size_wh: tuple[int, int] = (640, 480)) -> tuple[float, float]:
    """Screen position of image pixel (x, y) in the Review image (object-fit: contain)."""
    img = page.locator("#lt-overview img").first
    bb = img.bounding_box()
    w, h = size_wh
    scale = min(bb["width"] / w, bb["height"] / h)
    ox = bb["x"] + (bb["width"] - w * scale) / 2
    oy = bb["y"] + (bb["height"] - h * scale) / 2
    return ox + (x + 0.5) * scale, oy + (y + 0.5) * scale


def editor_point(page: Any, x: float, y: float, size_wh: tuple[int, int] = (640, 480)) -> tuple[float, float]:
    """Screen position of image pixel (x, y) on the painter (``static/painter.js``), at any zoom: the
    stage holding the frame is transformed as a whole, so its on-screen box maps pixels linearly."""
    bb = page.locator("#lt-editor .lt-pt-stage").bounding_box()
    if not bb or bb["width"] < 10:
        raise AssertionError("the painter shows no frame; is the Paint tab open?")
    w, h = size_wh
    return bb["x"] + (x + 0.5) * bb["width"] / w, bb["y"] + (y + 0.5) * bb["height"] / h


EDITOR_TOOLS = {"b": "Brush", "e": "Erase"}


def wait_painter(page: Any, timeout_ms: int = 60_000) -> None:
    """Wait until the painter holds the frame the page shows, its mask loaded."""
    page.wait_for_function(
        "() => { const p = window.labeltoolPainter && window.labeltoolPainter.state();"
        " const root = document.querySelector('#lt-editor .lt-painter');"
        " const f = document.querySelector('#lt-frameno');"
        " return p && p.src && f && String(p.src.frame) === f.dataset.frame && root && root.dataset.ready"
        " && root.dataset.ready === `${p.src.frameId}:${p.src.tool}:${p.src.version}`"
        " && document.querySelector('#lt-editor .lt-pt-stage').getBoundingClientRect().width > 10; }",
        timeout=timeout_ms,
    )


def open_paint(page: Any, tool_button: str) -> None:
    """Press b or e on a page whose Paint tab was not open yet, and wait until the painter holds the
    frame (its mask loaded) with the brush or eraser selected."""
    page.keyboard.press(tool_button)
    wait_painter(page)
    wait_tool(page, EDITOR_TOOLS[tool_button])


def wait_tool(page: Any, label: str, timeout_ms: int = 20_000) -> None:
    """Wait until the painter's ``label`` tool ("Brush", "Erase") is the selected one."""
    page.wait_for_function(
        "(l) => document.querySelector(`#lt-editor button[aria-label=\"${l}\"]`)?.getAttribute('aria-pressed') === 'true'",
        arg=label, timeout=timeout_ms,
    )


def wait_stroke_saved(page: Any, timeout_ms: int = 20_000) -> None:
    """Wait until the painter has no stroke in flight or queued (every stroke answered)."""
    page.wait_for_function(
        "() => { const p = window.labeltoolPainter.state(); return !p.inflight && !p.queued; }", timeout=timeout_ms)


def choose_video(page: Any, name: str) -> None:
    """Pick a video in the picker and wait until its frame is shown."""
    page.click("#lt-video input")
    page.get_by_role("option", name=name).first.click()
    page.wait_for_function("(n) => document.querySelector('#lt-header').innerText.includes(n)", arg=name,
                           timeout=20_000)


def settle_overview(page: Any, action: Callable[[], Any]) -> None:
    """Run ``action`` (a key, a jump) and wait until the Review image shows its answer, loaded.

    Every event that redraws the frame also rewrites the status line; waiting for the new
    image keeps its late answer from landing on top of the next event's message, and a click
    meant for the image from arriving before there is one.
    """
    old = page.get_attribute("#lt-overview img", "src")
    action()
    page.wait_for_function(
        "(old) => { const i = document.querySelector('#lt-overview img');"
        " return i && i.getAttribute('src') !== old && i.complete && i.naturalWidth > 0; }",
        arg=old, timeout=30_000,
    )


def trigger_id(page: Any, elem_id: str) -> int:
    """Gradio's id of the component with ``elem_id`` (what its events carry as ``trigger_id``)."""
    return int(page.evaluate(
        "(e) => window.gradio_config.components.find(c => c.props && c.props.elem_id === e).id", elem_id))


def answer_to(trigger: int, *, n_inputs: int | None = None) -> Callable[[Any], bool]:
    """A response predicate: the answer to an event of component ``trigger`` (``n_inputs``: only
    the event with that many inputs, e.g. 1 for the queue refresh chained after an edit)."""
    def _match(response: Any) -> bool:
        if "/gradio_api/run/predict" not in response.url or response.request.method != "POST":
            return False
        try:
            body = json.loads(response.request.post_data or "{}")
        except ValueError:
            return False
        return body.get("trigger_id") == trigger and (n_inputs is None or len(body.get("data") or []) == n_inputs)

    return _match


def rendered(page: Any) -> None:
    """Wait until the page has applied what it received: two animation frames."""
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def stroke(page: Any, points_xy: list[tuple[float, float]], steps: int = 4) -> None:
    """Drag the mouse through image pixels on the editor canvas."""
    first = editor_point(page, *points_xy[0])
    page.mouse.move(*first)
    page.mouse.down()
    for p in points_xy[1:]:
        page.mouse.move(*editor_point(page, *p), steps=steps)
    page.mouse.up()
