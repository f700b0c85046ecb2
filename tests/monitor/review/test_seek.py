"""The chunk-index seek agrees with the mcap library's reader on every pick and attachment."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import SeekingReader
from prometheus_client import CollectorRegistry

from monitor.picklog import CorruptMcapFile, PickLogger, Rotation, read_picks
from monitor.review.seek import read_attachment, read_summary, seek_pick
from tests.monitor.picklog import synth


@pytest.fixture
def archive(tmp_path: Path) -> list[Path]:
    rng = np.random.default_rng(11)
    with PickLogger(
        tmp_path,
        [synth.calibration(), synth.calibration("cam1")],
        registry=CollectorRegistry(),
        max_frame_wait_s=None,
        max_queued_frames=64,
        rotation=Rotation(max_bytes=200_000),
    ) as lg:
        for i in range(40):
            lg.log(
                synth.pick(i, rng, serial="cam1" if i % 4 == 3 else "cam0", with_frame=i % 5 > 0)
            )
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) >= 2
    return files


def test_seek_matches_the_library_reader(archive: list[Path]) -> None:
    n = 0
    for path in archive:
        for ref in read_picks(path):
            got = seek_pick(path, ref.record.time_ns, ref.sequence)
            assert got is not None
            assert got.record == ref.record
            assert sorted(got.topics) == sorted(ref.topics) and got.complete
            assert got.raw == ref.raw
            n += 1
        with open(path, "rb") as f:
            lib = {a.name: a.data for a in SeekingReader(f).iter_attachments()}
        assert lib and all(read_attachment(path, k) == v for k, v in lib.items())
        assert read_attachment(path, "nope") is None
    assert n == 40


def test_seek_absent_pick_unfinished_and_corrupt_files(archive: list[Path], tmp_path: Path) -> None:
    path = archive[0]
    ref = next(iter(read_picks(path)))
    with pytest.raises(LookupError):
        seek_pick(path, ref.record.time_ns, ref.sequence + 1000)
    torn = tmp_path / "torn.mcap.active"
    torn.write_bytes(path.read_bytes()[:-40])
    assert seek_pick(torn, ref.record.time_ns, ref.sequence) is None  # no footer: fall back
    bad = tmp_path / "bad.mcap"
    data = bytearray(path.read_bytes())
    with open(path, "rb") as f:
        summary = read_summary(f, path)
    assert summary is not None and summary.chunks
    off = summary.chunks[1][2]
    data[off] = 0x77  # the chunk index now points at something that is not a chunk
    bad.write_bytes(bytes(data))
    t0 = summary.chunks[1][0]
    with pytest.raises(CorruptMcapFile, match="does not point at a chunk"):
        seek_pick(bad, t0, 1)
