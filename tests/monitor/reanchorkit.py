"""Test kit for re-anchoring on the virtual cell: a commissioned cell (board fiducial), a nudge,
the alarm check, the re-anchor, and the truth to compare with."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from monitor.check.capture import CameraHandle, open_camera
from monitor.check.checks import CheckResult, CheckRunner
from monitor.check.commission import commission
from monitor.check.reanchor import Reanchor, reanchor
from monitor.check.store import Trigger
from monitor.config import CameraConfig
from monitor.sim.cell import Fault, FaultKind, ManualClock, VirtualCell
from monitor.sim.dataset import HandEyeOptions, generate_hand_eye_dataset
from monitor.sim.robot import Rig
from monitor.sim.scenarios import register_truth
from registry.calibrate.hand_eye import HandEyeInputs, inputs_from_files
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.mount import Setup
from registry.core.poses import PoseFormat, Units
from registry.core.rotations import R_from_rotvec
from registry.core.targets import parse_target_spec
from registry.store import Registry
from tests.monitor.cellkit import T0_NS, camera_config, migrated_sqlite

BOARD = "charuco:8x8:0.03:0.022:DICT_4X4_50"
"""The demo's fiducial: a 240 mm ChArUco board, ~0.6 m from the 640x480 camera."""
NUDGE_MM = 2.0
NUDGE_DEG = 0.5


def random_nudge(
    rng: np.random.Generator, mm: float = NUDGE_MM, deg: float = NUDGE_DEG
) -> FramedTransform:
    """A knock of the camera: ``mm`` along and ``deg`` about random axes (``T_cam_camnew``)."""
    a = rng.normal(size=3)
    t = rng.normal(size=3)
    R = R_from_rotvec(np.radians(deg) * a / np.linalg.norm(a))
    return FramedTransform("cam", "camnew", T_from_R_t(R, mm / 1000.0 * t / np.linalg.norm(t)))


@dataclass
class Cell:
    registry: Registry
    clock: ManualClock
    cfg: CameraConfig
    camera: CameraHandle

    @property
    def sim(self) -> VirtualCell:
        assert self.camera.cell is not None
        return self.camera.cell

    def check(self, frames: int = 3) -> CheckResult:
        self.clock.advance(60)
        return CheckRunner(self.cfg, self.camera, self.registry, self.clock).run(
            Trigger.MANUAL, frames=frames
        )

    def reanchor(self, frames: int = 4) -> Reanchor:
        self.clock.advance(60)
        return reanchor(self.cfg, self.camera, self.registry, self.clock(), frames=frames)

    def add(self, fault: Fault) -> None:
        self.sim.faults.append(fault)


VIEW_MM = 20.0
VIEW_DEG = 2.0


def vary_view(sim: VirtualCell, rng: np.random.Generator) -> None:
    """Give the cell its own view of the fiducial: ``T_cam_fid`` becomes ``D @ T_cam_fid`` with
    ``D`` a random rotation about the camera centre (sd :data:`VIEW_DEG` per axis) and shift (sd
    :data:`VIEW_MM` per axis). Eye-in-hand through the check pose (the robot looks from
    elsewhere), eye-to-hand through the fiducial's place. Call before commissioning."""
    D = T_from_R_t(
        R_from_rotvec(np.radians(VIEW_DEG) * rng.normal(size=3)),
        VIEW_MM / 1000.0 * rng.normal(size=3),
    )
    T_base_cam = sim.T_base_cam_at(sim.clock())
    if sim.rig.setup is Setup.EYE_IN_HAND:
        moved = T_base_cam @ FramedTransform("cam", "cam", np.linalg.inv(D))
        sim.check_pose = moved @ sim.rig.X.inverse()
        sim.move_robot(sim.check_pose)
    else:
        sim.T_base_fid = (
            T_base_cam @ FramedTransform("cam", "cam", D) @ sim.T_cam_fid_at(sim.clock())
        )


def make_cell(
    tmp: Path,
    scenario: str,
    seed: int,
    *,
    fiducial: str = BOARD,
    commission_frames: int = 6,
    verify_fiducial: str | None = None,
    thresholds: dict[str, float] | None = None,
    own_view: bool = False,
) -> Cell:
    """A migrated registry with the cell's true calibration, commissioned (with
    ``verify_fiducial`` beside the fiducial: both). ``own_view``: the seed also draws the
    camera's view of the fiducial (:func:`vary_view`), not only the cell's X and its render
    noise."""
    url = migrated_sqlite(tmp / "calwatch.db")
    clock = ManualClock(T0_NS)
    registry = Registry.open(url, clock=clock)
    cfg = camera_config(
        source=f"sim:{scenario}:{seed}",
        fiducial=fiducial,
        verify_fiducial=verify_fiducial,
        **(thresholds or {"warn_mm": 0.5, "alarm_mm": 1.0, "warn_deg": 0.1, "alarm_deg": 0.2}),
    )
    cam = open_camera(
        cfg.source,
        clock,
        serial=cfg.serial,
        fiducial=cfg.fiducial,
        verify_fiducial=cfg.verify_fiducial,
    )
    assert cam.cell is not None
    if own_view:
        vary_view(cam.cell, np.random.default_rng([seed, 2]))
    register_truth(registry, cam.cell, cfg.lens)
    commission(cfg, cam, registry, clock(), frames=commission_frames)
    return Cell(registry, clock, cfg, cam)


def nudge_fault(cell: Cell, delta: FramedTransform) -> Fault:
    return Fault(FaultKind.NUDGE, cell.clock() + 1, None, delta)


def focal_fault(cell: Cell, scale: float) -> Fault:
    """Focal length times ``scale`` from now on (a refocus: thermal drift over one hour)."""
    hour = 3_600_000_000_000
    return Fault(FaultKind.THERMAL_DRIFT, cell.clock() - hour, None, ppm_per_hour=(scale - 1) * 1e6)


HOLDOUT_TARGET = "charuco:5x7:0.04:0.02:DICT_6X6_250"


def holdout_inputs(cell: Cell, out: Path, views: int = 3, seed: int = 5) -> HandEyeInputs:
    """``views`` robot poses + images of a target, as the cell is now (the nudged camera), read
    back as ``calibrate hand-eye`` reads them (UR poses, m + rotation vector)."""
    sim = cell.sim
    rig = Rig(sim.rig.setup, sim.X_at(cell.clock()), sim.rig.T_fixed)
    spec = parse_target_spec(HOLDOUT_TARGET)
    fmt = PoseFormat.from_name("ur")
    generate_hand_eye_dataset(
        out,
        sim.camera,
        spec,
        HandEyeOptions(sim.rig.setup, views, fmt, Units.M, 0.02, 0.005),
        seed,
        rig=rig,
    )
    return inputs_from_files(
        sim.rig.setup, out, out / "poses.csv", fmt, Units.M, spec, sim.camera.intrinsics
    )
