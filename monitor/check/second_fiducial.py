"""``monitor verify`` with the second fiducial: evidence a re-anchored X did not see.

The camera's ``verify_fiducial`` was commissioned with the fiducial, from the same frames,
through the same calibration set (its reference: stream part ``verify``); re-anchoring never
looks at it. A re-anchored X' that is right brings it back onto that reference (within the
noise) although the reference was measured through the original X: the camera moved, X' moved
with it. An X' that is wrong (the fiducial it was anchored to moved, not the camera) shows the
second fiducial off by about the fiducial's move. The comparison is a check's:
:func:`registry.core.fiducial_check.check_fiducial` with the camera's thresholds, the
significance against the reference's and the measurement's combined covariance; only ``ok``
passes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from monitor.check.calibration import load_snapshot, reference_measurement
from monitor.check.capture import CameraHandle, required_check_pose
from monitor.check.checks import TornFrames, check_frame_count, torn_rows
from monitor.check.commission import reference_key
from monitor.check.frozen_frames import refuse_frozen
from monitor.config import CameraConfig
from registry.artefacts import ArtefactVersion, FiducialReferencePayload, HandEyePayload
from registry.core.drift import CalibrationVersions, CheckOutcome, Verdict
from registry.core.fiducial_check import check_fiducial
from registry.core.fiducial_measurement import FiducialMeasurement
from registry.errors import RegistryRefused
from registry.store import Registry

__all__ = [
    "SecondFiducial",
    "SecondFiducialNotCommissioned",
    "check_second_fiducial",
    "drift_axes_mm_deg",
    "second_reference",
]


class SecondFiducialNotCommissioned(RegistryRefused):
    """The configured second fiducial has no reference valid for the X being verified."""

    def __init__(self, camera: str, spec: str, problem: str) -> None:
        self.camera = camera
        self.spec = spec
        self.problem = problem
        super().__init__(f"camera {camera}: second fiducial {spec}: {problem}")


@dataclass(frozen=True)
class SecondFiducial:
    """The second fiducial measured through the provisional X against its reference:
    ``outcome`` a check's (drift in ``base``, floor), ``problems`` what disagreed (empty:
    passed)."""

    spec: str
    reference_version: int
    outcome: CheckOutcome
    measurement: FiducialMeasurement | None
    problems: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.problems

    @property
    def measured(self) -> bool:
        """Whether the second fiducial was measured (else: not found, frames unusable)."""
        return self.outcome.drift is not None


def second_reference(
    registry: Registry, cfg: CameraConfig, measured_version: int
) -> ArtefactVersion | None:
    """The active reference of ``cfg``'s ``verify_fiducial``; ``None`` when none is configured
    or commissioned. Raises :class:`SecondFiducialNotCommissioned` when it was measured through
    another hand-eye than ``measured_version`` (the X the re-anchor corrects) or for another
    spec."""
    if cfg.verify_fiducial is None:
        return None
    ref = registry.active(reference_key(cfg, verify=True), missing_ok=True)
    if ref is None:
        return None
    payload = ref.artefact.payload
    assert isinstance(payload, FiducialReferencePayload)
    through = ref.artefact.lineage.hand_eye_version
    if through != measured_version:
        raise SecondFiducialNotCommissioned(
            cfg.serial,
            cfg.verify_fiducial,
            f"its reference v{ref.version} was measured through hand-eye v{through}, the "
            f"re-anchored X corrects v{measured_version}: re-commission after a full calibration",
        )
    if payload.fiducial_spec != cfg.verify_fiducial:
        raise SecondFiducialNotCommissioned(
            cfg.serial,
            cfg.verify_fiducial,
            f"its reference v{ref.version} is of {payload.fiducial_spec}: re-commission",
        )
    return ref


def check_second_fiducial(
    cfg: CameraConfig,
    camera: CameraHandle,
    registry: Registry,
    provisional: ArtefactVersion,
    reference: ArtefactVersion,
    now_ns: int,
    *,
    frames: int,
) -> SecondFiducial:
    """Grab ``frames`` frames, measure ``cfg``'s second fiducial through the ``provisional``
    X and compare with ``reference`` (from :func:`second_reference`) as a check does."""
    check_frame_count(frames, "--frames")
    assert cfg.verify_fiducial is not None
    snap = load_snapshot(registry, cfg.serial, cfg.lens, now_ns)
    lin = reference.artefact.lineage
    if snap.intrinsics is None or snap.intrinsics_version != lin.intrinsics_version:
        raise SecondFiducialNotCommissioned(
            cfg.serial,
            cfg.verify_fiducial,
            f"its reference v{reference.version} was measured through intrinsics "
            f"v{lin.intrinsics_version}, active is v{snap.intrinsics_version}: re-commission",
        )
    payload = provisional.artefact.payload
    assert isinstance(payload, HandEyePayload)
    X = payload.transform
    pose = (
        required_check_pose(cfg, camera, "verifying with the second fiducial")
        if X.parent == "flange"
        else None
    )
    grabbed = [camera.frames.grab().image for _ in range(frames)]
    images = [im for im in grabbed if torn_rows(im) == 0]
    if 2 * len(images) <= len(grabbed):
        raise TornFrames(len(grabbed) - len(images), len(grabbed))
    refuse_frozen(images)
    # The reference belongs to the set the provisional X corrects: compared as if through it.
    same = CalibrationVersions(f"v{lin.intrinsics_version}", f"v{provisional.version}")
    kind = cfg.verify_fiducial_kind()
    assert kind is not None
    outcome, measured = check_fiducial(
        images,
        kind,
        snap.intrinsics,
        X,
        reference_measurement(reference),
        same,
        same,
        cfg.thresholds(),
        pose,
    )
    return SecondFiducial(
        cfg.verify_fiducial,
        reference.version,
        outcome,
        measured,
        _problems(cfg.verify_fiducial, reference.version, provisional.version, outcome),
    )


def _problems(spec: str, reference: int, version: int, outcome: CheckOutcome) -> list[str]:
    if outcome.verdict is Verdict.OK:
        return []
    d = outcome.drift
    if d is None:
        return [f"second fiducial {spec} not measured ({outcome.verdict.value}): {outcome.detail}"]
    t_mm = ", ".join(f"{a} {1000.0 * v:+.2f}" for a, v in zip("xyz", d.translation_m, strict=True))
    r_deg = ", ".join(
        f"{a} {math.degrees(v):+.3f}" for a, v in zip("xyz", d.rotation_rad, strict=True)
    )
    return [
        f"second fiducial {spec} through hand-eye v{version} is off its reference "
        f"v{reference} ({outcome.verdict.value}): {d.translation_mm:.2f} mm (base {t_mm} mm), "
        f"{d.rotation_deg:.3f} deg (base {r_deg} deg); {outcome.detail}"
    ]


def drift_axes_mm_deg(outcome: CheckOutcome) -> tuple[list[float], list[float]] | None:
    """The drift per ``base`` axis (mm, deg) of ``outcome``, or ``None`` when nothing was
    measured."""
    d = outcome.drift
    if d is None:
        return None
    return [1000.0 * float(v) for v in d.translation_m], [
        float(np.degrees(v)) for v in d.rotation_rad
    ]
