"""Simulated robot: eye-in-hand / eye-to-hand rigs with a known X, pose sampling, noise, outliers.

Frames (DESIGN §1): ``T_base_flange`` from the robot; X is ``T_flange_cam`` (eye-in-hand, the
target fixed in the cell: ``T_base_target``) or ``T_base_cam`` (eye-to-hand, the target on the
flange: ``T_flange_target``). Metres and radians; ``rng`` is always passed in.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.mount import Setup
from registry.core.rotations import R_from_rotvec
from registry.core.targets import TargetSpec
from registry.errors import InvalidInput

__all__ = [
    "Degenerate",
    "Rig",
    "RobotSample",
    "Setup",
    "add_pose_noise",
    "look_at",
    "make_rig",
    "sample_poses",
]

Mat4 = NDArray[np.float64]


class Degenerate(StrEnum):
    """Deliberately poor motion sets (for testing diagnostics)."""

    SINGLE_AXIS = "single-axis"
    """All rotations about the flange z axis: the translation along it is unobservable."""
    TRANSLATION_ONLY = "translation-only"
    """One orientation, only translations: the hand-eye rotation is unobservable."""


@dataclass(frozen=True)
class Rig:
    """A cell geometry with known truth: ``X`` and the fixed transform on the other side."""

    setup: Setup
    X: FramedTransform
    """``T_flange_cam`` (eye-in-hand) or ``T_base_cam`` (eye-to-hand)."""
    T_fixed: FramedTransform
    """``T_base_target`` (eye-in-hand) or ``T_flange_target`` (eye-to-hand)."""

    def __post_init__(self) -> None:
        want = (
            (("flange", "cam"), ("base", "target"))
            if self.setup is Setup.EYE_IN_HAND
            else (("base", "cam"), ("flange", "target"))
        )
        got = ((self.X.parent, self.X.child), (self.T_fixed.parent, self.T_fixed.child))
        if got != want:
            raise InvalidInput(f"{self.setup.value} rig needs X {want[0]} and {want[1]}, got {got}")

    def T_cam_target(self, T_base_flange: FramedTransform) -> FramedTransform:
        """Where the target is seen from the camera at robot pose ``T_base_flange``."""
        if self.setup is Setup.EYE_IN_HAND:
            return self.X.inverse() @ T_base_flange.inverse() @ self.T_fixed
        return self.X.inverse() @ T_base_flange @ self.T_fixed

    def T_base_flange_for(self, T_cam_target: FramedTransform) -> FramedTransform:
        """The robot pose that makes the camera see the target at ``T_cam_target``."""
        if self.setup is Setup.EYE_IN_HAND:
            return self.T_fixed @ T_cam_target.inverse() @ self.X.inverse()
        return self.X @ T_cam_target @ self.T_fixed.inverse()


@dataclass(frozen=True)
class RobotSample:
    """One robot pose: the truth (used to render) and what the controller reported."""

    true: FramedTransform
    reported: FramedTransform
    stale: bool = False
    """The reported pose is the previous one (an unsynchronised / stale sample)."""


def _rot(rotvec: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(R_from_rotvec(rotvec), dtype=np.float64)


def make_rig(setup: Setup, rng: np.random.Generator, standoff_m: float = 0.5) -> Rig:
    """A plausible rig with a random, known X.

    Eye-in-hand: camera ~8 cm off the flange axis, looking along the flange z axis (tilted a
    few degrees); target on the table ``standoff_m`` below. Eye-to-hand: camera fixed 1 m from
    the base looking at the workspace; target mounted ~10 cm out on the flange.
    """
    jitter = rng.normal(0, 0.05, 3)
    if setup is Setup.EYE_IN_HAND:
        X = T_from_R_t(
            _rot(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]) + jitter),
            np.array([0.07, -0.03, 0.05]) + rng.normal(0, 0.01, 3),
        )
        # Target on the table: its z points down (into the table), seen from above.
        T_base_target = T_from_R_t(
            _rot(np.array([np.pi, 0.0, rng.uniform(-0.5, 0.5)])), np.array([0.55, 0.05, 0.02])
        )
        return Rig(
            setup,
            FramedTransform("flange", "cam", X),
            FramedTransform("base", "target", T_base_target),
        )
    # Camera at (1.2, 0, 0.9) looking back towards (0.5, 0, 0.3).
    T_base_cam = look_at(
        np.array([1.2, 0.1, 0.9]), np.array([0.5, 0.0, 0.35]), rng.uniform(-0.3, 0.3)
    )
    T_flange_target = T_from_R_t(
        _rot(np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)]) + jitter),
        np.array([0.0, 0.0, 0.1]) + rng.normal(0, 0.01, 3),
    )
    return Rig(
        setup,
        FramedTransform("base", "cam", T_base_cam),
        FramedTransform("flange", "target", T_flange_target),
    )


def look_at(eye: NDArray[np.float64], centre: NDArray[np.float64], roll_rad: float = 0.0) -> Mat4:
    """``T_world_cam`` of a camera at ``eye`` whose +z looks at ``centre`` (OpenCV frame)."""
    z = centre - eye
    z = z / np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.95 else np.array([1.0, 0.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z]) @ _rot(np.array([0.0, 0.0, roll_rad]))
    return T_from_R_t(R, eye)


def _view(
    spec: TargetSpec,
    tilt_rad: float,
    azimuth_rad: float,
    roll_rad: float,
    standoff_m: float,
    aim: NDArray[np.float64],
) -> FramedTransform:
    """``T_cam_target``: the camera ``standoff_m`` from the target centre (+ ``aim``), its
    optical axis tilted by ``tilt_rad`` from the board normal about the in-plane axis at
    ``azimuth_rad``, then rolled by ``roll_rad`` about the optical axis."""
    P = spec.object_points()
    c = 0.5 * (P.min(axis=0) + P.max(axis=0)) + aim
    # Head-on: boards are seen from their -z side (camera axes = board axes); a single marker
    # (z towards the viewer) from +z.
    R0 = np.eye(3) if spec.kind != "aruco" else np.diag([1.0, -1.0, -1.0])
    axis = np.array([np.cos(azimuth_rad), np.sin(azimuth_rad), 0.0])
    R = R0 @ _rot(tilt_rad * axis) @ _rot(np.array([0.0, 0.0, roll_rad]))
    eye = c - standoff_m * R[:, 2]
    return FramedTransform("target", "cam", T_from_R_t(R, eye)).inverse()


def _visible(cam: CameraModel, spec: TargetSpec, T: FramedTransform, margin: float) -> bool:
    P_cam = T.apply(spec.object_points())
    if np.any(P_cam[:, 2] < 0.05):
        return False
    uv = cam.project(P_cam)
    w, h = cam.image_size
    return bool(np.all((uv > margin) & (uv < np.array([w, h]) - margin)))


def sample_poses(
    rig: Rig,
    camera: CameraModel,
    spec: TargetSpec,
    n: int,
    rng: np.random.Generator,
    *,
    standoff_m: float | None = None,
    tilt_deg: tuple[float, float] = (20.0, 30.0),
    degenerate: Degenerate | None = None,
    margin_px: float = 15.0,
    spread: float = 0.15,
) -> list[FramedTransform]:
    """``n`` true ``T_base_flange`` poses that see the whole target.

    Good sets: views tilted ``tilt_deg`` from the board normal about directions spread around
    the circle (plus a few near head-on ones), rolls over ±40°, standoff varied ±20 % about
    ``standoff_m`` (default: the target fills ~half the image). Degenerate sets keep one
    orientation (translation-only) or rotate only about the flange z axis (single-axis).
    ``spread`` moves the aim point off the target centre (fraction of the target size) so that
    views cover the image (intrinsics datasets use ~0.6).
    """
    if n < 1:
        raise InvalidInput(f"number of poses must be >= 1, got {n}")
    P = spec.object_points()
    size = float(np.ptp(P[:, :2], axis=0).max())
    d0 = standoff_m or 2.0 * size * camera.fx / camera.width + 0.05
    out: list[FramedTransform] = []
    base_view = _view(spec, np.radians(22.0), 0.3, 0.2, d0, np.zeros(3))
    T0 = rig.T_base_flange_for(base_view).matrix
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 200 * n:
            raise InvalidInput(f"cannot place {n} views of {spec.to_string()} in the image")
        k = len(out)
        if degenerate is Degenerate.TRANSLATION_ONLY:
            T = T0.copy()
            T[:3, 3] += rng.uniform(-0.25, 0.25, 3) * np.array([size, size, 0.6 * d0])
        elif degenerate is Degenerate.SINGLE_AXIS:
            T = T0 @ T_from_R_t(_rot(np.array([0.0, 0.0, rng.uniform(-1.4, 1.4)])), np.zeros(3))
            T[:3, 3] += rng.uniform(-0.15, 0.15, 3) * np.array([size, size, 0.5 * d0])
        else:
            az = 2 * np.pi * (k + rng.uniform(0, 1)) / max(n, 1) * 2.3
            tilt = np.radians(rng.uniform(*tilt_deg)) if k % 5 else np.radians(rng.uniform(3, 10))
            roll = rng.uniform(-0.7, 0.7)
            aim = np.r_[rng.uniform(-spread, spread, 2) * size, 0.0]
            view = _view(spec, tilt, az, roll, d0 * rng.uniform(0.8, 1.2), aim)
            T = rig.T_base_flange_for(view).matrix
        pose = FramedTransform("base", "flange", T)
        if _visible(camera, spec, rig.T_cam_target(pose), margin_px):
            out.append(pose)
    return out


def add_pose_noise(
    poses: list[FramedTransform],
    rng: np.random.Generator,
    *,
    noise_m: float = 0.0,
    noise_rad: float = 0.0,
    outliers: int = 0,
) -> list[RobotSample]:
    """What the controller reports: each pose perturbed (per-axis Gaussian translation
    ``noise_m`` and rotation ``noise_rad`` about a random axis, in the flange frame), and
    ``outliers`` samples replaced by the previous pose (stale), never the first."""
    if outliers < 0 or (outliers and outliers >= len(poses)):
        raise InvalidInput(f"outliers must be in 0..{max(len(poses) - 1, 0)}, got {outliers}")
    reported = []
    for p in poses:
        dR = _rot(rng.normal(0.0, noise_rad, 3)) if noise_rad > 0 else np.eye(3)
        dt = rng.normal(0.0, noise_m, 3) if noise_m > 0 else np.zeros(3)
        M = p.matrix @ T_from_R_t(dR, np.zeros(3))
        M[:3, 3] += dt
        reported.append(FramedTransform("base", "flange", M))
    stale: set[int] = set()
    if outliers:
        stale = set(rng.choice(np.arange(1, len(poses)), size=outliers, replace=False).tolist())
    out: list[RobotSample] = []
    for i, p in enumerate(poses):
        if i in stale:  # the controller repeats what it reported last time
            out.append(RobotSample(p, out[i - 1].reported, stale=True))
        else:
            out.append(RobotSample(p, reported[i]))
    return out
