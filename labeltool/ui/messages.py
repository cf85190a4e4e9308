"""The status lines of saves that did not happen: an edit conflict, a full disk, a read-only store.

Each names what happened and what to do next; the page keeps the edit (see
:meth:`labeltool.ui.handlers.UiHandlers.edit`), so the person repeats one action and loses nothing.
"""

from __future__ import annotations

from labeltool.store.faults import StorageFault
from labeltool.store.labels import EditConflict

SAVE_AGAIN = "press Save again"


def conflict_message(exc: EditConflict, what: str = "Change") -> str:
    cur = exc.current
    who = cur.author or cur.source
    return (
        f"{what} not saved: the {cur.tool} label was changed by {who} meanwhile (now v{cur.version}, "
        f"you edited v{exc.expected_version}). Showing the current version (v{cur.version}); edit again if needed."
    )


def fault_message(fault: StorageFault, retry: str = SAVE_AGAIN, *, kept: str | None = None) -> str:
    """A save the storage refused: the problem, the fix, what the page still holds."""
    held = f" {kept} is kept on this page." if kept else ""
    return f"Not saved: {fault.message(retry)}.{held} Nothing was written."


__all__ = ["SAVE_AGAIN", "conflict_message", "fault_message"]
