"""Reliability fixtures: the accepted synthetic store, and the curation store on PostgreSQL.

Helpers live in ``tests/reliability/faults.py`` (storage faults, database copies, integrity) and
``tests/reliability/snapshots.py``; the SQLite curation store (``ui_db`` / ``ui_store``) and
``browser`` come from ``tests/conftest.py``.
"""

from pathlib import Path

import pytest

from labeltool.store import Store
from tests.db import built_db
from tests.export.builders import label_store_from_gt
from tests.reliability.faults import clone_database


@pytest.fixture(scope="session")
def accepted_db(tmp_path_factory: pytest.TempPathFactory, ingested_db: Path, synth_dir: Path) -> Path:
    """The synthetic store with every frame labelled from ground truth and accepted."""
    return built_db(tmp_path_factory.mktemp("accepted") / "store.db", lambda s: label_store_from_gt(s, synth_dir),
                    source=ingested_db)


@pytest.fixture(scope="session")
def pg_ui_url(pg_server, synth_dir: Path) -> str:
    """A PostgreSQL database holding what ``ui_db`` holds: ingested synthetic videos plus the curation data."""
    from labeltool.ingest import ingest_path
    from tests.curate.builders import populate

    url = pg_server.new_database()
    store = Store.open(url)
    assert ingest_path(store, synth_dir).ok
    populate(store, synth_dir)
    store.close()  # no connection left: the database can serve as a template
    return url


@pytest.fixture
def pg_ui_store(pg_server, pg_ui_url: str):
    """A private copy of the populated PostgreSQL curation store."""
    store = Store.open(clone_database(pg_server, pg_ui_url))
    yield store
    store.close()
