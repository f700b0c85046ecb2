"""The calibration a check goes through, loaded from the registry: the active set and the
fiducial reference valid for it.

A :class:`CalibrationSnapshot` is what one camera's checks use. The daemon keeps the last one it
loaded, so checks go on with it while the database is unreachable.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from registry.artefacts import (
    ArtefactKind,
    ArtefactVersion,
    FiducialReferencePayload,
    FiducialReferenceResiduals,
    HandEyePayload,
    IntrinsicsPayload,
    StreamKey,
)
from registry.core.drift import CalibrationSet
from registry.core.fiducial_check import Intrinsics
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.frames import FramedTransform
from registry.store import Registry

__all__ = ["CalibrationSnapshot", "load_snapshot", "reference_measurement"]


@dataclass(frozen=True)
class CalibrationSnapshot:
    """The active intrinsics and hand-eye of a camera+lens and the active fiducial reference
    (each with its version, ``None`` when the stream has no active version)."""

    camera: str
    lens: str
    intrinsics: Intrinsics | None = None
    intrinsics_version: int | None = None
    hand_eye: FramedTransform | None = None
    hand_eye_version: int | None = None
    reference: FiducialMeasurement | None = None
    reference_version: int | None = None
    reference_set: CalibrationSet | None = None
    reference_check_pose: FramedTransform | None = None
    loaded_ns: int = 0

    @property
    def active_set(self) -> CalibrationSet | None:
        if self.intrinsics_version is None or self.hand_eye_version is None:
            return None
        return CalibrationSet(f"v{self.intrinsics_version}", f"v{self.hand_eye_version}")


def reference_measurement(version: ArtefactVersion) -> FiducialMeasurement:
    """A fiducial-reference artefact as the measurement checks compare against.

    Without a stored covariance (an imported reference) the noise is taken isotropic at the
    stated 1-sigma (``noise_translation_mm``, ``noise_rotation_deg``): conservative across the
    optical axis.
    """
    payload = version.artefact.payload
    res = version.artefact.residuals
    assert isinstance(payload, FiducialReferencePayload)
    assert isinstance(res, FiducialReferenceResiduals)
    if payload.covariance is not None:
        cov = np.array(payload.covariance, dtype=np.float64)
    else:
        r = math.radians(res.noise_rotation_deg)
        t = res.noise_translation_mm / 1000.0
        cov = np.diag([r * r] * 3 + [t * t] * 3)
    return FiducialMeasurement(
        payload.transform, cov, 0.0, (0.0, 0.0), 0, 0.0, (True,) * res.frames_used
    )


def _active(
    registry: Registry, kind: ArtefactKind, camera: str, lens: str
) -> ArtefactVersion | None:
    return registry.active(StreamKey(kind=kind, camera=camera, lens=lens), missing_ok=True)


def load_snapshot(registry: Registry, camera: str, lens: str, now_ns: int) -> CalibrationSnapshot:
    """The active calibration of ``camera`` + ``lens`` now (raises on database errors)."""
    vi = _active(registry, ArtefactKind.INTRINSICS, camera, lens)
    vh = _active(registry, ArtefactKind.HAND_EYE, camera, lens)
    vr = _active(registry, ArtefactKind.FIDUCIAL_REFERENCE, camera, lens)
    intr = None
    if vi is not None:
        p = vi.artefact.payload
        assert isinstance(p, IntrinsicsPayload)
        intr = Intrinsics(
            p.K_array,
            np.array(p.distortion),
            (p.image_width_px, p.image_height_px),
            p.distortion_model,
        )
    he = None
    if vh is not None:
        ph = vh.artefact.payload
        assert isinstance(ph, HandEyePayload)
        he = ph.transform
    ref = ref_set = check_pose = None
    if vr is not None:
        ref = reference_measurement(vr)
        lin = vr.artefact.lineage
        ref_set = CalibrationSet(f"v{lin.intrinsics_version}", f"v{lin.hand_eye_version}")
        pr = vr.artefact.payload
        assert isinstance(pr, FiducialReferencePayload)
        check_pose = pr.check_pose
    return CalibrationSnapshot(
        camera,
        lens,
        intr,
        None if vi is None else vi.version,
        he,
        None if vh is None else vh.version,
        ref,
        None if vr is None else vr.version,
        ref_set,
        check_pose,
        now_ns,
    )
