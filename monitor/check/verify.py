"""``monitor verify``: confirm a provisional (re-anchored) X with evidence it did not use.

Re-checking the fiducial the X was anchored to agrees by construction and is refused as
circular. The evidence is a short hold-out check (:mod:`registry.core.holdout_check`): the robot
shows a target at 2-4 poses, given as for ``calibrate hand-eye`` (poses + images), and the
views are held to the residuals of the measured X the reference came from; and/or the camera's
second fiducial (:mod:`monitor.check.second_fiducial`), measured through the X against its own
reference. When both are given both must pass. A pass records a ``confirm`` event (reason
``verified: ...``); a fail registers nothing and says what disagreed.
"""

from __future__ import annotations

from dataclasses import dataclass

from monitor.check.second_fiducial import SecondFiducial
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

__all__ = [
    "Verified",
    "confirm_verified",
    "holdout_result",
    "measured_hand_eye",
    "provisional_hand_eye",
    "verify_holdout",
]


@dataclass(frozen=True)
class Verified:
    """The provisional version, the measured X it corrects (the hold-out's limits come from
    it), the hold-out figures and the second fiducial's (each ``None`` when not given), and the
    ``confirm`` event (``None`` when it failed)."""

    version: ArtefactVersion
    measured_version: int
    holdout: HoldoutResult | None
    second: SecondFiducial | None
    event: Event | None

    @property
    def passed(self) -> bool:
        """Every piece of evidence given passed (and at least one was given)."""
        given = [e for e in (self.holdout, self.second) if e is not None]
        return bool(given) and all(e.passed for e in given)

    @property
    def problems(self) -> list[str]:
        """What disagreed, hold-out first."""
        return [p for e in (self.holdout, self.second) if e is not None for p in e.problems]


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


def measured_hand_eye(registry: Registry, provisional: ArtefactVersion) -> ArtefactVersion:
    """The measured X ``provisional`` corrects: the hand-eye its fiducial reference was
    measured through."""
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


def holdout_result(
    registry: Registry, provisional: ArtefactVersion, inputs: HandEyeInputs
) -> HoldoutResult:
    """Hold ``provisional`` X to the views of ``inputs`` (their camera: the registered
    intrinsics), within the residuals of the measured X it corrects."""
    payload = provisional.artefact.payload
    assert isinstance(payload, HandEyePayload)
    if payload.setup is not inputs.setup:
        raise InvalidInput(
            f"hold-out views are {inputs.setup.value} but the hand-eye is {payload.setup.value}"
        )
    measured = measured_hand_eye(registry, provisional)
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
    return check_holdout(
        inputs.setup, inputs.poses, observations, payload.transform, inputs.camera, expected
    )


def confirm_verified(
    registry: Registry,
    provisional: ArtefactVersion,
    *,
    holdout: HoldoutResult | None = None,
    second: SecondFiducial | None = None,
    author: str | None = None,
) -> Verified:
    """Confirm ``provisional`` when every piece of evidence given passed (a ``confirm`` event
    naming each); else register nothing. Raises :class:`InvalidInput` when none is given."""
    if holdout is None and second is None:
        raise InvalidInput(
            f"{provisional.key} v{provisional.version}: no evidence to verify with (a hold-out "
            "check or a commissioned second fiducial)"
        )
    measured = measured_hand_eye(registry, provisional).version
    done = Verified(provisional, measured, holdout, second, None)
    if not done.passed:
        return done
    parts = []
    if second is not None:
        d = second.outcome.drift
        assert d is not None
        parts.append(
            f"second fiducial {second.spec} through v{provisional.version} within "
            f"{d.translation_mm:.2f} mm / {d.rotation_deg:.3f} deg of its reference "
            f"v{second.reference_version}"
        )
    if holdout is not None:
        parts.append(
            f"hold-out of {holdout.views} views through v{provisional.version}: consistency "
            f"{holdout.consistency_mm:.2f} mm / {holdout.consistency_deg:.3f} deg"
            + (
                ""
                if holdout.reprojection_px is None
                else f", reprojection {holdout.reprojection_px:.2f} px"
            )
            + f" (limits from hand-eye v{measured})"
        )
    event = registry.confirm(
        provisional.key, provisional.version, reason="verified: " + "; ".join(parts), author=author
    )
    return Verified(provisional, measured, holdout, second, event)


def verify_holdout(
    registry: Registry, camera: str, lens: str, inputs: HandEyeInputs, *, author: str | None = None
) -> Verified:
    """Hold the active provisional X of ``camera``/``lens`` to the views of ``inputs`` (their
    camera: the registered intrinsics); confirm it when they agree."""
    v = provisional_hand_eye(registry, camera, lens)
    return confirm_verified(registry, v, holdout=holdout_result(registry, v, inputs), author=author)
