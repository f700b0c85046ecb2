"""What :meth:`PickLogger.log` and the writer thread share: the queue and its one condition.

Everything here is read and written with :attr:`PickQueue.cond` held: the queued picks (and file
headers: a calibration change), how many queued frames wait for the encoder, the recent
(camera, pick id) of the duplicate check, and the two flags — closing, and unwritable (``log()``
refuses picks until the writer writes again).
"""

from __future__ import annotations

import threading
from collections import OrderedDict, deque
from collections.abc import Iterable
from dataclasses import dataclass

from monitor.picklog.frame_policy import FrameChoice
from monitor.picklog.messages import ResolvedPick
from monitor.picklog.pickfile import FileHeader
from monitor.picklog.record import Pick

__all__ = ["PickQueue", "QueuedPick"]


@dataclass
class QueuedPick:
    resolved: ResolvedPick
    frame_dropped: bool
    enqueued_s: float  # time.monotonic() at log()
    choice: FrameChoice  # the frame policy's answer (how a kept frame is encoded)
    frame_skipped: bool = False  # not kept by the frame policy (not a drop)

    @property
    def pick(self) -> Pick:
        return self.resolved.pick


class PickQueue:
    """The queue between ``log()`` and the writer thread; hold :attr:`cond` for every field."""

    def __init__(self, recent_ids: int) -> None:
        self.cond = threading.Condition()
        self.items: deque[QueuedPick | FileHeader] = deque()
        self.frames_pending = 0
        self.recent: OrderedDict[tuple[str, str], None] = OrderedDict()
        self.recent_max = max(int(recent_ids), 1)
        self.closing = False
        self.unwritable = False

    def remember(self, keys: Iterable[tuple[str, str]]) -> None:
        """Add (camera, pick id) keys to the duplicate check, oldest first (cond held)."""
        for key in keys:
            self.recent[key] = None
            self.recent.move_to_end(key)
        while len(self.recent) > self.recent_max:
            self.recent.popitem(last=False)
