"""The web server: our own log-in pages in front of the Gradio app, and ``serve``.

Two locks on every door:

1. :class:`SessionGate` (ASGI middleware on the outer app) lets nothing but ``/login``
   through without a valid session cookie: browsers asking for a page are redirected to the
   log-in form, every other request (Gradio's API, queue, files, assets) gets ``401``.
2. Gradio is mounted with ``auth_dependency``, so Gradio itself also refuses every route and
   API call without a valid session, and each callback re-checks the user with
   :func:`labeltool.ui.auth.require_user`.

Behind them :class:`labeltool.ui.limits.RequestLimits` refuses the upload routes (the page takes
no files) and any request body over 1 MiB.

FastAPI is imported at module level because it reads the route functions' annotations.
No outbound network: analytics are off, no share link, no server-side rendering (no Node),
no web fonts or CDN assets on the page.
"""

from __future__ import annotations

import html
import os
from typing import Any
from urllib.parse import quote, urlsplit

from fastapi import Form, Request
from sqlalchemy.exc import DBAPIError

from labeltool.curate.login import SESSION_TTL, AuthError, login, logout, user_for_token
from labeltool.store import Store
from labeltool.store.faults import storage_fault
from labeltool.ui.auth import GATE_RECHECK_S, SESSION_COOKIE, token_from_request
from labeltool.ui.handlers import UiConfig
from labeltool.ui.limits import MAX_BODY_BYTES, RequestLimits

PUBLIC_PATHS = frozenset({"/login", "/logout", "/favicon.ico"})
FAVICON_SVG = (
    '<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 16 16">'
    '<path d="M8 1 15 8 8 15 1 8z" fill="#2563eb"/></svg>'
)
LOOPBACK = frozenset({"127.0.0.1", "localhost", "::1"})


def _safe_next(target: str | None) -> str:
    """Only same-site relative paths (no open redirect)."""
    if not target or not target.startswith("/") or target.startswith("//") or "\\" in target:
        return "/"
    parts = urlsplit(target)
    if parts.scheme or parts.netloc or parts.path in PUBLIC_PATHS:
        return "/"
    return target


class SessionGate:
    """Pure ASGI middleware: no valid session → redirect to ``/login`` (pages) or ``401``."""

    def __init__(self, app: Any, store: Store) -> None:
        self.app = app
        self.store = store

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket") or scope.get("path", "") in PUBLIC_PATHS:
            await self.app(scope, receive, send)
            return
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", [])}
        token = token_from_request(_HeaderView(headers))
        user = user_for_token(self.store, token, max_age_s=GATE_RECHECK_S) if token else None
        if user is not None:
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 4401})
            return
        await self._refuse(scope, headers, send)

    async def _refuse(self, scope: dict, headers: dict[str, str], send: Any) -> None:
        path = scope.get("path", "/")
        wants_page = scope.get("method") in ("GET", "HEAD") and "text/html" in headers.get("accept", "")
        if wants_page:
            qs = scope.get("query_string", b"").decode("latin-1")
            target = quote(path + (f"?{qs}" if qs else ""), safe="/?=&")
            await _send(send, 303, b"", [(b"location", f"/login?next={target}".encode("latin-1"))])
            return
        body = b'{"detail":"not logged in: your session is missing or has expired; log in again at /login"}'
        await _send(send, 401, body, [(b"content-type", b"application/json")])


class _HeaderView:
    def __init__(self, headers: dict[str, str]) -> None:
        self.headers = headers
        self.cookies = None


async def _send(send: Any, status: int, body: bytes, headers: list[tuple[bytes, bytes]]) -> None:
    headers = headers + [(b"content-length", str(len(body)).encode()), (b"cache-control", b"no-store")]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


def login_page(*, error: str = "", next_path: str = "/", user_name: str = "") -> str:
    from labeltool.ui.app import static_text

    page = static_text("login.html")
    err = f'<div class="err" role="alert" id="login-error">{html.escape(error)}</div>' if error else ""
    return (
        page.replace("{{error}}", err)
        .replace("{{next}}", html.escape(_safe_next(next_path), quote=True))
        .replace("{{user}}", html.escape(user_name, quote=True))
    )


def create_app(store: Store, config: UiConfig | None = None) -> Any:
    """The FastAPI app: ``/login``, ``/logout`` and the Gradio UI at ``/``, all behind the gate."""
    os.environ["GRADIO_ANALYTICS_ENABLED"] = "False"
    import gradio as gr
    from fastapi import FastAPI
    from fastapi.responses import HTMLResponse, RedirectResponse, Response

    from labeltool.ui.app import build_blocks, page_assets

    app = FastAPI(docs_url=None, redoc_url=None, openapi_url=None)

    @app.get("/login", response_class=HTMLResponse)
    def login_form(request: Request, next: str = "/") -> HTMLResponse:  # the query name
        if user_for_token(store, token_from_request(request)) is not None:
            return RedirectResponse(_safe_next(next), status_code=303)
        return HTMLResponse(login_page(next_path=next), headers={"cache-control": "no-store"})

    @app.post("/login")
    def login_submit(
        request: Request, username: str = Form(""), password: str = Form(""), next: str = Form("/"),
    ) -> Any:
        try:
            token, _user = login(store, username, password)
        except AuthError as exc:
            page = login_page(error=str(exc), next_path=next, user_name=username)
            return HTMLResponse(page, status_code=401 if "wrong" in str(exc) else 429, headers={"cache-control": "no-store"})
        except DBAPIError as exc:  # a log-in writes (attempt, session): a full disk or read-only store refuses it
            fault = storage_fault(exc)
            if fault is None:
                raise
            page = login_page(error=f"Cannot log in now: {fault.message('log in again')}.", next_path=next,
                              user_name=username)
            return HTMLResponse(page, status_code=503, headers={"cache-control": "no-store"})
        response = RedirectResponse(_safe_next(next), status_code=303)
        response.set_cookie(
            SESSION_COOKIE, token, max_age=int(SESSION_TTL.total_seconds()), httponly=True, samesite="strict",
            secure=request.url.scheme == "https", path="/",
        )
        return response

    @app.api_route("/logout", methods=["GET", "POST"])
    def logout_route(request: Request) -> Any:
        logout(store, token_from_request(request))
        response = RedirectResponse("/login", status_code=303)
        response.delete_cookie(SESSION_COOKIE, path="/", httponly=True, samesite="strict")
        return response

    @app.get("/favicon.ico")
    def favicon() -> Response:
        return Response(FAVICON_SVG, media_type="image/svg+xml", headers={"cache-control": "max-age=86400"})

    def auth_dependency(request: Request) -> str | None:
        user = user_for_token(store, token_from_request(request), max_age_s=GATE_RECHECK_S)
        return user.name if user else None

    blocks = build_blocks(store, config)
    assets = page_assets()
    gr.mount_gradio_app(
        app, blocks, path="/", auth_dependency=auth_dependency, footer_links=[], ssr_mode=False,
        run_history=False, mcp_server=False, pwa=False, enable_monitoring=False, show_error=True,
        max_file_size=MAX_BODY_BYTES, **assets,
    )
    app.add_middleware(RequestLimits)  # inside the gate: no uploads, bodies capped (ui/limits.py)
    app.add_middleware(SessionGate, store=store)
    return app


def serve(store: Store, *, host: str = "127.0.0.1", port: int = 7860, config: UiConfig | None = None,
          log_level: str = "warning") -> None:
    """Run the UI with uvicorn until interrupted."""
    import uvicorn

    app = create_app(store, config)
    uvicorn.run(app, host=host, port=port, log_level=log_level, access_log=False)


def is_loopback(host: str) -> bool:
    return host in LOOPBACK or host.startswith("127.")


class ServerThread:
    """The UI served by uvicorn in a background thread (tests and benchmarks).

    ``with ServerThread(store) as srv: ... srv.url ...`` starts it on a free loopback port and
    stops it on exit.
    """

    def __init__(self, store: Store, config: UiConfig | None = None, *, host: str = "127.0.0.1", port: int = 0) -> None:
        import socket
        import threading

        import uvicorn

        if port == 0:
            with socket.socket() as sock:
                sock.bind((host, 0))
                port = sock.getsockname()[1]
        self.host, self.port = host, port
        self.app = create_app(store, config)
        self.server = uvicorn.Server(uvicorn.Config(self.app, host=host, port=port, log_level="warning", access_log=False))
        self.thread = threading.Thread(target=self.server.run, name="labeltool-ui", daemon=True)

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}"

    def start(self, timeout_s: float = 30.0) -> ServerThread:
        import time

        self.thread.start()
        deadline = time.monotonic() + timeout_s
        while not self.server.started:
            if not self.thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"the UI server did not start on {self.url} within {timeout_s:.0f} s")
            time.sleep(0.05)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=10)

    def __enter__(self) -> ServerThread:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
