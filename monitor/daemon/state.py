"""What the running daemon holds: runners, scheduler, metrics, the registry, and their health.

The database is probed on every ``/healthz`` and refresh; while it is unreachable the runners
keep the calibration they last loaded, ``calwatch_registry_database_up`` is 0 and ``/healthz``
reports ``degraded`` with the fault.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from prometheus_client import CollectorRegistry, Gauge
from sqlalchemy import text

from monitor.check.checks import CheckRunner
from monitor.check.metrics import CalibrationInfo, MonitorMetrics
from monitor.check.scheduler import MonitorScheduler
from monitor.check.store import DB_ERRORS, last_check
from monitor.daemon.pick_service import PickLogService
from registry.store import Registry
from registry.version_flags import provisional_reason, stale_reason

__all__ = ["DaemonState"]

log = logging.getLogger(__name__)


@dataclass
class DaemonState:
    """The daemon's parts; ``clock`` int ns UTC."""

    registry: Registry
    runners: Sequence[CheckRunner]
    scheduler: MonitorScheduler
    metrics: MonitorMetrics
    metrics_registry: CollectorRegistry
    token: str | None
    max_request_bytes: int
    version: str
    clock: Callable[[], int] = time.time_ns
    pick_log: PickLogService | None = None
    db_error: str | None = None
    db_up: Gauge = field(init=False)

    def __post_init__(self) -> None:
        self.db_up = Gauge(
            "calwatch_registry_database_up",
            "1 when the registry database answers, 0 while checks run on the cached calibration",
            registry=self.metrics_registry,
        )
        self.db_up.set(1)

    def runner(self, camera: str) -> CheckRunner | None:
        return next((r for r in self.runners if r.cfg.serial == camera), None)

    def probe_db(self) -> bool:
        """``SELECT 1`` against the registry; updates the gauge and :attr:`db_error`."""
        try:
            with self.registry.engine.connect() as conn:
                conn.execute(text("SELECT 1"))
            self.db_error = None
        except DB_ERRORS as exc:
            self.db_error = f"{type(exc).__name__}: {str(exc).splitlines()[0][:200]}"
        for r in self.runners:
            if r.db_fault and self.db_error is None:
                self.db_error = r.db_fault
        self.db_up.set(0 if self.db_error else 1)
        return self.db_error is None

    def refresh_calibrations(self, *, starting: bool = False) -> None:
        """Reload every camera's calibration snapshot (one load per camera), hand the same
        snapshots to the pick log, and re-export ``calwatch_calibration_info``. ``starting``:
        a pick log that cannot write raises (the daemon exits 1) instead of being reported."""
        # The pick log loads them through the runners (PickLogService.load_snapshots); without
        # one, or when the database did not answer it, the runners reload (and say so) here.
        if self.pick_log is None or not self.pick_log.follow(force=True, strict=starting):
            for r in self.runners:
                r.refresh()
        infos = []
        try:
            for r in self.runners:
                for v in self.registry.active_set_at(r.cfg.serial):
                    if v.key.lens != r.cfg.lens:
                        continue
                    infos.append(
                        CalibrationInfo(
                            v.key.kind.value,
                            v.key.camera,
                            v.key.lens,
                            str(v.version),
                            stale_reason(self.registry, v) is not None,
                            provisional_reason(self.registry, v) is not None,
                            v.key.part or "",
                        )
                    )
        except DB_ERRORS as exc:
            log.warning("calibration info not refreshed: %s", exc)
            return
        except LookupError:  # a camera without any stream yet
            pass
        self.metrics.set_calibrations(infos)

    def health(self) -> dict[str, Any]:
        db_ok = self.probe_db()
        cameras = []
        for r in self.runners:
            snap = r.snapshot
            last = None
            if db_ok:
                try:
                    rec = last_check(self.registry.engine, r.cfg.serial)
                    last = (
                        None
                        if rec is None
                        else {
                            "verdict": rec.verdict.value,
                            "reason": None if rec.reason is None else rec.reason.value,
                            "finished_ns": rec.finished_ns,
                        }
                    )
                except DB_ERRORS:
                    last = None
            cameras.append(
                {
                    "serial": r.cfg.serial,
                    "source": r.camera.frames.name,
                    "calibration_loaded": snap is not None and snap.intrinsics is not None,
                    "commissioned": snap is not None and snap.reference is not None,
                    "last_check": last,
                }
            )
        sched_ok = self.scheduler.running
        pick_log = None if self.pick_log is None else self.pick_log.health()
        picks_ok = pick_log is None or pick_log["ok"]
        status = "ok" if db_ok and sched_ok and picks_ok else "degraded"
        return {
            "status": status,
            "version": self.version,
            "database": {"ok": db_ok, "error": self.db_error},
            "scheduler": {"running": sched_ok, "next_run_ns": self.scheduler.next_run_ns()},
            "cameras": cameras,
            "pick_log": pick_log,
        }

    def active_calibrations(self) -> dict[str, Any]:
        """Active versions per camera: from the DB, or the cached snapshot when it is down."""
        out = []
        db_ok = self.probe_db()
        for r in self.runners:
            if db_ok:
                r.refresh()
            snap = r.snapshot
            out.append(
                {
                    "camera": r.cfg.serial,
                    "lens": r.cfg.lens,
                    "intrinsics_version": None if snap is None else snap.intrinsics_version,
                    "hand_eye_version": None if snap is None else snap.hand_eye_version,
                    "hand_eye": None
                    if snap is None or snap.hand_eye is None
                    else snap.hand_eye.to_dict(),
                    "fiducial_reference_version": None if snap is None else snap.reference_version,
                    "loaded_ns": None if snap is None else snap.loaded_ns,
                }
            )
        return {"source": "database" if db_ok else "cache", "cameras": out}
