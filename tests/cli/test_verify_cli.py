"""``calwatch monitor verify`` with the second fiducial, as a user runs it: the registry is
prepared on the virtual cell in process (commission, nudge, alarm, re-anchor), then the command
opens the cell afresh from the config (``sim:demo:21``: the same scene, no fault: the camera
where it was first calibrated)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from monitor.check.capture import open_camera
from monitor.check.checks import CheckRunner
from monitor.check.commission import commission
from monitor.check.reanchor import hand_eye_key, reanchor
from monitor.check.store import Trigger
from monitor.sim.cell import Fault, FaultKind, ManualClock
from monitor.sim.scenarios import register_truth
from registry.core.drift import Verdict
from registry.store import Registry
from registry.version_flags import provisional_reason
from tests.cli.helpers import calwatch
from tests.monitor.cellkit import T0_NS, camera_config, migrated_sqlite
from tests.monitor.reanchorkit import BOARD, random_nudge
from tests.monitor.test_second_fiducial import SECOND, THRESHOLDS

SOURCE = "sim:demo:21"
CONFIG = """
[registry]
db_url = "{url}"

[[monitor.cameras]]
serial = "SIM-DEMO"
lens = "c270-fixed-focus"
source = "{source}"
fiducial = "{fiducial}"
{verify}warn_mm = {warn_mm}
alarm_mm = {alarm_mm}
warn_deg = {warn_deg}
alarm_deg = {alarm_deg}
"""


def _reanchored(tmp_path: Path, *, nudge_ends: bool) -> tuple[str, Registry]:
    """Commission (the camera nudged throughout, or only while commissioning), alarm,
    re-anchor. ``nudge_ends``: the camera is back where the command's fresh cell has it, so
    the re-anchored X is right for it; else the command sees the camera un-nudged, wrong for
    the re-anchored X."""
    url = migrated_sqlite(tmp_path / "calwatch.db")
    clock = ManualClock(T0_NS)
    reg = Registry.open(url, clock=clock)
    cfg = camera_config(source=SOURCE, fiducial=BOARD, verify_fiducial=SECOND, **THRESHOLDS)
    cam = open_camera(
        SOURCE, clock, serial=cfg.serial, fiducial=BOARD, verify_fiducial=cfg.verify_fiducial
    )
    assert cam.cell is not None
    register_truth(reg, cam.cell, cfg.lens)
    delta = random_nudge(np.random.default_rng(3))
    if nudge_ends:
        cam.cell.faults.append(Fault(FaultKind.NUDGE, clock() - 1, clock() + 30 * 10**9, delta))
    commission(cfg, cam, reg, clock(), frames=5)
    if not nudge_ends:
        cam.cell.faults.append(Fault(FaultKind.NUDGE, clock() + 1, None, delta))
    clock.advance(60)
    check = CheckRunner(cfg, cam, reg, clock).run(Trigger.MANUAL, frames=3)
    assert check.outcome.verdict is Verdict.ALARM
    clock.advance(60)
    reanchor(cfg, cam, reg, clock(), frames=4)
    return url, reg


def _config(tmp_path: Path, url: str, *, second: bool = True) -> str:
    verify = f'verify_fiducial = "{SECOND}"\n' if second else ""
    text = CONFIG.format(url=url, source=SOURCE, fiducial=BOARD, verify=verify, **THRESHOLDS)
    path = tmp_path / "calwatch.toml"
    path.write_text(text, encoding="utf-8")
    return str(path)


def _verify(config: str, *extra: str) -> tuple[int, str, str]:
    r = calwatch("--config", config, "monitor", "verify", "--camera", "SIM-DEMO", *extra)
    return r.code, r.out, r.err


def test_verify_with_the_second_fiducial_confirms(tmp_path: Path) -> None:
    url, reg = _reanchored(tmp_path, nudge_ends=True)
    code, out, err = _verify(_config(tmp_path, url), "--frames", "4", "--json")
    assert code == 0, err + out
    data = json.loads(out)
    assert data["confirmed"] and data["passed"] and data["holdout"] is None
    second = data["second_fiducial"]
    assert second["passed"] and second["fiducial"] == SECOND and second["verdict"] == "ok"
    assert len(second["drift_mm"]) == 3 and len(second["drift_deg"]) == 3
    assert provisional_reason(reg, reg.active(hand_eye_key(camera_config()))) is None  # type: ignore[arg-type]
    reg.close()


def test_verify_fails_when_the_second_fiducial_disagrees(tmp_path: Path) -> None:
    url, reg = _reanchored(tmp_path, nudge_ends=False)
    key = hand_eye_key(camera_config())
    events = len(reg.history(key))
    config = _config(tmp_path, url)
    code, out, err = _verify(config, "--frames", "4")
    assert code == 11, err + out
    assert "NOT verified, still provisional" in out
    assert f"second fiducial {SECOND} through hand-eye v2 is off its reference v1" in out
    assert " mm (base x " in out and " deg (base x " in out
    assert len(reg.history(key)) == events  # nothing registered
    assert provisional_reason(reg, reg.active(key)) is not None  # type: ignore[arg-type]
    # Without a second fiducial and without hold-out views there is nothing to verify with.
    code, out, err = _verify(_config(tmp_path, url, second=False))
    assert code == 2 and "verify needs evidence the re-anchor did not use" in err
    assert "circular" in err and "verify_fiducial" in err
    reg.close()


def test_commission_reports_the_second_fiducials_floor(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "calwatch.db")
    with Registry.open(url) as reg:
        cam = open_camera(SOURCE, ManualClock(T0_NS), serial="SIM-DEMO", fiducial=BOARD)
        assert cam.cell is not None
        register_truth(reg, cam.cell, "c270-fixed-focus")
    config = _config(tmp_path, url)
    r = calwatch(
        "--config", config, "monitor", "commission", "--camera", "SIM-DEMO", "--frames", "3"
    )
    assert r.code == 0, r.err
    assert f"second fiducial {SECOND}: fiducial-reference v1 (part verify" in r.out
    assert "verify noise floor (5 frames, worst axis): " in r.out
    r = calwatch(
        "--config", config, "show", "fiducial-reference", "--camera", "SIM-DEMO", "--lens",
        "c270-fixed-focus", "--part", "verify", "--json",
    )  # fmt: skip
    assert r.code == 0, r.err
    assert json.loads(r.out)["version"]["artefact"]["payload"]["fiducial_spec"] == SECOND
