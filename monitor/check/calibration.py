"""The calibration of one camera, loaded from the registry: the active intrinsics, hand-eye and
grasp offsets, and the fiducial reference valid for them.

A :class:`CalibrationSnapshot` is what one camera's checks use and what its pick log is built
from (:func:`monitor.daemon.pick_service.pick_calibration`): the daemon loads it once per camera
(:func:`load_snapshot`, one loader) and keeps the last one, so checks and picks go on with it
while the database is unreachable, and both follow an activation together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from monitor.picklog.calibration import GraspOffset
from registry.artefacts import (
    ArtefactKind,
    ArtefactVersion,
    FiducialReferencePayload,
    FiducialReferenceResiduals,
    GraspPayload,
    HandEyePayload,
    IntrinsicsPayload,
    StreamKey,
)
from registry.core.camera import CameraModel
from registry.core.drift import CalibrationVersions
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.frames import FramedTransform
from registry.io.intrinsics_file import camera_model_from_payload
from registry.store import Registry
from registry.version_flags import provisional_reason, unmeasured_reason

__all__ = [
    "MAX_REANCHOR_CHAIN",
    "CalibrationSnapshot",
    "anchored_to",
    "load_snapshot",
    "reference_measurement",
]


@dataclass(frozen=True)
class CalibrationSnapshot:
    """The active intrinsics and hand-eye of a camera+lens and the active fiducial reference
    (each with its version, ``None`` when the stream has no active version); the active grasp
    offset of every part (and gripper) registered for them; ``unmeasured``: artefact kind ->
    the import record of an active intrinsics or hand-eye imported unmeasured; ``provisional``:
    why the active hand-eye is provisional (re-anchored, unconfirmed), else ``None``."""

    camera: str
    lens: str
    intrinsics: CameraModel | None = None
    intrinsics_version: int | None = None
    hand_eye: FramedTransform | None = None
    hand_eye_version: int | None = None
    reference: FiducialMeasurement | None = None
    reference_version: int | None = None
    reference_set: CalibrationVersions | None = None
    reference_check_pose: FramedTransform | None = None
    loaded_ns: int = 0
    grasps: tuple[GraspOffset, ...] = ()
    unmeasured: dict[str, str] = field(default_factory=dict)
    provisional: str | None = None

    @property
    def active_set(self) -> CalibrationVersions | None:
        if self.intrinsics_version is None or self.hand_eye_version is None:
            return None
        return CalibrationVersions(f"v{self.intrinsics_version}", f"v{self.hand_eye_version}")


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


MAX_REANCHOR_CHAIN = 64
"""Re-anchors of re-anchors followed back to the measured X (a guard against a cycle)."""


def anchored_to(registry: Registry, hand_eye: ArtefactVersion, reference: ArtefactVersion) -> bool:
    """Whether ``hand_eye`` was re-anchored (``fiducial-reanchor``, possibly through earlier
    re-anchors) to ``reference`` from the hand-eye version the reference was measured through.

    Such an X keeps the original reference valid: checks through it compare against the
    reference it was anchored to, so a second move of the camera still shows as drift (a
    reference re-measured through a provisional X would hide it)."""
    wanted = reference.artefact.lineage.hand_eye_version
    v = hand_eye
    for _ in range(MAX_REANCHOR_CHAIN):
        lin = v.artefact.lineage
        if lin.previous_hand_eye_version is None:
            return False
        if lin.fiducial_reference_version != reference.version:
            return False
        if lin.previous_hand_eye_version == wanted:
            return True
        v = registry.get(v.key, lin.previous_hand_eye_version)
    return False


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
        intr = camera_model_from_payload(p)
    he = None
    if vh is not None:
        ph = vh.artefact.payload
        assert isinstance(ph, HandEyePayload)
        he = ph.transform
    ref = ref_set = check_pose = None
    if vr is not None:
        ref = reference_measurement(vr)
        lin = vr.artefact.lineage
        through = f"v{lin.hand_eye_version}"
        if vh is not None and anchored_to(registry, vh, vr):
            through = f"v{vh.version}"  # re-anchored to this reference: it stays the one
        ref_set = CalibrationVersions(f"v{lin.intrinsics_version}", through)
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
        _grasps(registry, camera, lens),
        {
            v.key.kind.value: reason
            for v in (vi, vh)
            if v is not None and (reason := unmeasured_reason(registry, v))
        },
        None if vh is None else provisional_reason(registry, vh),
    )


def _grasps(registry: Registry, camera: str, lens: str) -> tuple[GraspOffset, ...]:
    out = []
    for key in registry.streams(camera=camera, kind=ArtefactKind.GRASP):
        if key.lens != lens or key.part is None:
            continue
        v = registry.active(key)
        if v is None:
            continue
        payload = v.artefact.payload
        assert isinstance(payload, GraspPayload)
        out.append(GraspOffset(key.part, payload.transform, v.version, key.gripper))
    return tuple(out)
