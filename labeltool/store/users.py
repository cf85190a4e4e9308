"""Users, roles and password hashing (scrypt, a standard memory-hard KDF from hashlib), log-in
attempts and sessions (the rules around them, rate limits and expiry, are in
:mod:`labeltool.curate.login`)."""

from __future__ import annotations

import base64
import hashlib
import hmac
import secrets
import unicodedata
from datetime import datetime

from sqlalchemy import func, select, update
from sqlalchemy.orm import Session

from labeltool.store.db import StoreError
from labeltool.store.models import ROLES, AuthSession, LoginAttempt, User

_SCRYPT_N, _SCRYPT_R, _SCRYPT_P = 2**14, 8, 1
MIN_PASSWORD_LENGTH = 8
MAX_NAME_LENGTH = 64
_HIDDEN_CATEGORIES = frozenset({"Cc", "Cf", "Co", "Cs", "Cn", "Zl", "Zp"})  # controls, formatting, unassigned


class UnknownUser(StoreError):
    pass


def hash_password(password: str) -> str:
    """``scrypt$N$r$p$salt$hash`` with a random 16-byte salt (base64 fields)."""
    salt = secrets.token_bytes(16)
    digest = hashlib.scrypt(
        password.encode("utf-8"), salt=salt, n=_SCRYPT_N, r=_SCRYPT_R, p=_SCRYPT_P, dklen=32
    )
    b64 = lambda b: base64.b64encode(b).decode("ascii")  # noqa: E731
    return f"scrypt${_SCRYPT_N}${_SCRYPT_R}${_SCRYPT_P}${b64(salt)}${b64(digest)}"


def verify_password(password: str, encoded: str) -> bool:
    try:
        scheme, n, r, p, salt_b64, hash_b64 = encoded.split("$")
    except ValueError:
        return False
    if scheme != "scrypt":
        return False
    expected = base64.b64decode(hash_b64)
    digest = hashlib.scrypt(
        password.encode("utf-8"),
        salt=base64.b64decode(salt_b64),
        n=int(n),
        r=int(r),
        p=int(p),
        dklen=len(expected),
    )
    return hmac.compare_digest(digest, expected)


def validate_user_name(name: str) -> str:
    """The stripped name; refuses empty, over-long, spaced and invisible-character names."""
    name = (name or "").strip()
    if not name or len(name) > MAX_NAME_LENGTH:
        raise StoreError(
            f"user name must be 1 to {MAX_NAME_LENGTH} characters, got {len(name)}; pick a shorter name"
        )
    hidden = [c for c in name if c.isspace() or unicodedata.category(c) in _HIDDEN_CATEGORIES]
    if hidden:
        shown = ", ".join(sorted({ascii(c)[1:-1] for c in hidden}))
        raise StoreError(
            f"user name {ascii(name)} contains spaces, control or invisible characters ({shown}); "
            "use letters, digits, '.', '-' or '_'"
        )
    return name


def add_user(session: Session, name: str, role: str, password: str) -> User:
    name = validate_user_name(name)
    if role not in ROLES:
        raise StoreError(f"unknown role {role!r}; choose one of {', '.join(ROLES)}")
    if len(password) < MIN_PASSWORD_LENGTH:
        raise StoreError(
            f"password must have at least {MIN_PASSWORD_LENGTH} characters, got {len(password)}; choose a longer one"
        )
    if session.scalar(select(User).where(User.name == name)) is not None:
        raise StoreError(f"user {name!r} already exists; pick another name")
    user = User(name=name, role=role, password_hash=hash_password(password))
    session.add(user)
    session.flush()
    return user


def get_user(session: Session, name: str) -> User:
    user = session.scalar(select(User).where(User.name == name))
    if user is None or not user.active:
        raise UnknownUser(f"unknown user {name!r}; add it with: labeltool users add {name} --role ROLE")
    return user


def authenticate(session: Session, name: str, password: str) -> User | None:
    """The user when the password matches, else ``None`` (timing-safe compare)."""
    user = session.scalar(select(User).where(User.name == name, User.active.is_(True)))
    if user is None:
        hash_password(password)  # spend the same time as a real check
        return None
    return user if verify_password(password, user.password_hash) else None


def list_users(session: Session) -> list[User]:
    """Every user, by name."""
    return list(session.scalars(select(User).order_by(User.name)))


def user_name(session: Session, user_id: int | None) -> str | None:
    """The name of a user id (``None`` for no id or a deleted user); looked up once per session."""
    if user_id is None:
        return None
    names = session.info.setdefault("user_names", {})
    if user_id not in names:
        user = session.get(User, user_id)
        names[user_id] = user.name if user else None
    return names[user_id]


# -- log-in attempts and sessions (the policy around them is labeltool.curate.login) -------------
def last_successful_login(session: Session, name: str) -> datetime | None:
    return session.scalar(
        select(func.max(LoginAttempt.created_at)).where(LoginAttempt.user_name == name, LoginAttempt.ok.is_(True))
    )


def failed_logins_since(session: Session, name: str, since: datetime) -> tuple[int, datetime | None]:
    """``(count, time of the first)`` of failed log-ins for ``name`` after ``since``."""
    count, first = session.execute(
        select(func.count(), func.min(LoginAttempt.created_at)).where(
            LoginAttempt.user_name == name, LoginAttempt.ok.is_(False), LoginAttempt.created_at > since
        )
    ).one()
    return int(count or 0), first


def record_login(
    session: Session, name: str, user: User | None, *, token_sha256: str, now: datetime, expires_at: datetime
) -> None:
    """One log-in attempt, and the session it opens when ``user`` is the authenticated user."""
    session.add(LoginAttempt(user_name=name, ok=user is not None, created_at=now))
    if user is not None:
        session.add(AuthSession(token_sha256=token_sha256, user_id=user.id, created_at=now, expires_at=expires_at))


def session_user(session: Session, token_sha256: str, now: datetime) -> tuple[int, str, str] | None:
    """``(id, name, role)`` of the active user of an unexpired, unrevoked session, else ``None``."""
    row = session.execute(
        select(User.id, User.name, User.role)
        .join(AuthSession, AuthSession.user_id == User.id)
        .where(
            AuthSession.token_sha256 == token_sha256,
            AuthSession.revoked.is_(False),
            AuthSession.expires_at > now,
            User.active.is_(True),
        )
    ).first()
    return (int(row[0]), row[1], row[2]) if row else None


def revoke_session(session: Session, token_sha256: str) -> None:
    session.execute(update(AuthSession).where(AuthSession.token_sha256 == token_sha256).values(revoked=True))
