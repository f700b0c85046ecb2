"""``monitor reanchor``: after a confirmed drift with unchanged intrinsics, a corrected X from the
fiducial, registered as a *provisional* hand-eye version.

The math is :mod:`registry.core.reanchor` (X' from the commissioned reference and the fiducial
measured now, covariance propagated) and :mod:`registry.core.lens_change` (refuse when the
fiducial says the lens changed). Here: the preconditions, the frames, and the artefact:

- the active calibration set must have a valid reference, and the newest check that measured
  the fiducial through it must have seen drift (``warn`` or ``alarm``): that check's id goes into
  the lineage, with the X it corrects and the reference;
- the new version is method ``fiducial-reanchor``, ``provisional: true``; its residuals are the
  measured ones (the fiducial's reprojection RMS; as consistency, the per-frame 1-sigma of the
  fiducial's position and rotation; X's propagated 1-sigma);
- nothing is registered when a precondition fails or the lens changed.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from monitor.check.calibration import CalibrationSnapshot, load_snapshot
from monitor.check.capture import CameraHandle, required_check_pose
from monitor.check.frozen_frames import refuse_frozen
from monitor.check.store import CheckRecord, list_checks
from monitor.config import CameraConfig
from registry.artefacts import (
    Artefact,
    ArtefactKind,
    ArtefactVersion,
    FiducialReferenceResiduals,
    HandEyePayload,
    HandEyeResiduals,
    Lineage,
    StreamKey,
)
from registry.core.drift import Verdict, commissioning_problem
from registry.core.fiducial_check import base_from_camera, measure_with_focal_scale
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.focal_scale import FocalScale
from registry.core.frames import FramedTransform
from registry.core.lens_change import LensEvidence, lens_change_evidence
from registry.core.reanchor import Reanchored, isotropic_cov, reanchor_hand_eye
from registry.errors import CalwatchError, InvalidInput, RegistryRefused
from registry.history import RegisterResult
from registry.registration import register_solution
from registry.store import Registry

__all__ = [
    "METHOD",
    "LensChanged",
    "NoConfirmedDrift",
    "Reanchor",
    "hand_eye_key",
    "reanchor",
    "stated_cov",
]

log = logging.getLogger(__name__)

METHOD = "fiducial-reanchor"
DRIFT_VERDICTS = (Verdict.WARN, Verdict.ALARM)
MEASURED_VERDICTS = (Verdict.OK, Verdict.WARN, Verdict.ALARM)
CHECKS_LOOKED_AT = 50


class NoConfirmedDrift(RegistryRefused):
    """Re-anchoring needs a check through the active set that saw drift, and a reference."""

    def __init__(self, camera: str, problem: str) -> None:
        self.camera = camera
        self.problem = problem
        super().__init__(f"camera {camera}: not re-anchored: {problem}")


class LensChanged(CalwatchError):
    """The fiducial says the lens or intrinsics changed: a re-anchor would be wrong."""

    def __init__(self, camera: str, evidence: LensEvidence) -> None:
        self.camera = camera
        self.evidence = evidence
        super().__init__(
            f"camera {camera}: not re-anchored (nothing registered): "
            + "; ".join(evidence.problems)
        )


@dataclass(frozen=True)
class Reanchor:
    """The registered provisional version, the correction, the evidence and the drift check."""

    result: RegisterResult
    reanchored: Reanchored
    moved: FramedTransform
    """``inv(X_active) @ X'``: how the camera moved since the active X, in its own frame."""
    measurement: FiducialMeasurement
    scale: FocalScale
    evidence: LensEvidence
    check: CheckRecord


def hand_eye_key(cfg: CameraConfig) -> StreamKey:
    """The hand-eye stream of ``cfg``'s camera and lens."""
    return StreamKey(kind=ArtefactKind.HAND_EYE, camera=cfg.serial, lens=cfg.lens)


def stated_cov(version: ArtefactVersion) -> np.ndarray | None:
    """A hand-eye's stated uncertainty as a (6, 6) right-perturbation covariance (isotropic at
    its worst-axis 1-sigma; ``None`` when it states none)."""
    res = version.artefact.measured
    if not isinstance(res, HandEyeResiduals) or res.x_sigma_mm is None or res.x_sigma_deg is None:
        return None
    return isotropic_cov(res.x_sigma_mm / 1000.0, math.radians(res.x_sigma_deg))


def _drift_check(registry: Registry, cfg: CameraConfig, snap: CalibrationSnapshot) -> CheckRecord:
    for r in list_checks(registry.engine, cfg.serial, CHECKS_LOOKED_AT):
        if r.verdict not in MEASURED_VERDICTS:
            continue
        if (r.hand_eye_version, r.reference_version, r.intrinsics_version) != (
            snap.hand_eye_version,
            snap.reference_version,
            snap.intrinsics_version,
        ):
            break
        if r.verdict in DRIFT_VERDICTS and r.id is not None:
            return r
        raise NoConfirmedDrift(
            cfg.serial,
            f"the last check (#{r.id}) was {r.verdict.value}: re-anchoring corrects a confirmed "
            "drift (run `calwatch monitor check` and see warn or alarm first)",
        )
    raise NoConfirmedDrift(
        cfg.serial,
        "no check through the active calibration set measured the fiducial: run `calwatch "
        "monitor check` first",
    )


def reanchor(
    cfg: CameraConfig,
    camera: CameraHandle,
    registry: Registry,
    now_ns: int,
    *,
    frames: int = 10,
    reason: str | None = None,
) -> Reanchor:
    """Measure the fiducial from ``frames`` frames and register the corrected X as provisional
    (activated). Raises :class:`NoConfirmedDrift` or :class:`LensChanged` (nothing registered).
    """
    if frames < 2:
        raise InvalidInput(f"--frames {frames}: re-anchoring needs at least 2 frames")
    snap = load_snapshot(registry, cfg.serial, cfg.lens, now_ns)
    if snap.intrinsics is None or snap.hand_eye is None or snap.active_set is None:
        raise NoConfirmedDrift(cfg.serial, "no active intrinsics and hand-eye")
    problem = commissioning_problem(snap.reference_set, snap.active_set)
    if problem is not None or snap.reference is None or snap.reference_version is None:
        raise NoConfirmedDrift(cfg.serial, problem or "no fiducial reference")
    check = _drift_check(registry, cfg, snap)
    key = hand_eye_key(cfg)
    active = registry.get(key, snap.hand_eye_version)
    ref_version = registry.get(
        StreamKey(kind=ArtefactKind.FIDUCIAL_REFERENCE, camera=cfg.serial, lens=cfg.lens),
        snap.reference_version,
    )
    through = registry.get(key, ref_version.artefact.lineage.hand_eye_version)
    pose = (
        required_check_pose(cfg, camera, "re-anchoring")
        if snap.hand_eye.parent == "flange"
        else None
    )
    T_base_cam = base_from_camera(snap.hand_eye, pose)
    images = [camera.frames.grab().image for _ in range(frames)]
    refuse_frozen(images)
    prior = T_base_cam.inverse() @ snap.reference.T
    m, scale = measure_with_focal_scale(images, cfg.fiducial_kind(), snap.intrinsics, prior)
    ref_res = ref_version.artefact.residuals
    assert isinstance(ref_res, FiducialReferenceResiduals)
    evidence = lens_change_evidence(
        m.rms_px,
        ref_res.corner_rms_px,
        scale,
        ref_res.focal_scale,
        ref_res.focal_scale_sigma,
    )
    if evidence.changed:
        raise LensChanged(cfg.serial, evidence)
    through_payload = through.artefact.payload
    assert isinstance(through_payload, HandEyePayload)
    ra = reanchor_hand_eye(
        snap.reference,
        m,
        through_payload.transform,
        T_base_flange=pose,
        previous_cov=stated_cov(through),
    )
    payload = active.artefact.payload
    assert isinstance(payload, HandEyePayload)
    artefact = Artefact(
        key=key,
        payload=HandEyePayload(
            setup=payload.setup,
            transform=ra.X,
            robot=payload.robot,
            cell=payload.cell,
            provisional=True,
        ),
        residuals=_residuals(m, ra, check, snap.reference_version),
        lineage=Lineage(
            intrinsics_version=snap.intrinsics_version,
            previous_hand_eye_version=snap.hand_eye_version,
            fiducial_reference_version=snap.reference_version,
            check_id=check.id,
        ),
    )
    why = reason or (
        f"re-anchored from fiducial reference v{snap.reference_version} after check #{check.id} "
        f"({check.verdict.value})"
    )
    result = register_solution(registry, artefact, reason=why).accepted()
    moved = snap.hand_eye.inverse() @ ra.X
    for note in evidence.notes:
        log.warning("camera %s: %s", cfg.serial, note)
    log.info(
        "camera %s: hand-eye v%d re-anchored (provisional) from v%d",
        cfg.serial,
        result.version.version,
        snap.hand_eye_version,
    )
    return Reanchor(result, ra, moved, m, scale, evidence, check)


def _residuals(
    m: FiducialMeasurement, ra: Reanchored, check: CheckRecord, reference_version: int
) -> HandEyeResiduals:
    # Per-frame 1-sigma of the fiducial (the covariance is that of the mean of N frames).
    per_frame_t = m.translation_sigma_m * math.sqrt(m.n_frames) * 1000.0
    per_frame_r = np.degrees(m.rotation_sigma_rad * math.sqrt(m.n_frames))
    return HandEyeResiduals(
        consistency_mean_mm=float(np.sqrt(np.mean(per_frame_t**2))),
        consistency_max_mm=float(per_frame_t[-1]),
        consistency_mean_deg=float(np.sqrt(np.mean(per_frame_r**2))),
        consistency_max_deg=float(per_frame_r[-1]),
        reprojection_rms_px=m.rms_px,
        method_spread_mm=0.0,
        method_spread_deg=0.0,
        rotation_diversity=0.0,
        poses_used=1,
        poses_rejected=0,
        method=METHOD,
        method_reason=(
            f"camera moved (check #{check.id} {check.verdict.value}), intrinsics unchanged: X "
            f"from fiducial reference v{reference_version} and {m.n_frames} frames of the "
            "fiducial now; consistency is the fiducial's per-frame 1-sigma; provisional until "
            "verified with evidence it did not use"
        ),
        x_sigma_mm=max(ra.sigma_mm),
        x_sigma_deg=max(ra.sigma_deg),
    )
