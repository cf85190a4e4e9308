"""How many statements and transactions each resident handler sends (a design check, not a timing).

On PostgreSQL every statement is a round trip, and every transaction three more (the pool's
ping, BEGIN, its end), so the read-only handlers check the session and read what they show in
one transaction, and the queries that belong together are one query. Counted in the calling
thread only: the frame prefetch reads in its own thread, off the answer's path.
"""

from __future__ import annotations

import threading
from collections import Counter
from contextlib import contextmanager

import pytest
from sqlalchemy import event

from labeltool.ui.handlers import UiHandlers
from tests.ui.requests import request_for


@contextmanager
def counted(store):
    """Statements (``stmt``, engine-issued ``BEGIN`` left out) and transactions (``tx``) of this thread."""
    me, seen = threading.get_ident(), Counter()

    def on_statement(conn, cursor, statement, *args):
        if threading.get_ident() == me and not statement.startswith("BEGIN"):
            seen["stmt"] += 1

    def on_begin(conn):
        if threading.get_ident() == me:
            seen["tx"] += 1

    event.listen(store.engine, "before_cursor_execute", on_statement)
    event.listen(store.engine, "begin", on_begin)
    try:
        yield seen
    finally:
        event.remove(store.engine, "before_cursor_execute", on_statement)
        event.remove(store.engine, "begin", on_begin)


@pytest.mark.parametrize("name", ["rita", "leo"])  # a resident (lane of her assignment), a lead (lane 0, gold marks)
def test_read_only_handlers_use_one_transaction_and_few_statements(ui_store, name):
    handlers = UiHandlers(ui_store)
    req = request_for(ui_store, name)
    page = handlers.on_load("left", None, req).view
    handlers.on_step(page, "left", None, +1, req)  # warm: the queue cache and the decoded frames

    with counted(ui_store) as load:
        handlers.on_load("left", None, req)
    with counted(ui_store) as queue:
        handlers.on_queue(page, req)
    with counted(ui_store) as step:
        handlers.on_step(page, "left", None, +1, req)
    # the session; the videos, their done counts (one grouped query), picks and gold videos; the
    # frame items (lane, label versions, selections, proposal count, gold frames); the frame with its
    # lane and gold mark, its labels and a second lane's newest proposals (one query); gold marks
    assert load["tx"] == 1 and load["stmt"] <= 12, load
    assert queue["tx"] == 1 and queue["stmt"] <= 6, queue
    # the session; the frame with its video, lane and gold mark; its labels; the newest proposals
    # (a second lane only); its JPEG when the prefetch has not decoded it yet
    assert step["tx"] == 1 and step["stmt"] <= 5, step


def test_a_save_checks_the_session_then_writes_in_one_transaction(ui_store):
    handlers = UiHandlers(ui_store)
    req = request_for(ui_store, "rita")
    page = handlers.on_load("left", None, req).view
    with counted(ui_store) as save:
        screen = handlers.on_status(page, "left", None, "accepted", req)
    assert "saved" in str(screen.status), screen.status
    assert save["tx"] == 2, save  # the session check, the write (the answer is built without re-reading)
