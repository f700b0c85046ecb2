"""Fault: hostile and wrong-size frames. A PNG decompression bomb (875 kB declaring
30000x30000 px), a 1x1 and a 3000x2000 frame are refused from their header, before a pixel is
decoded, with a 422 naming both sizes; a frame is not held in memory once its pick is written."""

from __future__ import annotations

import dataclasses
import gc
import resource
import struct
import threading
import time
import weakref
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.daemon.image_header import read_image_header
from monitor.picklog import InvalidPick, PickLogger, read_picks
from tests.faults.picklog_kit import ingest, record
from tests.monitor.picklog import synth


def png_bomb(width: int, height: int) -> bytes:
    """A valid PNG of ``width`` x ``height`` black grey pixels, deflated to ~1/1000 of its size:
    one deflate block of 1000 zero rows after a full flush is byte-identical every time, so it is
    compressed once and repeated (the Adler-32 of n zero bytes is ``(n % 65521) << 16 | 1``)."""
    rows, block = 1000, b"\0" * ((width + 1) * 1000)
    assert height % rows == 0
    c = zlib.compressobj(9)
    first = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    again = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    assert first[2:] == again
    n = (width + 1) * height
    z = (
        first
        + again * (height // rows - 1)
        + b"\x03\x00"
        + struct.pack(">I", (n % 65521) << 16 | 1)
    )

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data)
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", z) + chunk(b"IEND", b"")


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def test_decompression_bomb_is_refused_from_its_header(tmp_path: Path) -> None:
    """Fault: an 875 kB PNG declaring 30000x30000 px (900 MB decoded). Holds: 422 naming the
    declared and the calibrated size, in well under a second, and the process's peak memory
    does not grow by the bomb; the next correct pick is accepted."""
    bomb = png_bomb(30000, 30000)
    assert len(bomb) < 1_000_000
    assert read_image_header(bomb).width_px == 30000
    with ingest(tmp_path) as ing:
        w, h = ing.size_px
        before = peak_rss_mb()
        t = time.perf_counter()
        r = ing.post(record(1), bomb)
        took = time.perf_counter() - t
        assert r.status_code == 422, r.text
        assert f"declares 30000x30000 px, the camera is calibrated for {w}x{h} px" in r.text
        assert took < 1.0
        assert peak_rss_mb() - before < 200
        assert ing.post(record(2), ing.frame_png()).status_code == 202


@pytest.mark.parametrize(
    ("width", "height", "ext"), [(1, 1, ".png"), (3000, 2000, ".png"), (320, 240, ".jpg")]
)
def test_a_frame_not_of_the_calibrated_size_is_refused(
    tmp_path: Path, width: int, height: int, ext: str
) -> None:
    """Fault: a decodable PNG/JPEG whose size is not the camera's calibrated size. Holds: 422
    naming both sizes; nothing of it reaches the file."""
    ok, data = cv2.imencode(ext, np.full((height, width), 90, np.uint8))
    assert ok
    with ingest(tmp_path) as ing:
        w, h = ing.size_px
        r = ing.post(record(1), data.tobytes())
        assert r.status_code == 422, r.text
        assert f"declares {width}x{height} px" in r.text and f"{w}x{h} px" in r.text
        assert ing.post(record(2), ing.frame_png()).status_code == 202
    ids = [p.record.pick_id for f in ing.directory.glob("*.mcap") for p in read_picks(f)]
    assert ids == ["f-0002"]


def test_in_process_frame_of_the_wrong_size_is_refused(tmp_path: Path) -> None:
    """Fault: the in-process API handed a frame that is not the calibrated size. Holds:
    InvalidPick naming both sizes, nothing queued."""
    rng = np.random.default_rng(3)
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry()) as lg:
        big = dataclasses.replace(synth.pick(0, rng), frame=synth.frame(rng, 640, 480))
        with pytest.raises(
            InvalidPick,
            match=r"frame is 640x480 px, camera 'cam0' is "
            r"calibrated for 320x240 px",
        ):
            lg.log(big)
        assert lg.queue_depth == 0


def test_the_last_frame_is_released_once_written(tmp_path: Path) -> None:
    """Fault: one large frame, then no pick for a while. Holds: once its pick is written the
    logger holds no reference to the frame (it used to keep it until the next pick)."""
    written = threading.Event()
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        max_frame_wait_s=None,
        index_sink=lambda _: written.set(),
    ) as lg:
        p = synth.pick(0, np.random.default_rng(4))
        assert p.frame is not None
        ref = weakref.ref(p.frame)
        lg.log(p)
        del p
        assert written.wait(10)
        deadline = time.monotonic() + 5
        while ref() is not None and time.monotonic() < deadline:
            gc.collect()
            time.sleep(0.05)
        assert ref() is None, gc.get_referrers(ref())
