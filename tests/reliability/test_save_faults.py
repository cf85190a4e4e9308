"""A full disk or a read-only database while a resident saves in the correction UI.

The faults are the databases' own: SQLite's SQLITE_FULL from ``PRAGMA max_page_count`` at the
file's page count (after a VACUUM, so no free page is left), SQLite's SQLITE_READONLY from
``PRAGMA query_only`` (as root, ``chmod 0444`` does not stop writes), and PostgreSQL's
read_only_sql_transaction from ``ALTER DATABASE ... SET default_transaction_read_only``.
Each is set on every new connection of the store the handlers (or the server) use.

Required: one clear message naming the problem and the fix; the edit stays on the page
(the editor's layer, a tip kept in the editor state); nothing written (integrity check,
version and revisions unchanged); Save after the fault is cleared stores the edit.
"""

from __future__ import annotations

import html
import sqlite3

import numpy as np
import pytest
from click.testing import CliRunner
from sqlalchemy import func, select
from sqlalchemy.exc import OperationalError

from labeltool.store import Store
from labeltool.store.faults import FULL, READ_ONLY, storage_fault
from labeltool.store.models import Revision, User
from labeltool.ui.handlers import UiHandlers
from labeltool.ui.state import EditorState
from tests.curate.builders import PASSWORD, label_at, stored_label
from tests.reliability.faults import integrity, pg_read_only, sqlite_fault, vacuum
from tests.reliability.snapshots import snapshot_changes, store_snapshot
from tests.ui.browser import (
    answer_to,
    choose_video,
    jump,
    login,
    open_paint,
    overview_point,
    settle_overview,
    shot,
    trigger_id,
    wait_status,
)
from tests.ui.requests import ImageClick, request_for, stroke_json

B = "Suturing_B001"
MESSAGES = {
    FULL: "Not saved: the disk holding the database is full (database or disk is full): free space on the "
          "database's disk (or ask an admin to), then press Save again.",
    READ_ONLY: "Not saved: the database is read-only",
}
ROWS = [130, 180, 230, 280, 330, 380]  # the browser stroke's passes (image rows)
FIXES = {FULL: "free space on the database's disk", READ_ONLY: "ask an admin to make the database writable again"}


@pytest.fixture(params=[("sqlite", FULL), ("sqlite", READ_ONLY), ("postgresql", READ_ONLY)],
                ids=["sqlite-full", "sqlite-read-only", "postgresql-read-only"])
def faulty(request):
    """``(store, kind, fault)``: a populated UI store and a context manager that breaks its storage."""
    engine, kind = request.param
    if engine == "sqlite":
        store = request.getfixturevalue("ui_store")
        vacuum(store)
        return store, kind, lambda: sqlite_fault(store, kind)
    store = request.getfixturevalue("pg_ui_store")
    return store, kind, lambda: pg_read_only(request.getfixturevalue("pg_server"), store)


def _video(store: Store, name: str) -> int:
    from labeltool.store.videos import get_video

    return store.read(lambda s: get_video(s, name).id)


def _revisions(store: Store) -> int:
    return store.read(lambda s: s.scalar(select(func.count()).select_from(Revision)))


def _striped(mask: np.ndarray) -> np.ndarray:
    """Paint 30 thin stripes: a mask whose RLE is far larger than one database page, so
    saving it needs new pages (what a full disk cannot give)."""
    out = mask.copy()
    out[200:260:2, 100:400] = True
    return out


def test_a_refused_paint_stays_in_the_editor_and_save_stores_it_after_the_fault(faulty):
    store, kind, fault = faulty
    h = UiHandlers(store)
    req = request_for(store, "rita")
    vid = _video(store, B)
    paint = h.on_tab(h._open(req, vid, 4, "left", None).view, "left", EditorState(), True, req)
    painted = _striped(stored_label(store, vid, 4, "left").mask)
    value = stroke_json(paint.view, "left", painted)
    before, n_rev, snap = stored_label(store, vid, 4, "left"), _revisions(store), store_snapshot(store)

    with fault():
        out = h.on_paint(value, paint.view, "left", paint.editor_state, req)
        again = h.on_save(value, paint.view, "left", paint.editor_state, req)  # still refused while it lasts
    for screen in (out, again):
        text = html.unescape(screen.status)
        assert MESSAGES[kind] in text and FIXES[kind] in text, text
        assert "Your painted left mask (frame 4) is kept on this page. Nothing was written." in text
        assert screen.editor is None and screen.overview is None and screen.view is None  # the page keeps its mask
        assert 'data-saved="0"' in screen.paint_ack and 'data-error="fault"' in screen.paint_ack
    assert snapshot_changes(snap, store_snapshot(store)) == {}  # not one row of any table changed
    after = stored_label(store, vid, 4, "left")
    assert (after.version, after.rle, after.status) == (before.version, before.rle, before.status)
    assert _revisions(store) == n_rev and integrity(store) == "ok"

    saved = h.on_save(value, paint.view, "left", paint.editor_state, req)
    assert "left mask · saved" in saved.status, saved.status
    stored = stored_label(store, vid, 4, "left")
    assert stored.version == before.version + 1 and stored.author == "rita"
    assert np.array_equal(stored.mask, painted)
    assert len(stored.rle["counts"]) > 8192  # the save needed pages beyond the full limit
    assert _revisions(store) == n_rev + 1 and integrity(store) == "ok"


@pytest.mark.parametrize("faulty", [("sqlite", READ_ONLY), ("postgresql", READ_ONLY)], indirect=True,
                         ids=["sqlite-read-only", "postgresql-read-only"])
def test_a_refused_tip_is_kept_for_save_and_a_refused_accept_changes_nothing(faulty):
    store, kind, fault = faulty
    h = UiHandlers(store)
    req = request_for(store, "rita")
    vid = _video(store, B)
    state = h._open(req, vid, 6, "right", None).view
    before, n_rev, snap = stored_label(store, vid, 6, "right"), _revisions(store), store_snapshot(store)
    ys, xs = np.nonzero(before.mask)
    x, y = int(xs[len(xs) // 2]), int(ys[len(ys) // 2])

    with fault():
        tip = h.on_click(state, "right", "Set tip", [], EditorState(), ImageClick(x, y), req)
        acc = h.on_status(state, "right", None, "accepted", req)
        nothing = h.on_save(None, state, "right", None, req)
    tip.status, acc.status = html.unescape(tip.status), html.unescape(acc.status)
    assert MESSAGES[kind] in tip.status and f"then press Save again. Your right tip at ({x}, {y}) is kept" in tip.status
    assert tip.editor_state.pending.tip_xy == (x, y) and tip.overview is None and tip.view is None
    assert MESSAGES[kind] in acc.status and "then press the same button again. Nothing was written." in acc.status
    assert "nothing waits to be saved" in nothing.status
    assert snapshot_changes(snap, store_snapshot(store)) == {}
    after = stored_label(store, vid, 6, "right")
    assert (after.version, after.tip_xy, after.status) == (before.version, before.tip_xy, before.status)
    assert _revisions(store) == n_rev and integrity(store) == "ok"

    saved = h.on_save(None, state, "right", tip.editor_state, req)
    assert "right tip · saved" in saved.status, saved.status
    assert saved.view.versions["right"] == before.version + 1
    assert saved.editor_state is None or saved.editor_state.pending is None
    stored = stored_label(store, vid, 6, "right")
    assert stored.tip_xy == (float(x), float(y)) and stored.version == before.version + 1
    acc = h.on_status(saved.view, "right", None, "accepted", req)  # pressed again after the fault: saved
    assert "right accepted · saved" in acc.status and _revisions(store) == n_rev + 2


def test_a_database_error_that_is_not_a_storage_fault_is_not_hidden(ui_store):
    """A lock held past the busy timeout is an outage, not 'disk full': it surfaces as it is."""
    from sqlalchemy import event

    h = UiHandlers(ui_store)
    req = request_for(ui_store, "rita")
    vid = _video(ui_store, B)
    state = h._open(req, vid, 3, "left", None).view

    def _short_wait(dbapi_conn, _record) -> None:
        dbapi_conn.execute("PRAGMA busy_timeout = 50")

    event.listen(ui_store.engine, "connect", _short_wait)
    ui_store.engine.dispose()
    holder = sqlite3.connect(ui_store.engine.url.database, isolation_level=None)
    holder.execute("BEGIN IMMEDIATE")
    try:
        with pytest.raises(OperationalError, match="database is locked") as err:
            h.on_status(state, "left", None, "accepted", req)
        assert storage_fault(err.value) is None
    finally:
        holder.execute("ROLLBACK")
        holder.close()
        event.remove(ui_store.engine, "connect", _short_wait)
        ui_store.engine.dispose()
    assert "left accepted · saved" in h.on_status(state, "left", None, "accepted", req).status


def test_commands_on_a_read_only_postgresql_store_print_one_line(pg_server, pg_ui_store):
    from labeltool.cli import cli

    with pg_read_only(pg_server, pg_ui_store):
        r = CliRunner().invoke(cli, ["--db", pg_ui_store.engine.url.render_as_string(hide_password=False),
                                     "users", "add", "newbie", "--role", "resident"], input="long-enough-pw\n")
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    line = r.output.strip()
    assert line.count("\n") == 0 and line.startswith("Error: the database refused a write: the database is read-only")
    assert "ask an admin to make the database writable again, then run the command again" in line
    assert pg_ui_store.read(lambda s: s.scalar(select(User).where(User.name == "newbie"))) is None


# -- the real server and browser -------------------------------------------------------------
@pytest.fixture
def live_sqlite(ui_store):
    from labeltool.ui.server import ServerThread

    vacuum(ui_store)
    with ServerThread(ui_store) as srv:
        yield srv, ui_store


def _serpentine(page) -> None:
    """One brush stroke back and forth along :data:`ROWS`: runs in every column, an RLE larger than a page."""
    from tests.ui.browser import editor_point

    pts = []
    for y in ROWS:
        ends = (120, 520) if len(pts) % 4 == 0 else (520, 120)
        pts += [editor_point(page, ends[0], y), editor_point(page, ends[1], y)]
    page.mouse.move(*pts[0])
    page.mouse.down()
    for p in pts[1:]:
        page.mouse.move(*p)
    page.mouse.up()


@pytest.mark.browser
def test_browser_full_disk_and_read_only_during_saves(live_sqlite, browser):
    srv, store = live_sqlite
    ctx = browser.new_context(viewport={"width": 1600, "height": 1000})
    page = ctx.new_page()
    login(page, srv.url, "rita", PASSWORD)
    choose_video(page, B)
    settle_overview(page, lambda: jump(page, 8))
    before, n_rev, snap = label_at(store, B, 8, "left"), _revisions(store), store_snapshot(store)

    # full disk: one stroke, refused; the editor keeps it; Save while still full is refused again
    open_paint(page, "b")
    with sqlite_fault(store, FULL):
        _serpentine(page)
        text = wait_status(page, r"Not saved")
        shot(page, "20_disk_full_stroke_refused")
        with page.expect_response(answer_to(trigger_id(page, "lt-save"), n_inputs=4)) as answer:
            page.click("#lt-save")
        assert "Not saved" in answer.value.text()  # the second answer, not the message already shown
        text2 = wait_status(page, r"Not saved")
    for t in (text, text2):
        assert MESSAGES[FULL] in t and "Your painted left mask (frame 8) is kept on this page" in t, t
    assert snapshot_changes(snap, store_snapshot(store)) == {} and integrity(store) == "ok"
    page.click("#lt-save")  # the disk has room again
    wait_status(page, r"left mask · saved")
    shot(page, "21_disk_full_saved_after")
    saved = label_at(store, B, 8, "left")
    assert saved.version == before.version + 1 and len(saved.rle["counts"]) > 4096 and _revisions(store) == n_rev + 1
    gaps = [y + 25 for y in ROWS[:-1]]
    assert saved.mask[ROWS, 140:500].mean() > 0.9 and not saved.mask[gaps, 300].any()

    # read-only: a tip click is refused and kept; a log-in meanwhile gets the same fix; Save stores the tip
    page.keyboard.press("v")
    page.keyboard.press("t")
    ys, xs = np.nonzero(saved.mask)
    tx, ty = int(xs[len(xs) // 2]), int(ys[len(ys) // 2])
    tip_before, snap = saved.tip_xy, store_snapshot(store)
    with sqlite_fault(store, READ_ONLY):
        page.mouse.click(*overview_point(page, tx, ty))
        text = wait_status(page, r"Not saved")
        shot(page, "22_read_only_tip_refused")
        other = browser.new_context().new_page()
        other.goto(f"{srv.url}/login")
        other.fill("#username", "remy")
        other.fill("#password", PASSWORD)
        other.click("#login-submit")
        other.wait_for_selector("#login-error")
        login_error = other.inner_text("#login-error")
        other.context.close()
    assert MESSAGES[READ_ONLY] in text and FIXES[READ_ONLY] in text and "Your left tip at" in text, text
    assert login_error.startswith("Cannot log in now: the database is read-only") and "log in again" in login_error
    assert label_at(store, B, 8, "left").tip_xy == tip_before
    assert snapshot_changes(snap, store_snapshot(store)) == {} and integrity(store) == "ok"  # nor the log-in
    page.keyboard.press("Control+s")  # the Save shortcut
    wait_status(page, r"left tip · saved")
    tipped = label_at(store, B, 8, "left")
    assert tipped.version == saved.version + 1 and abs(tipped.tip_xy[0] - tx) <= 2 and abs(tipped.tip_xy[1] - ty) <= 2
    assert integrity(store) == "ok"
    ctx.close()


def _sqlite_error(*sql: str) -> sqlite3.Error:
    """The error SQLite itself raises for the last statement (after the others ran)."""
    con = sqlite3.connect(":memory:", isolation_level=None)
    con.execute("CREATE TABLE t (x)")
    try:
        for stmt in sql:
            con.execute(stmt)
    except sqlite3.Error as exc:
        return exc
    finally:
        con.close()
    raise AssertionError(f"{sql[-1]!r} did not fail")


def _wrapped(orig: BaseException) -> OperationalError:
    return OperationalError("UPDATE labels ...", {}, orig)


@pytest.mark.parametrize("make, kind", [
    # SQLite's own result codes, raised by SQLite
    (lambda: _sqlite_error("PRAGMA query_only = ON", "INSERT INTO t VALUES (1)"), READ_ONLY),
    (lambda: _wrapped(_sqlite_error("PRAGMA max_page_count = 2", "INSERT INTO t VALUES (zeroblob(9000))")), FULL),
    (lambda: _wrapped(_sqlite_error("SELECT * FROM missing")), None),  # a bug: not a storage fault
    (lambda: _wrapped(_sqlite_error("INSERT INTO t VALUES (1, 2)")), None),
    # PostgreSQL SQLSTATEs as psycopg raises them
    (lambda: _wrapped(__import__("psycopg").errors.DiskFull("could not extend file: No space left on device")), FULL),
    (lambda: _wrapped(__import__("psycopg").errors.ReadOnlySqlTransaction(
        "cannot execute UPDATE in a read-only transaction")), READ_ONLY),
    (lambda: _wrapped(__import__("psycopg").errors.UniqueViolation("duplicate key")), None),
    (lambda: ValueError("not a database error"), None),
], ids=["sqlite-readonly", "sqlite-full", "sqlite-no-table", "sqlite-bad-insert", "pg-disk-full", "pg-read-only",
        "pg-unique", "not-a-db-error"])
def test_storage_fault_reads_the_databases_own_error_code(make, kind):
    fault = storage_fault(make())
    assert (fault.kind if fault else None) == kind
    if fault:
        assert FIXES[kind] in fault.message("press Save again")
        assert fault.message("press Save again").endswith(f"{fault.fix}, then press Save again")
        assert fault.detail and "\n" not in fault.detail
