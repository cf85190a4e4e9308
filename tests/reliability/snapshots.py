"""Whole-store and whole-folder snapshots: proof that a refused input changed nothing at all."""

from __future__ import annotations

from pathlib import Path

from labeltool.store import Store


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
