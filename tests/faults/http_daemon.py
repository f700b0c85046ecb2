"""A real ``calwatch daemon`` on loopback with short HTTP limits, for the slow-client faults."""

from __future__ import annotations

from pathlib import Path

from tests.monitor.daemonkit import Daemon, commissioned_db, free_port, start_daemon, write_config

HEADER_TIMEOUT_S = 1.0
BODY_TIMEOUT_S = 1.5
KEEP_ALIVE_S = 1
MAX_CONNECTIONS = 32
MAX_REQUEST_BYTES = 64 * 1024 * 1024

LIMITS = f"""max_request_bytes = {MAX_REQUEST_BYTES}
header_timeout_s = {HEADER_TIMEOUT_S}
body_timeout_s = {BODY_TIMEOUT_S}
keep_alive_timeout_s = {KEEP_ALIVE_S}
max_connections = {MAX_CONNECTIONS}
"""


def start_limited_daemon(tmp: Path) -> Daemon:
    """A commissioned ``sim:demo`` daemon with the limits above (the caller stops it)."""
    url, cfg = commissioned_db(tmp)
    port = free_port()
    path = write_config(tmp, url, cfg, port)
    text = path.read_text(encoding="utf-8")
    assert "max_request_bytes = 65536\n" in text
    path.write_text(text.replace("max_request_bytes = 65536\n", LIMITS), encoding="utf-8")
    d = start_daemon(path, port)
    d.db_url = url
    return d
