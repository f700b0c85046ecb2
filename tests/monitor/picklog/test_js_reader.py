"""The independent reader (@mcap/core, node) opens calwatch's files, finished and repaired,
decodes every message with the file's own schemas and agrees with the statistics."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from prometheus_client import CollectorRegistry

from monitor.picklog import PickLogger, Topics, repair_file, verify_file
from monitor.picklog.scan import scan_file
from tests.monitor.picklog import synth


def make_file(d: Path, n: int, serials: tuple[str, ...] = ("cam0",)) -> Path:
    rng = np.random.default_rng(21)
    cals = [synth.calibration(s) for s in serials]
    with PickLogger(
        d, cals, registry=CollectorRegistry(), max_queued_frames=100, max_frame_wait_s=None
    ) as lg:
        for i in range(n):
            lg.log(synth.pick(i, rng, serial=serials[i % len(serials)], with_frame=i % 4 != 3))
    (f,) = sorted(d.glob("*.mcap"))
    return f


def check_against_statistics(out: dict[str, Any]) -> None:
    assert out["returncode"] == 0, out
    stats = out["statistics"]
    assert stats is not None
    assert out["messages"] == stats["message_count"]
    assert out["counts"] == stats["channel_message_counts"]
    assert out["image_bytes"] > 0


def test_finished_file_in_both_js_readers(tmp_path: Path, node_reader: Any) -> None:
    f = make_file(tmp_path, 9, ("cam0", "cam1"))
    py = verify_file(f)
    assert py.ok
    for mode in ("indexed", "stream"):
        out = node_reader(mode, f)
        check_against_statistics(out)
        assert out["counts"] == py.counts
        assert out["attachments"] == 2 and out["metadata"] == 3
        picks = out["picks"]
        assert sorted(p["pick_id"] for p in picks.values()) == [f"p{i:06d}" for i in range(9)]
        assert all(sorted(p["topics"]) == sorted(p["expected_topics"]) for p in picks.values())
    assert out["done"] is True
    with_frame_cam1 = [i for i in range(9) if i % 2 == 1 and i % 4 != 3]
    assert out["counts"][Topics.image("cam1")] == len(with_frame_cam1)


def test_repaired_file_in_both_js_readers(tmp_path: Path, node_reader: Any) -> None:
    f = make_file(tmp_path, 6)
    c = scan_file(f).chunks[4]
    torn = tmp_path / "torn.mcap.active"
    torn.write_bytes(f.read_bytes()[: c.offset + c.length // 2])
    before = node_reader("indexed", torn)
    assert before["returncode"] == 1 and before["error"]  # no summary: the indexed reader refuses
    repair_file(torn)
    for mode in ("indexed", "stream"):
        out = node_reader(mode, torn)
        check_against_statistics(out)
        assert sorted(p["pick_id"] for p in out["picks"].values()) == [
            f"p{i:06d}" for i in range(3)
        ]


def test_garbage_is_an_error_in_the_js_reader_too(tmp_path: Path, node_reader: Any) -> None:
    f = tmp_path / "g.mcap"
    f.write_bytes(b"not mcap" * 10)
    assert node_reader("indexed", f)["returncode"] == 1
