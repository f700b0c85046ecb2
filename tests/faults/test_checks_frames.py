"""Fiducial checks with too few frames, non-integer frame counts and crashing checks.

Red team, issue 12 (6 and 10): one frame made ``brentq`` in ``required_noncentrality`` raise
(``POST /v1/checks {"frames": 1}`` 500, ``monitor check --frames 1`` exit 3, scheduled checks
lost), and ``{"frames": true}`` was coerced to 1. What must hold: a check takes 2..100 frames,
refused with a clear message everywhere a count enters (config, CLI, API); and a check that
crashes for any reason is a ``failed`` check, stored with its reason and counted.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry
from pydantic import ValidationError

from monitor.check.capture import CameraHandle
from monitor.check.checks import CheckRunner
from monitor.check.metrics import MonitorMetrics
from monitor.check.scheduler import MonitorScheduler
from monitor.check.sources import Frame
from monitor.check.store import Trigger, last_check, list_checks
from monitor.config import MonitorSettings
from monitor.daemon.api import make_app
from monitor.daemon.state import DaemonState
from registry.core.drift import (
    FailureReason,
    Verdict,
    configuration_check,
    required_noncentrality,
)
from registry.errors import InvalidInput
from tests.cli.helpers import calwatch
from tests.cli.test_monitor_cli import setup_cell
from tests.monitor.cellkit import Kit, camera_config, make_kit
from tests.monitor.daemonkit import commissioned_db, free_port, start_daemon, write_config
from tests.monitor.test_api_fuzz import AUTH, TOKEN, ApiClient


@pytest.fixture(scope="module")
def kit(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Kit]:
    k = make_kit(tmp_path_factory.mktemp("frames"), frames=8)
    yield k
    k.registry.close()


class CrashingDriver:
    """A frame source whose vendor driver raises an exception calwatch has never heard of."""

    name = "vendor:crashing"

    def grab(self) -> Frame:
        raise RuntimeError("GenTL producer: device lost in DMA callback")


def metered(kit: Kit, camera: CameraHandle | None = None) -> tuple[CheckRunner, CollectorRegistry]:
    reg = CollectorRegistry()
    metrics = MonitorMetrics(reg, version="t", opencv="5", python="3")
    metrics.configure_camera(kit.cfg.serial, interval_s=3600, thresholds=kit.cfg.thresholds())
    return CheckRunner(kit.cfg, camera or kit.camera, kit.registry, kit.clock, metrics), reg


def daemon_state(kit: Kit, runner: CheckRunner, reg: CollectorRegistry) -> DaemonState:
    assert runner.metrics is not None
    sched = MonitorScheduler(MonitorSettings(cameras=(kit.cfg,)), [runner], clock=kit.clock)
    return DaemonState(
        kit.registry, [runner], sched, runner.metrics, reg, TOKEN, 4096, "t", kit.clock
    )


def test_the_one_frame_statistics_do_not_crash() -> None:
    """Fault: the drift test's degrees of freedom of a 1-frame check (~1.7: the reported
    crash). Must hold: the required non-centrality is found (the search bracket widens), and a
    test that cannot reach the detection probability at all is a named error, never a bare
    ``ValueError`` from the root finder."""
    lam = required_noncentrality(1e-3, 0.99, 1.68)
    assert math.isfinite(lam) and lam > required_noncentrality(1e-3, 0.99, 30.0)
    with pytest.raises(InvalidInput, match=r"0\.5 degrees of freedom cannot reach detection"):
        required_noncentrality(1e-3, 0.99, 0.5)


def test_configuration_check_refuses_one_frame(kit: Kit) -> None:
    """Fault: the noise floor predicted for ``frames_per_check = 1``. Must hold: refused with
    the reason (one frame cannot estimate its own noise)."""
    assert kit.commissioned is not None
    ref = kit.commissioned.measurement
    with pytest.raises(InvalidInput, match=r"expected >= 2 \(one frame cannot estimate"):
        configuration_check(ref, 1, kit.cfg.thresholds())
    floor, _ = configuration_check(ref, 2, kit.cfg.thresholds())
    assert 0 < floor.translation_worst_m < 0.01


@pytest.mark.parametrize("frames", [1, 0, 101, True, 2.0, "5"])
def test_config_refuses_frames_per_check_outside_2_to_100(frames: object) -> None:
    """Fault: ``frames_per_check`` of 1, 0, 101, ``true``, ``2.0`` or ``"5"`` in the config.
    Must hold: the config does not load, and the error names the field."""
    with pytest.raises(ValidationError, match="frames_per_check"):
        camera_config(frames_per_check=frames)
    assert camera_config(frames_per_check=2).frames_per_check == 2


def test_runner_refuses_one_frame_before_grabbing(kit: Kit) -> None:
    """Fault: a caller asks the runner for a 1-frame check. Must hold: ``InvalidInput`` before
    any frame is grabbed or row stored (the callers validate first; this is the last guard)."""
    r, _ = metered(kit)
    before = len(list_checks(kit.registry.engine, kit.cfg.serial, 1000))
    for bad in (1, 0, 101, True):
        with pytest.raises(InvalidInput, match="expected an integer from 2 to 100"):
            r.run(Trigger.MANUAL, frames=bad)
    assert len(list_checks(kit.registry.engine, kit.cfg.serial, 1000)) == before


def test_two_frames_give_a_verdict(kit: Kit) -> None:
    """Fault: the smallest check allowed, 2 frames, ten times. Must hold: ten ``ok`` verdicts
    with a finite noise floor (no crash at the lowest degrees of freedom)."""
    r, reg = metered(kit)
    for _ in range(10):
        kit.clock.advance(60)
        res = r.run(Trigger.MANUAL, frames=2)
        assert res.record.verdict is Verdict.OK, res.outcome.detail
        assert res.outcome.floor is not None and math.isfinite(
            res.outcome.floor.translation_worst_m
        )
    assert (
        reg.get_sample_value("calwatch_checks_total", {"camera": kit.cfg.serial, "result": "ok"})
        == 10
    )


def test_a_crashing_scheduled_check_is_a_stored_counted_failure(kit: Kit) -> None:
    """Fault: at a scheduled shift the frame source raises an exception calwatch does not know
    (a driver defect). Must hold: the check is ``failed`` with reason ``internal-error`` and
    the exception named, stored in the checks table with its shift, counted in
    ``calwatch_checks_total`` and ``calwatch_check_failures_total``."""
    r, reg = metered(kit, CameraHandle(CrashingDriver()))
    kit.clock.advance(60)
    shift_ns = kit.clock() - 30_000_000_000
    daemon_state(kit, r, reg).scheduler.run_all(Trigger.SCHEDULE, shift_ns)
    stored = last_check(kit.registry.engine, kit.cfg.serial)
    assert stored is not None and (stored.trigger, stored.shift_ns) == (Trigger.SCHEDULE, shift_ns)
    assert (stored.verdict, stored.reason) == (Verdict.FAILED, FailureReason.INTERNAL_ERROR)
    assert "RuntimeError: GenTL producer: device lost" in str(stored.detail["message"])
    cam = kit.cfg.serial
    assert reg.get_sample_value("calwatch_checks_total", {"camera": cam, "result": "failed"}) == 1
    assert (
        reg.get_sample_value(
            "calwatch_check_failures_total", {"camera": cam, "reason": "internal-error"}
        )
        == 1
    )
    assert reg.get_sample_value("calwatch_check_verdict", {"camera": cam, "verdict": "failed"}) == 1


def test_a_crashing_check_through_the_api_is_200_failed_and_stored(kit: Kit) -> None:
    """Fault: ``POST /v1/checks`` on a camera whose check crashes. Must hold: 200 with the
    ``failed`` record (its stored id), never a 500 without a row."""
    r, reg = metered(kit, CameraHandle(CrashingDriver()))
    c = ApiClient(make_app(daemon_state(kit, r, reg)))
    res = c.post("/v1/checks", json={"camera": kit.cfg.serial, "frames": 3}, headers=AUTH)
    assert res.status_code == 200, res.text
    body = res.json()
    assert (body["verdict"], body["reason"]) == ("failed", "internal-error")
    stored = last_check(kit.registry.engine, kit.cfg.serial)
    assert stored is not None and stored.id == body["id"]


def test_cli_check_refuses_one_frame(tmp_path: Path) -> None:
    """Fault: ``calwatch monitor check --frames 1`` (exit 3 in 6/6 before). Must hold: exit 1
    with one line naming the option and the minimum, and no check stored."""
    cfg, _ = setup_cell(tmp_path)
    base = ["--config", str(cfg), "monitor"]
    assert calwatch(*base, "commission", "--camera", "SIM-DEMO", "--frames", "4").code == 0
    for bad in ("1", "0", "101"):
        r = calwatch(*base, "check", "--camera", "SIM-DEMO", "--frames", bad)
        assert r.code == 1, r.err
        assert f"--frames {bad}: expected an integer from 2 to 100" in r.err
        assert r.err.count("\n") == 1, r.err
    r = calwatch(*base, "history", "--camera", "SIM-DEMO", "--json")
    assert r.code == 0 and json.loads(r.out) == []


def test_daemon_api_refuses_non_integer_and_one_frame(tmp_path: Path) -> None:
    """Fault: ``POST /v1/checks`` with ``frames`` 1, 0, 101, ``true``, ``2.0``, ``"3"`` on the
    real daemon (uvicorn on loopback). Must hold: 422 naming ``frames`` for each, nothing
    stored; a 2-frame check is then 200 with a verdict."""
    url, cfg = commissioned_db(tmp_path)
    port = free_port()
    d = start_daemon(write_config(tmp_path, url, cfg, port), port)
    try:
        with d.client() as c:
            for bad in (1, 0, 101, True, 2.0, "3"):
                res = c.post("/v1/checks", json={"camera": cfg.serial, "frames": bad})
                assert res.status_code == 422, (bad, res.status_code, res.text)
                assert res.json()["detail"][0]["loc"] == ["body", "frames"], res.text
            res = c.post("/v1/checks", json={"camera": cfg.serial, "frames": 2})
            assert res.status_code == 200, res.text
            assert res.json()["verdict"] == "ok", res.text
            assert res.json()["frames_used"] == 2
    finally:
        assert d.stop() == 0, d.output()
