"""The HTTP API's gate: the bearer token (401) and the request size (413), before any route.

``Authorization: <scheme> <token>``: the scheme is matched case-insensitively (RFC 7235 §2.1:
``bearer``, ``Bearer`` and ``BEARER`` are one scheme), the token exactly and in constant time;
the token is never logged or echoed.

Sizes: every route's body is bounded by ``max_request_bytes``; ``POST /v1/picks`` also by what
one pick can be (:func:`pick_body_limit`): the record plus one frame of the largest calibrated
configured camera, so a body larger than any frame the cell can produce is refused before it
is read.
"""

from __future__ import annotations

import hmac
import math
from collections.abc import Awaitable, Callable, Iterable, MutableMapping
from dataclasses import dataclass
from typing import Any

__all__ = [
    "PICK_RECORD_MAX_BYTES",
    "BodyLimit",
    "Guard",
    "bearer_token",
    "frame_max_bytes",
    "pick_body_limit",
]

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]
ASGIApp = Callable[[Scope, Receive, Send], Awaitable[None]]

# Starlette's default limit of a non-file multipart field (the pick's JSON ``record``).
PICK_RECORD_MAX_BYTES = 1024 * 1024
# Worst case of a frame the pick log accepts: 3 channels of 16 bits, in PNG (incompressible data
# costs PNG 0.2-0.4 % over raw, JPEG at quality 100 at most 1.6x an 8-bit channel).
_FRAME_BYTES_PER_PX = 6
_FRAME_OVERHEAD = 1.01
_SLACK_BYTES = 64 * 1024  # PNG chunks, multipart boundaries and part headers


@dataclass(frozen=True)
class BodyLimit:
    """At most ``max_bytes`` of body; ``why`` says where the number comes from (in the 413)."""

    max_bytes: int
    why: str


def frame_max_bytes(width_px: int, height_px: int) -> int:
    """The largest encoded frame (PNG/JPEG) of a ``width_px`` x ``height_px`` camera, bytes."""
    raw = width_px * height_px * _FRAME_BYTES_PER_PX
    return math.ceil(raw * _FRAME_OVERHEAD) + _SLACK_BYTES


def pick_body_limit(image_sizes_wh: Iterable[tuple[int, int]], max_request_bytes: int) -> BodyLimit:
    """The body limit of ``POST /v1/picks`` for cameras calibrated at ``image_sizes_wh`` (px).

    Without any calibrated camera no frame can be logged; the route then answers 503 itself,
    so the limit stays ``max_request_bytes``.
    """
    sizes = list(image_sizes_wh)
    general = BodyLimit(max_request_bytes, "[daemon] max_request_bytes")
    if not sizes:
        return general
    w, h = max(sizes, key=lambda s: s[0] * s[1])
    pick = PICK_RECORD_MAX_BYTES + frame_max_bytes(w, h) + _SLACK_BYTES
    if pick >= max_request_bytes:
        return general
    return BodyLimit(pick, f"a pick record and one frame of the largest camera, {w}x{h} px")


def bearer_token(authorization: bytes) -> bytes | None:
    """The credentials of an ``Authorization: Bearer <token>`` value (scheme in any case), or
    None when the scheme is not ``bearer`` or the token is empty."""
    scheme, _, credentials = authorization.partition(b" ")
    if scheme.lower() != b"bearer":
        return None
    token = credentials.lstrip(b" ")  # RFC 7235: one or more spaces after the scheme
    return token or None


async def _reply(send: Send, status: int, detail: str, headers: list[tuple[bytes, bytes]]) -> None:
    body = ('{"detail":"' + detail + '"}').encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                *headers,
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


# A refused request's body is not read: the connection cannot carry another request after it.
_CLOSE = [(b"connection", b"close")]


class Guard:
    """ASGI middleware: bearer token (401) and request size limit (413).

    ``limit(path)`` is the body limit of a request to ``path``.
    """

    def __init__(self, app: ASGIApp, token: str | None, limit: Callable[[str], BodyLimit]) -> None:
        self.app = app
        self.token = None if token is None else token.encode()
        self.limit = limit

    def _authorized(self, headers: dict[bytes, bytes]) -> bool:
        if self.token is None:
            return True
        given = bearer_token(headers.get(b"authorization", b""))
        # compare_digest runs in time independent of where the bytes differ.
        return given is not None and hmac.compare_digest(given, self.token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        if not self._authorized(headers):
            await _reply(
                send,
                401,
                "missing or wrong bearer token",
                [(b"www-authenticate", b"Bearer"), *_CLOSE],
            )
            return
        limit = self.limit(str(scope.get("path", "")))
        too_big = f"request body over {limit.max_bytes} bytes ({limit.why})"
        length = headers.get(b"content-length")
        if length is not None and (not length.isdigit() or int(length) > limit.max_bytes):
            await _reply(send, 413, too_big, _CLOSE)
            return
        seen = 0
        refused = False

        async def counted() -> Message:
            # A body without Content-Length (chunked) is counted as it streams; past the limit
            # the 413 goes out at once and the app sees the client gone.
            nonlocal seen, refused
            if refused:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit.max_bytes:
                    refused = True
                    await _reply(send, 413, too_big, _CLOSE)
                    return {"type": "http.disconnect"}
            return message

        async def guarded_send(message: Message) -> None:
            if not refused:
                await send(message)

        await self.app(scope, counted, guarded_send)
