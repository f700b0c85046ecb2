"""Commissioning: measure the fiducial in the base frame through the active calibration set and
register it as a ``fiducial-reference`` artefact (lineage: the intrinsics + hand-eye versions).

The reference stores its covariance, so checks test drift per axis; its residuals state the
worst-axis 1-sigma (mm, deg). The noise floor a check of ``frames_per_check`` frames will have
is predicted from it, and thresholds below that floor are reported here, not discovered later
as false alarms.

A camera with a ``verify_fiducial`` has it measured from the same frames through the same set and
registered as its own reference (stream part ``verify``,
:data:`~registry.artefacts.VERIFY_FIDUCIAL_PART`), with its own floor; both are measured before
either is registered, so a second fiducial that is not found registers nothing.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from monitor.check.calibration import load_snapshot
from monitor.check.capture import CameraHandle, check_pose
from monitor.check.frozen_frames import refuse_frozen
from monitor.config import CameraConfig, parse_fiducial
from registry.artefacts import (
    VERIFY_FIDUCIAL_PART,
    Artefact,
    ArtefactKind,
    FiducialReferencePayload,
    FiducialReferenceResiduals,
    Lineage,
    StreamKey,
)
from registry.core.drift import (
    NoiseFloor,
    ThresholdWarning,
    noise_floor,
    predict_check_cov,
    threshold_warnings,
)
from registry.core.fiducial_check import base_from_camera, measure_with_focal_scale
from registry.core.fiducial_measurement import FiducialMeasurement, to_base_frame
from registry.core.focal_scale import FocalScale
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput, RegistryRefused
from registry.history import RegisterResult
from registry.registration import register_solution
from registry.store import Registry
from registry.version_flags import provisional_reason

__all__ = [
    "Commissioned",
    "NotCalibrated",
    "ProvisionalHandEye",
    "Reference",
    "commission",
    "predicted_floor",
    "reference_key",
]

log = logging.getLogger(__name__)


class NotCalibrated(RegistryRefused):
    """Commissioning needs an active intrinsics and hand-eye for the camera."""

    def __init__(self, camera: str, lens: str, missing: str) -> None:
        self.camera = camera
        self.lens = lens
        self.missing = missing
        super().__init__(
            f"camera {camera} lens {lens} has no active {missing}: register and activate it "
            "before commissioning the fiducial"
        )


class ProvisionalHandEye(RegistryRefused):
    """Commissioning through a provisional (re-anchored, unconfirmed) hand-eye is refused: a
    reference measured through it would make the drift it corrected disappear."""

    def __init__(self, camera: str, version: int, why: str) -> None:
        self.camera = camera
        self.version = version
        super().__init__(
            f"camera {camera}: hand-eye v{version} is provisional ({why}); the fiducial "
            "reference stays the one it was anchored to until it is confirmed"
        )


@dataclass(frozen=True)
class Reference:
    """One registered reference, its measurement, the predicted check floor and warnings."""

    result: RegisterResult
    measurement: FiducialMeasurement
    floor: NoiseFloor
    warnings: list[ThresholdWarning]


@dataclass(frozen=True)
class Commissioned(Reference):
    """The fiducial's reference (the fields of :class:`Reference`) and, with a
    ``verify_fiducial``, the second fiducial's (``verify``)."""

    verify: Reference | None = None


def reference_key(cfg: CameraConfig, *, verify: bool = False) -> StreamKey:
    """The fiducial-reference stream of ``cfg``'s fiducial, or (``verify``) of its second one."""
    return StreamKey(
        kind=ArtefactKind.FIDUCIAL_REFERENCE,
        camera=cfg.serial,
        lens=cfg.lens,
        part=VERIFY_FIDUCIAL_PART if verify else None,
    )


def predicted_floor(cfg: CameraConfig, reference: FiducialMeasurement) -> NoiseFloor:
    """Noise floor of a check of ``cfg.frames_per_check`` frames against ``reference``."""
    return noise_floor(predict_check_cov(reference, cfg.frames_per_check), cfg.thresholds())


def commission(
    cfg: CameraConfig,
    camera: CameraHandle,
    registry: Registry,
    now_ns: int,
    *,
    frames: int = 20,
    reason: str = "commissioning",
) -> Commissioned:
    """Measure ``T_base_fid`` from ``frames`` frames and register it (activated); frames that
    repeat one another exactly raise :class:`~monitor.check.frozen_frames.FrozenFrames` (nothing is
    registered)."""
    if frames < 2:
        raise InvalidInput(f"--frames {frames}: commissioning needs at least 2 frames")
    snap = load_snapshot(registry, cfg.serial, cfg.lens, now_ns)
    if snap.intrinsics is None or snap.intrinsics_version is None:
        raise NotCalibrated(cfg.serial, cfg.lens, "intrinsics")
    if snap.hand_eye is None or snap.hand_eye_version is None:
        raise NotCalibrated(cfg.serial, cfg.lens, "hand-eye")
    T_base_flange = check_pose(cfg, camera) if snap.hand_eye.parent == "flange" else None
    provisional = provisional_reason(
        registry,
        registry.get(
            StreamKey(kind=ArtefactKind.HAND_EYE, camera=cfg.serial, lens=cfg.lens),
            snap.hand_eye_version,
        ),
    )
    if provisional is not None:
        raise ProvisionalHandEye(cfg.serial, snap.hand_eye_version, provisional)
    T_base_cam = base_from_camera(snap.hand_eye, T_base_flange)
    images = [camera.frames.grab().image for _ in range(frames)]
    refuse_frozen(images)  # repeats would make the reference's noise (and so every floor) small
    lineage = Lineage(
        intrinsics_version=snap.intrinsics_version, hand_eye_version=snap.hand_eye_version
    )
    measured = [(reference_key(cfg), cfg.fiducial)]
    if cfg.verify_fiducial is not None:
        measured.append((reference_key(cfg, verify=True), cfg.verify_fiducial))
    artefacts = []
    for key, spec in measured:  # every fiducial measured before anything is registered
        m_cam, scale = measure_with_focal_scale(images, parse_fiducial(spec), snap.intrinsics)
        m = to_base_frame(m_cam, T_base_cam)
        artefacts.append((spec, m, _artefact(key, spec, m, scale, T_base_flange, lineage)))
    refs = []
    for spec, m, artefact in artefacts:
        result = register_solution(registry, artefact, reason=reason).accepted()
        floor = predicted_floor(cfg, m)
        warnings = threshold_warnings(cfg.thresholds(), floor)
        for w in warnings:
            log.warning("camera %s fiducial %s: %s", cfg.serial, spec, w.message)
        refs.append(Reference(result, m, floor, warnings))
    main = refs[0]
    return Commissioned(
        main.result, main.measurement, main.floor, main.warnings, refs[1] if len(refs) > 1 else None
    )


def _artefact(
    key: StreamKey,
    spec: str,
    m: FiducialMeasurement,
    scale: FocalScale,
    T_base_flange: FramedTransform | None,
    lineage: Lineage,
) -> Artefact:
    return Artefact(
        key=key,
        payload=FiducialReferencePayload(
            transform=m.T,
            fiducial_spec=spec,
            check_pose=T_base_flange,
            covariance=tuple(tuple(float(x) for x in row) for row in m.cov),
        ),
        residuals=FiducialReferenceResiduals(
            noise_translation_mm=1000.0 * float(m.translation_sigma_m[-1]),
            noise_rotation_deg=math.degrees(float(m.rotation_sigma_rad[-1])),
            frames_used=m.n_frames,
            corner_rms_px=m.rms_px,
            focal_scale=scale.scale,
            focal_scale_sigma=scale.sigma,
        ),
        lineage=lineage,
    )
