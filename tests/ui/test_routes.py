"""Routes the page does not use are closed to a logged-in user: no uploads, capped request bodies.

The real server on a free port, requests over HTTP with a resident's session cookie; Gradio's
temp folder is a private one so what it holds can be listed.
"""

from __future__ import annotations

import os
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from labeltool.store import Store
from tests.curate.builders import PASSWORD
from tests.db import copy_db

TWO_MB = 2 * 1024 * 1024


@pytest.fixture(scope="module")
def served(ui_db: Path, tmp_path_factory: pytest.TempPathFactory):
    """(server, store, resident's cookie, Gradio's temp folder)."""
    from labeltool.curate.login import login
    from labeltool.ui.server import ServerThread

    temp = tmp_path_factory.mktemp("gradio-temp")
    old = os.environ.get("GRADIO_TEMP_DIR")
    os.environ["GRADIO_TEMP_DIR"] = str(temp)
    store = Store.open(f"sqlite:///{copy_db(ui_db, tmp_path_factory.mktemp('routes') / 'live.db')}")
    token, _ = login(store, "rita", PASSWORD)
    try:
        with ServerThread(store) as srv:
            yield srv, store, f"labeltool_session={token}", temp
    finally:
        store.close()
        if old is None:
            os.environ.pop("GRADIO_TEMP_DIR", None)
        else:
            os.environ["GRADIO_TEMP_DIR"] = old


def _call(url: str, cookie: str, *, data=None, headers: dict | None = None, method: str = "POST") -> tuple[int, bytes]:
    req = urllib.request.Request(url, data=data, method=method, headers={"Cookie": cookie, **(headers or {})})
    try:
        with urllib.request.urlopen(req, timeout=30) as resp:
            return resp.status, resp.read()
    except urllib.error.HTTPError as err:
        return err.code, err.read()


def _stored_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()]


def test_a_logged_in_resident_cannot_upload_a_file(served):
    srv, _, cookie, temp = served
    assert _call(f"{srv.url}/config", cookie, method="GET")[0] == 200  # the session is good
    payload = np.random.default_rng(0).integers(0, 256, TWO_MB, dtype=np.uint8).tobytes()
    boundary = "lt-boundary-0123456789"
    body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"files\"; filename=\"x.bin\"\r\n"
            f"Content-Type: application/octet-stream\r\n\r\n").encode() + payload + f"\r\n--{boundary}--\r\n".encode()
    for path in ("/gradio_api/upload", "/gradio_api/upload/", "/upload", "/gradio_api/upload?upload_id=x"):
        status, answer = _call(f"{srv.url}{path}", cookie, data=body,
                               headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})
        assert status == 403 and b"uploads are refused" in answer, (path, status, answer[:200])
    small = f"--{boundary}\r\nContent-Disposition: form-data; name=\"files\"; filename=\"y.txt\"\r\n\r\nhi\r\n" \
            f"--{boundary}--\r\n"
    assert _call(f"{srv.url}/gradio_api/upload", cookie, data=small.encode(),
                 headers={"Content-Type": f"multipart/form-data; boundary={boundary}"})[0] == 403
    stored = _stored_files(temp)
    assert not any(p.stat().st_size >= 1024 * 1024 for p in stored), stored
    assert not any(p.name in ("x.bin", "y.txt") for p in stored), stored


def test_request_bodies_over_the_cap_are_refused_with_or_without_a_length(served):
    from labeltool.ui.limits import MAX_BODY_BYTES

    srv, _, cookie, _ = served
    big = b'{"data": ["' + b"a" * (MAX_BODY_BYTES + 10) + b'"], "fn_index": 0, "session_hash": "x"}'
    status, answer = _call(f"{srv.url}/gradio_api/queue/join", cookie, data=big,
                           headers={"Content-Type": "application/json"})
    assert status == 413 and b"larger than" in answer

    def chunks():
        for _ in range(3):
            yield b"b" * (MAX_BODY_BYTES // 2)

    status, answer = _call(f"{srv.url}/gradio_api/queue/join", cookie, data=chunks(),
                           headers={"Content-Type": "application/json", "Transfer-Encoding": "chunked"})
    assert status == 413 and b"larger than" in answer
    # a body under the cap still reaches Gradio (which answers for itself)
    status, _ = _call(f"{srv.url}/gradio_api/queue/join", cookie, data=b'{"data": []}',
                      headers={"Content-Type": "application/json"})
    assert status not in (403, 413)


def test_a_chunked_body_under_the_cap_is_handed_on_whole():
    """The held chunks are replayed in order to the app behind the limit."""
    import asyncio

    from labeltool.ui.limits import RequestLimits

    seen: list[bytes] = []

    async def app(scope, receive, send):
        while True:
            msg = await receive()
            seen.append(msg.get("body", b""))
            if not msg.get("more_body"):
                break
        await send({"type": "http.response.start", "status": 200, "headers": []})
        await send({"type": "http.response.body", "body": b"ok"})

    incoming = iter([{"type": "http.request", "body": b"ab", "more_body": True},
                     {"type": "http.request", "body": b"cd", "more_body": False}])
    sent: list[dict] = []

    async def receive():
        return next(incoming)

    async def send(msg):
        sent.append(msg)

    scope = {"type": "http", "path": "/gradio_api/queue/join", "headers": [(b"transfer-encoding", b"chunked")]}
    asyncio.run(RequestLimits(app, max_body_bytes=10)(scope, receive, send))
    assert b"".join(seen) == b"abcd" and sent[0]["status"] == 200
    sent.clear()
    incoming = iter([{"type": "http.request", "body": b"abcdef", "more_body": True},
                     {"type": "http.request", "body": b"ghijkl", "more_body": False}])
    seen.clear()
    asyncio.run(RequestLimits(app, max_body_bytes=10)(scope, receive, send))
    assert sent[0]["status"] == 413 and seen == []
