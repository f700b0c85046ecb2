"""``calwatch demo``: the whole calwatch story on the virtual cell and the embedded defaults.

1. Calibrate intrinsics from rendered ChArUco views, and hand-eye (eye-to-hand) from robot poses
   in KUKA format (mm) plus views of a board on the flange; register both with their measured
   residuals and write the HTML reports.
2. Commission the cell's fixed fiducial through that calibration.
3. Start the real daemon (a subprocess: scheduler, /metrics, HTTP API) with accelerated shifts
   and see the checks come back ``ok``; log simulated picks to MCAP through the pick logger.
4. Nudge the camera (2 mm, 0.5 deg) in the daemon's virtual cell: the next check alarms and
   /metrics shows it.
5. Re-anchor X from the fiducial (a provisional hand-eye version, in seconds instead of a
   stopped cell): the next check, through the re-anchored X against the original reference, is
   ``ok`` again.
6. Verify the re-anchored X with evidence it did not use: a hold-out check from 3 robot poses of
   the calibration board; it passes and confirms the version.
7. Optionally, at the next planned stop: recalibrate the hand-eye under the moved camera and
   register it: the monitor reports ``uncommissioned`` (never a false drift alarm),
   re-commissioning brings it back to ``ok``; the registry still answers which calibration was
   active before the recalibration.

Everything is written under one work directory: the SQLite registry, datasets, reports, MCAP
pick logs and the daemon's config and log.
"""

from __future__ import annotations

import contextlib
import json
import logging
import shutil
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from prometheus_client import CollectorRegistry

from monitor.check.calibration import load_snapshot
from monitor.check.capture import open_camera, open_configured_camera
from monitor.check.commission import commission
from monitor.check.store import list_checks
from monitor.config import MonitorSettings, load_section
from monitor.daemon.pick_service import pick_calibration
from monitor.demo.interrupts import signals_ignored, stop_signals_interrupt
from monitor.demo.picks import log_demo_picks
from monitor.demo.quick_fix import HOLDOUT_VIEWS, reanchor_step, verify_step
from monitor.picklog.index import PickIndex
from monitor.sim.cell import Fault, FaultKind
from monitor.sim.dataset import (
    HandEyeOptions,
    generate_hand_eye_dataset,
    generate_intrinsics_dataset,
)
from monitor.sim.robot import Rig
from registry.artefacts import (
    Artefact,
    ArtefactKind,
    IntrinsicsPayload,
    StreamKey,
)
from registry.calibrate.hand_eye import hand_eye_artefact, inputs_from_files, run_hand_eye
from registry.calibrate.intrinsics import intrinsics_artefact, run_intrinsics
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.handeye import RobotNoise
from registry.core.mount import Setup
from registry.core.poses import PoseFormat, Units
from registry.core.rotations import R_from_rotvec
from registry.core.targets import parse_target_spec
from registry.db.engine import make_engine
from registry.db.migrate import upgrade
from registry.history import RegisterResult
from registry.io.images import list_images
from registry.io.intrinsics_file import camera_model_from_payload
from registry.registration import register_solution
from registry.report.hand_eye import add_hand_eye_section
from registry.report.html import HtmlReport
from registry.report.intrinsics import add_intrinsics_section
from registry.report.provenance import add_provenance, provenance_of_version
from registry.store import Registry

__all__ = ["DemoSummary", "register_step", "run_demo"]

log = logging.getLogger(__name__)

MARKER = ".calwatch-demo"
SERIAL = "SIM-DEMO-01"
LENS = "c270-fixed-focus"
# A 240 mm ChArUco board (8x8 squares of 30 mm): on this 640x480 camera at 0.6 m its rotation
# floor is ~6x below an 80 mm single marker's (bench_fiducial --kinds).
FIDUCIAL = "charuco:8x8:0.03:0.022:DICT_4X4_50"
BOARD = "charuco:5x7:0.04:0.02:DICT_6X6_250"
# A knocked camera: 2 mm and 0.5 deg (the fiducial 0.6 m away then appears ~7 mm off).
NUDGE_MM = (2.0, 0.0, 0.0)
NUDGE_DEG = (0.0, 0.5, 0.0)
CHECK_EVERY_S = 2.0


@dataclass
class DemoSummary:
    """Where everything is, and what happened (for the CLI to print)."""

    workdir: Path
    db_url: str
    config: Path
    reports: list[Path] = field(default_factory=list)
    pick_dir: Path | None = None
    metrics_url: str = ""
    steps: list[str] = field(default_factory=list)
    verdicts: list[str] = field(default_factory=list)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _prepare(workdir: Path) -> None:
    if workdir.exists() and any(workdir.iterdir()):
        if not (workdir / MARKER).exists():
            raise FileExistsError(
                f"{workdir} exists and is not a calwatch demo directory: choose another --workdir"
            )
        shutil.rmtree(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / MARKER).write_text("calwatch demo work directory (safe to delete)\n")


def _config(workdir: Path, db_url: str, port: int) -> Path:
    path = workdir / "calwatch.toml"
    path.write_text(
        f"""# Written by `calwatch demo`: the virtual cell on the embedded defaults.
[registry]
db_url = "{db_url}"

[monitor]
timezone = "UTC"

[[monitor.cameras]]
serial = "{SERIAL}"
lens = "{LENS}"
source = "sim:demo"
fiducial = "{FIDUCIAL}"
frames_per_check = 5
# Above the noise floor of this board on this 640x480 camera at 0.6 m (commissioning reports
# it: ~0.5 mm / 0.1 deg; a single 80 mm marker's is ~1 mm / 0.5 deg).
warn_mm = 1.0
alarm_mm = 2.0
warn_deg = 0.15
alarm_deg = 0.3

[[monitor.shifts]]
name = "early"
cron = "0 6 * * *"

[daemon]
host = "127.0.0.1"
port = {port}
check_every_s = {CHECK_EVERY_S}

[picklog]
# The daemon's own pick log (every check's frames); the demo's picks go to picks/.
directory = "{workdir / "daemon-picks"}"
"""
    )
    return path


class _Daemon:
    """The real daemon as a subprocess, and the few HTTP calls the demo makes."""

    def __init__(self, config: Path, port: int, logfile: Path) -> None:
        self.base = f"http://127.0.0.1:{port}"
        self._log = logfile.open("w")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "cli", "--config", str(config), "daemon"],
            stdout=self._log,
            stderr=subprocess.STDOUT,
        )

    def get(self, path: str) -> str:
        with urllib.request.urlopen(self.base + path, timeout=10) as r:
            return str(r.read().decode())

    def post(self, path: str, body: dict[str, Any]) -> Any:
        req = urllib.request.Request(
            self.base + path, json.dumps(body).encode(), {"Content-Type": "application/json"}
        )
        with urllib.request.urlopen(req, timeout=60) as r:
            return json.loads(r.read().decode())

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the daemon exited with {self.proc.returncode}; see its log")
            try:
                self.get("/healthz")
                return
            except (urllib.error.URLError, ConnectionError, TimeoutError):
                time.sleep(0.3)
        raise TimeoutError(f"the daemon did not answer on {self.base} within {timeout_s:.0f} s")

    def verdict(self) -> str:
        for line in self.get("/metrics").splitlines():
            if line.startswith("calwatch_check_verdict{") and line.endswith(" 1.0"):
                return line.split('verdict="', 1)[1].split('"', 1)[0]
        return "none"

    def wait_verdict(self, wanted: set[str], timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        v = self.verdict()
        while v not in wanted and time.monotonic() < deadline:
            time.sleep(0.5)
            v = self.verdict()
        return v

    def stop(self) -> int:
        self.proc.terminate()
        try:
            code = self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        self._log.close()
        return code


def register_step(
    reg: Registry,
    artefact: Artefact,
    diagnostics: Sequence[Mapping[str, str]],
    *,
    reason: str,
    dataset_hash: str,
) -> RegisterResult:
    """Register one of the demo's solutions under the registration policy, as ``calibrate
    --register`` does: error diagnostics or a failed gate stop the demo (raised), never a
    calibration the monitor would then trust."""
    return register_solution(
        reg, artefact, diagnostics, reason=reason, dataset_hash=dataset_hash
    ).accepted()


def _calibrate(
    reg: Registry,
    work: Path,
    rig: Rig,
    info: Any,
    say: Callable[[str], None],
    tag: str,
    seed: int,
    with_intrinsics: bool,
    summary: DemoSummary,
) -> None:
    spec = parse_target_spec(BOARD)
    if with_intrinsics:
        d = work / "datasets" / "intrinsics"
        generate_intrinsics_dataset(d, info, spec, 15, seed)
        run = run_intrinsics(list_images(d), spec)
        sol = run.solution
        res = register_step(
            reg,
            intrinsics_artefact(run, SERIAL, LENS),
            run.diagnostics,
            reason="demo: calibrated",
            dataset_hash=run.dataset_hash,
        )
        rep = HtmlReport(f"calwatch demo: intrinsics of {SERIAL}")
        add_provenance(rep, provenance_of_version(res.version, BOARD, time.time_ns()))
        add_intrinsics_section(rep, sol, reg.gates)
        summary.reports.append(rep.write(work / "report-intrinsics.html"))
        say(
            f"   intrinsics v{res.version.version}: fx {sol.K[0, 0]:.2f} px (true "
            f"{info.intrinsics.K[0, 0]:.2f}), RMS {sol.rms_px:.3f} px, {sol.quality.value}"
        )
    he_dir = work / "datasets" / f"hand-eye-{tag}"
    fmt = PoseFormat.from_name("kuka")
    generate_hand_eye_dataset(
        he_dir,
        info,
        spec,
        HandEyeOptions(Setup.EYE_TO_HAND, 15, fmt, Units.MM, 0.05, 0.01),
        seed + 1,
        rig=rig,
    )
    key = StreamKey(kind=ArtefactKind.INTRINSICS, camera=SERIAL, lens=LENS)
    active = reg.active(key)
    assert active is not None and isinstance(active.artefact.payload, IntrinsicsPayload)
    camera = camera_model_from_payload(active.artefact.payload)
    inputs = inputs_from_files(
        Setup.EYE_TO_HAND, he_dir, he_dir / "poses.csv", fmt, Units.MM, spec, camera
    )
    run_he = run_hand_eye(inputs, robot_noise=RobotNoise(0.05, 0.01))
    r = run_he.result
    res = register_step(
        reg,
        hand_eye_artefact(
            run_he,
            SERIAL,
            LENS,
            robot="sim-kuka",
            cell="demo-cell",
            intrinsics_version=active.version,
        ),
        [d.to_dict() for d in r.diagnostics],
        reason=f"demo: hand-eye ({tag})",
        dataset_hash=run_he.dataset_hash,
    )
    rep = HtmlReport(f"calwatch demo: hand-eye of {SERIAL} ({tag})")
    add_provenance(rep, provenance_of_version(res.version, BOARD, time.time_ns()))
    add_hand_eye_section(rep, run_he, reg.gates)
    summary.reports.append(rep.write(work / f"report-hand-eye-{tag}.html"))
    dt, dr = r.transform.distance_to(rig.X)
    say(
        f"   hand-eye v{res.version.version} ({r.selected.method}): error vs truth "
        f"{dt * 1e3:.2f} mm / {np.degrees(dr):.3f} deg, consistency "
        f"{r.residuals.consistency_mean_mm:.2f} mm; gates {res.report.grade.value}"
    )


def _commission(
    reg: Registry, config: Path, faults: list[Fault], say: Callable[[str], None]
) -> None:
    cfg = load_section(MonitorSettings, config).cameras[0]
    with open_configured_camera(cfg) as cam:
        assert cam.cell is not None
        cam.cell.faults.extend(faults)
        done = commission(cfg, cam, reg, time.time_ns(), frames=10, reason="demo: commissioning")
    floor = done.floor
    say(
        f"   fiducial reference v{done.result.version.version} registered; smallest drift a "
        f"check detects: {floor.translation_worst_m * 1e3:.3f} mm / "
        f"{np.degrees(floor.rotation_worst_rad):.4f} deg (worst axis)"
    )


def run_demo(workdir: Path, say: Callable[[str], None], *, serve: bool = False) -> DemoSummary:
    """Run the story (see the module docstring); ``say`` receives one line per step."""
    t0 = time.monotonic()
    work = workdir.resolve()
    _prepare(work)
    db_url = f"sqlite:///{work / 'calwatch.db'}"
    engine = make_engine(db_url, create_dirs=True)
    upgrade(engine)
    engine.dispose()
    port = _free_port()
    config = _config(work, db_url, port)
    summary = DemoSummary(work, db_url, config, metrics_url=f"http://127.0.0.1:{port}/metrics")

    with open_camera("sim:demo", time.time_ns, serial=SERIAL, fiducial=FIDUCIAL) as cam:
        assert cam.cell is not None
        cell = cam.cell
    rig = Rig(Setup.EYE_TO_HAND, cell.rig.X, cell.rig.T_fixed)
    with Registry.open(db_url) as reg:
        say("1. calibrating the virtual cell (rendered ChArUco views, KUKA poses in mm)")
        _calibrate(reg, work, rig, cell.camera, say, "initial", 11, True, summary)
        say("2. commissioning the fiducial through the active calibration")
        _commission(reg, config, [], say)

    say(f"3. starting the daemon (checks every {CHECK_EVERY_S:g} s) on 127.0.0.1:{port}")
    daemon = _Daemon(config, port, work / "daemon.log")
    stack = contextlib.ExitStack()
    stack.enter_context(stop_signals_interrupt())
    try:
        daemon.wait_ready()
        v = daemon.wait_verdict({"ok", "warn", "alarm", "failed"}, 60)
        summary.verdicts.append(v)
        say(f"   first shift check: {v}")
        with Registry.open(db_url) as reg:
            summary.pick_dir = _log_picks(reg, work, cell, say)

        say(f"4. nudging the camera by {NUDGE_MM} mm, {NUDGE_DEG} deg")
        daemon.post(
            "/v1/sim/faults",
            {
                "camera": SERIAL,
                "kind": "nudge",
                "translation_mm": list(NUDGE_MM),
                "rotation_deg": list(NUDGE_DEG),
            },
        )
        v = daemon.wait_verdict({"alarm"}, 60)
        summary.verdicts.append(v)
        say(f'   next check: {v} (calwatch_check_verdict{{verdict="{v}"}} = 1 on /metrics)')

        nudge = _nudge_fault()
        assert nudge.delta is not None
        nudged_X = cell.rig.X.matrix @ nudge.delta.matrix  # T_base_cam @ T_cam_camnew
        new_rig = Rig(Setup.EYE_TO_HAND, FramedTransform("base", "cam", nudged_X), rig.T_fixed)
        cfg = load_section(MonitorSettings, config).cameras[0]
        say("5. re-anchoring X from the fiducial (calwatch monitor reanchor)")
        with Registry.open(db_url) as reg:
            fix = reanchor_step(reg, cfg, [nudge], new_rig.X, say)
            v = daemon.wait_verdict({"ok"}, 60)
            summary.verdicts.append(v)
            last = list_checks(reg.engine, SERIAL, 1)[0]
            say(
                f"   next check through hand-eye v{last.hand_eye_version} against fiducial "
                f"reference v{last.reference_version}: {v}"
            )
            say(
                f"6. verifying it from {HOLDOUT_VIEWS} robot poses it did not see "
                "(calwatch monitor verify)"
            )
            verified = verify_step(
                reg,
                cfg,
                work / "datasets" / "holdout",
                cell.camera,
                new_rig,
                parse_target_spec(BOARD),
                31,
                say,
            )
        say("7. optional, at the next planned stop: the full hand-eye recalibration")
        before_ns = time.time_ns()
        with Registry.open(db_url) as reg:
            _calibrate(reg, work, new_rig, cell.camera, say, "after-nudge", 21, False, summary)
            v = daemon.wait_verdict({"uncommissioned"}, 60)
            summary.verdicts.append(v)
            say(f"   monitor: {v} (the reference belongs to the old calibration set)")
            _commission(reg, config, [nudge], say)
            v = daemon.wait_verdict({"ok", "warn"}, 60)
            summary.verdicts.append(v)
            say(f"   after re-commissioning: {v}")
            old = reg.active_at(
                StreamKey(kind=ArtefactKind.HAND_EYE, camera=SERIAL, lens=LENS), before_ns
            )
            what = ""
            if old is not None and old.version == fix.result.version.version:
                what = " (the verified re-anchor)" if verified.passed else " (re-anchored)"
            say(
                f"   hand-eye active before the recalibration: v{old.version if old else '-'}{what}"
            )
        if serve:
            with contextlib.suppress(KeyboardInterrupt):  # the way to stop serving: exit 0
                say(f"serving: {summary.metrics_url} (Ctrl-C or SIGTERM stops the daemon)")
                daemon.proc.wait()
    finally:
        stack.close()
        with signals_ignored():  # a second signal must not interrupt stopping the daemon
            code = daemon.stop()
        if code != 0:
            log.warning("daemon exited with %d (see %s)", code, work / "daemon.log")
    say(f"done in {time.monotonic() - t0:.0f} s")
    return summary


def _nudge_fault() -> Fault:
    R = R_from_rotvec(np.radians(np.array(NUDGE_DEG)))
    delta = FramedTransform("cam", "camnew", T_from_R_t(R, np.array(NUDGE_MM) / 1000.0))
    return Fault(FaultKind.NUDGE, 0, None, delta)


def _log_picks(reg: Registry, work: Path, cell: Any, say: Callable[[str], None]) -> Path:
    """Log a few simulated picks to MCAP through the pick logger (in this process), located
    through the registry's active intrinsics and hand-eye (the snapshot the daemon loads)."""
    snap = load_snapshot(reg, SERIAL, LENS, time.time_ns())
    base = pick_calibration(snap)
    assert base is not None, "the demo registered intrinsics and hand-eye before its picks"
    cal = replace(
        base,
        T_obj_grasp=FramedTransform("obj", "grasp", T_from_R_t(np.eye(3), [0.0, 0.0, 0.01])),
    )
    d = work / "picks"
    with PickIndex(reg.engine, registry=CollectorRegistry()) as index:  # `calwatch review list`
        n = log_demo_picks(d, cell, cal, index_sink=index)
    say(
        f"   logged {n} simulated picks to {d} (intrinsics v{snap.intrinsics_version}, "
        f"hand-eye v{snap.hand_eye_version})"
    )
    return d
