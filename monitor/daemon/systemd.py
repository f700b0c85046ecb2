"""systemd integration without a dependency: ``sd_notify`` is one datagram to ``$NOTIFY_SOCKET``.

``Type=notify`` services send ``READY=1`` once serving, ``WATCHDOG=1`` at least every half of
``WatchdogSec`` (``$WATCHDOG_USEC``), ``STATUS=...`` for ``systemctl status``, and ``STOPPING=1``
on shutdown. Outside systemd (no ``NOTIFY_SOCKET``) every call is a no-op that returns False.
"""

from __future__ import annotations

import logging
import os
import socket
from collections.abc import Mapping

__all__ = ["Notifier", "watchdog_interval_s"]

log = logging.getLogger(__name__)


def watchdog_interval_s(environ: Mapping[str, str]) -> float | None:
    """Seconds between watchdog pings (half of ``WatchdogSec``), or None when not enabled."""
    usec = environ.get("WATCHDOG_USEC")
    pid = environ.get("WATCHDOG_PID")
    if not usec or (pid and pid != str(os.getpid())):
        return None
    try:
        return int(usec) / 2e6
    except ValueError:
        log.warning("ignoring malformed WATCHDOG_USEC=%r", usec)
        return None


class Notifier:
    """Send state to systemd; ``environ`` is injected (``os.environ`` in the daemon)."""

    def __init__(self, environ: Mapping[str, str]) -> None:
        addr = environ.get("NOTIFY_SOCKET")
        if addr and addr.startswith("@"):
            addr = "\0" + addr[1:]  # abstract namespace socket
        self._addr = addr

    @property
    def enabled(self) -> bool:
        return bool(self._addr)

    def notify(self, **fields: str) -> bool:
        """Send ``KEY=value`` lines (e.g. ``notify(READY="1", STATUS="serving")``)."""
        if not self._addr:
            return False
        message = "\n".join(f"{k}={v}" for k, v in fields.items()).encode()
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC) as s:
                s.connect(self._addr)
                s.sendall(message)
        except OSError as exc:
            log.warning("sd_notify to %r failed: %s", self._addr, exc)
            return False
        return True

    def ready(self, status: str) -> bool:
        return self.notify(READY="1", STATUS=status)

    def status(self, status: str) -> bool:
        return self.notify(STATUS=status)

    def watchdog(self) -> bool:
        return self.notify(WATCHDOG="1")

    def stopping(self) -> bool:
        return self.notify(STOPPING="1", STATUS="stopping")
