"""The virtual cell: camera, robot, true X, fixed fiducial, objects to pick, clock and faults.

Everything that changes with time is a function of the injected clock (integer ns since the
epoch, UTC), so tests and the demo can run shifts in milliseconds. Faults are scheduled windows
``[start_ns, end_ns)`` (``end_ns`` None: until the end):

- ``nudge``: the camera mount moved by a rigid ``delta`` (``T_cam_camnew``, applied on the camera
  side of X) from ``start_ns`` on;
- ``thermal-drift``: focal length grows by ``ppm_per_hour`` from ``start_ns`` on;
- ``occluded-fiducial``: something covers the fiducial;
- ``disconnect``: ``grab`` raises CameraUnavailable;
- ``corrupt-frame``: frames come back torn (a band of rows shifted and zeroed);
- ``stale-pose``: the robot keeps reporting the pose (and stamp) it had at ``start_ns``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from monitor.check.sources import CameraUnavailable, Clock, Frame, StampedPose
from monitor.sim.fiducials import FiducialTarget, fiducial_extent, fiducial_texture
from monitor.sim.render import Placement, RayMap, RenderSettings, make_background, render_scene
from monitor.sim.robot import Rig
from monitor.sim.textures import make_plate_texture
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.errors import InvalidInput

__all__ = [
    "CameraInfo",
    "Fault",
    "FaultKind",
    "ManualClock",
    "PickObject",
    "VirtualCamera",
    "VirtualCell",
    "VirtualRobot",
]

NS_PER_HOUR = 3_600_000_000_000


class FaultKind(StrEnum):
    """The faults the virtual cell can inject."""

    NUDGE = "nudge"
    THERMAL_DRIFT = "thermal-drift"
    OCCLUDED_FIDUCIAL = "occluded-fiducial"
    DISCONNECT = "disconnect"
    CORRUPT_FRAME = "corrupt-frame"
    STALE_POSE = "stale-pose"


@dataclass(frozen=True)
class Fault:
    """One scheduled fault; see the module docstring for each kind's parameters."""

    kind: FaultKind
    start_ns: int
    end_ns: int | None = None
    delta: FramedTransform | None = None
    ppm_per_hour: float = 0.0

    def __post_init__(self) -> None:
        if self.kind is FaultKind.NUDGE and (
            self.delta is None or (self.delta.parent, self.delta.child) != ("cam", "camnew")
        ):
            raise InvalidInput("a nudge needs delta = T_cam_camnew (parent 'cam', child 'camnew')")
        if self.end_ns is not None and self.end_ns <= self.start_ns:
            raise InvalidInput(f"fault {self.kind.value} ends before it starts")

    def active(self, t_ns: int) -> bool:
        """Whether the fault is on at ``t_ns``."""
        return self.start_ns <= t_ns and (self.end_ns is None or t_ns < self.end_ns)


@dataclass(frozen=True)
class CameraInfo:
    """The camera of the cell: identity (registry key) and its true intrinsics."""

    serial: str
    lens: str
    model: str
    mount: Setup
    intrinsics: CameraModel


@dataclass(frozen=True, eq=False)
class PickObject:
    """A part to pick: ``T_base_obj`` and model keypoints (N, 3) m in ``obj`` (z = 0 plane)."""

    name: str
    T_base_obj: FramedTransform
    keypoints_obj: NDArray[np.float64]
    half_size_m: float = 0.04


class ManualClock:
    """A clock the test or demo sets and advances (ns since the epoch, UTC)."""

    def __init__(self, start_ns: int) -> None:
        self.t_ns = int(start_ns)

    def __call__(self) -> int:
        return self.t_ns

    def advance(self, seconds: float) -> int:
        """Move time forward by ``seconds``; returns the new time."""
        self.t_ns += round(seconds * 1e9)
        return self.t_ns


@dataclass
class VirtualCell:
    """A simulated cell. ``rig`` holds the true X (and the calibration target's mount);
    ``T_base_fid`` is the monitor fiducial fixed in the cell; ``check_pose`` is the robot pose
    (``T_base_flange``) at which the fiducial is checked (eye-in-hand) or the robot's rest pose;
    ``verify_fiducial`` at ``T_base_vfid``: a second fiducial in the same view, or ``None``."""

    camera: CameraInfo
    rig: Rig
    fiducial: FiducialTarget
    T_base_fid: FramedTransform
    check_pose: FramedTransform
    clock: Clock
    rng: np.random.Generator
    objects: list[PickObject] = field(default_factory=list)
    faults: list[Fault] = field(default_factory=list)
    settings: RenderSettings = field(
        default_factory=lambda: RenderSettings(
            blur_sigma_px=0.6, read_noise_dn=1.5, shot_gain_e_per_dn=8.0, vignetting=0.15
        )
    )
    start_ns: int = 0
    verify_fiducial: FiducialTarget | None = None
    T_base_vfid: FramedTransform | None = None
    _pose: FramedTransform | None = None
    _rays: dict[float, RayMap] = field(default_factory=dict)
    _background: NDArray[np.float32] | None = None
    _held: dict[int, StampedPose] = field(default_factory=dict)

    # -- truth at time t -------------------------------------------------------------------
    def _active(self, kind: FaultKind, t_ns: int) -> list[Fault]:
        return [f for f in self.faults if f.kind is kind and f.active(t_ns)]

    def intrinsics_at(self, t_ns: int) -> CameraModel:
        """The true intrinsics at ``t_ns`` (thermal drift applied)."""
        ppm = sum(
            f.ppm_per_hour * (t_ns - f.start_ns) / NS_PER_HOUR
            for f in self._active(FaultKind.THERMAL_DRIFT, t_ns)
        )
        cam = self.camera.intrinsics
        return cam if ppm == 0 else cam.with_focal_scale(1.0 + ppm * 1e-6)

    def X_at(self, t_ns: int) -> FramedTransform:
        """The true X at ``t_ns`` (nudges applied on the camera side)."""
        M = self.rig.X.matrix
        for f in self._active(FaultKind.NUDGE, t_ns):
            assert f.delta is not None
            M = M @ f.delta.matrix
        return FramedTransform(self.rig.X.parent, "cam", M)

    def robot_pose_true(self) -> FramedTransform:
        """Where the flange really is now."""
        return self._pose or self.check_pose

    def move_robot(self, T_base_flange: FramedTransform) -> None:
        """Command the (perfect) robot to a pose."""
        if (T_base_flange.parent, T_base_flange.child) != ("base", "flange"):
            raise InvalidInput(f"robot poses are T_base_flange, got {T_base_flange.name}")
        self._pose = T_base_flange

    def T_base_cam_at(self, t_ns: int) -> FramedTransform:
        """The true camera pose in the base frame at ``t_ns``."""
        X = self.X_at(t_ns)
        return self.robot_pose_true() @ X if self.rig.setup is Setup.EYE_IN_HAND else X

    def T_cam_fid_at(self, t_ns: int) -> FramedTransform:
        """The true fiducial pose seen from the camera."""
        return self.T_base_cam_at(t_ns).inverse() @ self.T_base_fid

    def keypoints_px(self, obj: PickObject, t_ns: int) -> NDArray[np.float64]:
        """True image positions (N, 2) px of an object's keypoints at ``t_ns``."""
        T_cam_obj = self.T_base_cam_at(t_ns).inverse() @ obj.T_base_obj
        return self.intrinsics_at(t_ns).project_target(obj.keypoints_obj, T_cam_obj)

    # -- rendering -------------------------------------------------------------------------
    def _placements(self, t_ns: int) -> list[Placement]:
        T_cam_base = self.T_base_cam_at(t_ns).inverse()
        out = []
        fid_tex = fiducial_texture(self.fiducial)
        if self._active(FaultKind.OCCLUDED_FIDUCIAL, t_ns):
            x0, x1, y0, y1 = fiducial_extent(self.fiducial)
            mx, my = (x1 - x0) / 2, (y1 - y0) / 2  # a cover twice the pattern's size
            out.append(
                Placement(
                    make_plate_texture((x0 - mx, x1 + mx, y0 - my, y1 + my), np.zeros((0, 2)), 0.0),
                    T_cam_base @ self.T_base_fid,
                )
            )
        else:
            out.append(Placement(fid_tex, T_cam_base @ self.T_base_fid))
        if self.verify_fiducial is not None and self.T_base_vfid is not None:
            out.append(
                Placement(fiducial_texture(self.verify_fiducial), T_cam_base @ self.T_base_vfid)
            )
        for obj in self.objects:
            h = obj.half_size_m
            tex = make_plate_texture((-h, h, -h, h), obj.keypoints_obj[:, :2], 0.004)
            out.append(Placement(tex, T_cam_base @ obj.T_base_obj))
        return out

    def render(self, t_ns: int) -> NDArray[np.uint8]:
        """The frame the camera sees at ``t_ns`` (no disconnect/corruption applied)."""
        cam = self.intrinsics_at(t_ns)
        rays = self._rays.get(cam.fx)
        if rays is None:
            rays = RayMap.for_camera(cam)
            self._rays = {cam.fx: rays}  # keep one: drift changes it slowly
        if self._background is None:
            self._background = make_background(cam.image_size, np.random.default_rng(12345))
        return render_scene(
            cam,
            self._placements(t_ns),
            settings=self.settings,
            rng=self.rng,
            background=self._background,
            rays=rays,
        )

    def grab(self) -> Frame:
        """The next frame now, with faults applied; raises CameraUnavailable on disconnect."""
        t = int(self.clock())
        name = f"sim:{self.camera.serial}"
        if self._active(FaultKind.DISCONNECT, t):
            raise CameraUnavailable(name, "camera disconnected (simulated fault)")
        img = self.render(t)
        if self._active(FaultKind.CORRUPT_FRAME, t):
            h = img.shape[0]
            a = int(self.rng.integers(0, h // 2))
            img[a : a + h // 3] = np.roll(
                img[a : a + h // 3], int(self.rng.integers(20, 200)), axis=1
            )
            img[a + h // 3 :] = 0
        return Frame(img, t, name)

    def current_pose(self) -> StampedPose:
        """What the robot controller reports now (stale-pose fault: the old pose and stamp)."""
        t = int(self.clock())
        stale = self._active(FaultKind.STALE_POSE, t)
        if stale:
            first = min(stale, key=lambda f: f.start_ns)
            held = self._held.get(first.start_ns)
            if held is None:
                held = StampedPose(self.robot_pose_true(), first.start_ns)
                self._held[first.start_ns] = held
            return held
        return StampedPose(self.robot_pose_true(), t)


class VirtualCamera:
    """The virtual cell's camera as a :class:`monitor.check.sources.FrameSource`."""

    def __init__(self, cell: VirtualCell) -> None:
        self.cell = cell

    @property
    def name(self) -> str:
        """``sim:<serial>``."""
        return f"sim:{self.cell.camera.serial}"

    def grab(self) -> Frame:
        """A frame now (faults applied)."""
        return self.cell.grab()


class VirtualRobot:
    """The virtual cell's robot as a :class:`monitor.check.sources.RobotPoseSource`."""

    def __init__(self, cell: VirtualCell) -> None:
        self.cell = cell

    def current_pose(self) -> StampedPose:
        """``T_base_flange`` now as the controller reports it."""
        return self.cell.current_pose()
