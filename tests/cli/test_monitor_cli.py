"""``calwatch monitor commission|check|history`` as a user runs them, and their bad inputs."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from monitor.check.capture import open_camera
from monitor.sim.scenarios import register_truth
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.monitor.cellkit import FIDUCIAL, migrated_sqlite

CONFIG = """
[registry]
db_url = "{url}"

[monitor]
timezone = "Europe/Berlin"

[[monitor.cameras]]
serial = "SIM-DEMO"
lens = "c270-fixed-focus"
source = "sim:demo"
fiducial = "{fiducial}"
warn_mm = {warn_mm}
alarm_mm = 2.0
warn_deg = 0.5
alarm_deg = 1.0

[[monitor.shifts]]
name = "early"
cron = "0 6 * * *"
"""


def setup_cell(tmp_path: Path, warn_mm: float = 1.0) -> tuple[Path, str]:
    url = migrated_sqlite(tmp_path / "calwatch.db")
    with Registry.open(url) as reg:
        cam = open_camera("sim:demo", time.time_ns, serial="SIM-DEMO", fiducial=FIDUCIAL)
        assert cam.cell is not None
        register_truth(reg, cam.cell, "c270-fixed-focus")
    cfg = tmp_path / "calwatch.toml"
    cfg.write_text(CONFIG.format(url=url, fiducial=FIDUCIAL, warn_mm=warn_mm), encoding="utf-8")
    return cfg, url


def test_commission_check_history(tmp_path: Path) -> None:
    cfg, _ = setup_cell(tmp_path)
    r = calwatch(
        "--config",
        str(cfg),
        "monitor",
        "commission",
        "--camera",
        "SIM-DEMO",
        "--frames",
        "8",
        "--json",
    )
    assert r.code == 0, r.err
    data = json.loads(r.out)
    assert data["version"] == 1 and data["lineage"] == {
        "intrinsics_version": 1,
        "hand_eye_version": 1,
    }
    assert 0 < data["check_floor_translation_mm"] < 1.0
    assert data["warnings"] == []
    r = calwatch("--config", str(cfg), "monitor", "check", "--camera", "SIM-DEMO", "--json")
    assert r.code == 0, r.err
    check = json.loads(r.out)
    assert (
        check["verdict"] == "ok" and check["reference_version"] == 1 and check["frames_used"] == 5
    )
    r = calwatch("--config", str(cfg), "monitor", "check", "--camera", "SIM-DEMO", "--frames", "3")
    assert r.code == 0 and "camera SIM-DEMO: ok" in r.out and "reference v1" in r.out
    r = calwatch("--config", str(cfg), "monitor", "history", "--camera", "SIM-DEMO", "--json")
    rows = json.loads(r.out)
    assert [x["frames_used"] for x in rows] == [3, 5]
    r = calwatch("--config", str(cfg), "monitor", "history", "--camera", "SIM-DEMO")
    assert r.out.splitlines()[0].split()[:3] == ["finished", "trigger", "verdict"]


def test_threshold_below_floor_is_warned_at_commissioning(tmp_path: Path) -> None:
    cfg, _ = setup_cell(tmp_path, warn_mm=0.05)
    r = calwatch(
        "--config", str(cfg), "monitor", "commission", "--camera", "SIM-DEMO", "--frames", "6"
    )
    assert r.code == 0, r.err
    assert "warning: warn_mm = 0.05 mm is below the noise floor" in r.out


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["monitor", "check", "--camera", "NOPE"], "'NOPE' is not in [monitor] cameras"),
        (
            ["monitor", "check", "--camera", "SIM-DEMO", "--frames", "0"],
            "--frames 0: expected an integer from 2 to 100",
        ),
        (["monitor", "commission", "--camera", "SIM-DEMO", "--frames", "1"], "at least 2 frames"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    cfg, _ = setup_cell(tmp_path)
    r = calwatch("--config", str(cfg), *args)
    assert r.code == 1 and message in r.err and r.err.count("\n") == 1, r.err


def test_missing_config_and_unmigrated_db(tmp_path: Path) -> None:
    r = calwatch("--config", str(tmp_path / "none.toml"), "monitor", "check", "--camera", "X")
    assert r.code == 1 and "does not exist" in r.err
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        CONFIG.format(url=f"sqlite:///{tmp_path}/empty.db", fiducial=FIDUCIAL, warn_mm=1.0),
        encoding="utf-8",
    )
    r = calwatch("--config", str(cfg), "monitor", "history", "--camera", "SIM-DEMO")
    assert r.code == 1 and "calwatch db upgrade" in r.err
    assert not (tmp_path / "empty.db").exists()


def test_commission_without_calibration_is_refused(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "calwatch.db")
    cfg = tmp_path / "calwatch.toml"
    cfg.write_text(CONFIG.format(url=url, fiducial=FIDUCIAL, warn_mm=1.0), encoding="utf-8")
    r = calwatch("--config", str(cfg), "monitor", "commission", "--camera", "SIM-DEMO")
    assert r.code == 1 and "has no active intrinsics" in r.err, r.err
    with Registry.open(url) as reg:
        assert reg.streams() == []
