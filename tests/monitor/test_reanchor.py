"""Re-anchoring on the virtual cell: nudge 2 mm / 0.5 deg, alarm, re-anchor, verify; the
corrected X within 3 sigma of the truth (5 seeds per setup here; 20 in bench_reanchor)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from monitor.check.commission import ProvisionalHandEye, commission
from monitor.check.reanchor import METHOD, NoConfirmedDrift, hand_eye_key
from monitor.check.verify import verify_holdout
from registry.calibrate.batch_detect import detect_images
from registry.core.drift import Verdict
from registry.core.handeye import observation_from_corners
from registry.core.holdout_check import Expected, check_holdout
from registry.history import Action
from registry.version_flags import provisional_reason, stream_status
from tests.monitor.reanchorkit import holdout_inputs, make_cell, nudge_fault, random_nudge

THREE_SIGMA_6DOF = float(chi2.ppf(0.9973, 6))


@pytest.mark.parametrize("scenario", ["demo", "demo-eye-in-hand"])
@pytest.mark.parametrize("seed", range(5))
def test_reanchored_x_is_within_three_sigma_of_truth(
    tmp_path: Path, scenario: str, seed: int
) -> None:
    cell = make_cell(tmp_path, scenario, seed)
    cell.add(nudge_fault(cell, random_nudge(np.random.default_rng(1000 + seed))))
    assert cell.check().outcome.verdict is Verdict.ALARM
    done = cell.reanchor()
    truth = cell.sim.X_at(cell.clock())
    assert done.reanchored.mahalanobis(truth) < THREE_SIGMA_6DOF
    v = done.result.version
    assert v.artefact.payload.provisional is True  # type: ignore[union-attr]
    assert v.artefact.measured.method == METHOD  # type: ignore[union-attr]
    lin = v.artefact.lineage
    assert (lin.previous_hand_eye_version, lin.fiducial_reference_version) == (1, 1)
    assert lin.check_id == done.check.id
    # The next check goes through the new X against the original reference: ok again.
    after = cell.check()
    assert after.outcome.verdict is Verdict.OK and after.record.reference_version == 1
    cell.registry.close()


def test_provisional_until_verified_and_a_second_move_still_alarms(tmp_path: Path) -> None:
    cell = make_cell(tmp_path, "demo", 11)
    key = hand_eye_key(cell.cfg)
    old_X = cell.registry.active(key).artefact.payload.transform  # type: ignore[union-attr]
    cell.add(nudge_fault(cell, random_nudge(np.random.default_rng(5))))
    cell.check()
    done = cell.reanchor()
    reg = cell.registry
    assert provisional_reason(reg, done.result.version) is not None
    assert any(s.provisional for s in stream_status(reg) if s.key == key)
    with pytest.raises(ProvisionalHandEye):  # a reference through it would hide the drift
        commission(cell.cfg, cell.camera, reg, cell.clock(), frames=3)
    # The un-corrected X fails the same hold-out views the corrected one passes.
    inputs = holdout_inputs(cell, tmp_path / "holdout")
    obs = [
        observation_from_corners(d.detection.image_points, d.detection.object_points, inputs.camera)
        for d in detect_images(inputs.images, inputs.spec)
        if d.detection is not None
    ]
    stale = check_holdout(
        inputs.setup, inputs.poses, obs, old_X, inputs.camera, Expected(0.2, 0.02, 0.15)
    )
    assert not stale.passed and stale.problems
    verified = verify_holdout(reg, cell.cfg.serial, cell.cfg.lens, inputs)
    assert verified.holdout.passed and verified.event is not None
    assert verified.event.action is Action.CONFIRM and verified.event.reason.startswith("verified:")
    assert provisional_reason(reg, reg.active(key)) is None  # type: ignore[arg-type]
    # A second knock after re-anchoring is still seen against the original reference.
    cell.add(nudge_fault(cell, random_nudge(np.random.default_rng(6))))
    assert cell.check().outcome.verdict is Verdict.ALARM
    reg.close()


def test_no_reanchor_without_a_confirmed_drift(tmp_path: Path) -> None:
    cell = make_cell(tmp_path, "demo", 2)
    assert cell.check().outcome.verdict is Verdict.OK
    with pytest.raises(NoConfirmedDrift, match="was ok"):
        cell.reanchor()
    assert len(cell.registry.versions(hand_eye_key(cell.cfg))) == 1
    cell.registry.close()


def test_activate_with_reason_confirms_the_active_provisional_version(tmp_path: Path) -> None:
    cell = make_cell(tmp_path, "demo", 3)
    cell.add(nudge_fault(cell, random_nudge(np.random.default_rng(7))))
    cell.check()
    v = cell.reanchor().result.version
    event = cell.registry.activate(v.key, v.version, reason="checked with a touch probe")
    assert event.action is Action.CONFIRM and event.from_version == event.to_version == v.version
    assert provisional_reason(cell.registry, cell.registry.active(v.key)) is None  # type: ignore[arg-type]
    cell.registry.close()
