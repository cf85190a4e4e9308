"""Log-in, sessions and roles for the correction UI.

- A log-in checks the password against the store (scrypt, :mod:`labeltool.store.users`),
  records a :class:`~labeltool.store.models.LoginAttempt`, and refuses further tries after
  :data:`MAX_FAILURES` failures for that user name within :data:`FAILURE_WINDOW`.
- A session is a random token in an HttpOnly, SameSite=Strict cookie; the store keeps only
  its SHA-256 (:class:`~labeltool.store.models.AuthSession`) with an expiry. Log-out revokes it.
- :func:`require_user` is the one check every UI callback makes: it resolves the user from
  the request's cookie on the server (never from anything the page says) and checks the role.
"""

from __future__ import annotations

import hashlib
import secrets
import threading
import time
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import func, select, update

from labeltool.store import Store, StoreError
from labeltool.store.models import ROLES, AuthSession, LoginAttempt, User, utcnow

SESSION_COOKIE = "labeltool_session"
SESSION_TTL = timedelta(hours=12)
GATE_RECHECK_S = 5.0  # the request gate re-asks the store about a session after this long
MAX_FAILURES = 5
FAILURE_WINDOW = timedelta(minutes=5)


class AuthError(StoreError):
    """A log-in or session problem; the message tells the person what to do."""


class LoginRefused(AuthError):
    """Too many failed log-ins for a user name: wait, then try again."""


@dataclass(frozen=True)
class SessionUser:
    """The logged-in person, as resolved on the server."""

    id: int
    name: str
    role: str

    @property
    def sees_all_videos(self) -> bool:
        return self.role in ("engineer", "lead")


def token_sha256(token: str) -> str:
    return hashlib.sha256(token.encode("utf-8")).hexdigest()


def _recent_failures(session: Any, name: str, now: datetime) -> tuple[int, datetime | None]:
    since = now - FAILURE_WINDOW
    last_ok = session.scalar(
        select(func.max(LoginAttempt.created_at)).where(LoginAttempt.user_name == name, LoginAttempt.ok.is_(True))
    )
    if last_ok is not None and last_ok > since:
        since = last_ok  # a success resets the count
    rows = session.execute(
        select(func.count(), func.min(LoginAttempt.created_at)).where(
            LoginAttempt.user_name == name, LoginAttempt.ok.is_(False), LoginAttempt.created_at > since
        )
    ).one()
    return int(rows[0] or 0), rows[1]


def login(store: Store, name: str, password: str, *, ttl: timedelta = SESSION_TTL) -> tuple[str, SessionUser]:
    """Check a password and open a session; returns ``(token, user)``.

    Raises :class:`LoginRefused` when the user name is rate limited and :class:`AuthError`
    for a wrong name or password (the same message for both).
    """
    from labeltool.store.users import authenticate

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
    user = store.read(lambda s: authenticate(s, name, password))  # scrypt, outside any write lock
    token = secrets.token_urlsafe(32)

    def _record(session: Any) -> SessionUser | None:
        session.add(LoginAttempt(user_name=name, ok=user is not None, created_at=utcnow()))
        if user is None:
            return None
        session.add(
            AuthSession(token_sha256=token_sha256(token), user_id=user.id, created_at=now, expires_at=now + ttl)
        )
        return SessionUser(id=user.id, name=user.name, role=user.role)

    who = store.write(_record)
    if who is None:
        left = MAX_FAILURES - failures - 1
        hint = f" ({left} tr{'y' if left == 1 else 'ies'} left before a {int(FAILURE_WINDOW.total_seconds() // 60)}-minute pause)" if left < 3 else ""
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

    def _lookup(session: Any) -> SessionUser | None:
        row = session.execute(
            select(User.id, User.name, User.role)
            .join(AuthSession, AuthSession.user_id == User.id)
            .where(
                AuthSession.token_sha256 == digest,
                AuthSession.revoked.is_(False),
                AuthSession.expires_at > utcnow(),
                User.active.is_(True),
            )
        ).first()
        return SessionUser(id=row[0], name=row[1], role=row[2]) if row else None

    user = store.read(_lookup)
    if user is not None:
        _RECENT.put(store, digest, user)
    return user


def logout(store: Store, token: str | None) -> None:
    """Revoke the session of ``token`` (a no-op for unknown tokens)."""
    if not token:
        return
    digest = token_sha256(token)
    _RECENT.drop(digest)
    store.write(lambda s: s.execute(update(AuthSession).where(AuthSession.token_sha256 == digest).values(revoked=True)))


def token_from_request(request: Any) -> str | None:
    """The session token of a FastAPI or Gradio request (``None`` when absent)."""
    if request is None:
        return None
    cookies = getattr(request, "cookies", None)
    if cookies is not None:
        try:
            value = cookies.get(SESSION_COOKIE) if hasattr(cookies, "get") else getattr(cookies, SESSION_COOKIE, None)
        except Exception:  # noqa: BLE001 - gradio's attribute-style dict wrapper
            value = None
        if value:
            return str(value)
    headers = getattr(request, "headers", None)
    raw = None
    if headers is not None:
        try:
            raw = headers.get("cookie") if hasattr(headers, "get") else getattr(headers, "cookie", None)
        except Exception:  # noqa: BLE001
            raw = None
    if raw:
        for part in str(raw).split(";"):
            key, _, value = part.strip().partition("=")
            if key == SESSION_COOKIE and value:
                return value
    return None


def require_user(request: Any, store: Store, roles: tuple[str, ...] | None = None) -> SessionUser:
    """The logged-in user of a Gradio request, checked on the server.

    Raises ``gr.Error`` with a clear message when there is no valid session or the user's
    role is not in ``roles``.
    """
    import gradio as gr

    if roles is not None:
        unknown = [r for r in roles if r not in ROLES]
        if unknown:
            raise ValueError(f"unknown roles {unknown}; choose from {ROLES}")
    user = user_for_token(store, token_from_request(request))
    if user is None:
        raise gr.Error("Your session has expired or you are logged out. Log in again at /login.", title="Not logged in")
    if roles is not None and user.role not in roles:
        raise gr.Error(
            f"This needs the {' or '.join(roles)} role; you are logged in as {user.name} ({user.role}). "
            f"Log in as a {' or '.join(roles)} to use it.",
            title="Not allowed",
        )
    return user
