// labeltool correction UI: the timeline strip under the frame.
// The server puts one 4-character cell per frame into #lt-timeline-data (labeltool.curate.timeline):
// left state, right state (t to do, c corrected, d done, a absent, r rejected; upper case =
// occluded), shade 0-9 (difficulty), marks (hex: 1 sampled, 2 gold, 4 difficult, 8 propagated).
// This script draws them on a canvas, one pixel column per frame range, and after a save
// repaints only the columns of the cells that changed. Click or drag to jump; l / shift+l jump
// to the next / previous low-confidence frame. Loaded into the page <head> after shortcuts.js.
(function () {
  "use strict";
  if (window.labeltoolTimeline) return;

  var H = 40, MARK_H = 6, TOOL_H = 14, BAR_Y = MARK_H + 2 * TOOL_H + 1, BAR_H = H - BAR_Y;
  var STATE = { t: [226, 232, 240], c: [96, 165, 250], d: [34, 197, 94], a: [168, 162, 158], r: [239, 68, 68] };
  var URGENCY = { r: 5, t: 4, c: 3, a: 2, d: 1 };  // what a column shows when it holds several frames
  var TODO_HARD = [217, 119, 6];  // to-do cells blend towards this with their shade

  var st = { cells: "", n: 0, video: null, low: 3, current: -1, width: 0, canvas: null, ctx: null,
             dragging: false, lastPaint: null, renderMs: null };

  function clamp(v, lo, hi) { return Math.max(lo, Math.min(hi, v)); }
  function cell(i) { return st.cells.substr(4 * i, 4); }
  function rgb(c) { return "rgb(" + c[0] + "," + c[1] + "," + c[2] + ")"; }
  function mix(a, b, t) { return [0, 1, 2].map(function (k) { return Math.round(a[k] + (b[k] - a[k]) * t); }); }
  function isDone(code) { return "dar".indexOf(code.toLowerCase()) >= 0; }
  function frameDone(c) { return isDone(c[0]) && isDone(c[1]); }

  function framesOf(x) {  // frames [f0, f1) drawn in pixel column x
    var f0 = Math.floor(x * st.n / st.width);
    return [f0, Math.max(f0 + 1, Math.floor((x + 1) * st.n / st.width))];
  }
  function columnsOf(f) {  // pixel columns [x0, x1) that show frame f
    var x0 = Math.floor(f * st.width / st.n);
    return [x0, Math.max(x0 + 1, Math.ceil((f + 1) * st.width / st.n))];
  }

  function toolColor(codes, shades) {
    var best = null, shade = 0, occluded = false;
    for (var i = 0; i < codes.length; i++) {
      var c = codes[i].toLowerCase();
      if (best === null || URGENCY[c] > URGENCY[best]) best = c;
      if (codes[i] !== c) occluded = true;
      if (c === "t") shade = Math.max(shade, shades[i]);
    }
    var color = best === "t" ? mix(STATE.t, TODO_HARD, shade / 9) : STATE[best];
    return { color: color, occluded: occluded };
  }

  function drawColumn(x) {
    var ctx = st.ctx, r = framesOf(x), lefts = [], rights = [], shades = [], marks = 0, maxShade = 0;
    for (var f = r[0]; f < r[1] && f < st.n; f++) {
      var c = cell(f);
      lefts.push(c[0]); rights.push(c[1]);
      var s = parseInt(c[2], 10) || 0;
      shades.push(s);
      if (!frameDone(c)) maxShade = Math.max(maxShade, s);
      marks |= parseInt(c[3], 16) || 0;
    }
    ctx.fillStyle = "#fff";
    ctx.fillRect(x, 0, 1, H);
    if (!lefts.length) return;
    var tools = [toolColor(lefts, shades), toolColor(rights, shades)];
    for (var k = 0; k < 2; k++) {
      var y = MARK_H + k * TOOL_H;
      ctx.fillStyle = rgb(tools[k].color);
      ctx.fillRect(x, y, 1, TOOL_H - 1);
      if (tools[k].occluded) {  // hatched: every other pixel row darker
        ctx.fillStyle = "rgba(15,23,42,0.45)";
        for (var yy = y; yy < y + TOOL_H - 1; yy += 3) ctx.fillRect(x, yy + ((x % 2) ? 1 : 0), 1, 1);
      }
    }
    if (marks & 1) { ctx.fillStyle = "#334155"; ctx.fillRect(x, 0, 1, 3); }  // sampled
    if (marks & 2) { ctx.fillStyle = "#ca8a04"; ctx.fillRect(x, 3, 1, 3); }  // gold (leads only)
    if (marks & 4) { ctx.fillStyle = "#9a3412"; ctx.fillRect(x, MARK_H + TOOL_H - 1, 1, 1); ctx.fillRect(x, 0, 1, 2); }
    if (marks & 8) { ctx.fillStyle = "#7c3aed"; ctx.fillRect(x, BAR_Y - 1, 1, 1); }  // propagated
    if (maxShade > 0) {  // the difficulty bar under the tools
      ctx.fillStyle = "rgba(180,83,9," + (0.12 + 0.88 * maxShade / 9).toFixed(3) + ")";
      var h = Math.max(1, Math.round(BAR_H * maxShade / 9));
      ctx.fillRect(x, H - h, 1, h);
    }
  }

  function drawColumns(x0, x1) {
    for (var x = clamp(x0, 0, st.width); x < clamp(x1, 0, st.width); x++) drawColumn(x);
  }

  function drawCurrent() {
    if (st.current < 0 || st.current >= st.n) return;
    var c = columnsOf(st.current), x0 = c[0], w = Math.max(3, c[1] - c[0]);
    if (w > c[1] - c[0]) x0 = clamp(x0 - 1, 0, st.width - w);
    st.ctx.strokeStyle = "#0f172a";
    st.ctx.lineWidth = 2;
    st.ctx.strokeRect(x0 + 1, 1, w - 2, H - 2);
  }
  function currentSpan() {  // columns the outline may cover
    if (st.current < 0 || st.current >= st.n) return [0, 0];
    var c = columnsOf(st.current);
    return [c[0] - 2, c[1] + 2];
  }

  function setup() {
    var box = document.querySelector("#lt-timeline .lt-tl");
    if (!box) return false;
    var canvas = box.querySelector("canvas");
    var width = Math.max(1, Math.floor(box.clientWidth));
    if (canvas !== st.canvas || width !== st.width) {
      st.canvas = canvas;
      st.width = width;
      canvas.width = width;
      canvas.height = H;
      st.ctx = canvas.getContext("2d");
      return "resized";
    }
    return true;
  }

  // Draw everything (a new video, a resize) or only the changed cells; returns what was painted.
  function apply(cells, n, video, low) {
    var t0 = performance.now();
    var ready = setup();
    if (!ready) return null;
    var old = st.cells, full = ready === "resized" || video !== st.video || n !== st.n || old.length !== cells.length;
    if (!full && old === cells) return st.lastPaint;  // the same cells again: nothing to paint
    st.cells = cells; st.n = n; st.video = video; st.low = low;
    var changed = [];
    if (full) {
      drawColumns(0, st.width);
    } else {
      for (var i = 0; i < cells.length; i += 4) {
        if (old.substr(i, 4) !== cells.substr(i, 4)) changed.push(i / 4);
      }
      changed.forEach(function (f) { var c = columnsOf(f); drawColumns(c[0], c[1]); });
      var span = currentSpan();
      drawColumns(span[0], span[1]);
    }
    drawCurrent();
    st.renderMs = performance.now() - t0;
    st.lastPaint = { full: full, frames: full ? null : changed, ms: st.renderMs };
    return st.lastPaint;
  }

  function readData() {
    var el = document.querySelector("#lt-timeline-data .lt-tl-data");
    if (!el) return;
    apply(el.getAttribute("data-cells") || "", parseInt(el.getAttribute("data-n"), 10) || 0,
          el.getAttribute("data-video"), parseInt(el.getAttribute("data-low"), 10) || 3);
  }

  function readCurrent() {
    var el = document.querySelector("#lt-frameno");
    var f = el ? parseInt(el.getAttribute("data-frame"), 10) : -1;
    if (f === st.current || !st.ctx) { st.current = f; return; }
    var old = currentSpan();
    st.current = f;
    drawColumns(old[0], old[1]);
    var span = currentSpan();
    drawColumns(span[0], span[1]);
    drawCurrent();
  }

  function nextLow(step) {  // the rule of labeltool.curate.timeline.next_low_confidence
    for (var k = 1; k < st.n; k++) {
      var i = ((st.current + step * k) % st.n + st.n) % st.n, c = cell(i);
      if (!frameDone(c) && (parseInt(c[2], 10) || 0) >= st.low) return i;
    }
    return null;
  }

  function frameAt(ev) {
    var rect = st.canvas.getBoundingClientRect();
    return clamp(Math.floor((ev.clientX - rect.left) / rect.width * st.n), 0, st.n - 1);
  }

  var NAMES = { t: "to do", c: "corrected", d: "done", a: "absent", r: "rejected" };
  function describe(f) {
    var c = cell(f), marks = parseInt(c[3], 16) || 0, parts = ["frame " + f];
    ["L", "R"].forEach(function (t, k) {
      parts.push(t + " " + NAMES[c[k].toLowerCase()] + (c[k] !== c[k].toLowerCase() ? " (occluded)" : ""));
    });
    parts.push("difficulty " + c[2] + "/9");
    if (marks & 4) parts.push("difficult");
    if (marks & 8) parts.push("propagated");
    if (marks & 1) parts.push("sampled");
    if (marks & 2) parts.push("gold");
    return parts.join(" · ");
  }

  function showTip(ev, f) {
    var tip = document.querySelector("#lt-timeline .lt-tl-tip");
    if (!tip) return;
    var rect = st.canvas.getBoundingClientRect();
    tip.hidden = false;
    tip.textContent = describe(f);
    tip.style.left = clamp(ev.clientX - rect.left, 0, rect.width - 10) + "px";
  }
  function hideTip() {
    var tip = document.querySelector("#lt-timeline .lt-tl-tip");
    if (tip) tip.hidden = true;
  }

  function jump(f) {
    if (window.labeltoolShortcuts && f !== null && f !== st.current) window.labeltoolShortcuts.jumpTo(f);
  }

  document.addEventListener("mousedown", function (ev) {
    if (!st.canvas || ev.target !== st.canvas || ev.button !== 0 || !st.n) return;
    st.dragging = true;
    showTip(ev, frameAt(ev));
    ev.preventDefault();
  });
  document.addEventListener("mousemove", function (ev) {
    if (!st.canvas || !st.n) return;
    if (st.dragging || ev.target === st.canvas) showTip(ev, frameAt(ev));
    else hideTip();
  });
  document.addEventListener("mouseup", function (ev) {
    if (!st.dragging) return;
    st.dragging = false;
    jump(frameAt(ev));
  });
  window.addEventListener("resize", function () { if (st.n) apply(st.cells, st.n, st.video, st.low); });

  // Watch the two places the server writes: the cells and the frame number.
  function watch() {
    var data = document.querySelector("#lt-timeline-data"), head = document.querySelector("#lt-header");
    if (!data || !head) { setTimeout(watch, 100); return; }
    new MutationObserver(readData).observe(data, { childList: true, subtree: true, attributes: true });
    new MutationObserver(readCurrent).observe(head, { childList: true, subtree: true, attributes: true });
    readData();
    readCurrent();
  }
  if (document.readyState === "loading") document.addEventListener("DOMContentLoaded", watch);
  else watch();

  function addKeys() {
    if (!window.labeltoolShortcuts || !window.labeltoolShortcuts.keys) { setTimeout(addKeys, 50); return; }
    window.labeltoolShortcuts.keys["l"] = function () { jump(nextLow(+1)); return true; };
    window.labeltoolShortcuts.keys["S-l"] = function () { jump(nextLow(-1)); return true; };
  }
  addKeys();

  window.labeltoolTimeline = {
    apply: apply, nextLow: nextLow, describe: describe,
    state: function () { return { n: st.n, current: st.current, width: st.width, lastPaint: st.lastPaint,
                                   renderMs: st.renderMs, video: st.video }; },
    pixel: function (x, y) { var d = st.ctx.getImageData(x, y, 1, 1).data; return [d[0], d[1], d[2]]; },
    columnsOf: function (f) { return columnsOf(f); }
  };
})();
