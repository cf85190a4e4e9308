"""The log-in core: only token hashes stored, one message for wrong name or password, rate limits, expiry."""

from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import select, update

from labeltool.curate import login as auth
from labeltool.curate.login import MAX_FAILURES, AuthError, LoginRefused
from labeltool.store.models import AuthSession, LoginAttempt
from tests.curate.builders import PASSWORD


def test_login_stores_only_the_token_hash_and_resolves_the_user(ui_store):
    token, user = auth.login(ui_store, "rita", PASSWORD)
    assert user.name == "rita" and user.role == "resident"
    rows = ui_store.read(lambda s: list(s.scalars(select(AuthSession))))
    assert [r.token_sha256 for r in rows] == [auth.token_sha256(token)]
    assert all(token not in (r.token_sha256 or "") for r in rows)
    assert auth.user_for_token(ui_store, token) == user
    assert auth.user_for_token(ui_store, token + "x") is None
    attempts = ui_store.read(lambda s: [(a.user_name, a.ok) for a in s.scalars(select(LoginAttempt))])
    assert attempts == [("rita", True)]


def test_wrong_password_and_unknown_user_get_the_same_message(ui_store):
    for name in ("rita", "nobody"):
        with pytest.raises(AuthError, match="wrong user name or password"):
            auth.login(ui_store, name, "not-it-at-all")


def test_failures_are_rate_limited_per_user_name(ui_store):
    for _ in range(MAX_FAILURES):
        with pytest.raises(AuthError):
            auth.login(ui_store, "remy", "wrong-password")
    with pytest.raises(LoginRefused, match="too many failed log-ins for 'remy': wait 5 minutes"):
        auth.login(ui_store, "remy", PASSWORD)  # even the right password is refused for now
    token, _ = auth.login(ui_store, "rita", PASSWORD)  # other users are not affected
    assert token
    # once the window has passed, the right password works again
    ui_store.write(lambda s: s.execute(
        update(LoginAttempt).values(created_at=LoginAttempt.created_at - timedelta(minutes=6))))
    assert auth.login(ui_store, "remy", PASSWORD)[1].name == "remy"


def test_expired_and_revoked_sessions_resolve_to_nobody(ui_store):
    token, _ = auth.login(ui_store, "eve", PASSWORD, ttl=timedelta(seconds=-1))
    assert auth.user_for_token(ui_store, token) is None
    token, _ = auth.login(ui_store, "eve", PASSWORD)
    auth.logout(ui_store, token)
    assert auth.user_for_token(ui_store, token) is None
