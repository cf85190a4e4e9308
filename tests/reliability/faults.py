"""Real storage faults and database copies: SQLite's own SQLITE_FULL / SQLITE_READONLY, a PostgreSQL
database made read-only by the server, template copies of PostgreSQL databases, integrity checks."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

from labeltool.store import Store


def _pg_admin(pg_server):
    import psycopg

    return psycopg.connect(f"host=127.0.0.1 port={pg_server.port} user=postgres dbname=postgres", autocommit=True)


def clone_database(pg_server, url: str) -> str:
    """A fresh PostgreSQL database copied from the one at ``url`` (``CREATE DATABASE ... TEMPLATE``)."""
    template = url.rsplit("/", 1)[1]
    fresh = pg_server.new_database().rsplit("/", 1)[1]
    with _pg_admin(pg_server) as c:
        c.execute(f'DROP DATABASE "{fresh}"')
        c.execute(f'CREATE DATABASE "{fresh}" TEMPLATE "{template}"')
    return pg_server.url(fresh)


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

    def _on_connect(dbapi_conn, _record) -> None:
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
def pg_read_only(pg_server, store: Store) -> Iterator[None]:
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
