"""Helpers for driving the correction UI in Debian's chromium through Playwright."""

from __future__ import annotations

import re
import time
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
    """Screen position of image pixel (x, y) on the ImageEditor canvas (centred at its zoom)."""
    canvas = page.locator("#lt-editor canvas").first
    bb = canvas.bounding_box()
    m = re.search(r"(\d+)%", page.inner_text("#lt-editor"))
    if not m:
        raise AssertionError("the image editor shows no zoom level; is the Paint tab open?")
    zoom = int(m.group(1)) / 100.0
    w, h = size_wh
    cx, cy = bb["x"] + bb["width"] / 2, bb["y"] + bb["height"] / 2
    return cx + (x + 0.5 - w / 2) * zoom, cy + (y + 0.5 - h / 2) * zoom


def open_paint(page: Any, tool_button: str) -> None:
    """Press b or e and wait until the editor shows the frame."""
    page.keyboard.press(tool_button)
    page.wait_for_selector("#lt-editor canvas", timeout=20_000)
    page.wait_for_function("() => /\\d+%/.test(document.querySelector('#lt-editor').innerText)", timeout=20_000)
    time.sleep(0.8)  # the canvas loads its textures after the zoom label appears


def stroke(page: Any, points_xy: list[tuple[float, float]], steps: int = 4) -> None:
    """Drag the mouse through image pixels on the editor canvas."""
    first = editor_point(page, *points_xy[0])
    page.mouse.move(*first)
    page.mouse.down()
    for p in points_xy[1:]:
        page.mouse.move(*editor_point(page, *p), steps=steps)
    page.mouse.up()
