// labeltool correction UI: zoom and pan (Review and Paint), and the Paint tab's mask painter.
//
// Zoom (1x, 2-8x) is one state for the page, kept across frames and between the two tabs: the
// mouse wheel zooms at the pointer, z / shift+z zoom in / out, 0 fits, the arrow keys pan, and
// so do a middle-button drag, a drag with the space bar held, or (Review only) a left drag when
// zoomed. The Review image is zoomed with a CSS transform, so Gradio's click coordinates (taken
// from the image's on-screen box) stay exact.
//
// The painter draws the active tool's mask on a canvas over the frame: brush / eraser (b / e),
// size with [ / ] (shown as the cursor ring), mask opacity and contours-only from the View
// controls. Each stroke sends the tool's whole mask as run lengths through #lt-paint-data and
// #lt-paint-send (labeltool.ui.paint) with the frame and label version it was painted on; one
// stroke is in flight at a time, the next goes out on the version the answer names. ctrl+z
// while the button is down drops the stroke; after it, ctrl+z undoes the saved stroke (once its
// save has been answered). Loaded into the page <head> after shortcuts.js.
(function () {
  "use strict";
  if (window.labeltoolPainter) return;

  var LEVELS = [1, 2, 3, 4, 6, 8], MAX_Z = 8, SIZES = [1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 24, 32, 40, 48, 64];
  var COLORS = { left: [38, 139, 255], right: [255, 149, 0] };
  var zoom = { z: 1, fx: 0.5, fy: 0.5 };  // view centre as a fraction of the image box
  var pt = {
    root: null, view: null, stage: null, bg: null, canvas: null, cursor: null, sizeEl: null, zoomEl: null,
    mask: null, mctx: null, w: 0, h: 0, src: null, tool: "brush", size: 10, stroke: null, last: null,
    seq: 0, inflight: null, queued: null, undoAfter: false, unsaved: false, dirtyDraw: false, space: false
  };

  function byId(id) { return document.getElementById(id); }
  function clamp(v, lo, hi) { return Math.max(lo, Math.min(hi, v)); }
  function shortcuts() { return window.labeltoolShortcuts; }
  function paintActive() {
    var tabs = document.querySelectorAll('#lt-view-tabs button[role="tab"]');
    for (var i = 0; i < tabs.length; i++) {
      if (tabs[i].textContent.trim() === "Paint") return tabs[i].getAttribute("aria-selected") === "true";
    }
    return false;
  }

  // -- zoom -------------------------------------------------------------------------------
  function reviewImg() { return document.querySelector("#lt-overview img"); }
  function target() { return paintActive() ? pt.stage : reviewImg(); }

  function offsets(el) {  // the translation the zoom gives an element of this size
    var w = el.offsetWidth, h = el.offsetHeight, z = zoom.z;
    if (z === 1) return { tx: 0, ty: 0, w: w, h: h };
    return { tx: clamp(w / 2 - zoom.fx * w * z, w - w * z, 0), ty: clamp(h / 2 - zoom.fy * h * z, h - h * z, 0), w: w, h: h };
  }
  function applyTo(el) {
    if (!el) return;
    var o = offsets(el);
    el.style.transformOrigin = "0 0";
    el.style.transform = zoom.z === 1 ? "" : "translate(" + o.tx + "px," + o.ty + "px) scale(" + zoom.z + ")";
    if (el.parentElement) el.parentElement.style.overflow = "hidden";
  }
  function applyZoom() {
    applyTo(reviewImg());
    applyTo(pt.stage);
    var text = Math.round(zoom.z * 100) + "%";
    if (pt.zoomEl) pt.zoomEl.textContent = text;
    drawCursor(pt.last);
  }
  function setZoom(z, clientX, clientY) {  // keep the image point under (clientX, clientY) where it is
    var el = target();
    z = clamp(z, 1, MAX_Z);
    if (el && clientX !== undefined && el.offsetWidth) {
      var r = el.getBoundingClientRect(), o = offsets(el);
      var ox = r.left - o.tx, oy = r.top - o.ty;  // the element's place before the zoom
      var u = (clientX - r.left) / r.width, v = (clientY - r.top) / r.height;  // fraction of the image
      var tx = (clientX - ox) - u * o.w * z, ty = (clientY - oy) - v * o.h * z;
      zoom.fx = (o.w / 2 - tx) / (o.w * z);
      zoom.fy = (o.h / 2 - ty) / (o.h * z);
    }
    zoom.z = z;
    if (z === 1) { zoom.fx = 0.5; zoom.fy = 0.5; }
    zoom.fx = clamp(zoom.fx, 0.5 / z, 1 - 0.5 / z);
    zoom.fy = clamp(zoom.fy, 0.5 / z, 1 - 0.5 / z);
    applyZoom();
  }
  function stepZoom(dir) {
    var i = 0;
    while (i < LEVELS.length && LEVELS[i] <= zoom.z + 1e-6) i++;
    var next = dir > 0 ? LEVELS[Math.min(i, LEVELS.length - 1)] : LEVELS[Math.max(0, i - 2)];
    setZoom(next);
  }
  function pan(dxPx, dyPx) {  // screen pixels
    var el = target();
    if (!el || zoom.z === 1) return;
    zoom.fx = clamp(zoom.fx - dxPx / (el.offsetWidth * zoom.z), 0.5 / zoom.z, 1 - 0.5 / zoom.z);
    zoom.fy = clamp(zoom.fy - dyPx / (el.offsetHeight * zoom.z), 0.5 / zoom.z, 1 - 0.5 / zoom.z);
    applyZoom();
  }

  function onWheel(ev) {
    var inReview = ev.target.closest && ev.target.closest("#lt-overview");
    var inPaint = ev.target.closest && ev.target.closest("#lt-editor .lt-pt-view");
    if (!inReview && !inPaint) return;
    ev.preventDefault();
    setZoom(zoom.z * (ev.deltaY < 0 ? 1.25 : 0.8), ev.clientX, ev.clientY);
  }
  document.addEventListener("wheel", onWheel, { passive: false, capture: true });

  // Drag to pan. A drag on the Review image must not also set a tip: its click is swallowed.
  var drag = null;
  document.addEventListener("mousedown", function (ev) {
    var inReview = ev.target.closest && ev.target.closest("#lt-overview");
    var inPaint = ev.target.closest && ev.target.closest("#lt-editor .lt-pt-view");
    if (!inReview && !inPaint) return;
    var panning = ev.button === 1 || (ev.button === 0 && pt.space) || (ev.button === 0 && inReview && zoom.z > 1);
    if (!panning) return;
    drag = { x: ev.clientX, y: ev.clientY, moved: 0, review: !!inReview, explicit: ev.button === 1 || pt.space };
    if (drag.explicit) ev.preventDefault();
  }, true);
  document.addEventListener("mousemove", function (ev) {
    if (!drag) return;
    var dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
    drag.moved += Math.abs(dx) + Math.abs(dy);
    drag.x = ev.clientX; drag.y = ev.clientY;
    if (drag.explicit || drag.moved > 4) pan(dx, dy);
  }, true);
  document.addEventListener("mouseup", function () {
    if (drag && (drag.moved > 4 || drag.explicit)) drag.swallow = true;
    var d = drag;
    setTimeout(function () { if (drag === d) drag = null; }, 0);
  }, true);
  document.addEventListener("click", function (ev) {
    if (drag && drag.swallow && drag.review) { ev.stopPropagation(); ev.preventDefault(); }
    drag = null;
  }, true);
  document.addEventListener("keydown", function (ev) {
    var tag = (ev.target && ev.target.tagName || "").toLowerCase();
    if (ev.key !== " " || !paintActive() || tag === "input" || tag === "textarea") return;
    pt.space = true;
    ev.preventDefault();  // no page scroll, no click on a focused button
  });
  document.addEventListener("keyup", function (ev) { if (ev.key === " ") pt.space = false; });

  // Review images are replaced by Gradio on every frame: re-apply the zoom to each new one.
  function watchReview() {
    var box = byId("lt-overview");
    if (!box) { setTimeout(watchReview, 100); return; }
    new MutationObserver(function () { applyTo(reviewImg()); }).observe(box, { childList: true, subtree: true });
    box.addEventListener("load", function () { applyTo(reviewImg()); }, true);
  }

  // -- the painter --------------------------------------------------------------------------
  function build() {
    var root = document.querySelector("#lt-editor .lt-painter");
    if (!root) return false;
    if (root === pt.root) return true;
    root.innerHTML =
      '<div class="lt-pt-bar">' +
      '<button type="button" aria-label="Brush" data-tool="brush" aria-pressed="true">Brush (b)</button>' +
      '<button type="button" aria-label="Erase" data-tool="erase" aria-pressed="false">Erase (e)</button>' +
      '<span class="lt-pt-size">size <b>10</b> px <kbd>[</kbd> <kbd>]</kbd></span>' +
      '<span class="lt-pt-zoom" title="wheel or z / shift+z; 0 fits">100%</span>' +
      '<span class="lt-pt-state"></span></div>' +
      '<div class="lt-pt-view"><div class="lt-pt-stage"><img class="lt-pt-bg" alt="frame" draggable="false">' +
      '<canvas class="lt-pt-canvas"></canvas></div><div class="lt-pt-cursor" hidden></div></div>';
    pt.root = root;
    pt.view = root.querySelector(".lt-pt-view");
    pt.stage = root.querySelector(".lt-pt-stage");
    pt.bg = root.querySelector(".lt-pt-bg");
    pt.canvas = root.querySelector(".lt-pt-canvas");
    pt.cursor = root.querySelector(".lt-pt-cursor");
    pt.sizeEl = root.querySelector(".lt-pt-size b");
    pt.zoomEl = root.querySelector(".lt-pt-zoom");
    pt.stateEl = root.querySelector(".lt-pt-state");
    root.querySelectorAll("button[data-tool]").forEach(function (b) {
      b.addEventListener("click", function () { setTool(b.getAttribute("data-tool")); });
    });
    pt.view.addEventListener("pointerdown", onDown);
    pt.view.addEventListener("pointermove", onMove);
    pt.view.addEventListener("pointerleave", function () { pt.last = null; drawCursor(null); });
    window.addEventListener("pointerup", onUp);
    if (window.ResizeObserver) new ResizeObserver(layout).observe(pt.view);
    return true;
  }

  function setTool(tool) {
    pt.tool = tool === "erase" ? "erase" : "brush";
    if (!pt.root) return;
    pt.root.querySelectorAll("button[data-tool]").forEach(function (b) {
      var on = b.getAttribute("data-tool") === pt.tool;
      b.setAttribute("aria-pressed", on ? "true" : "false");
      b.classList.toggle("highlight", on);
    });
  }
  function setSize(dir) {
    var i = SIZES.indexOf(pt.size);
    if (i < 0) i = SIZES.indexOf(10);
    pt.size = SIZES[clamp(i + dir, 0, SIZES.length - 1)];
    if (pt.sizeEl) pt.sizeEl.textContent = String(pt.size);
    drawCursor(pt.last);
  }

  function layout() {  // fit the frame into the view (before zoom)
    if (!pt.view || !pt.w) return;
    var vw = pt.view.clientWidth, vh = pt.view.clientHeight, s = Math.min(vw / pt.w, vh / pt.h);
    var w = Math.floor(pt.w * s), h = Math.floor(pt.h * s);
    pt.stage.style.width = w + "px";
    pt.stage.style.height = h + "px";
    pt.stage.style.left = Math.floor((vw - w) / 2) + "px";
    pt.stage.style.top = Math.floor((vh - h) / 2) + "px";
    applyZoom();
  }

  function load(src) {  // the server names the frame, tool, version and the two images
    if (!build()) return;
    pt.src = src;
    pt.unsaved = false;
    pt.inflight = null;
    pt.undoAfter = false;
    if (pt.w !== src.w || pt.h !== src.h) {
      pt.w = src.w; pt.h = src.h;
      pt.canvas.width = pt.w; pt.canvas.height = pt.h;
      pt.mask = document.createElement("canvas");
      pt.mask.width = pt.w; pt.mask.height = pt.h;
      pt.mctx = pt.mask.getContext("2d", { willReadFrequently: true });
    }
    pt.bg.src = src.bg;
    var img = new Image();
    img.onload = function () {
      if (pt.src !== src) return;  // a newer frame arrived meanwhile
      pt.mctx.globalCompositeOperation = "source-over";
      pt.mctx.clearRect(0, 0, pt.w, pt.h);
      pt.mctx.drawImage(img, 0, 0);
      binarize();
      render();
      pt.root.setAttribute("data-ready", src.frameId + ":" + src.tool + ":" + src.version);
      layout();
    };
    img.src = src.mask;
    layout();
    state("");
  }

  function binarize() {  // what is shown is what is stored: alpha >= 128 is mask
    var d = pt.mctx.getImageData(0, 0, pt.w, pt.h), a = d.data;
    for (var i = 3; i < a.length; i += 4) { var on = a[i] >= 128; a[i - 3] = a[i - 2] = a[i - 1] = 255; a[i] = on ? 255 : 0; }
    pt.mctx.putImageData(d, 0, 0);
  }

  function display() {
    var op = document.querySelector("#lt-opacity input[type=number], #lt-opacity input[type=range]");
    var ct = document.querySelector("#lt-contour input[type=checkbox]");
    return { opacity: op ? clamp(parseFloat(op.value) / 100, 0, 1) : 0.38, contour: !!(ct && ct.checked) };
  }

  function render() {
    if (!pt.mctx) return;
    pt.dirtyDraw = false;
    var src = pt.mctx.getImageData(0, 0, pt.w, pt.h).data, ctx = pt.canvas.getContext("2d");
    var out = ctx.createImageData(pt.w, pt.h), o = out.data, w = pt.w, h = pt.h;
    var c = COLORS[(pt.src && pt.src.tool) || "left"], disp = display();
    var fill = Math.round(255 * Math.max(disp.opacity, 0.0)), edge = 255;
    for (var y = 0; y < h; y++) {
      for (var x = 0; x < w; x++) {
        var i = (y * w + x) * 4;
        if (src[i + 3] < 128) continue;
        var border = x === 0 || y === 0 || x === w - 1 || y === h - 1 ||
          src[i - 1] < 128 || src[i + 7] < 128 || src[i - 4 * w + 3] < 128 || src[i + 4 * w + 3] < 128;
        var a = border ? edge : (disp.contour ? 0 : fill);
        if (!a) continue;
        o[i] = c[0]; o[i + 1] = c[1]; o[i + 2] = c[2]; o[i + 3] = a;
      }
    }
    ctx.putImageData(out, 0, 0);
  }
  function scheduleRender() {
    if (pt.dirtyDraw) return;
    pt.dirtyDraw = true;
    requestAnimationFrame(render);
  }

  function imagePoint(ev) {
    var r = pt.stage.getBoundingClientRect();
    return { x: (ev.clientX - r.left) / r.width * pt.w, y: (ev.clientY - r.top) / r.height * pt.h };
  }

  function drawCursor(p) {
    if (!pt.cursor) return;
    if (!p || !pt.stage || !pt.w) { pt.cursor.hidden = true; return; }
    var r = pt.stage.getBoundingClientRect(), v = pt.view.getBoundingClientRect(), d = pt.size * r.width / pt.w;
    pt.cursor.hidden = false;
    pt.cursor.style.width = pt.cursor.style.height = d + "px";
    pt.cursor.style.left = (p.cx - v.left - d / 2) + "px";
    pt.cursor.style.top = (p.cy - v.top - d / 2) + "px";
    pt.cursor.classList.toggle("lt-pt-erase", pt.tool === "erase");
  }

  function paintSegment(a, b) {
    var ctx = pt.mctx;
    ctx.globalCompositeOperation = pt.tool === "erase" ? "destination-out" : "source-over";
    ctx.strokeStyle = ctx.fillStyle = "#fff";
    ctx.lineWidth = pt.size;
    ctx.lineCap = ctx.lineJoin = "round";
    ctx.beginPath();
    if (a.x === b.x && a.y === b.y) { ctx.arc(a.x, a.y, pt.size / 2, 0, 2 * Math.PI); ctx.fill(); }
    else { ctx.moveTo(a.x, a.y); ctx.lineTo(b.x, b.y); ctx.stroke(); }
  }

  function onDown(ev) {
    if (ev.button !== 0 || pt.space || !pt.src || !pt.mctx) return;
    ev.preventDefault();
    pt.view.setPointerCapture && pt.view.setPointerCapture(ev.pointerId);
    var p = imagePoint(ev);
    pt.stroke = { before: pt.mctx.getImageData(0, 0, pt.w, pt.h), prev: p, src: pt.src };
    paintSegment(p, p);
    scheduleRender();
  }
  function onMove(ev) {
    pt.last = { cx: ev.clientX, cy: ev.clientY };
    drawCursor(pt.last);
    if (!pt.stroke) return;
    var p = imagePoint(ev);
    paintSegment(pt.stroke.prev, p);
    pt.stroke.prev = p;
    scheduleRender();
  }
  function onUp() {
    if (!pt.stroke) return;
    var s = pt.stroke;
    pt.stroke = null;
    binarize();
    render();
    if (s.src !== pt.src) return;  // the frame changed under the stroke: it is dropped
    queueSend(payload());
  }

  function runs() {  // row-major run lengths of the mask, background first
    var a = pt.mctx.getImageData(0, 0, pt.w, pt.h).data, out = [], cur = false, n = 0;
    for (var i = 3; i < a.length; i += 4) {
      var on = a[i] >= 128;
      if (on !== cur) { out.push(n); n = 0; cur = on; }
      n++;
    }
    out.push(n);
    return out.join(",");
  }
  function payload() {
    pt.seq += 1;
    return { video_id: pt.src.video, frame_index: pt.src.frame, frame_id: pt.src.frameId, tool: pt.src.tool,
             version: pt.src.version, size_hw: [pt.h, pt.w], runs: runs(), seq: pt.seq };
  }

  function setBox(text) {
    var el = document.querySelector("#lt-paint-data textarea, #lt-paint-data input");
    if (!el) return false;
    var proto = el.tagName === "TEXTAREA" ? HTMLTextAreaElement.prototype : HTMLInputElement.prototype;
    Object.getOwnPropertyDescriptor(proto, "value").set.call(el, text);
    el.dispatchEvent(new Event("input", { bubbles: true }));
    return true;
  }
  function clickId(id) {
    var el = byId(id), btn = el && (el.tagName === "BUTTON" ? el : el.querySelector("button"));
    if (btn) btn.click();
    return !!btn;
  }
  function send(p, button) {
    pt.inflight = p;
    pt.unsaved = true;
    state("saving…");
    setBox(JSON.stringify(p));
    setTimeout(function () { clickId(button || "lt-paint-send"); }, 0);
  }
  function queueSend(p) {
    if (pt.inflight) { pt.queued = p; return; }  // goes out when the answer names the new version
    send(p);
  }
  function state(text) { if (pt.stateEl) pt.stateEl.textContent = text; }

  function onAck(el) {  // the answer to a stroke
    var seq = parseInt(el.getAttribute("data-seq"), 10), saved = el.getAttribute("data-saved") === "1";
    var version = parseInt(el.getAttribute("data-version"), 10), frameId = el.getAttribute("data-frame-id");
    var tool = el.getAttribute("data-tool"), error = el.getAttribute("data-error") || "";
    if (pt.src && String(pt.src.frameId) === frameId && pt.src.tool === tool && saved) pt.src.version = version;
    if (pt.queued && String(pt.queued.frame_id) === frameId && pt.queued.tool === tool && saved) pt.queued.version = version;
    if (!pt.inflight || pt.inflight.seq !== seq) return;
    pt.inflight = null;
    pt.unsaved = !saved;
    state(saved ? "" : (error === "fault" ? "not saved: press Save (ctrl+s)" : "not saved"));
    if (pt.queued) { var q = pt.queued; pt.queued = null; send(q); return; }
    if (pt.undoAfter && saved) { pt.undoAfter = false; clickId("lt-undo"); }
  }

  function undo() {  // ctrl+z in Paint
    if (pt.stroke) {  // while drawing: drop the stroke
      pt.mctx.putImageData(pt.stroke.before, 0, 0);
      pt.stroke = null;
      render();
      return true;
    }
    if (pt.queued) { pt.queued = null; }
    if (pt.inflight) { pt.undoAfter = true; return true; }  // undo it once its save is answered
    return clickId("lt-undo");
  }
  function save() {  // ctrl+s in Paint: resend the mask the painter holds
    if (!pt.src || !pt.mctx || !pt.unsaved) return clickId("lt-save");
    send(payload(), "lt-save");
    return true;
  }

  function readSrc() {
    var el = document.querySelector("#lt-paint-src .lt-paint-src");
    if (!el) return;
    var src = {
      video: parseInt(el.getAttribute("data-video"), 10), frame: parseInt(el.getAttribute("data-frame"), 10),
      frameId: parseInt(el.getAttribute("data-frame-id"), 10), tool: el.getAttribute("data-tool"),
      version: parseInt(el.getAttribute("data-version"), 10), w: parseInt(el.getAttribute("data-w"), 10),
      h: parseInt(el.getAttribute("data-h"), 10), bg: el.getAttribute("data-bg"), mask: el.getAttribute("data-mask")
    };
    var key = [src.frameId, src.tool, src.version, src.bg, src.mask].join("|");
    if (pt.srcKey === key) return;
    pt.srcKey = key;
    load(src);
  }
  function readAck() {
    var el = document.querySelector("#lt-paint-ack .lt-paint-ack");
    if (el) onAck(el);
  }

  function watch() {
    var src = byId("lt-paint-src"), ack = byId("lt-paint-ack");
    if (!src || !ack || !build()) { setTimeout(watch, 100); return; }
    new MutationObserver(readSrc).observe(src, { childList: true, subtree: true, attributes: true });
    new MutationObserver(readAck).observe(ack, { childList: true, subtree: true, attributes: true });
    ["#lt-opacity", "#lt-contour"].forEach(function (sel) {
      document.addEventListener("input", function (ev) { if (ev.target.closest && ev.target.closest(sel)) scheduleRender(); });
      document.addEventListener("change", function (ev) { if (ev.target.closest && ev.target.closest(sel)) scheduleRender(); });
    });
    readSrc();
    watchReview();
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", watch);
  else watch();

  function addKeys() {
    var sc = shortcuts();
    if (!sc || !sc.keys) { setTimeout(addKeys, 50); return; }
    var keys = sc.keys, plainUndo = keys["C-z"], plainSave = keys["C-s"], plainB = keys.b, plainE = keys.e;
    keys.b = function () { plainB(); setTool("brush"); return true; };
    keys.e = function () { plainE(); setTool("erase"); return true; };
    keys["["] = function () { setSize(-1); return true; };
    keys["]"] = function () { setSize(+1); return true; };
    keys["C-z"] = function () { return paintActive() ? undo() : plainUndo(); };
    keys["C-s"] = function () { return paintActive() ? save() : plainSave(); };
    keys.z = function () { stepZoom(+1); return true; };
    keys["S-z"] = function () { stepZoom(-1); return true; };
    keys["0"] = function () { setZoom(1); return true; };
    var step = 60;
    keys.ArrowLeft = function () { if (zoom.z === 1) return false; pan(step, 0); return true; };
    keys.ArrowRight = function () { if (zoom.z === 1) return false; pan(-step, 0); return true; };
    keys.ArrowUp = function () { if (zoom.z === 1) return false; pan(0, step); return true; };
    keys.ArrowDown = function () { if (zoom.z === 1) return false; pan(0, -step); return true; };
  }
  addKeys();

  window.labeltoolPainter = {
    zoom: function () { return { z: zoom.z, fx: zoom.fx, fy: zoom.fy }; },
    setZoom: setZoom, setTool: setTool,
    state: function () {
      return { tool: pt.tool, size: pt.size, inflight: !!pt.inflight, queued: !!pt.queued, unsaved: pt.unsaved,
               src: pt.src && { frame: pt.src.frame, frameId: pt.src.frameId, tool: pt.src.tool, version: pt.src.version } };
    }
  };
})();
