"""Frame encoding off the caller's thread: PNG (lossless, default) or JPEG.

``cv2.imencode`` releases the GIL; measured on the 2-core VM with 5 MP frames, two threads encode
PNG 1.6x faster than one, while a process pool of two is slower than two threads because every
frame (5 MB) is pickled across a pipe and back (``tests/benchmarks/bench_picklog.py`` measures
both). Threads are therefore the default; a process pool is selectable for hosts where threads do
not scale.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["EncodedFrame", "EncoderKind", "FrameEncoder", "FrameFormat", "encode_frame"]


class FrameFormat(StrEnum):
    PNG = "png"
    JPEG = "jpeg"


class EncoderKind(StrEnum):
    THREAD = "thread"
    PROCESS = "process"


@dataclass(frozen=True)
class EncodedFrame:
    data: bytes
    fmt: FrameFormat
    width_px: int
    height_px: int


def encode_frame(
    frame: NDArray[Any], fmt: FrameFormat, jpeg_quality: int = 95, scale: float = 1.0
) -> EncodedFrame:
    """Encode ``frame`` ((H, W) or (H, W, 3) BGR) as PNG (compression 1: fast, still lossless)
    or JPEG at ``jpeg_quality``, first shrunk by ``scale`` in (0, 1] (area-averaged; at least
    1 px a side) when below 1."""
    if scale < 1.0:
        h0, w0 = frame.shape[:2]
        size = (max(1, round(w0 * scale)), max(1, round(h0 * scale)))
        frame = cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
    if fmt is FrameFormat.PNG:
        ok, buf = cv2.imencode(".png", frame, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    else:
        img = frame if frame.dtype == np.uint8 else (frame >> 8).astype(np.uint8)
        ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    if not ok:
        raise ValueError(f"cv2.imencode failed for a {frame.shape} {frame.dtype} frame as {fmt}")
    h, w = frame.shape[:2]
    return EncodedFrame(buf.tobytes(), fmt, int(w), int(h))


class FrameEncoder:
    """A small pool that encodes frames asynchronously; a context manager."""

    def __init__(
        self,
        fmt: FrameFormat = FrameFormat.PNG,
        kind: EncoderKind = EncoderKind.THREAD,
        workers: int | None = None,
        jpeg_quality: int = 95,
    ) -> None:
        self.fmt = fmt
        self.kind = kind
        self.workers = workers or min(4, os.cpu_count() or 1)
        self.jpeg_quality = jpeg_quality
        self._pool: Executor
        if kind is EncoderKind.PROCESS:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=multiprocessing.get_context("spawn")
            )
            # start the workers now (spawn + import cv2 take ~1 s), not on the first pick
            tiny = np.zeros((1, 1), np.uint8)
            for f in [self._pool.submit(encode_frame, tiny, fmt) for _ in range(self.workers)]:
                f.result()
        else:
            self._pool = ThreadPoolExecutor(self.workers, thread_name_prefix="picklog-encode")

    def submit(
        self, frame: NDArray[Any], fmt: FrameFormat | None = None, scale: float = 1.0
    ) -> Future[EncodedFrame]:
        """Encode ``frame`` in ``fmt`` (``None``: the pool's format), shrunk by ``scale``."""
        return self._pool.submit(encode_frame, frame, fmt or self.fmt, self.jpeg_quality, scale)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=False)

    def __enter__(self) -> FrameEncoder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
