"""Camera presets of the virtual cell and a ready-made default cell."""

from __future__ import annotations

import numpy as np

from monitor.check.sources import Clock
from monitor.sim.cell import CameraInfo, PickObject, VirtualCell
from monitor.sim.fiducials import fid_from_face, fiducial_target
from monitor.sim.render import RenderSettings
from monitor.sim.robot import Rig, make_rig
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.mount import Setup
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidInput

__all__ = ["CAMERA_PRESETS", "camera_preset", "default_cell"]

CAMERA_PRESETS: dict[str, tuple[str, str, CameraModel]] = {
    # 2/3" 5 MP industrial camera (3.45 um pixels) behind an 8.5 mm lens: f ~ 2464 px.
    "industrial-5mp": (
        "acA2440-20gm",
        "kowa-lm8hc-f4-focus500",
        CameraModel(
            np.array([[2463.8, 0.0, 1226.4], [0.0, 2464.5, 1019.7], [0.0, 0.0, 1.0]]),
            np.array([-0.118, 0.142, 0.00031, -0.00022, -0.048]),
            (2448, 2048),
        ),
    ),
    # 1280x960 industrial camera (3.75 um pixels) behind a 6 mm lens: f ~ 1600 px. The smallest
    # preset whose view of the demo's 240 mm board at 0.6 m resolves a 1 % focal change (focal
    # scale 1-sigma ~0.1 %, docs/accuracy.md).
    "industrial-1280": (
        "acA1300-30gm",
        "kowa-lm6hc-f4-focus600",
        CameraModel(
            np.array([[1600.0, 0.0, 642.6], [0.0, 1600.5, 477.2], [0.0, 0.0, 1.0]]),
            np.array([-0.12, 0.10, 0.0002, -0.0001, -0.03]),
            (1280, 960),
        ),
    ),
    # A 640x480 USB webcam with a wide, strongly distorting lens.
    "webcam-640": (
        "c270",
        "c270-fixed-focus",
        CameraModel(
            np.array([[522.4, 0.0, 318.3], [0.0, 523.1, 241.7], [0.0, 0.0, 1.0]]),
            np.array([-0.31, 0.11, 0.0008, -0.0005, -0.02]),
            (640, 480),
        ),
    ),
}


def camera_preset(
    name: str, serial: str | None = None, mount: Setup = Setup.EYE_TO_HAND
) -> CameraInfo:
    """The camera of preset ``name`` (see CAMERA_PRESETS)."""
    if name not in CAMERA_PRESETS:
        raise InvalidInput(
            f"unknown camera preset {name!r}: expected one of {', '.join(CAMERA_PRESETS)}"
        )
    model, lens, cam = CAMERA_PRESETS[name]
    return CameraInfo(serial or f"SIM-{name}", lens, model, mount, cam)


VERIFY_OFFSET_M = (0.0, -0.17, 0.12)
"""The second fiducial's centre in the first's face frame (m): below it in the image."""


def default_cell(
    clock: Clock,
    rng: np.random.Generator,
    *,
    setup: Setup = Setup.EYE_TO_HAND,
    preset: str = "webcam-640",
    fiducial: str = "aruco:DICT_5X5_250:7:0.08",
    settings: RenderSettings | None = None,
    verify_fiducial: str | None = None,
) -> VirtualCell:
    """A plausible cell: random known X, a fiducial (any kind) ~0.6 m from the camera with its
    face tilted ~25°, two objects with four keypoints each near the fiducial; a
    ``verify_fiducial`` (up to ~100 mm across) beside it, right of the image centre, turned
    another way."""
    spec = fiducial_target(fiducial)
    info = camera_preset(preset, mount=setup)
    rig: Rig = make_rig(setup, rng)
    T_face_fid = fid_from_face(spec)
    T_cam_face = FramedTransform(
        "cam",
        "face",
        T_from_R_t(
            R_from_rotvec(np.array([np.pi + 0.35, 0.25, 0.2])), np.array([0.03, -0.02, 0.6])
        ),
    )
    if setup is Setup.EYE_TO_HAND:
        check = FramedTransform("base", "flange", T_from_R_t(np.eye(3), np.array([0.4, -0.3, 0.5])))
        T_base_face = rig.X @ T_cam_face
    else:
        T_base_face = FramedTransform(
            "base",
            "face",
            T_from_R_t(R_from_rotvec(np.array([np.pi, 0, 0.3])), np.array([0.6, -0.15, 0.01])),
        )
        check = T_base_face @ T_cam_face.inverse() @ rig.X.inverse()
    T_base_fid = T_base_face @ T_face_fid
    kp = np.array(
        [[-0.02, -0.015, 0.0], [0.02, -0.015, 0.0], [0.02, 0.015, 0.0], [-0.02, 0.015, 0.0]]
    )
    objects = []
    for k, (dx, dy) in enumerate([(-0.12, 0.06), (0.1, 0.07)]):
        T = T_base_face.matrix @ T_from_R_t(
            R_from_rotvec(np.array([0.0, 0.0, 0.4 * k])), np.array([dx, dy, 0.0])
        )
        objects.append(PickObject(f"part{k}", FramedTransform("base", "obj", T), kp))
    cell = VirtualCell(info, rig, spec, T_base_fid, check, clock, rng, objects)
    if verify_fiducial is not None:
        vspec = fiducial_target(verify_fiducial)
        T_face_vface = T_from_R_t(
            R_from_rotvec(np.array([-0.35, 0.0, 0.1])), np.array(VERIFY_OFFSET_M)
        )
        cell.verify_fiducial = vspec
        cell.T_base_vfid = FramedTransform(
            "base", "fid", T_base_face.matrix @ T_face_vface @ fid_from_face(vspec).matrix
        )
    if settings is not None:
        cell.settings = settings
    return cell
