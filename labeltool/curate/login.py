"""The log-in core: passwords, rate limits and sessions, without a web framework.

- :func:`login` checks a password against the store (scrypt, :mod:`labeltool.store.users`),
  records a :class:`~labeltool.store.models.LoginAttempt`, and refuses further tries after
  :data:`MAX_FAILURES` failures for that user name within :data:`FAILURE_WINDOW` (a success
  resets the count; a wrong name and a wrong password get the same message).
- A session is a random token; the store keeps only its SHA-256
  (:class:`~labeltool.store.models.AuthSession`) with an expiry (:data:`SESSION_TTL`).
  :func:`user_for_token` resolves it, :func:`logout` revokes it.

The web front end (:mod:`labeltool.ui.auth`) carries the token in a cookie; another front
end (a CLI, a REST client) would call the same functions.
"""

from __future__ import annotations

import hashlib
import secrets
import threading
import time
from datetime import datetime, timedelta
from typing import Any

from labeltool.curate.users import SessionUser
from labeltool.store import Store, StoreError, users as user_rows
from labeltool.store.models import utcnow

SESSION_TTL = timedelta(hours=12)
MAX_FAILURES = 5
FAILURE_WINDOW = timedelta(minutes=5)


class AuthError(StoreError):
    """A log-in or session problem; the message tells the person what to do."""


class LoginRefused(AuthError):
    """Too many failed log-ins for a user name: wait, then try again."""


def token_sha256(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def _recent_failures(session: Any, name: str, now: datetime) -> tuple[int, datetime | None]:
    """Failed log-ins for ``name`` in the window, counted from the last success if later."""
    since = now - FAILURE_WINDOW
    last_ok = user_rows.last_successful_login(session, name)
    if last_ok is not None and last_ok > since:
        since = last_ok  # a success resets the count
    return user_rows.failed_logins_since(session, name, since)


def login(store: Store, name: str, password: str, *, ttl: timedelta = SESSION_TTL) -> tuple[str, SessionUser]:
    """Check a password and open a session; returns ``(token, user)``.

    Raises :class:`LoginRefused` when the user name is rate limited and :class:`AuthError`
    for a wrong name or password (the same message for both).
    """
    name = (name or "").strip()[:64]
    if not name or not password:
        raise AuthError("enter your user name and password")
    now = utcnow()
    failures, first = store.read(lambda s: _recent_failures(s, name, now))
    if failures >= MAX_FAILURES:
        wait_s = (first + FAILURE_WINDOW - now).total_seconds() if first else FAILURE_WINDOW.total_seconds()
        minutes = max(1, int(wait_s // 60) + (1 if wait_s % 60 else 0))
        raise LoginRefused(
            f"too many failed log-ins for {name!r}: wait {minutes} minute{'s' if minutes != 1 else ''} "
            "and try again, or ask a lead to reset your password"
        )
    user = store.read(lambda s: user_rows.authenticate(s, name, password))  # scrypt, outside any write lock
    token = secrets.token_urlsafe(32)

    def _record(session: Any) -> SessionUser | None:
        user_rows.record_login(session, name, user, token_sha256=token_sha256(token), now=utcnow(),
                               expires_at=now + ttl)
        return SessionUser(id=user.id, name=user.name, role=user.role) if user is not None else None

    who = store.write(_record)
    if who is None:
        left = MAX_FAILURES - failures - 1
        pause_min = int(FAILURE_WINDOW.total_seconds() // 60)
        hint = f" ({left} tr{'y' if left == 1 else 'ies'} left before a {pause_min}-minute pause)" if left < 3 else ""
        raise AuthError(f"wrong user name or password{hint}; check both and try again, or ask a lead to reset your password")
    return token, who


class _RecentSessions:
    """Sessions checked in the last few seconds, so page assets don't each hit the store."""

    def __init__(self) -> None:
        self._items: dict[tuple[int, str], tuple[SessionUser, float]] = {}
        self._lock = threading.Lock()

    def get(self, store: Store, digest: str, max_age_s: float) -> SessionUser | None:
        with self._lock:
            hit = self._items.get((id(store), digest))
        if hit is not None and time.monotonic() - hit[1] <= max_age_s:
            return hit[0]
        return None

    def put(self, store: Store, digest: str, user: SessionUser) -> None:
        with self._lock:
            if len(self._items) > 4096:
                self._items.clear()
            self._items[(id(store), digest)] = (user, time.monotonic())

    def drop(self, digest: str) -> None:
        with self._lock:
            for key in [k for k in self._items if k[1] == digest]:
                del self._items[key]


_RECENT = _RecentSessions()


def user_for_token(store: Store, token: str | None, *, max_age_s: float = 0.0) -> SessionUser | None:
    """The user of a valid (known, unexpired, unrevoked) session token, else ``None``.

    ``max_age_s > 0`` accepts a positive answer given that recently (the gate in front of
    page assets uses a few seconds; log-out here drops it at once); callbacks that change
    data always ask the store.
    """
    if not token or len(token) > 256:
        return None
    digest = token_sha256(token)
    if max_age_s > 0:
        hit = _RECENT.get(store, digest, max_age_s)
        if hit is not None:
            return hit

    user = store.read(lambda session: session_user_for_token(session, token))
    if user is not None:
        _RECENT.put(store, digest, user)
    return user


def session_user_for_token(session: Any, token: str | None) -> SessionUser | None:
    """:func:`user_for_token` inside the caller's transaction (always asks the store), so a
    handler checks the session and reads what it shows in one transaction."""
    if not token or len(token) > 256:
        return None
    row = user_rows.session_user(session, token_sha256(token), utcnow())
    return SessionUser(*row) if row else None


def logout(store: Store, token: str | None) -> None:
    """Revoke the session of ``token`` (a no-op for unknown tokens)."""
    if not token:
        return
    digest = token_sha256(token)
    _RECENT.drop(digest)
    store.write(lambda s: user_rows.revoke_session(s, digest))
