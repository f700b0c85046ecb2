"""Slow and greedy HTTP clients against the real daemon (uvicorn on loopback).

The red team held 300 of 300 slowloris connections open for 60 s. Here the daemon runs with a
1 s header deadline, a 1.5 s body deadline, a 1 s keep-alive and 32 connections
(``tests/faults/http_daemon.py``); every client is a raw socket with its own give-up time, so
each test ends by itself in bounded time whether or not the server holds.
"""

from __future__ import annotations

import json
import re
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from monitor.daemon.api_guard import pick_body_limit
from tests.faults.http_daemon import (
    BODY_TIMEOUT_S,
    HEADER_TIMEOUT_S,
    KEEP_ALIVE_S,
    MAX_CONNECTIONS,
    MAX_REQUEST_BYTES,
    start_limited_daemon,
)
from tests.monitor.daemonkit import TOKEN, Daemon

pytestmark = pytest.mark.slow

SLACK_S = 2.5  # scheduling on a shared 2-core machine
SIM_DEMO_WH = (640, 480)


@pytest.fixture(scope="module")
def daemon(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Daemon]:
    d = start_limited_daemon(tmp_path_factory.mktemp("slow-clients"))
    yield d
    d.stop()


@dataclass
class Outcome:
    closed_after_s: float | None  # None: still open when the client gave up
    received: bytes


def slow_client(port: int, head: bytes, tail: bytes, every_s: float, give_up_s: float) -> Outcome:
    """Send ``head`` at once, then ``tail`` one byte per ``every_s``; until the server closes
    the connection or ``give_up_s`` passed."""
    t0 = time.monotonic()
    received = b""
    with socket.create_connection(("127.0.0.1", port), timeout=every_s) as s:
        s.sendall(head)
        i = 0
        while time.monotonic() - t0 < give_up_s:
            try:
                if i < len(tail):
                    s.sendall(tail[i : i + 1])
                    i += 1
                chunk = s.recv(4096)
            except TimeoutError:
                continue
            except (BrokenPipeError, ConnectionResetError):
                return Outcome(time.monotonic() - t0, received)
            if not chunk:
                return Outcome(time.monotonic() - t0, received)
            received += chunk
    return Outcome(None, received)


def in_threads(n: int, fn: object, *args: object) -> list[Outcome]:
    out: list[Outcome | None] = [None] * n

    def run(k: int) -> None:
        out[k] = fn(*args)  # type: ignore[operator]

    threads = [threading.Thread(target=run, args=(k,), daemon=True) for k in range(n)]
    for t in threads:
        t.start()
    return [*_joined(threads, out)]


def _joined(threads: list[threading.Thread], out: list[Outcome | None]) -> Iterator[Outcome]:
    for t in threads:
        t.join(30)
    for o in out:
        assert o is not None, "a slow client thread did not finish"
        yield o


SLOW_HEADERS = b"GET /healthz HTTP/1.1\r\nHost: calwatch\r\nX-Slow: " + b"a" * 4000


def healthz_status(d: Daemon) -> int:
    with d.client() as c:
        return c.get("/healthz").status_code


def test_slowloris_headers_are_cut_off_while_a_normal_client_is_served(daemon: Daemon) -> None:
    """Fault: 20 connections send their headers one byte per 50 ms and never finish.
    Must hold: each is closed within the 1 s header deadline (plus scheduling slack), a normal
    client is served meanwhile, and the closes are counted on /metrics."""
    n = 20
    results: list[Outcome] = []
    attack = threading.Thread(
        target=lambda: results.extend(
            in_threads(n, slow_client, daemon.port, b"", SLOW_HEADERS, 0.05, 10.0)
        ),
        daemon=True,
    )
    attack.start()
    time.sleep(0.3)
    assert healthz_status(daemon) == 200  # served while 20 slow clients are connected
    attack.join(40)
    assert len(results) == n
    still_open = [r for r in results if r.closed_after_s is None]
    assert not still_open, f"{len(still_open)} of {n} slowloris connections still open after 10 s"
    for r in results:
        assert r.closed_after_s is not None
        assert HEADER_TIMEOUT_S * 0.9 <= r.closed_after_s <= HEADER_TIMEOUT_S + SLACK_S
        assert r.received == b""  # no response to a request that never arrived
    assert metric(daemon, "calwatch_http_requests_timed_out_total", 'phase="headers"') >= n


@pytest.mark.parametrize(
    ("path", "content_type"),
    [("/v1/checks", "application/json"), ("/v1/picks", "multipart/form-data; boundary=b")],
)
def test_slow_body_gets_408_and_is_closed(daemon: Daemon, path: str, content_type: str) -> None:
    """Fault: complete headers declaring a 4000-byte body, then the body one byte per 50 ms.
    Must hold: 408 and the connection closed within the 1.5 s body deadline (plus slack); the
    route sees the client gone, no check or traceback results, and the daemon serves on."""
    head = (
        f"POST {path} HTTP/1.1\r\nHost: calwatch\r\nAuthorization: Bearer {TOKEN}\r\n"
        f"Content-Type: {content_type}\r\nContent-Length: 4000\r\n\r\n"
    ).encode()
    # A well-formed start (the multipart parser waits for the rest instead of failing early).
    start = b'--b\r\nContent-Disposition: form-data; name="record"\r\n\r\n{"pick_id": "'
    tail = start if path == "/v1/picks" else b'{"camera": "'
    r = slow_client(daemon.port, head, tail + b"x" * (4000 - len(tail)), 0.05, 10.0)
    assert r.closed_after_s is not None, "slow body still open after 10 s"
    assert BODY_TIMEOUT_S * 0.9 <= r.closed_after_s <= BODY_TIMEOUT_S + SLACK_S
    assert r.received.startswith(b"HTTP/1.1 408 "), r.received[:200]
    assert b"connection: close" in r.received.lower()
    assert healthz_status(daemon) == 200
    assert "Traceback" not in daemon.output()


def test_idle_keep_alive_connection_is_closed(daemon: Daemon) -> None:
    """Fault: a client gets its answer and then holds the connection without a word.
    Must hold: closed after the 1 s keep-alive timeout (plus slack), not uvicorn's default 5 s."""
    head = (
        f"GET /healthz HTTP/1.1\r\nHost: calwatch\r\nAuthorization: Bearer {TOKEN}\r\n\r\n"
    ).encode()
    r = slow_client(daemon.port, head, b"", 0.05, 10.0)
    assert r.received.startswith(b"HTTP/1.1 200 "), r.received[:200]
    assert r.closed_after_s is not None and r.closed_after_s <= KEEP_ALIVE_S + SLACK_S


def metric(d: Daemon, name: str, labels: str) -> float:
    with d.client() as c:
        text = c.get("/metrics").text
    m = re.search(re.escape(f"{name}{{{labels}}}") + r" (\S+)", text)
    assert m is not None, f"{name}{{{labels}}} not exported"
    return float(m.group(1))


def test_a_flood_of_silent_connections_cannot_lock_out_a_client(daemon: Daemon) -> None:
    """Fault: twice the connection limit (64) opened and left silent, then one real request.
    Must hold: the request is served at once (the connections waiting longest for headers are
    evicted to make room, and counted), not 503 until the header deadline frees a slot."""
    before = metric(daemon, "calwatch_http_requests_timed_out_total", 'phase="evicted"')
    idle = [
        socket.create_connection(("127.0.0.1", daemon.port), timeout=5)
        for _ in range(2 * MAX_CONNECTIONS)
    ]
    try:
        t0 = time.monotonic()
        status = healthz_status(daemon)
        took = time.monotonic() - t0
    finally:
        for s in idle:
            s.close()
    assert status == 200
    assert took < HEADER_TIMEOUT_S  # not waiting for the deadline to free a slot
    after = metric(daemon, "calwatch_http_requests_timed_out_total", 'phase="evicted"')
    assert after - before >= MAX_CONNECTIONS


def test_requests_beyond_the_limit_get_503(daemon: Daemon) -> None:
    """Fault: 31 requests in progress (headers sent, body withheld), then one more (32 = the
    limit). Must hold: that one gets 503 at once instead of queueing or evicting a request in
    progress; once the body deadline ends the 31, the next request is served."""
    head = (
        f"POST /v1/checks HTTP/1.1\r\nHost: calwatch\r\nAuthorization: Bearer {TOKEN}\r\n"
        "Content-Type: application/json\r\nContent-Length: 4000\r\n\r\n"
    ).encode()
    busy = []
    for _ in range(MAX_CONNECTIONS - 1):
        s = socket.create_connection(("127.0.0.1", daemon.port), timeout=5)
        s.sendall(head)
        busy.append(s)
    try:
        time.sleep(0.3)  # every request's headers parsed: each is a request in progress
        assert healthz_status(daemon) == 503
        deadline = time.monotonic() + BODY_TIMEOUT_S + SLACK_S
        while time.monotonic() < deadline and healthz_status(daemon) != 200:
            time.sleep(0.1)
        assert healthz_status(daemon) == 200  # the server ended them (408), not the client
        assert all(s.recv(64).startswith(b"HTTP/1.1 408 ") for s in busy)
    finally:
        for s in busy:
            s.close()


def raw_request(port: int, head: bytes, body: bytes = b"") -> bytes:
    with socket.create_connection(("127.0.0.1", port), timeout=10) as s:
        s.sendall(head + body)
        out = b""
        while b"\r\n\r\n" not in out or len(out) < out.index(b"\r\n\r\n") + 4 + 40:
            chunk = s.recv(65536)
            if not chunk:
                break
            out += chunk
        return out


def test_pick_body_larger_than_any_frame_is_refused_unread(daemon: Daemon) -> None:
    """Fault: a pick declaring a body one byte over a record plus the largest 640x480 frame,
    below max_request_bytes (64 MiB). Must hold: 413 naming the camera size, before the body
    is sent; a real worst-case frame (16-bit BGR noise PNG) still fits."""
    limit = pick_body_limit([SIM_DEMO_WH], MAX_REQUEST_BYTES)
    assert limit.max_bytes < MAX_REQUEST_BYTES
    head = (
        f"POST /v1/picks HTTP/1.1\r\nHost: calwatch\r\nAuthorization: Bearer {TOKEN}\r\n"
        "Content-Type: multipart/form-data; boundary=b\r\n"
        f"Content-Length: {limit.max_bytes + 1}\r\n\r\n"
    ).encode()
    out = raw_request(daemon.port, head)
    assert out.startswith(b"HTTP/1.1 413 "), out[:300]
    assert b"640x480" in out
    w, h = SIM_DEMO_WH
    noise = np.random.default_rng(1).integers(0, 65536, (h, w, 3), dtype=np.uint16)
    png = cv2.imencode(".png", noise)[1].tobytes()
    record = {
        "pick_id": "worst-frame",
        "time_ns": time.time_ns(),
        "camera": "SIM-DEMO",
        "T_cam_obj": np.eye(4).reshape(-1).tolist(),
    }
    with daemon.client() as c:
        r = c.post(
            "/v1/picks",
            files={
                "record": (None, json.dumps(record), "application/json"),
                "frame": ("f.png", png, "image/png"),
            },
        )
    assert r.status_code != 413, r.text


def test_sigterm_with_slow_clients_connected_exits_promptly(daemon: Daemon) -> None:
    """Fault: SIGTERM while 10 slowloris clients and one slow body are connected.
    Must hold: the daemon exits 0 within 10 s (nothing waits on a client that never finishes)."""
    head = (
        f"POST /v1/checks HTTP/1.1\r\nHost: calwatch\r\nAuthorization: Bearer {TOKEN}\r\n"
        "Content-Type: application/json\r\nContent-Length: 4000\r\n\r\n"
    ).encode()
    attackers = [
        threading.Thread(
            target=in_threads, args=(10, slow_client, daemon.port, b"", SLOW_HEADERS, 0.05, 12.0)
        ),
        threading.Thread(
            target=slow_client, args=(daemon.port, head, b'{"camera": "' + b"x" * 3000, 0.05, 12.0)
        ),
    ]
    for a in attackers:
        a.start()
    time.sleep(0.3)
    t0 = time.monotonic()
    assert daemon.stop(timeout_s=10) == 0
    assert time.monotonic() - t0 < 10
    for a in attackers:
        a.join(20)
