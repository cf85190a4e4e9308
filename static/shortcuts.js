// labeltool correction UI: keyboard shortcuts and the "session expired" banner.
// Loaded into the page <head> by labeltool.ui.app (read from this file at build time).
(function () {
  "use strict";
  if (window.labeltoolShortcuts) return;
  window.labeltoolShortcuts = { version: 1 };

  function byId(id) { return document.getElementById(id); }

  function clickButton(id) {
    var el = byId(id);
    if (!el) return false;
    var btn = el.tagName === "BUTTON" ? el : el.querySelector("button");
    if (!btn || btn.disabled) return false;
    btn.click();
    return true;
  }

  function chooseRadio(id, value) {
    var input = document.querySelector("#" + id + ' input[value="' + value + '"]');
    if (input && !input.checked) input.click();
    return !!input;
  }

  function selectTab(name) {
    var tabs = document.querySelectorAll('#lt-view-tabs button[role="tab"]');
    for (var i = 0; i < tabs.length; i++) {
      if (tabs[i].textContent.trim() === name) {
        if (tabs[i].getAttribute("aria-selected") !== "true") tabs[i].click();
        return true;
      }
    }
    return false;
  }

  function editorTool(label, tries) {
    var btn = document.querySelector('#lt-editor button[aria-label="' + label + '"]');
    if (btn) { btn.click(); return; }
    if ((tries || 0) < 40) setTimeout(function () { editorTool(label, (tries || 0) + 1); }, 50);
  }

  function paint(label) {
    selectTab("Paint");
    editorTool(label, 0);
  }

  // key -> action; "C-" = ctrl/cmd, "S-" = shift
  var KEYS = {
    "n": function () { return clickButton("lt-next"); },
    "p": function () { return clickButton("lt-prev"); },
    "u": function () { return clickButton("lt-next-unfinished"); },
    "a": function () { return clickButton("lt-accept"); },
    "S-a": function () { return clickButton("lt-accept-frame"); },
    "r": function () { return clickButton("lt-reject"); },
    "x": function () { return clickButton("lt-absent"); },
    "o": function () { return clickButton("lt-occluded"); },
    "d": function () { return clickButton("lt-difficult"); },
    "s": function () { return clickButton("lt-swap"); },
    "f": function () { return clickButton("lt-refine"); },
    "1": function () { return chooseRadio("lt-tool", "left"); },
    "2": function () { return chooseRadio("lt-tool", "right"); },
    "t": function () { selectTab("Review"); return chooseRadio("lt-mode", "Set tip"); },
    "+": function () { selectTab("Review"); return chooseRadio("lt-mode", "Add + point"); },
    "=": function () { selectTab("Review"); return chooseRadio("lt-mode", "Add + point"); },
    "-": function () { selectTab("Review"); return chooseRadio("lt-mode", "Add − point"); },
    "v": function () { return selectTab("Review"); },
    "b": function () { paint("Brush"); return true; },
    "e": function () { paint("Erase"); return true; },
    "C-s": function () { return clickButton("lt-save"); },
    "C-z": function () { return clickButton("lt-undo"); },
    "C-S-z": function () { return clickButton("lt-redo"); },
    "C-y": function () { return clickButton("lt-redo"); },
    "Escape": function () { return clickButton("lt-clear-points"); }
  };

  var NON_TEXT_INPUTS = { radio: 1, checkbox: 1, button: 1, submit: 1, range: 1, color: 1, file: 1 };

  function typing(target) {
    if (!target) return false;
    var tag = (target.tagName || "").toLowerCase();
    if (tag === "input") return !NON_TEXT_INPUTS[(target.type || "text").toLowerCase()];
    return tag === "textarea" || tag === "select" || target.isContentEditable;
  }

  document.addEventListener("keydown", function (ev) {
    if (ev.altKey || ev.isComposing) return;
    if (typing(ev.target) && ev.key !== "Escape") return;
    var key = ev.key.length === 1 ? ev.key.toLowerCase() : ev.key;
    var name = (ev.ctrlKey || ev.metaKey ? "C-" : "") + (ev.shiftKey && key.length === 1 && /[a-z]/.test(key) ? "S-" : "") + key;
    var action = KEYS[name];
    if (!action) return;
    if (action() !== false) {
      ev.preventDefault();
      ev.stopPropagation();
    }
  }, true);

  // Open a frame through the jump box, so it is one ordinary jump event (queue rows, the timeline).
  function jumpTo(frame) {
    var input = document.querySelector("#lt-jump input");
    if (!input) return false;
    var setter = Object.getOwnPropertyDescriptor(HTMLInputElement.prototype, "value").set;
    setter.call(input, String(frame));
    input.dispatchEvent(new Event("input", { bubbles: true }));
    setTimeout(function () { clickButton("lt-jump-go"); }, 0);
    return true;
  }
  window.labeltoolShortcuts.jumpTo = jumpTo;
  window.labeltoolShortcuts.keys = KEYS;  // other page scripts add their keys here

  // A click on a queue row opens that frame.
  document.addEventListener("click", function (ev) {
    var row = ev.target && ev.target.closest ? ev.target.closest("#lt-queue tr[data-frame]") : null;
    if (row) jumpTo(row.getAttribute("data-frame"));
  });

  // A request refused for a missing or expired session: say so instead of failing silently.
  function sessionBanner() {
    if (byId("lt-session-banner")) return;
    var div = document.createElement("div");
    div.id = "lt-session-banner";
    div.setAttribute("role", "alert");
    div.innerHTML = "Your session has expired or you were logged out, so nothing more can be saved. " +
      '<a href="/login?next=/">Log in again</a> — everything saved so far is kept.';
    document.body.appendChild(div);
  }
  var realFetch = window.fetch;
  window.fetch = function () {
    return realFetch.apply(this, arguments).then(function (resp) {
      if (resp && resp.status === 401) sessionBanner();
      return resp;
    });
  };
  window.labeltoolShortcuts.sessionBanner = sessionBanner;
})();
