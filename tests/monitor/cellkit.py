"""Shared test kit: a migrated SQLite registry with the virtual cell's calibration, commissioned."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from monitor.check.capture import CameraHandle, open_camera
from monitor.check.commission import Commissioned, commission
from monitor.config import CameraConfig
from monitor.sim.cell import ManualClock
from monitor.sim.scenarios import register_truth
from registry.db.engine import make_engine
from registry.db.migrate import upgrade
from registry.store import Registry

T0_NS = 1_796_000_000_000_000_000  # 2026-11-30
FIDUCIAL = "aruco:DICT_5X5_250:7:0.1"


def camera_config(serial: str = "SIM-DEMO", source: str = "sim:demo", **kw: object) -> CameraConfig:
    base: dict[str, object] = {
        "serial": serial,
        "lens": "c270-fixed-focus",
        "source": source,
        "fiducial": FIDUCIAL,
        "warn_mm": 1.0,
        "alarm_mm": 2.0,
        "warn_deg": 0.5,
        "alarm_deg": 1.0,
    }
    base.update(kw)
    return CameraConfig.model_validate(base)


def migrated_sqlite(path: Path) -> str:
    url = f"sqlite:///{path}"
    engine = make_engine(url)
    upgrade(engine)
    engine.dispose()
    return url


@dataclass
class Kit:
    url: str
    registry: Registry
    clock: ManualClock
    cfg: CameraConfig
    camera: CameraHandle
    commissioned: Commissioned | None


def make_kit(
    tmp: Path, *, source: str = "sim:demo", frames: int = 8, commissioned: bool = True
) -> Kit:
    url = migrated_sqlite(tmp / "calwatch.db")
    clock = ManualClock(T0_NS)
    registry = Registry.open(url, clock=clock)
    cfg = camera_config(source=source)
    cam = open_camera(cfg.source, clock, serial=cfg.serial, fiducial=cfg.fiducial)
    assert cam.cell is not None
    register_truth(registry, cam.cell, cfg.lens)
    done = commission(cfg, cam, registry, clock(), frames=frames) if commissioned else None
    clock.advance(3600)
    return Kit(url, registry, clock, cfg, cam, done)
