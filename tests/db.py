"""Copying SQLite store files for tests (SQLite's online backup: a consistent copy, WAL included)."""

from __future__ import annotations

import sqlite3
from pathlib import Path


def copy_db(src: Path, dst: Path) -> Path:
    """Copy the database at ``src`` into ``dst`` (created or overwritten) and return ``dst``."""
    a, b = sqlite3.connect(src), sqlite3.connect(dst)
    try:
        a.backup(b)
    finally:
        a.close()
        b.close()
    return dst
