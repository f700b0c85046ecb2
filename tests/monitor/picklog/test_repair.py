"""Repair of torn and unfinished files: cut a real file at many offsets, repair, and check that
exactly the picks whose chunk was complete before the cut survive, in both readers."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.picklog import (
    CorruptMcapFile,
    PickLogger,
    RepairRefused,
    read_picks,
    repair_file,
    repair_leftovers,
    verify_file,
)
from monitor.picklog.scan import scan_file
from tests.monitor.picklog import synth


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("finished")
    rng = np.random.default_rng(11)
    with PickLogger(
        d,
        [synth.calibration()],
        registry=CollectorRegistry(),
        max_queued_frames=100,
        max_frame_wait_s=None,
    ) as lg:
        for i in range(8):
            lg.log(synth.pick(i, rng, with_frame=i % 3 != 2))
    (f,) = sorted(d.glob("*.mcap"))
    return f


def cut_copy(src: Path, dst: Path, n: int) -> Path:
    dst.write_bytes(src.read_bytes()[:n])
    return dst


def chunk_ends(f: Path) -> list[tuple[int, int, int]]:
    """(chunk start, chunk end, end of its message indexes) of every chunk."""
    scan = scan_file(f)
    return [(c.offset, c.offset + c.length, c.index_end) for c in scan.chunks]


def test_cut_anywhere_then_repair_keeps_exactly_the_complete_picks(
    finished: Path, tmp_path: Path
) -> None:
    data_len = scan_file(finished).data_end_offset
    assert data_len is not None
    bounds = chunk_ends(finished)
    rng = np.random.default_rng(12)
    cuts = {data_len, data_len + 5, finished.stat().st_size - 3}
    for start, end, idx_end in bounds:
        cuts |= {start, start + 1, start + 9, end - 1, end, end + 3, idx_end - 1, idx_end}
    cuts |= set(rng.integers(40, finished.stat().st_size, 25).tolist())
    for n in sorted(cuts):
        f = cut_copy(finished, tmp_path / f"cut{n}.mcap.active", n)
        report = repair_file(f)
        assert report.repaired
        v = verify_file(f)
        assert v.ok, (n, v.problems)
        # picks: chunk 0 holds the camera calibration; chunk k (k >= 1) is pick k-1
        complete_chunks = sum(1 for _, end, _ in bounds if end <= n)
        expected = max(0, complete_chunks - 1)
        stored = list(read_picks(f))
        assert [s.record.pick_id for s in stored] == [f"p{i:06d}" for i in range(expected)], n
        assert all(s.complete for s in stored)
        assert repair_file(f).repaired is False  # idempotent: complete now


def test_torn_message_indexes_are_rebuilt(finished: Path, tmp_path: Path, node_reader: Any) -> None:
    _, end, idx_end = chunk_ends(finished)[3]
    assert idx_end > end + 9
    f = cut_copy(finished, tmp_path / "torn-index.mcap.active", end + 20)
    repair_file(f)
    assert len(list(read_picks(f))) == 3  # chunk 3 (pick 2) is complete; only its index was torn
    scan = scan_file(f)
    assert scan.chunks[-1].indexes_complete
    out = node_reader("indexed", f)
    assert out["returncode"] == 0, out
    assert out["counts"]["/pick/record"] == 3  # the JS reader needs the message indexes


def test_unfinished_file_is_readable_before_repair_by_stream_readers(
    finished: Path, tmp_path: Path, node_reader: Any
) -> None:
    _, _, idx_end = chunk_ends(finished)[5]
    f = cut_copy(finished, tmp_path / "open.mcap.active", idx_end + 30)
    assert [s.record.pick_id for s in read_picks(f)] == [f"p{i:06d}" for i in range(5)]
    out = node_reader("stream", f)
    assert out["returncode"] == 0, out
    assert out["counts"]["/pick/record"] == 5
    assert out["done"] is False and out["bytes_remaining"] == 30


def test_empty_and_header_only_files_are_refused_and_left_alone(tmp_path: Path) -> None:
    for n, name in [(0, "empty"), (5, "magic-part")]:
        f = tmp_path / f"{name}.mcap.active"
        f.write_bytes(b"\x89MCAP0\r\n"[:n])
        with pytest.raises(RepairRefused, match="nothing to"):
            repair_file(f)
        assert f.read_bytes() == b"\x89MCAP0\r\n"[:n]


def test_not_an_mcap_file_is_refused_and_left_alone(tmp_path: Path) -> None:
    f = tmp_path / "notes.mcap"
    f.write_bytes(b"hello, this is not MCAP at all\n")
    with pytest.raises(
        CorruptMcapFile, match=r"notes.mcap: not an MCAP file \(bad leading magic\)"
    ):
        repair_file(f)
    assert f.read_bytes() == b"hello, this is not MCAP at all\n"
    with pytest.raises(CorruptMcapFile, match="no such file"):
        repair_file(tmp_path / "missing.mcap")


def test_flipped_byte_in_a_chunk_is_reported_by_verify_and_skipped_by_repair(
    finished: Path, tmp_path: Path
) -> None:
    start, end, _ = chunk_ends(finished)[4]
    data = bytearray(finished.read_bytes())
    data[(start + end) // 2] ^= 0xFF
    f = tmp_path / "flipped.mcap"
    f.write_bytes(bytes(data))
    v = verify_file(f)
    assert not v.ok
    assert "CRC mismatch" in v.problems[0]
    report = repair_file(f)
    assert f.read_bytes() == bytes(data)  # the damaged original is never touched
    assert report.output == tmp_path / "flipped.repaired.mcap" and not report.in_place
    assert verify_file(report.output).ok
    ids = [s.record.pick_id for s in read_picks(report.output)]
    assert ids == [f"p{i:06d}" for i in range(8) if i != 3]  # only the damaged chunk's pick


def test_leftovers_are_repaired_at_start_and_the_next_start_uses_a_new_file(
    finished: Path, tmp_path: Path
) -> None:
    _, end, _ = chunk_ends(finished)[6]
    shutil.copy(finished, tmp_path / "x")
    cut_copy(finished, tmp_path / "picks-20250101T000000Z-0001.mcap.active", end + 100)
    (tmp_path / "junk.mcap.active").write_bytes(b"garbage")
    rng = np.random.default_rng(13)
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry()) as lg:
        assert [r.chunks for r in lg.repaired] == [7]
        lg.log(synth.pick(100, rng))
    names = sorted(p.name for p in tmp_path.iterdir())
    assert "junk.mcap.corrupt" in names
    assert "picks-20250101T000000Z-0001.mcap" in names
    new = [n for n in names if n.endswith(".mcap") and not n.startswith("picks-2025")]
    assert len(new) == 1
    assert [s.record.pick_id for s in read_picks(tmp_path / new[0])] == ["p000100"]


def test_finished_but_not_renamed_leftover_is_only_renamed(finished: Path, tmp_path: Path) -> None:
    leftover = tmp_path / "picks-20250101T000000Z-0007.mcap.active"
    shutil.copy(finished, leftover)  # a crash between finish() and the rename
    with PickLogger(tmp_path, [synth.calibration()], registry=CollectorRegistry()) as lg:
        (report,) = lg.repaired
    assert report.repaired is False
    assert report.chunks == 9  # the calibration chunk and 8 picks
    done = tmp_path / "picks-20250101T000000Z-0007.mcap"
    assert done.read_bytes() == finished.read_bytes()


def test_verify_reports_a_pick_missing_a_message_its_record_announces(tmp_path: Path) -> None:
    from monitor.picklog import FileHeader, PickFile, Topics
    from monitor.picklog.messages import pick_messages, resolve_pick

    rng = np.random.default_rng(14)
    cal = synth.calibration()
    path = tmp_path / "handmade.mcap.active"
    f = PickFile(path, FileHeader("c", {"cam0": cal}, {}), synth.T0_NS)
    for i in range(3):
        p = synth.pick(i, rng, with_frame=False)
        msgs = pick_messages(resolve_pick(p, cal), None)
        if i == 1:
            msgs = [m for m in msgs if m[0] != Topics.T_BASE_OBJ]  # a writer bug, simulated
        f.write_pick(p.time_ns, msgs, synth.T0_NS)
    final = f.finish()
    v = verify_file(final)
    assert not v.ok
    assert v.incomplete_picks == ["p000001"]
    assert v.problems == ["1 picks miss messages their record announces"]


def test_leftovers_that_hold_nothing_are_removed_and_symlinks_left_alone(tmp_path: Path) -> None:
    (tmp_path / "picks-a.mcap.active").write_bytes(b"")  # died right after creating it
    (tmp_path / "picks-b.mcap.active").write_bytes(b"\x89MCAP")  # died writing the magic
    target = tmp_path / "elsewhere.bin"
    target.write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 40)
    (tmp_path / "picks-c.mcap.active").symlink_to(target)
    assert repair_leftovers(tmp_path) == []
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["elsewhere.bin", "picks-c.mcap.active"]
    assert target.read_bytes() == b"\x89MCAP0\r\n" + b"\x01" * 40
