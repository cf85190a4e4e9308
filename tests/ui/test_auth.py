"""The web side of log-in: the role check on Gradio requests, the cookie, the log-in form."""

from __future__ import annotations

import pytest

from labeltool.curate import login as auth
from labeltool.ui.auth import SESSION_COOKIE, require_user
from tests.curate.builders import PASSWORD
from tests.ui.requests import gradio_request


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
