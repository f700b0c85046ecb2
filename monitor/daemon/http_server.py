"""The daemon's uvicorn server, bounded against slow and hostile clients.

uvicorn alone closes only idle keep-alive connections: a client that sends its request line and
headers one byte at a time, or declares a body and never sends it, holds its connection (and a
file descriptor, and with a body a task) for as long as it likes. :class:`DeadlineProtocol`
(uvicorn's h11 protocol plus two deadlines) closes such connections:

- **headers**: a request's line and headers must arrive within ``header_timeout_s`` of the
  connection opening or of the previous response on it; otherwise the connection is closed;
- **body**: its body must arrive within ``body_timeout_s`` of its headers; otherwise the client
  gets ``408`` (``Connection: close``) if nothing was answered yet, the app sees the client
  gone, and the connection is closed.

- **connections**: a new connection that finds ``max_connections`` open evicts the one that
  has waited longest for its request line and headers (an idle keep-alive or a slow client),
  so a flood of slow connections cannot lock out a client that sends its request at once;
  only when every connection carries a request in progress do new requests get 503
  (uvicorn's ``limit_concurrency``).

Each closed connection counts in ``calwatch_http_requests_timed_out_total{phase}`` (phase
``headers``, ``body`` or ``evicted``). The rest is uvicorn's: ``timeout_keep_alive`` (idle
connections) and ``h11_max_incomplete_event_size`` (request line and headers over it get 400).
"""

from __future__ import annotations

import asyncio
import logging
from dataclasses import dataclass
from enum import Enum
from typing import Any

import h11
import uvicorn
from prometheus_client import CollectorRegistry, Counter
from uvicorn.protocols.http.h11_impl import H11Protocol

__all__ = ["DeadlineProtocol", "HttpLimits", "Phase", "make_server"]

log = logging.getLogger(__name__)

_TIMEOUT_BODY = b'{"detail":"request body not received in time"}'


class Phase(Enum):
    """The part of a request the server is waiting for."""

    HEADERS = "headers"
    BODY = "body"


EVICTED = "evicted"  # the counter's label for connections closed to make room


@dataclass(frozen=True)
class HttpLimits:
    """How long, how large and how many: the ``[daemon]`` settings of the HTTP server."""

    header_timeout_s: float
    body_timeout_s: float
    keep_alive_timeout_s: int
    max_connections: int
    max_header_bytes: int


class DeadlineProtocol(H11Protocol):
    """uvicorn's h11 protocol with a header and a body deadline per request (see module doc).

    Subclassed per server by :func:`make_server`, which sets :attr:`limits` and :attr:`timeouts`.
    """

    limits: HttpLimits
    timeouts: Counter

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._phase: Phase | None = None
        self._since = 0.0  # loop time the current phase started
        self._deadline: asyncio.TimerHandle | None = None

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._track()
        if len(self.connections) >= self.limits.max_connections:
            self._evict_one()

    def _evict_one(self) -> None:
        waiting = [
            c
            for c in self.connections
            if isinstance(c, DeadlineProtocol)
            and c is not self
            and c._phase is Phase.HEADERS
            and not c.transport.is_closing()
        ]
        if not waiting:
            return  # every other connection carries a request: uvicorn answers 503
        oldest = min(waiting, key=lambda c: c._since)
        self.timeouts.labels(EVICTED).inc()
        log.debug("%s: evicted to make room (waiting for headers)", oldest.client)
        oldest._phase = None
        oldest._cancel()
        oldest.transport.close()
        self.connections.discard(oldest)  # gone now for uvicorn's count, not at connection_lost

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        self._track()

    def on_response_complete(self) -> None:
        super().on_response_complete()
        self._track()

    def connection_lost(self, exc: Exception | None) -> None:
        self._cancel()
        super().connection_lost(exc)

    def _cancel(self) -> None:
        if self._deadline is not None:
            self._deadline.cancel()
            self._deadline = None

    def _track(self) -> None:
        # Called after every event that can move the client's h11 state: IDLE is waiting for a
        # request line and headers (h11 buffers partial headers), SEND_BODY for its body.
        state = self.conn.their_state
        phase = {h11.IDLE: Phase.HEADERS, h11.SEND_BODY: Phase.BODY}.get(state)
        if self.transport.is_closing():
            phase = None
        if phase is self._phase:
            return
        self._cancel()
        self._phase = phase
        self._since = self.loop.time()
        if phase is Phase.HEADERS:
            self._deadline = self.loop.call_later(self.limits.header_timeout_s, self._expired)
        elif phase is Phase.BODY:
            self._deadline = self.loop.call_later(self.limits.body_timeout_s, self._expired)

    def _expired(self) -> None:
        self._deadline = None
        phase = self._phase
        if phase is None or self.transport.is_closing():
            return
        self.timeouts.labels(phase.value).inc()
        log.debug("%s: %s not received in time, connection closed", self.client, phase.value)
        cycle = self.cycle
        if phase is Phase.BODY and cycle is not None and not cycle.response_started:
            cycle.response_started = True
            cycle.response_complete = True
            headers = [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(_TIMEOUT_BODY)).encode()),
                (b"connection", b"close"),
            ]
            try:
                self.transport.write(
                    self.conn.send(h11.Response(status_code=408, headers=headers))
                    + (self.conn.send(h11.Data(data=_TIMEOUT_BODY)) or b"")
                    + (self.conn.send(h11.EndOfMessage()) or b"")
                )
            except h11.LocalProtocolError:  # the state does not allow a response: just close
                log.debug("no 408 to %s", self.client, exc_info=True)
        if cycle is not None:
            cycle.disconnected = True  # the app's receive() returns http.disconnect
            cycle.message_event.set()
        self._phase = None
        self.transport.close()


def make_server(
    app: Any,
    host: str,
    port: int,
    limits: HttpLimits,
    metrics_registry: CollectorRegistry,
) -> uvicorn.Server:
    """A uvicorn server for ``app`` with ``limits``; timeouts are counted on the registry."""
    timeouts = Counter(
        "calwatch_http_requests_timed_out",
        "HTTP connections closed because a request's headers or body were not received in time",
        ["phase"],
        registry=metrics_registry,
    )
    for label in (*(p.value for p in Phase), EVICTED):
        timeouts.labels(label)  # every series from 0, so increase() sees the first one

    class Protocol(DeadlineProtocol):
        pass

    Protocol.limits = limits
    Protocol.timeouts = timeouts
    config = uvicorn.Config(
        app,
        host=host,
        port=port,
        http=Protocol,
        ws="none",
        log_config=None,
        access_log=False,
        lifespan="off",
        timeout_keep_alive=limits.keep_alive_timeout_s,
        limit_concurrency=limits.max_connections,
        h11_max_incomplete_event_size=limits.max_header_bytes,
    )
    return uvicorn.Server(config)
