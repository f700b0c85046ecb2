"""Fault: capture times the pick log cannot store. A pick with ``time_ns`` >= 2^64 (or >= 2^63,
before 2000, a day ahead of the clock) is refused at the HTTP and in-process boundary, and a pick
whose time the MCAP encoder refuses anyway costs that pick only: later picks are written, the
file is finished at close, and the loss is logged and counted."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from prometheus_client import CollectorRegistry

from monitor.picklog import InvalidPick, PickLogger, read_picks, verify_file
from tests.faults.picklog_kit import ingest, record
from tests.monitor.picklog import synth


@pytest.mark.parametrize(
    ("time_ns", "expected"),
    [
        (2**64, "less than or equal to 9223372036854775807"),
        (2**63, "less than or equal to 9223372036854775807"),
        (5, "greater than or equal to 946684800000000000"),
        (1.76e18, "valid integer"),
    ],
)
def test_http_refuses_a_time_out_of_int64_and_later_picks_are_written(
    tmp_path: Path, time_ns: object, expected: str
) -> None:
    """Fault: POST a pick whose time_ns is past int64 (or before 2000, or a float). Holds: 422
    naming the field and range; the picks after it are acknowledged, written and the file is
    finished (no ``.mcap.active``) with each of them."""
    with ingest(tmp_path) as ing:
        bad = ing.post(record(0, time_ns=time_ns))
        assert bad.status_code == 422, bad.text
        assert "time_ns" in bad.text and expected in bad.text, bad.text
        for i in range(1, 6):
            assert ing.post(record(i)).status_code == 202
    assert not list(ing.directory.glob("*.active"))
    (f,) = ing.directory.glob("*.mcap")
    assert verify_file(f).ok
    assert [p.record.pick_id for p in read_picks(f)] == [f"f-{i:04d}" for i in range(1, 6)]


def test_a_time_far_ahead_of_the_clock_is_refused(tmp_path: Path) -> None:
    """Fault: a pick stamped two days ahead of the host clock (a sender whose clock is wrong).
    Holds: InvalidPick naming how far ahead; nothing is queued."""
    clock = synth.T0_NS
    with PickLogger(
        tmp_path, [synth.calibration()], registry=CollectorRegistry(), clock=lambda: clock
    ) as lg:
        p = dataclasses.replace(
            synth.pick(0, np.random.default_rng(1), with_frame=False),
            time_ns=synth.T0_NS + 2 * 86400 * 10**9,
        )
        with pytest.raises(InvalidPick, match=r"172800 s ahead of this host's clock"):
            lg.log(p)
        assert lg.queue_depth == 0


def test_a_pick_the_encoder_refuses_costs_only_that_pick(tmp_path: Path) -> None:
    """Fault: a pick whose time the MCAP encoder cannot pack (>= 2^64) reaches the writer (here
    by bypassing the Pick's own validation, as a future bug could). Holds: it is dropped,
    counted (write errors, picks dropped reason ``invalid``) and logged; every pick before and
    after it is in a finished, verified file; close() finishes without error."""
    rng = np.random.default_rng(2)
    reg = CollectorRegistry()
    lg = PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=reg,
        max_frame_wait_s=None,
        max_clock_ahead_s=1e12,  # no clock window: the bad time reaches the writer
    )
    bad = synth.pick(3, rng)
    object.__setattr__(bad, "time_ns", 2**64)  # past the boundary check on purpose
    for i in range(8):
        lg.log(bad if i == 3 else synth.pick(i, rng))
    lg.close()
    assert (
        reg.get_sample_value(
            "calwatch_picks_dropped_total", {"camera": "cam0", "reason": "invalid"}
        )
        == 1
    )
    assert reg.get_sample_value("calwatch_pick_log_write_errors_total") == 1
    assert reg.get_sample_value("calwatch_picks_logged_total", {"camera": "cam0"}) == 7
    assert reg.get_sample_value("calwatch_pick_log_writable") == 1
    assert not list(tmp_path.glob("*.active"))
    files = sorted(tmp_path.glob("*.mcap"))
    assert len(files) == 2 and all(verify_file(f).ok for f in files)
    ids = [p.record.pick_id for f in files for p in read_picks(f)]
    assert ids == [f"p{i:06d}" for i in range(8) if i != 3]
