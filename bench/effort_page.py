"""The scripted resident's hands: the correction page driven through Playwright, nothing else.

Every action goes through the page a person uses: keys (``1``/``2``, ``a``, ``x``, ``t``,
``v``, ``b``/``e``, ``[``/``]`` for the pen size), clicks on the Review image and on buttons,
and mouse drags on the painter (``static/painter.js``, the Paint tab). Each action returns once
the page has the server's answer to it (the answer to that button's or component's event,
matched by Gradio's trigger id), so the caller can read back what was saved.

Before a stroke the resident waits until the painter holds the label the store holds (the
frame on the page, the tool, the label's version, its mask loaded: what
``window.labeltoolPainter.state()`` and the painter's ``data-ready`` say) and has no stroke in
flight; after it, until the painter has the stroke's answer (it sends the next stroke on the
version that answer names).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1600, "height": 1000}
SIZE_WH = (640, 480)
QUIET_MS = 400          # the editor counts as settled after this long without a request of its own
ANSWER_TIMEOUT_MS = 180_000
PAINTER_SIZES = (1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64)  # static/painter.js SIZES, px wide


class PageError(RuntimeError):
    """The page did not do what the resident asked (the message says what it showed)."""


def launch(playwright: Any) -> Any:
    from pathlib import Path

    if not Path(CHROMIUM).exists():
        raise RuntimeError(f"{CHROMIUM} is missing: install Debian's chromium (make sysdeps)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)


class Network:
    """Counts the page's requests to Gradio (uploads, events, files) to know when the editor is quiet."""

    def __init__(self, page: Any) -> None:
        self.in_flight: set[Any] = set()
        self.last = time.monotonic()
        page.on("request", self._start)
        page.on("requestfinished", self._end)
        page.on("requestfailed", self._end)

    @staticmethod
    def _ours(request: Any) -> bool:
        url = request.url
        return "/gradio_api/" in url and "heartbeat" not in url and "/queue/" not in url

    def _start(self, request: Any) -> None:
        if self._ours(request):
            self.in_flight.add(request)
            self.last = time.monotonic()

    def _end(self, request: Any) -> None:
        if request in self.in_flight:
            self.in_flight.discard(request)
            self.last = time.monotonic()

    def quiet_for(self) -> float:
        return 0.0 if self.in_flight else (time.monotonic() - self.last) * 1000.0


class ResidentPage:
    """One logged-in correction page; every method is one thing a person does on it."""

    def __init__(self, page: Any) -> None:
        self.page = page
        self.net = Network(page)
        self._ids: dict[str, int] = {}
        self.tab = "review"
        self.editor_tool: str | None = None
        self.tool = "left"
        self.phases: list[tuple[float, float, float]] = []  # per stroke: tools and size, canvas wait, answer

    # -- waiting ---------------------------------------------------------------------------
    def trigger(self, elem_id: str) -> int:
        if elem_id not in self._ids:
            self._ids[elem_id] = int(self.page.evaluate(
                "(e) => window.gradio_config.components.find(c => c.props && c.props.elem_id === e).id", elem_id))
        return self._ids[elem_id]

    def answer(self, elem_id: str, act: Callable[[], Any], *, n_inputs: int | None = None) -> dict:
        """Do ``act`` and wait for the server's answer to the event of component ``elem_id``."""
        from tests.ui.browser import answer_to  # the browser tests' own predicate

        match = answer_to(self.trigger(elem_id), n_inputs=n_inputs)
        with self.page.expect_response(match, timeout=ANSWER_TIMEOUT_MS) as info:
            act()
        return info.value.json()

    def settle(self, quiet_ms: float = QUIET_MS, timeout_s: float = 120.0) -> None:
        """Wait until the page has no request of its own in flight and has been quiet for ``quiet_ms``."""
        deadline = time.monotonic() + timeout_s
        while self.net.quiet_for() < quiet_ms:
            if time.monotonic() > deadline:
                raise PageError(f"the page kept sending requests for {timeout_s:.0f} s")
            self.page.wait_for_timeout(50)

    def status(self) -> str:
        return self.page.inner_text("#lt-status-box")

    # -- log-in and navigation (not counted as actions) ------------------------------------
    def login(self, url: str, user: str, password: str) -> None:
        self.page.goto(f"{url}/")
        self.page.wait_for_selector("#username")
        self.page.fill("#username", user)
        self.page.fill("#password", password)
        self.page.click("#login-submit")
        self.page.wait_for_selector("#lt-frameno", timeout=ANSWER_TIMEOUT_MS)
        self.settle()

    def open_video(self, name: str) -> None:
        header = self.page.inner_text("#lt-header")
        if name in header:
            return
        self.page.click("#lt-video input")
        self.answer("lt-video", lambda: self.page.get_by_role("option", name=name).first.click())
        self.page.wait_for_function("(n) => document.querySelector('#lt-header').innerText.includes(n)", arg=name)

    def frame_index(self) -> int:
        return int(self.page.get_attribute("#lt-frameno", "data-frame"))

    def goto(self, index: int) -> None:
        if self.frame_index() == index:
            return
        self.review()
        box = self.page.locator("#lt-jump input")
        box.fill(str(index))
        self.answer("lt-jump-go", lambda: self.page.click("#lt-jump-go"))
        self.page.wait_for_function("(i) => document.querySelector('#lt-frameno')?.dataset.frame == String(i)",
                                    arg=index)
        self.page.evaluate("() => document.activeElement && document.activeElement.blur()")

    def select_tool(self, tool: str) -> None:
        if self.tool == tool and self.page.is_checked(f'#lt-tool input[value="{tool}"]'):
            return
        self.review()
        self.answer("lt-tool", lambda: self.page.keyboard.press("1" if tool == "left" else "2"))
        self.tool = tool

    def review(self) -> None:
        """The Review tab (tips, points, decisions are made there)."""
        if self.tab == "review":
            return
        self.page.keyboard.press("v")
        self.page.wait_for_function(
            "() => [...document.querySelectorAll('#lt-view-tabs button[role=tab]')]"
            ".some(t => t.textContent.trim() === 'Review' && t.getAttribute('aria-selected') === 'true')")
        self.tab = "review"
        self.settle()

    # -- counted actions -----------------------------------------------------------------
    def accept(self) -> dict:
        self.review()
        return self.answer("lt-accept", lambda: self.page.keyboard.press("a"), n_inputs=3)

    def absent(self) -> dict:
        self.review()
        return self.answer("lt-absent", lambda: self.page.keyboard.press("x"), n_inputs=3)

    def click_tip(self, xy: tuple[int, int]) -> dict:
        """Tip mode, then a click on the image pixel ``xy`` of the Review image."""
        self.review()
        if not self.page.is_checked('#lt-mode input[value="Set tip"]'):
            self.page.keyboard.press("t")
            self.page.wait_for_function("() => document.querySelector('#lt-mode input[value=\"Set tip\"]').checked")
        img = self.page.locator("#lt-overview img").first
        bb = img.bounding_box()
        w, h = SIZE_WH
        scale = min(bb["width"] / w, bb["height"] / h)
        ox, oy = bb["x"] + (bb["width"] - w * scale) / 2, bb["y"] + (bb["height"] - h * scale) / 2
        x, y = xy
        return self.answer("lt-overview", lambda: self.page.mouse.click(ox + (x + 0.5) * scale, oy + (y + 0.5) * scale),
                           n_inputs=5)

    def propagate(self, n_frames: int) -> dict:
        """Propagate the frame to the next ``n_frames`` (its event: view, tool, editor, count, minimum confidence)."""
        self.review()
        self.page.locator("#lt-prop-n input").fill(str(n_frames))
        return self.answer("lt-propagate", lambda: self.page.click("#lt-propagate"), n_inputs=5)

    def stroke(self, points_xy: list[tuple[float, float]], size: int, *, eraser: bool, version: int) -> dict:
        """One brush or eraser stroke of radius ``size`` (the policy's brush model) through image
        pixels ``points_xy``, on the label the store holds at ``version`` (the stroke waits until
        the painter holds that version, see the module docstring)."""
        t0 = time.perf_counter()
        self.paint(eraser)
        self.set_size(size)
        t1 = time.perf_counter()
        self.wait_painter(version)
        t2 = time.perf_counter()
        pts = [self.canvas_point(x, y) for x, y in points_xy]
        out = self.answer("lt-paint-send", lambda: self._drag(pts), n_inputs=4)
        self.page.wait_for_function(
            "() => { const p = window.labeltoolPainter.state(); return !p.inflight && !p.queued; }",
            timeout=ANSWER_TIMEOUT_MS)
        self.phases.append((t1 - t0, t2 - t1, time.perf_counter() - t2))
        return out

    def _drag(self, pts: list[tuple[float, float]]) -> None:
        mouse = self.page.mouse
        mouse.move(*pts[0])
        mouse.down()
        for p in pts[1:]:
            mouse.move(*p)
        mouse.up()

    # -- the painter (static/painter.js) -----------------------------------------------------
    def painter(self) -> dict:
        return self.page.evaluate("() => window.labeltoolPainter.state()")

    def paint(self, eraser: bool) -> None:
        """The Paint tab with the brush (``b``) or the eraser (``e``) selected."""
        label = "Erase" if eraser else "Brush"
        if self.tab != "paint" or self.editor_tool != label:
            self.page.keyboard.press("e" if eraser else "b")
            self.page.wait_for_function(
                "(l) => document.querySelector(`#lt-editor button[aria-label=\"${l}\"]`)"
                "?.getAttribute('aria-pressed') === 'true'", arg=label, timeout=ANSWER_TIMEOUT_MS)
            self.tab = "paint"
            self.editor_tool = label

    def set_size(self, size: int) -> None:
        """The painter's pen is ``2 * size`` px wide (it paints pixels closer than ``size`` to the
        stroke); ``[`` / ``]`` step through its sizes."""
        width = 2 * int(size)
        if width not in PAINTER_SIZES:
            raise PageError(f"the painter has no {width} px pen (sizes {PAINTER_SIZES})")
        for _ in range(len(PAINTER_SIZES)):
            now = int(self.painter()["size"])
            if now == width:
                return
            self.page.keyboard.press("]" if now < width else "[")
        raise PageError(f"the painter's size stayed at {self.painter()['size']}, not {width}")

    def wait_painter(self, version: int, timeout_ms: float = ANSWER_TIMEOUT_MS) -> None:
        """Until the painter holds the frame on the page, the selected tool's label at ``version``
        (its mask loaded) and has no stroke in flight."""
        self.page.wait_for_function(
            """([tool, version]) => { const p = window.labeltoolPainter && window.labeltoolPainter.state();
              const root = document.querySelector('#lt-editor .lt-painter');
              const src = document.querySelector('#lt-paint-src .lt-paint-src');
              const f = document.querySelector('#lt-frameno');
              // loaded: the painter's data-ready names what the server last gave it (a saved stroke
              // moves the painter's version on through the stroke's answer, not through a reload)
              return p && p.src && f && src && root && String(p.src.frame) === f.dataset.frame
                && p.src.tool === tool && p.src.version === version && !p.inflight && !p.queued
                && root.dataset.ready === `${src.dataset.frameId}:${src.dataset.tool}:${src.dataset.version}`
                && String(p.src.frameId) === src.dataset.frameId
                && document.querySelector('#lt-editor .lt-pt-stage').getBoundingClientRect().width > 10; }""",
            arg=[self.tool, int(version)], timeout=timeout_ms)

    def canvas_point(self, x: float, y: float) -> tuple[float, float]:
        """Screen position of the centre of image pixel ``(x, y)`` on the painter, at any zoom (its
        stage is transformed as a whole, so the on-screen box maps pixels linearly)."""
        bb = self.page.locator("#lt-editor .lt-pt-stage").bounding_box()
        w, h = SIZE_WH
        return bb["x"] + (x + 0.5) * bb["width"] / w, bb["y"] + (y + 0.5) * bb["height"] / h
