"""``monitor verify``: confirm a provisional (re-anchored) X with evidence it did not use.

Re-checking the fiducial the X was anchored to agrees by construction and is refused as
circular. The evidence is a short hold-out check (:mod:`registry.core.holdout_check`): the robot
shows a target at 2-4 poses, given as for ``calibrate hand-eye`` (poses + images), and the
views are held to the residuals of the measured X the reference came from. A pass records a
``confirm`` event (reason ``verified: ...``); a fail registers nothing and says what disagreed.
"""

from __future__ import annotations

from dataclasses import dataclass

from registry.artefacts import (
    ArtefactKind,
    ArtefactVersion,
    HandEyePayload,
    HandEyeResiduals,
    StreamKey,
)
from registry.calibrate.batch_detect import detect_images
from registry.calibrate.hand_eye import HandEyeInputs
from registry.core.handeye import observation_from_corners
from registry.core.holdout_check import Expected, HoldoutResult, check_holdout
from registry.errors import InvalidInput
from registry.history import Event
from registry.store import Registry
from registry.version_flags import provisional_reason

__all__ = ["Verified", "provisional_hand_eye", "verify_holdout"]


@dataclass(frozen=True)
class Verified:
    """The provisional version, the measured X it was held to, the hold-out figures and the
    ``confirm`` event (``None`` when it failed)."""

    version: ArtefactVersion
    measured_version: int
    holdout: HoldoutResult
    event: Event | None


def provisional_hand_eye(registry: Registry, camera: str, lens: str) -> ArtefactVersion:
    """The active hand-eye of ``camera``/``lens`` if it is provisional; else
    :class:`InvalidInput` (nothing to verify)."""
    key = StreamKey(kind=ArtefactKind.HAND_EYE, camera=camera, lens=lens)
    v = registry.active(key, missing_ok=True)
    if v is None:
        raise InvalidInput(f"camera {camera} lens {lens} has no active hand-eye to verify")
    if provisional_reason(registry, v) is None:
        raise InvalidInput(
            f"{key} version {v.version} is not provisional: nothing to verify (verify confirms "
            "a re-anchored X)"
        )
    return v


def _measured(registry: Registry, provisional: ArtefactVersion) -> ArtefactVersion:
    lin = provisional.artefact.lineage
    key = provisional.key
    assert lin.fiducial_reference_version is not None
    ref = registry.get(
        StreamKey(kind=ArtefactKind.FIDUCIAL_REFERENCE, camera=key.camera, lens=key.lens),
        lin.fiducial_reference_version,
    )
    through = ref.artefact.lineage.hand_eye_version
    assert through is not None
    return registry.get(key, through)


def verify_holdout(
    registry: Registry, camera: str, lens: str, inputs: HandEyeInputs, *, author: str | None = None
) -> Verified:
    """Hold the active provisional X of ``camera``/``lens`` to the views of ``inputs`` (their
    camera: the registered intrinsics); confirm it when they agree."""
    v = provisional_hand_eye(registry, camera, lens)
    payload = v.artefact.payload
    assert isinstance(payload, HandEyePayload)
    if payload.setup is not inputs.setup:
        raise InvalidInput(
            f"hold-out views are {inputs.setup.value} but the hand-eye is {payload.setup.value}"
        )
    measured = _measured(registry, v)
    m_res = measured.artefact.measured
    if not isinstance(m_res, HandEyeResiduals):
        raise InvalidInput(
            f"hand-eye v{measured.version} has no measured residuals to hold the views to"
        )
    expected = Expected(
        m_res.consistency_mean_mm, m_res.consistency_mean_deg, m_res.reprojection_rms_px
    )
    found = detect_images(inputs.images, inputs.spec)
    observations = [
        None
        if d.detection is None or not d.detection.found
        else observation_from_corners(
            d.detection.image_points, d.detection.object_points, inputs.camera
        )
        for d in found
    ]
    result = check_holdout(
        inputs.setup, inputs.poses, observations, payload.transform, inputs.camera, expected
    )
    event = None
    if result.passed:
        reason = (
            f"verified: hold-out of {result.views} views through v{v.version}: consistency "
            f"{result.consistency_mm:.2f} mm / {result.consistency_deg:.3f} deg"
            + (
                ""
                if result.reprojection_px is None
                else f", reprojection {result.reprojection_px:.2f} px"
            )
            + f" (limits from hand-eye v{measured.version})"
        )
        event = registry.confirm(v.key, v.version, reason=reason, author=author)
    return Verified(v, measured.version, result, event)
