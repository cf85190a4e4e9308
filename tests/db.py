"""Store files for tests: build one once per session, hand every test a private writable copy.

Copies use SQLite's online backup (a consistent copy, WAL included), so a session-scoped
store built once can serve many tests that write to it.
"""

from __future__ import annotations

import sqlite3
from collections.abc import Callable, Iterator
from pathlib import Path

from labeltool.store import Store


def copy_db(src: Path, dst: Path) -> Path:
    """Copy the database at ``src`` into ``dst`` (created or overwritten) and return ``dst``."""
    a, b = sqlite3.connect(src), sqlite3.connect(dst)
    try:
        a.backup(b)
    finally:
        a.close()
        b.close()
    return dst


def built_db(path: Path, build: Callable[[Store], object], *, source: Path | None = None) -> Path:
    """The store file ``path`` (a copy of ``source``, when given) after ``build(store)``; closed again."""
    if source is not None:
        copy_db(source, path)
    store = Store.open(f"sqlite:///{path}")
    try:
        build(store)
    finally:
        store.close()
    return path


def private_store(src: Path, dst: Path) -> Iterator[Store]:
    """A writable copy of the store file ``src`` at ``dst``, open while a test runs (``yield from`` it)."""
    store = Store.open(f"sqlite:///{copy_db(src, dst)}")
    try:
        yield store
    finally:
        store.close()
