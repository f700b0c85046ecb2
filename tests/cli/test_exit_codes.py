"""Exit codes a script can act on (issue 12): one table (:mod:`cli.exit_codes`), the same for
every command that reports a verdict, documented in ``--help`` and docs/cli.md."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from cli.exit_codes import ExitCode
from monitor.capture import open_camera
from monitor.sim.cell import Fault, FaultKind
from registry.core.frames import FramedTransform, T_from_R_t
from registry.io.calwatch_json import dump_artefact
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.cli.test_monitor_cli import setup_cell
from tests.monitor.cellkit import FIDUCIAL, migrated_sqlite
from tests.registry import factories as f

REPO = Path(__file__).resolve().parents[2]
CLI_DOC = (REPO / "docs" / "cli.md").read_text(encoding="utf-8")
CAMERA = "SIM-DEMO"


@dataclass(frozen=True)
class Cell:
    """A commissioned virtual cell (warn 1 mm, alarm 2 mm) and its config text."""

    tmp: Path
    config: Path

    def with_source(self, name: str, source: str) -> Path:
        path = self.tmp / f"{name}.toml"
        text = self.config.read_text(encoding="utf-8")
        path.write_text(text.replace('source = "sim:demo"', f'source = "{source}"'))
        return path

    def nudged(self, name: str, dx_m: float, frames: int = 5) -> Path:
        """A config whose camera reads frames of the cell with the camera moved by ``dx_m``."""
        cam = open_camera("sim:demo", time.time_ns, serial=CAMERA, fiducial=FIDUCIAL)
        assert cam.cell is not None
        delta = FramedTransform("cam", "camnew", T_from_R_t(np.eye(3), np.array([dx_m, 0, 0])))
        cam.cell.faults.append(Fault(FaultKind.NUDGE, 0, delta=delta))
        d = self.tmp / name
        d.mkdir()
        for i in range(frames):
            cv2.imwrite(str(d / f"f{i}.png"), cam.cell.grab().image)
        return self.with_source(name, f"files:{d}/*.png")


@pytest.fixture(scope="module")
def cell(tmp_path_factory: pytest.TempPathFactory) -> Cell:
    tmp = tmp_path_factory.mktemp("exit")
    cfg, _ = setup_cell(tmp)
    r = calwatch("--config", str(cfg), "monitor", "commission", "--camera", CAMERA)
    assert r.code == 0, r.err
    return Cell(tmp, cfg)


def check(config: Path) -> tuple[int, dict[str, object]]:
    r = calwatch("--config", str(config), "monitor", "check", "--camera", CAMERA, "--json")
    return r.code, json.loads(r.out)


def test_check_ok_exits_0(cell: Cell) -> None:
    code, out = check(cell.config)
    assert (code, out["verdict"]) == (0, "ok")


def test_check_warn_exits_10(cell: Cell) -> None:
    code, out = check(cell.nudged("warn", 0.0015))
    assert (code, out["verdict"]) == (ExitCode.WARN, "warn"), out
    assert out["id"] is not None  # printed and stored before the exit


def test_check_alarm_exits_11(cell: Cell) -> None:
    code, out = check(cell.nudged("alarm", 0.004))
    assert (code, out["verdict"]) == (ExitCode.ALARM, "alarm"), out


def test_check_failed_exits_12(cell: Cell) -> None:
    code, out = check(cell.with_source("gone", f"files:{cell.tmp}/no-such-dir/*.png"))
    assert (code, out["verdict"], out["reason"]) == (
        ExitCode.FAILED,
        "failed",
        "camera-unavailable",
    )


def test_check_uncommissioned_exits_13(tmp_path: Path) -> None:
    cfg, _ = setup_cell(tmp_path)
    r = calwatch("--config", str(cfg), "monitor", "check", "--camera", CAMERA)
    assert r.code == ExitCode.UNCOMMISSIONED, r.err
    assert f"camera {CAMERA}: uncommissioned" in r.out


def test_the_console_script_exits_with_the_verdict(cell: Cell) -> None:
    """The real entry point (``sys.exit(run_mapped(cli))``) in a subprocess, human output."""
    cfg = cell.nudged("alarm-subprocess", 0.004)
    res = subprocess.run(
        [sys.executable, "-m", "cli", "--config", str(cfg), "monitor", "check", "--camera", CAMERA],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert res.returncode == 11, res.stderr
    assert f"camera {CAMERA}: alarm" in res.stdout and "Traceback" not in res.stderr


def test_status_exits_10_when_an_active_calibration_is_stale(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "r.db")
    with Registry.open(url) as reg:
        reg.register(f.intrinsics())
        reg.register(f.hand_eye(intrinsics_version=1))
    r = calwatch("--db", url, "status")
    assert r.code == 0, r.err
    src = tmp_path / "i2.json"
    src.write_text(dump_artefact(f.intrinsics(1201.0)))
    assert calwatch("--db", url, "register", "intrinsics", "--camera", f.CAMERA, "--lens",
                    f.LENS, str(src)).code == 0  # fmt: skip
    r = calwatch("--db", url, "status", "--json")
    assert r.code == ExitCode.WARN, r.err
    assert any(s["stale"] for s in json.loads(r.out))


def test_gate_failure_exits_11(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "r.db")
    src = tmp_path / "bad.json"
    src.write_text(dump_artefact(f.intrinsics(rms_px=0.9)))
    key = ["--camera", f.CAMERA, "--lens", f.LENS]
    r = calwatch("--db", url, "register", "intrinsics", *key, str(src))
    assert r.code == ExitCode.ALARM and "fails acceptance gate" in r.err, r.err
    r = calwatch("--db", url, "register", "intrinsics", *key, str(src), "--no-activate")
    assert r.code == 0, r.err  # stored as asked; nothing was refused


def test_every_code_is_in_help_and_the_cli_reference() -> None:
    help_text = calwatch("monitor", "check", "--help").out
    top = calwatch("--help").out
    for code in ExitCode:
        name = code.name.lower()
        assert f"{code.value} {name}" in " ".join(help_text.split()), (code, help_text)
        assert f"{code.value} {name}" in " ".join(top.split()), code
        assert re.search(rf"^\| {code.value} \| `{name}` \|", CLI_DOC, flags=re.M), code
