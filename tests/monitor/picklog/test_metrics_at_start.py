"""The pick log's labelled counters exist at 0 from the start, so ``increase()`` sees the first
drop (a counter that first appears with its first increment has no earlier sample)."""

from __future__ import annotations

from pathlib import Path

from prometheus_client import CollectorRegistry

from monitor.picklog import DropReason, PickLogger
from monitor.picklog.metrics import PICK_DROP_REASONS
from tests.monitor.picklog import synth


def counters(reg: CollectorRegistry, camera: str) -> dict[str, float | None]:
    out: dict[str, float | None] = {
        "logged": reg.get_sample_value("calwatch_picks_logged_total", {"camera": camera}),
        "duplicate": reg.get_sample_value("calwatch_picks_duplicate_total", {"camera": camera}),
    }
    for r in DropReason:
        out[f"frames/{r.value}"] = reg.get_sample_value(
            "calwatch_pick_frames_dropped_total", {"camera": camera, "reason": r.value}
        )
    for r in PICK_DROP_REASONS:
        out[f"picks/{r.value}"] = reg.get_sample_value(
            "calwatch_picks_dropped_total", {"camera": camera, "reason": r.value}
        )
    return out


def test_counters_of_known_cameras_start_at_zero(tmp_path: Path) -> None:
    reg = CollectorRegistry()
    with PickLogger(tmp_path, [synth.calibration("cam0")], registry=reg) as lg:
        assert set(counters(reg, "cam0").values()) == {0.0}, counters(reg, "cam0")
        assert set(counters(reg, "cam1").values()) == {None}
        # A camera whose calibration arrives later is exported when it does.
        lg.set_calibrations([synth.calibration("cam0"), synth.calibration("cam1")])
        assert set(counters(reg, "cam1").values()) == {0.0}, counters(reg, "cam1")
    # late/encode_error cost only the frame: no whole-pick series for them.
    assert (
        reg.get_sample_value("calwatch_picks_dropped_total", {"camera": "cam0", "reason": "late"})
        is None
    )
