"""Fault: bit flips, broken lengths and hostile paths under ``review repair``. A damaged chunk in
the middle of a file costs that chunk's pick only: every intact pick is kept, in a verified copy
beside the original, which is never touched; both readers open the copy. A symbolic link, an
empty file and a header-only file are refused and left as they are."""

from __future__ import annotations

import json
import shutil
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.picklog import PickLogger, read_picks, repair_file, repair_leftovers, verify_file
from monitor.picklog.scan import scan_file
from tests.cli.helpers import calwatch
from tests.monitor.picklog import synth

N = 110


@pytest.fixture(scope="module")
def finished(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished file of 110 picks (every 4th with a frame): chunk 0 holds the calibration,
    chunk k (k >= 1) pick k-1."""
    d = tmp_path_factory.mktemp("repair")
    rng = np.random.default_rng(21)
    with PickLogger(
        d, [synth.calibration()], registry=CollectorRegistry(), max_frame_wait_s=None
    ) as lg:
        for i in range(N):
            lg.log(synth.pick(i, rng, with_frame=i % 4 == 0))
    (f,) = d.glob("*.mcap")
    return f


def ids(path: Path) -> list[str]:
    return [p.record.pick_id for p in read_picks(path)]


def damaged(finished: Path, tmp: Path, name: str, chunk: int, where: str) -> Path:
    c = scan_file(finished).chunks[chunk]
    data = bytearray(finished.read_bytes())
    if where == "data":  # one bit in the middle of the chunk's records
        data[c.offset + c.length // 2] ^= 0x10
    elif where == "time":  # the chunk's start time, which its CRC does not cover
        data[c.offset + 9 + 2] ^= 0x01
    else:  # the chunk's record length: the scan must search for the next chunk
        struct.pack_into("<Q", data, c.offset + 1, 2**40)
    out = tmp / name
    out.write_bytes(bytes(data))
    return out


@pytest.mark.parametrize("where", ["data", "length", "time"])
def test_a_bad_chunk_in_the_middle_costs_only_its_pick(
    finished: Path, tmp_path: Path, where: str, node_reader: Any
) -> None:
    """Fault: one flipped bit in chunk 10 of a finished 110-pick file: in its records (CRC), in
    its start time (outside the CRC), or its record length garbled. Holds: ``review repair``
    exits 0, writes ``<name>.repaired.mcap`` with the 109 intact picks, says what it skipped,
    leaves the original byte for byte; the copy verifies and opens in @mcap/core's indexed
    reader."""
    f = damaged(finished, tmp_path, "picks.mcap", 10, where)
    original = f.read_bytes()
    r = calwatch("review", "repair", str(f), "--json")
    assert r.code == 0, r.err
    out = json.loads(r.out)
    assert out["in_place"] is False and out["picks"] == N - 1, out
    assert (
        len(out["skipped"]) == 1
        and out["skipped"][0]["start"] == scan_file(finished).chunks[10].offset
    )
    copy = tmp_path / "picks.repaired.mcap"
    assert out["output"] == str(copy)
    assert f.read_bytes() == original
    assert verify_file(copy).ok
    assert ids(copy) == [f"p{i:06d}" for i in range(N) if i != 9]
    js = node_reader("indexed", copy)
    assert js["returncode"] == 0, js
    assert js["counts"]["/pick/record"] == N - 1
    text = calwatch("review", "repair", str(f))
    assert text.code == 0 and "the original is left as it is" in text.out
    assert (tmp_path / "picks.repaired2.mcap").exists()  # never overwrites an earlier copy


def test_a_bad_first_chunk_keeps_every_pick_through_the_summary(
    finished: Path, tmp_path: Path
) -> None:
    """Fault: a flipped bit in chunk 0, which defines the schemas and channels. Holds: the
    channels come from the finished file's summary; all 110 picks are kept (only the per-file
    calibration message is lost)."""
    f = damaged(finished, tmp_path, "first.mcap", 0, "data")
    report = repair_file(f)
    assert report.output is not None and verify_file(report.output).ok
    assert ids(report.output) == [f"p{i:06d}" for i in range(N)]


def test_an_unfinished_file_damaged_in_the_middle_keeps_its_original(
    finished: Path, tmp_path: Path
) -> None:
    """Fault: a leftover ``.mcap.active`` (a crash: torn tail) with a bad chunk in the middle,
    found at start-up. Holds: the intact picks on both sides of the damage are in the repaired
    file, the original is kept as ``.mcap.corrupt``; nothing is deleted."""
    c = scan_file(finished).chunks
    cut = c[60].offset + 100  # torn inside pick 59
    f = damaged(finished, tmp_path, "x.mcap", 20, "data")
    d = tmp_path / "dir"
    d.mkdir()
    active = d / "picks-1.mcap.active"
    active.write_bytes(f.read_bytes()[:cut])
    original = active.read_bytes()
    (report,) = repair_leftovers(d)
    assert report.path == d / "picks-1.repaired.mcap"
    assert ids(report.path) == [f"p{i:06d}" for i in range(59) if i != 19]
    assert (d / "picks-1.mcap.corrupt").read_bytes() == original


def test_symlink_empty_and_header_only_files_are_refused_untouched(
    finished: Path, tmp_path: Path
) -> None:
    """Fault: ``review repair`` on a symbolic link pointing out of the directory, a 0-byte file
    and a file cut inside its magic. Holds: each is refused with a reason, exit non-zero,
    nothing is written anywhere (the link's target included)."""
    outside = tmp_path / "outside"
    outside.mkdir()
    target = outside / "victim.mcap"
    torn = finished.read_bytes()[: scan_file(finished).chunks[5].offset + 50]
    target.write_bytes(torn)
    d = tmp_path / "picks"
    d.mkdir()
    link = d / "link.mcap.active"
    link.symlink_to(target)
    empty = d / "empty.mcap.active"
    empty.write_bytes(b"")
    magic = d / "magic.mcap"
    magic.write_bytes(b"\x89MCA")
    for path, reason in [
        (link, "a symbolic link (to "),
        (empty, "empty file (0 bytes): nothing to repair"),
        (magic, "holds no MCAP header (4 bytes)"),
    ]:
        r = calwatch("review", "repair", str(path))
        assert r.code != 0 and reason in r.out, (path, r.out, r.err)
    assert target.read_bytes() == torn and link.is_symlink()
    assert empty.read_bytes() == b"" and magic.read_bytes() == b"\x89MCA"
    assert sorted(p.name for p in d.iterdir()) == [
        "empty.mcap.active",
        "link.mcap.active",
        "magic.mcap",
    ]
    assert sorted(p.name for p in outside.iterdir()) == ["victim.mcap"]
    shutil.rmtree(d)
