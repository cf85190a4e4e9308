"""Storage faults a person can fix: the disk is full, or the database is read-only.

:func:`storage_fault` reads the database's own error code from a SQLAlchemy ``DBAPIError``
(SQLite's primary result code, PostgreSQL's SQLSTATE) and returns a :class:`StorageFault`
whose :meth:`~StorageFault.message` names the problem and the fix. Every other error gives
``None``: those are bugs or outages and must surface as they are, not as a friendly line.

A write that fails this way was rolled back by the database as a whole (one transaction per
save, see :meth:`labeltool.store.Store.transaction`), so nothing is half-written and the
same change can simply be made again once the fault is cleared.
"""

from __future__ import annotations

from dataclasses import dataclass

FULL = "full"
READ_ONLY = "read-only"

SQLITE_CODES = {13: FULL, 8: READ_ONLY}  # SQLITE_FULL, SQLITE_READONLY (primary codes)
PG_SQLSTATES = {
    "53100": FULL,       # disk_full
    "25006": READ_ONLY,  # read_only_sql_transaction (default_transaction_read_only, a hot standby)
}
PROBLEMS = {FULL: "the disk holding the database is full", READ_ONLY: "the database is read-only"}
FIXES = {
    FULL: "free space on the database's disk (or ask an admin to)",
    READ_ONLY: "ask an admin to make the database writable again",
}


@dataclass(frozen=True)
class StorageFault:
    """A write refused by the storage: ``kind`` is :data:`FULL` or :data:`READ_ONLY`."""

    kind: str
    detail: str  # the database's own words, e.g. "database or disk is full"

    @property
    def problem(self) -> str:
        return PROBLEMS[self.kind]

    @property
    def fix(self) -> str:
        return FIXES[self.kind]

    def message(self, retry: str = "try again") -> str:
        """``"<problem> (<detail>): <fix>, then <retry>"``."""
        return f"{self.problem} ({self.detail}): {self.fix}, then {retry}"


def _detail(orig: BaseException) -> str:
    text = str(orig).strip().splitlines()
    return text[0] if text else type(orig).__name__


def storage_fault(exc: BaseException) -> StorageFault | None:
    """The storage fault behind ``exc`` (a SQLAlchemy ``DBAPIError`` or a driver error), else ``None``."""
    orig = getattr(exc, "orig", None) or exc
    code = getattr(orig, "sqlite_errorcode", None)
    if isinstance(code, int) and (code & 0xFF) in SQLITE_CODES:
        return StorageFault(SQLITE_CODES[code & 0xFF], _detail(orig))
    state = getattr(orig, "sqlstate", None) or getattr(orig, "pgcode", None)
    if isinstance(state, str) and state in PG_SQLSTATES:
        return StorageFault(PG_SQLSTATES[state], _detail(orig))
    return None


__all__ = ["FULL", "READ_ONLY", "StorageFault", "storage_fault"]
