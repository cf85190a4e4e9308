"""A private PostgreSQL server for the scale bench, its cluster kept in the bench cache.

Debian's PostgreSQL binaries (``make sysdeps`` installs them), on a free loopback port, run as
the ``postgres`` system user when the bench runs as root. The cluster lives in
``<bench cache>/pg`` so built stores survive between runs; the server runs only while the
bench does. Settings: PostgreSQL's defaults but ``synchronous_commit = off`` (commits do not
wait for the WAL flush; SQLite's WAL mode with ``synchronous = NORMAL``, labeltool's setting,
is the same trade), ``max_wal_size = 4GB`` (bulk loads without checkpoint storms).
"""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
from pathlib import Path


def _bin(name: str) -> str:
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    if not found:
        raise RuntimeError(f"PostgreSQL's {name} not found; install Debian's postgresql package (make sysdeps)")
    return found[-1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PgCluster:
    """``with PgCluster(folder) as pg:`` starts the server (creating the cluster once)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.data = self.folder / "data"
        self.port = 0
        self._as = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []

    def _run(self, cmd: list[str], timeout: float = 300) -> str:
        proc = subprocess.run([*self._as, *cmd], capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr or proc.stdout}")
        return proc.stdout

    def __enter__(self) -> PgCluster:
        self.folder.mkdir(parents=True, exist_ok=True)
        if self._as:
            shutil.chown(self.folder, "postgres", "postgres")
        if not (self.data / "PG_VERSION").is_file():
            shutil.rmtree(self.data, ignore_errors=True)
            self._run([_bin("initdb"), "-D", str(self.data), "-A", "trust", "-U", "postgres", "-E", "UTF8"])
        (self.data / "postmaster.pid").unlink(missing_ok=True)  # left by a killed bench
        self.port = _free_port()
        opts = (f"-h 127.0.0.1 -p {self.port} -k {self.folder} -c synchronous_commit=off "
                "-c max_wal_size=4GB -c max_connections=100")
        self._run([_bin("pg_ctl"), "-D", str(self.data), "-l", str(self.folder / "log"), "-w", "start", "-o", opts])
        return self

    def __exit__(self, *exc) -> None:
        self._run([_bin("pg_ctl"), "-D", str(self.data), "-m", "fast", "-w", "stop"])

    def url(self, db: str) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{db}"

    def _sql(self, statement: str) -> list[tuple]:
        import psycopg

        with psycopg.connect(f"host=127.0.0.1 port={self.port} user=postgres dbname=postgres", autocommit=True) as c:
            cur = c.execute(statement)
            return cur.fetchall() if cur.description else []

    def exists(self, db: str) -> bool:
        return bool(self._sql(f"SELECT 1 FROM pg_database WHERE datname = '{db}'"))

    def create(self, db: str, *, template: str | None = None) -> str:
        self.drop(db)
        self._sql(f'CREATE DATABASE "{db}"' + (f' TEMPLATE "{template}"' if template else ""))
        return self.url(db)

    def drop(self, db: str) -> None:
        self._sql(f'DROP DATABASE IF EXISTS "{db}" WITH (FORCE)')

    def rename(self, old: str, new: str) -> None:
        self.drop(new)
        self._sql(f'ALTER DATABASE "{old}" RENAME TO "{new}"')

    def size_bytes(self, db: str) -> int:
        return int(self._sql(f"SELECT pg_database_size('{db}')")[0][0])

    def databases(self, prefix: str) -> list[str]:
        return [r[0] for r in self._sql(f"SELECT datname FROM pg_database WHERE datname LIKE '{prefix}%'")]
