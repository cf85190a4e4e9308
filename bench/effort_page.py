"""The scripted resident's hands: the correction page driven through Playwright, nothing else.

Every action goes through the page a person uses: keys (``1``/``2``, ``a``, ``x``, ``t``,
``v``, ``b``/``e``), clicks on the Review image and on buttons, the editor's own brush and
eraser size sliders, and strokes on the editor's canvas. Each action returns once the page has
the server's answer to it (the answer to that button's or component's event, matched by
Gradio's trigger id), so the caller can read back what was saved.

Strokes are the pointer events a mouse drag produces (``pointerdown``, ``pointermove``...,
``pointerup`` on the editor's canvas), dispatched inside the page in one call: Playwright's
own mouse waits for a rendered frame after every move, which takes 0.5-10 s per move with
software WebGL on a loaded 2-core machine, while the editor paints the same stroke from
these events.

Before a stroke the resident waits until the canvas shows the label the store holds (a
screenshot of the canvas, compared pixel by pixel with the editor's background and the
layer colours): Gradio's ImageEditor reloads its layers from the server's answer and from
its own exports for a while after every change, and a stroke drawn on a stale layer would
save that layer.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]
VIEWPORT = {"width": 1600, "height": 1000}
SIZE_WH = (640, 480)
QUIET_MS = 400          # the editor counts as settled after this long without a request of its own
ANSWER_TIMEOUT_MS = 180_000
LAYER_ALPHA = 150 / 255.0
POPOVER_MARGIN_PX = 8   # around the size slider's pop-over (its shadow)
CURSOR_MARGIN_PX = 6    # around the brush outline the editor draws at the pointer

STROKE_JS = """
([pts]) => {
  const c = document.querySelector('#lt-editor canvas');
  const ev = (type, [x, y], buttons) => c.dispatchEvent(new PointerEvent(type, {
    clientX: x, clientY: y, bubbles: true, cancelable: true, pointerId: 1, pointerType: 'mouse',
    isPrimary: true, button: 0, buttons}));
  ev('pointermove', pts[0], 0);
  ev('pointerdown', pts[0], 1);
  for (const p of pts.slice(1)) ev('pointermove', p, 1);
  ev('pointerup', pts[pts.length - 1], 0);
  return pts.length;
}
"""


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
        self.sizes: dict[str, int] = {}
        self.tool = "left"
        self.largest_size = 0
        self.cursor_xy: tuple[float, float] = (SIZE_WH[0] / 2, SIZE_WH[1] / 2)  # image pixel under the pointer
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
        self.review()
        self.page.locator("#lt-prop-n input").fill(str(n_frames))
        return self.answer("lt-propagate", lambda: self.page.click("#lt-propagate"), n_inputs=4)

    def stroke(self, points_xy: list[tuple[float, float]], size: int, *, eraser: bool, shows: Any) -> dict:
        """One brush or eraser stroke of ``size`` through image pixels ``points_xy``.

        ``shows(canvas_rgb, hidden) -> bool`` says whether the canvas shows the label the store holds;
        the stroke waits for it (see the module docstring).
        """
        t0 = time.perf_counter()
        self.paint(eraser)
        self.set_size(size, eraser=eraser)
        t1 = time.perf_counter()
        self.wait_canvas(shows)
        t2 = time.perf_counter()
        pts = [self.canvas_point(x, y) for x, y in points_xy]
        out = self.answer("lt-editor", lambda: self.page.evaluate(STROKE_JS, [pts]), n_inputs=4)
        self.cursor_xy = tuple(points_xy[-1])
        self.settle()  # the editor may send the stroke more than once (its first export can precede the end)
        self.phases.append((t1 - t0, t2 - t1, time.perf_counter() - t2))
        return out

    # -- the paint editor ----------------------------------------------------------------
    def paint(self, eraser: bool) -> None:
        label = "Erase" if eraser else "Brush"
        if self.tab != "paint":
            self.page.keyboard.press("e" if eraser else "b")
            self.page.wait_for_function(
                "() => { const e = document.querySelector('#lt-editor');"
                " return e && e.querySelector('canvas') && /\\d+%/.test(e.innerText) && /Layer 1/.test(e.innerText); }",
                timeout=ANSWER_TIMEOUT_MS)
            self.tab = "paint"
            self.editor_tool = None
            self.settle()
            self.zoom_100()
        if self.editor_tool != label:
            button = self.page.locator(f'#lt-editor button[aria-label="{label}"]')
            if "highlight" not in (button.get_attribute("class") or ""):
                button.click()
            self.page.wait_for_function(
                "(l) => document.querySelector(`#lt-editor button[aria-label=\"${l}\"]`)?.classList.contains('highlight')",
                arg=label)
            self.editor_tool = label

    def zoom_100(self) -> None:
        """Show the frame at 100 % (the editor fits it to the canvas on every frame it loads)."""
        if "100%" in self.page.inner_text("#lt-editor .zoom-number"):
            return
        self.page.click("#lt-editor .zoom-number span")
        self.page.locator("#lt-editor .zoom-controls button", has_text="100%").click()
        self.page.wait_for_function("() => /^100%/.test(document.querySelector('#lt-editor .zoom-number').innerText)")

    def set_size(self, size: int, *, eraser: bool) -> None:
        label = "Eraser Size" if eraser else "Brush Size"
        if self.sizes.get(label) == size:
            return
        picker = "eraser_picker" if eraser else "size_picker"  # the classes Gradio gives the two pop-overs
        slider = self.page.locator(f"#lt-editor .{picker} input[type=range]")
        if not slider.is_visible():
            self.page.locator(f'#lt-editor button[aria-label="{label}"]').click()
            slider.wait_for(state="visible")
        slider.fill(str(int(size)))
        if slider.input_value() != str(int(size)):
            raise PageError(f"the {label.lower()} slider shows {slider.input_value()}, not {size}")
        self.sizes[label] = size
        self.largest_size = max(self.largest_size, int(size))  # the outline keeps the old size until a move

    def canvas_box(self) -> dict:
        return self.page.locator("#lt-editor canvas").first.bounding_box()

    def canvas_point(self, x: float, y: float) -> tuple[float, float]:
        """Screen position that paints centred on image pixel ``(x, y)`` at 100 % zoom (the editor
        paints around the pixel corner under the pointer: half a pixel more reaches the centre)."""
        bb = self.canvas_box()
        w, h = SIZE_WH
        return bb["x"] + bb["width"] / 2 + (x + 0.5 - w / 2), bb["y"] + bb["height"] / 2 + (y + 0.5 - h / 2)

    def canvas_rgb(self) -> tuple[np.ndarray, np.ndarray]:
        """What the canvas shows at 100 % zoom: ``(H, W, 3)`` RGB of the frame's pixels, and the
        ``(H, W)`` pixels hidden under the editor's own pop-overs (the size slider)."""
        import cv2

        bb = self.canvas_box()
        w, h = SIZE_WH
        x0, y0 = bb["x"] + bb["width"] / 2 - w / 2, bb["y"] + bb["height"] / 2 - h / 2
        png = self.page.screenshot(clip={"x": x0, "y": y0, "width": w, "height": h}, animations="disabled",
                                   caret="hide")
        bgr = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
        if bgr.shape[:2] != (h, w):
            bgr = cv2.resize(bgr, (w, h), interpolation=cv2.INTER_NEAREST)
        hidden = np.zeros((h, w), bool)
        for pop in self.page.locator("#lt-editor .size_picker, #lt-editor .eraser_picker").all():
            pb = pop.bounding_box() if pop.is_visible() else None
            if pb:
                m = POPOVER_MARGIN_PX
                ys = slice(max(int(pb["y"] - y0) - m, 0), max(int(pb["y"] + pb["height"] - y0) + m, 0))
                xs = slice(max(int(pb["x"] - x0) - m, 0), max(int(pb["x"] + pb["width"] - x0) + m, 0))
                hidden[ys, xs] = True
        # the editor draws its brush outline where the pointer last was, or mid-canvas for a new tool
        radius = self.largest_size + CURSOR_MARGIN_PX
        yy, xx = np.ogrid[:h, :w]
        for cx, cy in (self.cursor_xy, (w / 2, h / 2)):
            hidden |= (xx - cx) ** 2 + (yy - cy) ** 2 <= radius * radius
        return bgr[..., ::-1].copy(), hidden

    def wait_canvas(self, shows: Any, timeout_s: float = 120.0) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            self.settle()
            if shows(*self.canvas_rgb()):
                return
            if time.monotonic() > deadline:
                raise PageError("the paint editor never showed the stored label")
            self.page.wait_for_timeout(200)


def shown_mask(canvas_rgb: np.ndarray, background_rgb: np.ndarray, colours: list[tuple[int, int, int]]) -> np.ndarray:
    """Pixels the canvas shows painted: closer to a layer colour over the background than to the background."""
    s = canvas_rgb.astype(np.float32)
    bg = background_rgb.astype(np.float32)
    d_bg = np.abs(s - bg).sum(axis=2)
    d_layer = np.full(d_bg.shape, np.inf, np.float32)
    for c in colours:
        c = np.asarray(c, np.float32)
        for alpha in (LAYER_ALPHA, 1.0):
            d_layer = np.minimum(d_layer, np.abs(s - (bg * (1 - alpha) + c * alpha)).sum(axis=2))
    return d_layer < d_bg
