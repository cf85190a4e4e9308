"""Log-in for the web UI: the session cookie, and the role check every callback makes.

The log-in core (passwords, rate limits, sessions) is :mod:`labeltool.curate.login`; this
module only carries its token in an HttpOnly, SameSite=Strict cookie and checks it on
Gradio requests. :func:`require_user` is the one check every UI callback makes: it resolves
the user from the request's cookie on the server (never from anything the page says) and
checks the role.
"""

from __future__ import annotations

from typing import Any

from labeltool.curate.login import session_user_for_token, user_for_token
from labeltool.curate.users import SessionUser
from labeltool.store import Store
from labeltool.store.models import ROLES

SESSION_COOKIE = "labeltool_session"
GATE_RECHECK_S = 5.0  # the request gate re-asks the store about a session after this long


def token_from_request(request: Any) -> str | None:
    """The session token of a FastAPI or Gradio request (``None`` when absent)."""
    if request is None:
        return None
    cookies = getattr(request, "cookies", None)
    if cookies is not None:
        try:
            value = cookies.get(SESSION_COOKIE) if hasattr(cookies, "get") else getattr(cookies, SESSION_COOKIE, None)
        except Exception:  # gradio's attribute-style dict wrapper
            value = None
        if value:
            return str(value)
    headers = getattr(request, "headers", None)
    raw = None
    if headers is not None:
        try:
            raw = headers.get("cookie") if hasattr(headers, "get") else getattr(headers, "cookie", None)
        except Exception:  # gradio's attribute-style dict wrapper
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
    _check_roles(roles)
    return _required(user_for_token(store, token_from_request(request)), roles)


def require_user_in(session: Any, request: Any, roles: tuple[str, ...] | None = None) -> SessionUser:
    """:func:`require_user` inside the caller's read transaction (the handler's one transaction)."""
    _check_roles(roles)
    return _required(session_user_for_token(session, token_from_request(request)), roles)


def _check_roles(roles: tuple[str, ...] | None) -> None:
    if roles is not None:
        unknown = [r for r in roles if r not in ROLES]
        if unknown:
            raise ValueError(f"unknown roles {unknown}; choose from {ROLES}")


def _required(user: SessionUser | None, roles: tuple[str, ...] | None) -> SessionUser:
    import gradio as gr

    if user is None:
        raise gr.Error("Your session has expired or you are logged out. Log in again at /login.", title="Not logged in")
    if roles is not None and user.role not in roles:
        raise gr.Error(
            f"This needs the {' or '.join(roles)} role; you are logged in as {user.name} ({user.role}). "
            f"Log in as a {' or '.join(roles)} to use it.",
            title="Not allowed",
        )
    return user
