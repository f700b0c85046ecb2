"""SIGTERM as an interrupt for foreground commands that own a child process (``calwatch demo``).

Python turns SIGINT into KeyboardInterrupt, so ``finally`` blocks run; SIGTERM's default action
ends the process at once and leaves its children running. These context managers make both
signals interrupt, and ignore both while a shutdown runs.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["signals_ignored", "stop_signals_interrupt"]

_STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


@contextlib.contextmanager
def stop_signals_interrupt() -> Iterator[None]:
    """While the demo's daemon runs, SIGTERM interrupts like Ctrl-C (KeyboardInterrupt), so the
    daemon is stopped on the way out instead of being left running and holding the port (the
    default SIGTERM action ends this process at once). Outside the main thread: unchanged."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.default_int_handler) for s in _STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@contextlib.contextmanager
def signals_ignored() -> Iterator[None]:
    """SIGTERM and SIGINT ignored (main thread only): for a shutdown that must not be cut."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in _STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
