"""Log-in, sessions, rate limiting, cookies and role checks (real store, real FastAPI app)."""

from __future__ import annotations

from datetime import timedelta

import pytest
from sqlalchemy import select, update

from labeltool.store.models import AuthSession, LoginAttempt
from labeltool.curate import login as auth
from labeltool.curate.login import MAX_FAILURES, AuthError, LoginRefused
from labeltool.ui.auth import SESSION_COOKIE, require_user

from tests.ui.conftest import PASSWORD


def gradio_request(token: str | None):
    """A real ``gr.Request`` around a Starlette request carrying the session cookie."""
    import gradio as gr
    from starlette.requests import Request

    headers = [(b"cookie", f"{SESSION_COOKIE}={token}".encode())] if token else []
    return gr.Request(request=Request({"type": "http", "method": "POST", "path": "/", "headers": headers}))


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


def test_require_user_checks_session_and_role_on_the_server(ui_store):
    import gradio as gr

    token, _ = auth.login(ui_store, "rita", PASSWORD)
    assert require_user(gradio_request(token), ui_store).name == "rita"
    with pytest.raises(gr.Error, match="Log in again at /login"):
        require_user(gradio_request(None), ui_store)
    with pytest.raises(gr.Error, match="needs the lead role; you are logged in as rita"):
        require_user(gradio_request(token), ui_store, roles=("lead",))
    lead_token, _ = auth.login(ui_store, "leo", PASSWORD)
    assert require_user(gradio_request(lead_token), ui_store, roles=("lead",)).role == "lead"


def test_login_form_sets_a_strict_httponly_cookie_and_refuses_open_redirects(ui_store):
    from starlette.testclient import TestClient

    from labeltool.ui.server import create_app

    client = TestClient(create_app(ui_store), follow_redirects=False)
    page = client.get("/login")
    assert page.status_code == 200 and 'name="password"' in page.text
    resp = client.post("/login", data={"username": "rita", "password": PASSWORD, "next": "//evil.example/x"})
    assert resp.status_code == 303 and resp.headers["location"] == "/"
    cookie = resp.headers["set-cookie"]
    assert cookie.startswith(f"{SESSION_COOKIE}=") and "HttpOnly" in cookie and "SameSite=strict" in cookie
    assert client.get("/config").status_code == 200  # the cookie opens the app
    bad = client.post("/login", data={"username": "rita", "password": "nope", "next": "/"})
    assert bad.status_code == 401 and "wrong user name or password" in bad.text
    out = client.get("/logout")
    assert out.status_code == 303 and out.headers["location"] == "/login"
    assert client.get("/config").status_code == 401
