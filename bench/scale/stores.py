"""Built scale stores, cached by builder version, and the working copies the bench measures.

A built store is kept per engine and size under ``<bench cache>/stores-<key>/`` (SQLite files,
plus a JSON of what went in) or as PostgreSQL databases ``b<key>_<n>`` in the bench's
cluster. ``<key>`` hashes the builder, the frame pool and the code whose rows it writes
(``labeltool/store``, ``record.py``, ``masks.py``, ``labeltool/sample``, the migrations), so a
change there rebuilds; stores of other keys are deleted. Each measurement run works on a
copy (a file copy, or ``CREATE DATABASE ... TEMPLATE``), so the cached store never changes.
"""

from __future__ import annotations

import json
import shutil
import sqlite3
from dataclasses import asdict
from pathlib import Path

from bench.scale.builder import BuildInfo, ScaleSpec, build_store
from bench.scale.pg import PgCluster
from bench.scale.pool import REPO, FramePool, cache_root, source_key


def build_key() -> str:
    scale = REPO / "bench" / "scale"
    files = [scale / "builder.py", scale / "work.py", scale / "pool.py", *(REPO / "labeltool" / "store").glob("*.py"),
             *(REPO / "labeltool" / "sample").glob("*.py"), *(REPO / "migrations" / "versions").glob("*.py"),
             REPO / "labeltool" / "record.py", REPO / "labeltool" / "masks.py"]
    return source_key(*files)


def depth_model_dir() -> str:
    """A small Depth Anything folder (random weights): its path is the depth cache's key."""
    folder = cache_root() / "depth-tiny"
    if not (folder / "config.json").is_file():
        from bench.bench_track3d import _tiny_model

        _tiny_model(folder)
    return str(folder)


class Stores:
    """Built stores of one engine (``sqlite`` or ``postgresql``, with its running cluster)."""

    def __init__(self, engine: str, pg: PgCluster | None = None) -> None:
        self.engine = engine
        self.pg = pg
        self.key = build_key()
        self.folder = cache_root() / f"stores-{self.key}"
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in cache_root().glob("stores-*"):
            if old != self.folder:
                shutil.rmtree(old, ignore_errors=True)
        if pg is not None:
            for db in pg.databases("b"):
                if not db.startswith(f"b{self.key}_"):
                    pg.drop(db)

    def _meta(self, n: int) -> Path:
        return self.folder / f"{self.engine}-{n}.json"

    def _db(self, n: int) -> str:
        return f"b{self.key}_{n}"

    def built(self, n: int, pool: FramePool) -> BuildInfo:
        """The store of ``n`` videos, built now unless cached; what went in."""
        meta = self._meta(n)
        if meta.is_file() and (self.engine == "sqlite" and (self.folder / f"{n}.db").is_file()
                               or self.engine == "postgresql" and self.pg.exists(self._db(n))):
            return BuildInfo(**json.loads(meta.read_text()))
        if self.engine == "sqlite":
            tmp = self.folder / f"{n}.db.tmp"
            for p in tmp.parent.glob(f"{tmp.name}*"):
                p.unlink()
            info = build_store(f"sqlite:///{tmp}", ScaleSpec(n), pool, depth_model_dir=depth_model_dir())
            with sqlite3.connect(tmp) as conn:
                conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
            tmp.rename(self.folder / f"{n}.db")
        else:
            url = self.pg.create(self._db(n) + "_tmp")
            info = build_store(url, ScaleSpec(n), pool, depth_model_dir=depth_model_dir())
            self.pg.rename(self._db(n) + "_tmp", self._db(n))
        meta.write_text(json.dumps(asdict(info), indent=1))
        return info

    def work_copy(self, n: int) -> str:
        """A copy of the built store to measure on (its URL)."""
        if self.engine == "sqlite":
            dst = self.folder / "work.db"
            for p in self.folder.glob("work.db*"):
                p.unlink()
            shutil.copyfile(self.folder / f"{n}.db", dst)
            return f"sqlite:///{dst}"
        return self.pg.create("work", template=self._db(n))

    def drop_work(self) -> None:
        if self.engine == "sqlite":
            for p in self.folder.glob("work.db*"):
                p.unlink()
        else:
            self.pg.drop("work")

    def sizes(self, url: str) -> dict[str, int]:
        """Bytes per table (indexes included) of the store at ``url``, and ``total``."""
        from sqlalchemy import create_engine, text

        engine = create_engine(url)
        try:
            with engine.connect() as conn:
                if self.engine == "sqlite":
                    rows = conn.execute(text(
                        "SELECT coalesce(m.tbl_name, d.name), sum(d.pgsize) FROM dbstat d "
                        "LEFT JOIN sqlite_schema m ON m.name = d.name GROUP BY 1")).all()
                    total = int(conn.execute(text("PRAGMA page_count")).scalar()) * int(
                        conn.execute(text("PRAGMA page_size")).scalar())
                else:
                    rows = conn.execute(text(
                        "SELECT relname, pg_total_relation_size(oid) FROM pg_class WHERE relkind = 'r' "
                        "AND relnamespace = 'public'::regnamespace")).all()
                    total = int(conn.execute(text("SELECT pg_database_size(current_database())")).scalar())
        finally:
            engine.dispose()
        out = {str(name): int(size) for name, size in rows}
        out["total"] = total
        return out

