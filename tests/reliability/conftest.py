from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import copy_db
from tests.export.builders import label_store_from_gt


@pytest.fixture(scope="session")
def accepted_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    """The synthetic store with every frame labelled from ground truth and accepted."""
    path = copy_db(ingested_db, tmp_path_factory.mktemp("accepted") / "store.db")
    store = Store.open(f"sqlite:///{path}")
    label_store_from_gt(store, synth_dir)
    store.close()
    return path


# -- hostile-input suite helpers (tests/reliability/test_hostile_input.py) ------------------------
def store_snapshot(store: Store) -> dict[str, tuple[int, str]]:
    """``{table: (row count, sha256 of every row)}`` for every table in the database.

    Rows are read in primary-key order (all columns when a table has none), so two snapshots
    are equal exactly when no row was added, removed or changed anywhere, blobs included.
    """
    import hashlib

    from sqlalchemy import MetaData, select

    meta = MetaData()
    meta.reflect(bind=store.engine)
    out = {}
    with store.engine.connect() as conn:
        for table in meta.sorted_tables:
            order = list(table.primary_key.columns) or list(table.columns)
            digest = hashlib.sha256()
            count = 0
            for row in conn.execute(select(table).order_by(*order)):
                digest.update(repr(tuple(row)).encode("utf-8", "backslashreplace"))
                count += 1
            out[table.name] = (count, digest.hexdigest())
    return out


def snapshot_changes(before: dict[str, tuple[int, str]], after: dict[str, tuple[int, str]]) -> dict[str, int | str]:
    """Tables that differ: ``{table: rows added (negative: removed)}``, or ``"rows changed"``."""
    out: dict[str, int | str] = {}
    for name in sorted(set(before) | set(after)):
        b, a = before.get(name, (0, "")), after.get(name, (0, ""))
        if a != b:
            out[name] = a[0] - b[0] if a[0] != b[0] else "rows changed"
    return out


def tree_snapshot(root: Path) -> dict[str, str]:
    """``{relative path: sha256 | "dir" | "link -> target"}`` under ``root`` (links not followed)."""
    import hashlib
    import os

    if not root.exists():
        return {}
    out = {}
    for folder, dirs, files in os.walk(root, followlinks=False):
        for name in dirs + files:
            path = Path(folder) / name
            rel = str(path.relative_to(root))
            if path.is_symlink():
                out[rel] = f"link -> {os.readlink(path)}"
            elif path.is_dir():
                out[rel] = "dir"
            else:
                out[rel] = hashlib.sha256(path.read_bytes()).hexdigest()
    return out


# -- PostgreSQL stores for the UI, and storage faults --------------------------------------
from collections.abc import Iterator  # noqa: E402
from contextlib import contextmanager  # noqa: E402

from tests.ui.conftest import ui_db, ui_store  # noqa: E402, F401 - the populated SQLite UI store, reused
from tests.ui.test_browser import browser  # noqa: E402, F401 - chromium through Playwright, per module


def _pg_admin(pg_server):  # noqa: ANN001, ANN202
    import psycopg

    return psycopg.connect(f"host=127.0.0.1 port={pg_server.port} user=postgres dbname=postgres", autocommit=True)


def clone_database(pg_server, url: str) -> str:  # noqa: ANN001
    """A fresh PostgreSQL database copied from the one at ``url`` (``CREATE DATABASE ... TEMPLATE``)."""
    template = url.rsplit("/", 1)[1]
    fresh = pg_server.new_database().rsplit("/", 1)[1]
    with _pg_admin(pg_server) as c:
        c.execute(f'DROP DATABASE "{fresh}"')
        c.execute(f'CREATE DATABASE "{fresh}" TEMPLATE "{template}"')
    return pg_server.url(fresh)


@pytest.fixture(scope="session")
def pg_ui_url(pg_server, synth_dir: Path) -> str:
    """A PostgreSQL database holding what ``ui_db`` holds: ingested synthetic videos plus the UI fixture data."""
    from labeltool.ingest import ingest_path
    from tests.ui.conftest import populate

    url = pg_server.new_database()
    store = Store.open(url)
    assert ingest_path(store, synth_dir).ok
    populate(store, synth_dir)
    store.close()  # no connection left: the database can serve as a template
    return url


@pytest.fixture
def pg_ui_store(pg_server, pg_ui_url: str):
    """A private copy of the populated PostgreSQL UI store."""
    store = Store.open(clone_database(pg_server, pg_ui_url))
    yield store
    store.close()


@contextmanager
def sqlite_fault(store: Store, kind: str) -> Iterator[None]:
    """Every new connection of ``store`` (the server's too) hits a real SQLite storage fault.

    ``full``: ``PRAGMA max_page_count`` at the current page count, so a write that needs one
    more page gets SQLite's own SQLITE_FULL ("database or disk is full"); vacuum first so no
    free page is left to reuse. ``read-only``: ``PRAGMA query_only``, SQLite's SQLITE_READONLY.
    The pool is emptied on entry and exit, so the fault starts and ends for every connection.
    """
    from sqlalchemy import event

    if kind not in ("full", "read-only"):
        raise ValueError(f"unknown fault {kind!r}; use full or read-only")

    def _on_connect(dbapi_conn, _record) -> None:  # noqa: ANN001
        cur = dbapi_conn.cursor()
        if kind == "full":
            pages = cur.execute("PRAGMA page_count").fetchone()[0]
            cur.execute(f"PRAGMA max_page_count = {pages}")
        else:
            cur.execute("PRAGMA query_only = ON")
        cur.close()

    event.listen(store.engine, "connect", _on_connect)
    store.engine.dispose()
    try:
        yield
    finally:
        event.remove(store.engine, "connect", _on_connect)
        store.engine.dispose()


@contextmanager
def pg_read_only(pg_server, store: Store) -> Iterator[None]:  # noqa: ANN001
    """The store's PostgreSQL database turned read-only by the server (``default_transaction_read_only``)."""
    name = store.engine.url.database
    with _pg_admin(pg_server) as c:
        c.execute(f'ALTER DATABASE "{name}" SET default_transaction_read_only = on')
    store.engine.dispose()
    try:
        yield
    finally:
        with _pg_admin(pg_server) as c:
            c.execute(f'ALTER DATABASE "{name}" RESET default_transaction_read_only')
        store.engine.dispose()


def vacuum(store: Store) -> None:
    """SQLite: rebuild the file so no free page is left (a ``full`` fault then bites at once)."""
    raw = store.engine.raw_connection()
    try:
        raw.driver_connection.execute("VACUUM")  # autocommit connection (see labeltool.store.db)
        assert raw.driver_connection.execute("PRAGMA freelist_count").fetchone()[0] == 0
    finally:
        raw.close()
    store.engine.dispose()


def integrity(store: Store) -> str:
    """``"ok"`` when SQLite's ``PRAGMA integrity_check`` passes (SQLite) and every label's
    current version has its revision row (both engines: no save was half-written)."""
    from sqlalchemy import text

    problems = []
    with store.engine.connect() as conn:
        if store.dialect == "sqlite":
            checked = "\n".join(r[0] for r in conn.exec_driver_sql("PRAGMA integrity_check"))
            if checked != "ok":
                problems.append(checked)
        orphans = conn.execute(text(
            "SELECT count(*) FROM labels l LEFT JOIN revisions r ON r.label_id = l.id AND r.version = l.version "
            "WHERE r.id IS NULL")).scalar()
        if orphans:
            problems.append(f"{orphans} labels without the revision of their version")
    return "; ".join(problems) or "ok"


class ImageClick:
    """What ``gr.SelectData`` carries for a click on the Review image: ``index = [x, y]``."""

    def __init__(self, x: float, y: float) -> None:
        self.index = [x, y]


def settle_overview(page, action) -> None:  # noqa: ANN001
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
