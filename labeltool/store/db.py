"""Opening a store: database URL → engine, pragmas, migrations to head, transactions.

The store is a database URL. ``sqlite:///path.db`` is the embedded default (WAL journal,
foreign keys on, a busy timeout, and ``BEGIN IMMEDIATE`` for write transactions so two
writers queue instead of failing half-way); ``postgresql://user@host/db`` runs the same
code on a server. Nothing outside this package opens the database.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Collection, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from sqlalchemy import Engine, create_engine, event, inspect, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError, OperationalError
from sqlalchemy.orm import Session, sessionmaker

T = TypeVar("T")

DEFAULT_DB_URL = "sqlite:///labeltool.db"
SQLITE_BUSY_TIMEOUT_MS = 30_000
# PostgreSQL advisory-lock keys (one home, so two users of a lock can never disagree on it).
# SQLite needs none: its write transactions (BEGIN IMMEDIATE) already run one at a time.
MIGRATION_LOCK = 7860001  # processes opening a store at once migrate it one at a time
RUN_OPEN_LOCK = 7860002   # proposer workers opening the same run at once share one Run row


class StoreError(RuntimeError):
    """A problem with the store that the user can fix; the message names the fix."""


def id_chunks(ids: Collection[int], size: int = 500) -> Iterator[list[int]]:
    """``ids`` sorted, in lists of at most ``size``: the bound parameters one ``IN (...)`` may carry."""
    ordered = sorted(ids)
    for i in range(0, len(ordered), size):
        yield ordered[i:i + size]


def migrations_dir() -> Path:
    """The Alembic script directory (``migrations/`` at the top of the checkout)."""
    override = os.environ.get("LABELTOOL_MIGRATIONS")
    path = Path(override) if override else Path(__file__).resolve().parents[2] / "migrations"
    if not (path / "env.py").is_file():
        raise StoreError(
            f"Alembic migrations not found at {path}; install labeltool from its checkout "
            "(pip install -e .) or set LABELTOOL_MIGRATIONS to the migrations/ folder"
        )
    return path


def normalise_url(url: str) -> str:
    """Accept ``sqlite:///x.db``, ``postgresql://...`` or a bare file path."""
    if "://" not in url:
        url = f"sqlite:///{url}"
    try:
        parsed = make_url(url)
    except ArgumentError as exc:
        raise StoreError(f"not a database URL: {url!r} ({exc})") from None
    if parsed.get_backend_name() == "postgresql" and parsed.drivername == "postgresql":
        parsed = parsed.set(drivername="postgresql+psycopg")
    if parsed.get_backend_name() not in ("sqlite", "postgresql"):
        raise StoreError(
            f"unsupported database {parsed.get_backend_name()!r}; use sqlite:///path.db "
            "or postgresql://user@host/dbname"
        )
    return parsed.render_as_string(hide_password=False)


def _configure_sqlite(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_conn, _record) -> None:
        dbapi_conn.isolation_level = None  # we issue BEGIN ourselves
        cur = dbapi_conn.cursor()
        cur.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
        cur.execute("PRAGMA journal_mode = WAL")
        cur.execute("PRAGMA foreign_keys = ON")
        cur.execute("PRAGMA synchronous = NORMAL")
        cur.close()

    @event.listens_for(engine, "begin")
    def _on_begin(conn) -> None:
        conn.exec_driver_sql("BEGIN IMMEDIATE" if conn.info.get("write") else "BEGIN")


def create_store_engine(url: str) -> Engine:
    url = normalise_url(url)
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            parent = Path(parsed.database).expanduser().resolve().parent
            if not parent.is_dir():
                raise StoreError(
                    f"folder {parent} for the database does not exist; create it first"
                )
        engine = create_engine(url, connect_args={"timeout": SQLITE_BUSY_TIMEOUT_MS / 1000})
        _configure_sqlite(engine)
        return engine
    return create_engine(url, pool_pre_ping=True)


def alembic_config(url: str):  # alembic.config.Config
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(migrations_dir()))
    cfg.set_main_option("sqlalchemy.url", normalise_url(url).replace("%", "%%"))
    return cfg


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Run Alembic migrations on ``engine`` up to ``revision``."""
    from alembic import command

    cfg = alembic_config(engine.url.render_as_string(hide_password=False))
    with engine.connect() as conn:
        conn.info["write"] = True  # SQLite: BEGIN IMMEDIATE, so concurrent openers queue
        with conn.begin():
            if conn.dialect.name == "postgresql":
                conn.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": MIGRATION_LOCK})
            cfg.attributes["connection"] = conn
            command.upgrade(cfg, revision)


def advisory_lock(session: Session, key: int) -> None:
    """Hold PostgreSQL's transaction-scoped advisory lock ``key`` until the transaction ends
    (a no-op on SQLite, whose write transactions are serialised already)."""
    if session.get_bind().dialect.name == "postgresql":
        session.execute(text("SELECT pg_advisory_xact_lock(:key)"), {"key": key})


def current_revision(engine: Engine) -> str | None:
    if "alembic_version" not in inspect(engine).get_table_names():
        return None
    with engine.connect() as conn:
        return conn.execute(text("SELECT version_num FROM alembic_version")).scalar()


class Store:
    """A labeltool store: an engine plus read and write transaction helpers.

    ``Store.open(url)`` upgrades the database to the newest migration. Writes run in
    :meth:`write` (one transaction, ``BEGIN IMMEDIATE`` on SQLite); reads in :meth:`read`.
    """

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._sessions = sessionmaker(bind=engine, expire_on_commit=False)

    @classmethod
    def open(cls, url: str | None = None, *, migrate: bool = True) -> Store:
        url = url or os.environ.get("LABELTOOL_DB") or DEFAULT_DB_URL
        engine = create_store_engine(url)
        try:
            if migrate:
                upgrade(engine)
        except OperationalError as exc:
            engine.dispose()
            raise StoreError(f"cannot open the store at {url}: {exc.orig}") from None
        return cls(engine)

    @property
    def url(self) -> str:
        return self.engine.url.render_as_string(hide_password=True)

    @property
    def dialect(self) -> str:
        return self.engine.dialect.name

    @contextmanager
    def transaction(self) -> Iterator[Session]:
        """One write transaction: commits on success, rolls back everything on error."""
        with self.engine.connect() as conn:
            conn.info["write"] = True
            try:
                with conn.begin():
                    session = Session(bind=conn, expire_on_commit=False)
                    try:
                        yield session
                        session.flush()
                    finally:
                        session.close()
            finally:
                conn.info.pop("write", None)

    def write(self, fn: Callable[[Session], T]) -> T:
        """Run ``fn(session)`` inside :meth:`transaction` and return its result."""
        with self.transaction() as session:
            return fn(session)

    @contextmanager
    def session(self) -> Iterator[Session]:
        """A read session (nothing it does is committed)."""
        session = self._sessions()
        try:
            yield session
        finally:
            session.close()  # releases the connection (rolled back) and keeps loaded objects

    def read(self, fn: Callable[[Session], T]) -> T:
        with self.session() as session:
            return fn(session)

    def close(self) -> None:
        self.engine.dispose()
