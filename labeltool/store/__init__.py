"""The store: the only package that opens the database."""

from labeltool.store.db import DEFAULT_DB_URL, Store, StoreError

__all__ = ["DEFAULT_DB_URL", "Store", "StoreError"]
