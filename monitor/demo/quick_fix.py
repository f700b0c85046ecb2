"""The demo's quick fix after a drift alarm: re-anchor X from the fiducial (a *provisional*
hand-eye version, :func:`~monitor.check.reanchor.reanchor`), then confirm it with a hold-out
check from a few robot poses the correction did not see
(:func:`~monitor.check.verify.verify_holdout`), as ``calwatch monitor reanchor`` and
``calwatch monitor verify`` do."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from monitor.check.capture import open_configured_camera
from monitor.check.reanchor import Reanchor, reanchor
from monitor.check.verify import Verified, verify_holdout
from monitor.config import CameraConfig
from monitor.sim.cell import CameraInfo, Fault
from monitor.sim.dataset import HandEyeOptions, generate_hand_eye_dataset
from monitor.sim.robot import Rig
from registry.artefacts import ArtefactKind, IntrinsicsPayload, StreamKey
from registry.calibrate.hand_eye import inputs_from_files
from registry.core.frames import FramedTransform, rotation_angle
from registry.core.poses import PoseFormat, Units
from registry.core.targets import TargetSpec
from registry.io.intrinsics_file import camera_model_from_payload
from registry.store import Registry

__all__ = ["HOLDOUT_VIEWS", "reanchor_step", "verify_step"]

REANCHOR_FRAMES = 5
"""As many as a check takes (the demo config's frames_per_check): rendering them is most of the
step's time."""
HOLDOUT_VIEWS = 3
"""Robot poses of the hold-out check (verify takes 2-4)."""


def reanchor_step(
    registry: Registry,
    cfg: CameraConfig,
    faults: Sequence[Fault],
    truth: FramedTransform,
    say: Callable[[str], None],
) -> Reanchor:
    """Re-anchor ``cfg``'s camera (the virtual cell with ``faults``, as the daemon's cell is
    now) and say how far X moved, its 1-sigma and its error against ``truth`` (the cell's X)."""
    with open_configured_camera(cfg) as cam:
        assert cam.cell is not None
        cam.cell.faults.extend(faults)
        done = reanchor(cfg, cam, registry, time.time_ns(), frames=REANCHOR_FRAMES)
    ra = done.reanchored
    lin = done.result.version.artefact.lineage
    err_m, err_rad = ra.X.distance_to(truth)
    say(
        f"   hand-eye v{done.result.version.version} (PROVISIONAL, active): re-anchored from "
        f"fiducial reference v{lin.fiducial_reference_version} after check #{lin.check_id} "
        f"({done.check.verdict.value}), correcting v{lin.previous_hand_eye_version}"
    )
    say(
        f"   X changed by {1000.0 * float(np.linalg.norm(done.moved.t)):.2f} mm, "
        f"{math.degrees(rotation_angle(done.moved.R)):.3f} deg; 1-sigma "
        f"{max(ra.sigma_mm):.2f} mm / {max(ra.sigma_deg):.3f} deg (worst axis); error vs "
        f"truth {err_m * 1e3:.2f} mm / {math.degrees(err_rad):.3f} deg"
    )
    return done


def verify_step(
    registry: Registry,
    cfg: CameraConfig,
    directory: Path,
    info: CameraInfo,
    rig: Rig,
    spec: TargetSpec,
    seed: int,
    say: Callable[[str], None],
) -> Verified:
    """Render :data:`HOLDOUT_VIEWS` robot poses of ``spec`` as the cell is now (``rig``: the
    moved camera) into ``directory``, read them back as ``calibrate hand-eye`` does (KUKA, mm;
    the registered intrinsics) and hold the provisional X to them; say the figures."""
    fmt = PoseFormat.from_name("kuka")
    generate_hand_eye_dataset(
        directory,
        info,
        spec,
        HandEyeOptions(rig.setup, HOLDOUT_VIEWS, fmt, Units.MM, 0.05, 0.01),
        seed,
        rig=rig,
    )
    intr = registry.active(
        StreamKey(kind=ArtefactKind.INTRINSICS, camera=cfg.serial, lens=cfg.lens)
    )
    assert intr is not None and isinstance(intr.artefact.payload, IntrinsicsPayload)
    inputs = inputs_from_files(
        rig.setup,
        directory,
        directory / "poses.csv",
        fmt,
        Units.MM,
        spec,
        camera_model_from_payload(intr.artefact.payload),
    )
    done = verify_holdout(registry, cfg.serial, cfg.lens, inputs)
    h = done.holdout
    assert h is not None
    rp = "-" if h.reprojection_px is None else f"{h.reprojection_px:.2f}"
    say(
        f"   {h.views} hold-out views: consistency {h.consistency_mm:.2f} mm (limit "
        f"{h.limit_mm:.2f}), {h.consistency_deg:.3f} deg (limit {h.limit_deg:.3f}), "
        f"reprojection {rp} px (limit {h.limit_px:.2f}); limits from hand-eye "
        f"v{done.measured_version}"
    )
    say(
        f"   hand-eye v{done.version.version}: "
        + ("verified, confirmed" if h.passed else "NOT verified, still provisional: ")
        + "; ".join(h.problems)
    )
    return done
