"""The statements a piece of work sends, and the database's plan of each (``EXPLAIN``).

:func:`captured` records every statement run on a store's engine while a block runs;
:func:`full_scans` asks the database how it would run each one that reads a table, and
returns the full scans of the named tables: SQLite's ``EXPLAIN QUERY PLAN`` lines
``SCAN <table>`` (with or without an index: an index scan reads every entry too);
PostgreSQL's ``EXPLAIN`` with ``enable_seqscan`` off, so a ``Seq Scan`` left in the plan means
no index can serve the query (the planner would otherwise pick sequential scans of small
test tables that it would not pick at the store's real size).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from contextlib import contextmanager

from sqlalchemy import event

_READS = ("SELECT", "WITH", "UPDATE", "DELETE", "INSERT")


@contextmanager
def captured(store) -> Iterator[list[tuple[str, object]]]:
    """``(statement, parameters)`` of every statement sent while the block runs, in order."""
    seen: list[tuple[str, object]] = []

    def record(conn, cursor, statement, parameters, context, executemany):
        if statement.lstrip().upper().startswith(_READS):
            many = executemany and isinstance(parameters, list | tuple) and parameters and isinstance(
                parameters[0], list | tuple | dict)
            seen.append((statement, parameters[0] if many else parameters))

    event.listen(store.engine, "before_cursor_execute", record)
    try:
        yield seen
    finally:
        event.remove(store.engine, "before_cursor_execute", record)


def plan(store, statement: str, parameters) -> list[str]:
    """The database's plan of one statement, one line per step."""
    with store.engine.connect() as conn:
        if store.dialect == "sqlite":
            rows = conn.exec_driver_sql(f"EXPLAIN QUERY PLAN {statement}", parameters or ()).all()
            return [str(r[-1]) for r in rows]
        conn.exec_driver_sql("SET enable_seqscan = off")
        rows = conn.exec_driver_sql(f"EXPLAIN {statement}", parameters or None).all()
        conn.rollback()
        return [str(r[0]) for r in rows]


def full_scans(store, statements, tables: tuple[str, ...]) -> list[tuple[str, str]]:
    """``(plan line, statement)`` of every full scan of ``tables`` in the statements' plans."""
    if store.dialect == "sqlite":
        pattern = re.compile(rf"^SCAN ({'|'.join(tables)})(_\d+)?\b")
    else:
        pattern = re.compile(rf"Seq Scan on ({'|'.join(tables)})\b")
    out = []
    for statement in dict.fromkeys(s for s, _p in statements):
        params = next(p for s, p in statements if s == statement)
        for line in plan(store, statement, params):
            if pattern.search(line.strip().lstrip("-> ").strip()):
                out.append((line.strip(), " ".join(statement.split())[:600]))
    return out
