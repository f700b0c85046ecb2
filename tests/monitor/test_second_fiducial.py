"""Verifying a re-anchored X with a second fiducial on the virtual cell: the camera nudged
(2 mm / 0.5 deg) and re-anchored brings the second fiducial back onto its commissioned
reference, the uncorrected X shows the nudge; a re-anchor after the *fiducial* moved (not the
camera) is wrong, the main fiducial cannot tell (circular), the second fiducial can."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from monitor.check.commission import reference_key
from monitor.check.reanchor import hand_eye_key
from monitor.check.second_fiducial import (
    SecondFiducial,
    SecondFiducialNotCommissioned,
    check_second_fiducial,
    second_reference,
)
from monitor.check.verify import confirm_verified, measured_hand_eye
from registry.artefacts import ArtefactVersion
from registry.core.drift import Verdict
from registry.history import Action
from registry.version_flags import provisional_reason
from tests.monitor.reanchorkit import Cell, make_cell, nudge_fault, random_nudge

SECOND = "charuco:6x4:0.025:0.018:DICT_5X5_50"
"""A 150 x 100 mm ChArUco board below the demo's, another dictionary (15 corners: its view
dependent bias is ~0.2 deg and ~0.7 mm, against the demo board's ~0.02 deg and ~0.1 mm)."""
THRESHOLDS = {"warn_mm": 1.0, "alarm_mm": 2.0, "warn_deg": 0.3, "alarm_deg": 0.6}
"""Above the second fiducial's floor (a threshold it cannot hold is warned at commissioning)."""
FRAMES = 4


def _cell(tmp_path: Path, seed: int = 21) -> Cell:
    return make_cell(
        tmp_path,
        "demo",
        seed,
        verify_fiducial=SECOND,
        commission_frames=5,
        thresholds=THRESHOLDS,
    )


def _second(cell: Cell, through: ArtefactVersion) -> SecondFiducial:
    reg = cell.registry
    ref = second_reference(reg, cell.cfg, 1)
    assert ref is not None
    cell.clock.advance(60)
    return check_second_fiducial(
        cell.cfg, cell.camera, reg, through, ref, cell.clock(), frames=FRAMES
    )


def test_commissioning_registers_the_second_reference_apart(tmp_path: Path) -> None:
    cell = _cell(tmp_path)
    reg = cell.registry
    main = reg.active(reference_key(cell.cfg))
    second = reg.active(reference_key(cell.cfg, verify=True))
    assert main is not None and second is not None
    assert main.artefact.payload.fiducial_spec == cell.cfg.fiducial  # type: ignore[union-attr]
    assert second.artefact.payload.fiducial_spec == SECOND  # type: ignore[union-attr]
    assert main.artefact.lineage == second.artefact.lineage
    assert (main.version, second.version) == (1, 1)
    reg.close()


def test_nudged_camera_reanchored_passes_and_confirms(tmp_path: Path) -> None:
    cell = _cell(tmp_path)
    reg = cell.registry
    cell.add(nudge_fault(cell, random_nudge(np.random.default_rng(3))))
    assert cell.check().outcome.verdict is Verdict.ALARM
    done = cell.reanchor()
    # Re-anchoring used the fiducial only: its lineage names the main reference.
    assert done.result.version.artefact.lineage.fiducial_reference_version == 1
    assert len(reg.versions(reference_key(cell.cfg, verify=True))) == 1
    provisional = done.result.version
    stale = _second(cell, reg.get(hand_eye_key(cell.cfg), 1))
    assert not stale.passed and stale.outcome.verdict is Verdict.ALARM  # shows the nudge
    assert stale.outcome.drift is not None and stale.outcome.drift.translation_mm > 1.0
    good = _second(cell, provisional)
    assert good.passed, good.problems
    assert measured_hand_eye(reg, provisional).version == 1
    verified = confirm_verified(reg, provisional, second=good)
    assert verified.event is not None and verified.event.action is Action.CONFIRM
    assert verified.event.reason.startswith("verified: second fiducial " + SECOND)
    assert provisional_reason(reg, reg.active(hand_eye_key(cell.cfg))) is None  # type: ignore[arg-type]
    reg.close()


def test_reanchor_after_the_fiducial_moved_fails_verify(tmp_path: Path) -> None:
    cell = _cell(tmp_path)
    reg = cell.registry
    moved = random_nudge(np.random.default_rng(4))
    sim = cell.sim
    sim.T_base_fid = sim.T_base_fid @ type(moved)("fid", "fid", moved.matrix)
    assert cell.check().outcome.verdict is Verdict.ALARM
    provisional = cell.reanchor().result.version
    # Without the second fiducial nothing tells: the fiducial agrees with the X made from it.
    assert cell.check().outcome.verdict is Verdict.OK
    second = _second(cell, provisional)
    assert not second.passed and second.measured
    assert "off its reference v1" in second.problems[0] and " mm (base x " in second.problems[0]
    done = confirm_verified(reg, provisional, second=second)
    assert done.event is None and not done.passed
    assert provisional_reason(reg, reg.active(hand_eye_key(cell.cfg))) is not None  # type: ignore[arg-type]
    reg.close()


def test_second_reference_through_another_hand_eye_is_refused(tmp_path: Path) -> None:
    cell = _cell(tmp_path)
    with pytest.raises(SecondFiducialNotCommissioned, match="through hand-eye v1"):
        second_reference(cell.registry, cell.cfg, 2)
    cell.registry.close()
