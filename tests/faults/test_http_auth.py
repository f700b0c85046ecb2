"""The API's bearer token against Authorization headers as clients really send them.

The red team found lowercase ``bearer`` refused, against RFC 7235 §2.1 (the auth scheme is
case-insensitive). The gate is the daemon's own :class:`monitor.daemon.api_guard.Guard`, over a
route that answers 200, driven in-process through httpx's ASGI transport.
"""

from __future__ import annotations

import asyncio
import logging

import httpx
import pytest

from monitor.daemon.api_guard import BodyLimit, Guard, Receive, Scope, Send, bearer_token

TOKEN = "s3cret-Token.with+chars"


async def ok_app(scope: Scope, receive: Receive, send: Send) -> None:
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": b"ok"})


def status(authorization: str | None) -> httpx.Response:
    app = Guard(ok_app, TOKEN, lambda path: BodyLimit(1024, "test"))

    async def go() -> httpx.Response:
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
            headers = {} if authorization is None else {"Authorization": authorization}
            return await c.get("/healthz", headers=headers)

    return asyncio.run(go())


@pytest.mark.parametrize(
    "authorization",
    [
        f"Bearer {TOKEN}",
        f"bearer {TOKEN}",
        f"BEARER {TOKEN}",
        f"bEaReR {TOKEN}",
        f"Bearer  {TOKEN}",
    ],
)
def test_bearer_scheme_in_any_case_is_accepted(authorization: str) -> None:
    """Fault: the scheme written ``bearer``, ``BEARER``, mixed case, or with two spaces.
    Must hold: accepted (200) with the right token: RFC 7235 makes the scheme case-insensitive
    and allows one or more spaces before the credentials."""
    r = status(authorization)
    assert r.status_code == 200, r.text


@pytest.mark.parametrize(
    "authorization",
    [
        None,
        "",
        "Bearer",
        "Bearer ",
        f"Bearer{TOKEN}",
        f"Basic {TOKEN}",
        f"Bearer {TOKEN.lower()}",  # the token itself is case-sensitive
        f"Bearer {TOKEN}x",
        f"Bearer {TOKEN[:-1]}",
        f"Token {TOKEN}",
        f"Bearer\t{TOKEN}",
    ],
)
def test_anything_else_is_401_without_the_token_in_reply_or_log(
    authorization: str | None, caplog: pytest.LogCaptureFixture
) -> None:
    """Fault: missing, empty, wrong-scheme, glued, truncated, extended or case-changed tokens.
    Must hold: 401 with ``WWW-Authenticate: Bearer``, and the token appears neither in the
    reply nor in any log record."""
    with caplog.at_level(logging.DEBUG):
        r = status(authorization)
    assert r.status_code == 401
    assert r.headers["www-authenticate"] == "Bearer"
    assert TOKEN not in r.text
    assert all(TOKEN not in rec.getMessage() for rec in caplog.records)


def test_bearer_token_parsing() -> None:
    """The parser alone: scheme case-insensitive, token verbatim, empty token is no token."""
    assert bearer_token(b"bearer abc") == b"abc"
    assert bearer_token(b"BEARER   abc") == b"abc"
    assert bearer_token(b"Bearer a b") == b"a b"  # compared whole: never equal to a token
    assert bearer_token(b"Bearer ") is None
    assert bearer_token(b"Basic abc") is None
    assert bearer_token(b"") is None
