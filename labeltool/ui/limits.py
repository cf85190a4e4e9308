"""Close what the page does not use: no uploads, and a cap on every request body.

The page takes no file: frames come from the store, strokes go out as run lengths in a JSON
event (:mod:`labeltool.ui.paint`). Gradio still mounts ``/gradio_api/upload`` (any logged-in
user could store any file of any size under its temp folder), so :class:`RequestLimits`
(ASGI middleware on the outer app, in front of everything) answers

- ``403`` to the upload routes (:data:`REFUSED_PATHS`, at any mount prefix), before a byte of
  the body is read, so nothing reaches Gradio's temp folder;
- ``413`` to any request whose body is larger than :data:`MAX_BODY_BYTES`: at once when its
  ``Content-Length`` says so, or, for a chunked body, as soon as the bytes read pass the cap
  (the body is held until it is complete, then handed on; the app never sees a partial one).

A refused body is read and dropped (up to :data:`DRAIN_BYTES`) before the answer, so the client,
still sending, gets the answer rather than a reset connection; nothing of it is kept.
"""

from __future__ import annotations

from typing import Any

MAX_BODY_BYTES = 1 << 20  # 1 MiB: a stroke's run lengths are a few kB, a whole noisy mask a few hundred
REFUSED_PATHS = ("/gradio_api/upload", "/upload")
DRAIN_BYTES = 16 << 20  # read and drop at most this much of a refused body, then close


def refused(path: str) -> bool:
    """Is ``path`` one of the upload routes (at any prefix, with or without a trailing slash)?"""
    path = "/" + path.strip("/")
    return any(path == p or path.endswith(p) for p in REFUSED_PATHS)


class RequestLimits:
    """Pure ASGI middleware: refuse the upload routes and bodies over ``max_body_bytes``."""

    def __init__(self, app: Any, max_body_bytes: int = MAX_BODY_BYTES) -> None:
        self.app = app
        self.max_body_bytes = int(max_body_bytes)

    async def __call__(self, scope: dict, receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        if refused(scope.get("path", "")):
            await _drain(receive)
            await _answer(send, 403, b'{"detail":"uploads are refused: this page takes no files"}')
            return
        headers = dict(scope.get("headers", []))
        length = headers.get(b"content-length")
        if length is not None:
            try:
                too_big = int(length) > self.max_body_bytes
            except ValueError:
                await _answer(send, 400, b'{"detail":"the Content-Length header is not a number"}')
                return
            if too_big:
                await _drain(receive)
                await _answer(send, 413, self._too_big())
                return
            await self.app(scope, receive, send)
            return
        if headers.get(b"transfer-encoding", b"").lower() != b"chunked":
            await self.app(scope, receive, send)
            return
        messages, size = [], 0
        while True:  # a chunked body: hold it until complete, refuse it once it passes the cap
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                break
            size += len(message.get("body", b""))
            if size > self.max_body_bytes:
                if message.get("more_body", False):
                    await _drain(receive, DRAIN_BYTES - size)
                await _answer(send, 413, self._too_big())
                return
            if not message.get("more_body", False):
                break
        pending = iter(messages)

        async def replay() -> dict:
            return next(pending, None) or await receive()

        await self.app(scope, replay, send)

    def _too_big(self) -> bytes:
        return (b'{"detail":"the request body is larger than %d bytes: this page sends strokes and clicks, '
                b'not files"}' % self.max_body_bytes)


async def _answer(send: Any, status: int, body: bytes) -> None:
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"cache-control", b"no-store"), (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


async def _drain(receive: Any, limit: int = DRAIN_BYTES) -> None:
    """Read and drop the rest of a request body (at most ``limit`` bytes)."""
    read = 0
    while read < limit:
        message = await receive()
        if message["type"] != "http.request":
            return
        read += len(message.get("body", b""))
        if not message.get("more_body", False):
            return
