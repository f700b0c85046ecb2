"""Small valid artefacts for tests (values chosen by hand, not produced by the code under test)."""

from __future__ import annotations

import numpy as np

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    FiducialReferencePayload,
    FiducialReferenceResiduals,
    GraspPayload,
    GraspResiduals,
    HandEyePayload,
    HandEyeResiduals,
    IntrinsicsPayload,
    IntrinsicsResiduals,
    Lineage,
    StreamKey,
)
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec

CAMERA, LENS = "21471234", "kowa-lm8hc-f4"


def key(kind: ArtefactKind | str, camera: str = CAMERA, lens: str = LENS, **kw: str) -> StreamKey:
    return StreamKey(kind=ArtefactKind(kind), camera=camera, lens=lens, **kw)


def intrinsics(fx: float = 1200.0, rms_px: float = 0.2, camera: str = CAMERA) -> Artefact:
    return Artefact(
        key=key("intrinsics", camera=camera),
        payload=IntrinsicsPayload(
            K=((fx, 0.0, 640.5), (0.0, fx * 1.001, 480.25), (0.0, 0.0, 1.0)),
            distortion_model="radtan5",
            distortion=(-0.12, 0.03, 1e-4, -2e-4, 0.0),
            image_width_px=1280,
            image_height_px=960,
            target_spec="charuco:5x7:0.036195:0.018256:DICT_6X6_250",
        ),
        residuals=IntrinsicsResiduals(
            rms_px=rms_px, per_view_px=(0.1, 0.2, 0.3), views_used=3, coverage=0.7
        ),
    )


def X_flange_cam(tx: float = 0.05) -> FramedTransform:
    return FramedTransform.from_R_t(
        "flange", "cam", R_from_rotvec([0.0, 0.0, np.pi / 2]), [tx, 0.0, 0.1]
    )


def hand_eye_residuals(consistency_mm: float = 0.6) -> HandEyeResiduals:
    return HandEyeResiduals(
        consistency_mean_mm=consistency_mm,
        consistency_max_mm=2 * consistency_mm,
        consistency_mean_deg=0.05,
        consistency_max_deg=0.1,
        reprojection_rms_px=0.3,
        method_spread_mm=0.4,
        method_spread_deg=0.03,
        rotation_diversity=0.5,
        poses_used=15,
        poses_rejected=1,
        method="park",
        method_reason="smallest fixed-target spread",
    )


def hand_eye(
    intrinsics_version: int = 1, consistency_mm: float = 0.6, tx: float = 0.05
) -> Artefact:
    return Artefact(
        key=key("hand-eye"),
        payload=HandEyePayload(
            setup="eye-in-hand", transform=X_flange_cam(tx), robot="ur10e", cell="cell-3"
        ),
        residuals=hand_eye_residuals(consistency_mm),
        lineage=Lineage(intrinsics_version=intrinsics_version),
    )


def grasp(part: str = "bracket-a", z: float = 0.02) -> Artefact:
    return Artefact(
        key=key("grasp", part=part),
        payload=GraspPayload(
            transform=FramedTransform.from_R_t("obj", "grasp", np.eye(3), [0.0, 0.0, z]), part=part
        ),
        residuals=GraspResiduals(source="pick-test", error_mm=0.8, trials=20),
    )


def fiducial_reference(intrinsics_version: int = 1, hand_eye_version: int = 1) -> Artefact:
    return Artefact(
        key=key("fiducial-reference"),
        payload=FiducialReferencePayload(
            transform=FramedTransform.from_R_t("base", "fid", np.eye(3), [0.8, 0.1, 0.0]),
            fiducial_spec="aruco:DICT_5X5_250:7:0.100",
        ),
        residuals=FiducialReferenceResiduals(
            noise_translation_mm=0.05, noise_rotation_deg=0.01, frames_used=5
        ),
        lineage=Lineage(intrinsics_version=intrinsics_version, hand_eye_version=hand_eye_version),
    )
