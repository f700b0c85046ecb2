"""The calibration set the pick logger computes base-frame poses through.

A plain frozen dataclass that the caller fills from the registry (the active intrinsics, hand-eye
and grasp artefacts of one camera) and hands to the logger. The hand-eye transform says the setup
by its frames: ``T_base_cam`` is eye-to-hand, ``T_flange_cam`` is eye-in-hand (then every pick
must carry the robot pose ``T_base_flange`` at capture).

Grasp offsets: ``grasps`` holds one registered offset per part (and gripper), chosen by the
pick's ``part``/``gripper``; ``T_obj_grasp`` is the offset of picks that name no part, and of
every pick when ``grasps`` is empty (a cell with one part, or an in-process caller that sets it
directly). A pick of a part that has no offset of its own gets none, never another part's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import numpy as np
from numpy.typing import NDArray

from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.errors import InvalidInput
from registry.grasp_selection import select_grasp

__all__ = ["CalibrationSet", "GraspOffset", "RosDistortionModel"]


class RosDistortionModel(StrEnum):
    """OpenCV distortion models, named as ROS ``camera_info`` / Foxglove name them."""

    PLUMB_BOB = "plumb_bob"  # radial-tangential k1 k2 p1 p2 k3
    RATIONAL_POLYNOMIAL = "rational_polynomial"  # 8, 12 or 14 coefficients
    FISHEYE = "kannala_brandt"  # OpenCV fisheye k1..k4 (Foxglove's name)


_N_COEFFS = {
    RosDistortionModel.PLUMB_BOB: (4, 5),
    RosDistortionModel.RATIONAL_POLYNOMIAL: (8, 12, 14),
    RosDistortionModel.FISHEYE: (4,),
}


@dataclass(frozen=True)
class GraspOffset:
    """A registered grasp offset: ``T_obj_grasp`` of ``part`` (with ``gripper``), its version."""

    part: str
    T_obj_grasp: FramedTransform
    version: int
    gripper: str | None = None

    def __post_init__(self) -> None:
        if (self.T_obj_grasp.parent, self.T_obj_grasp.child) != ("obj", "grasp"):
            raise InvalidInput(
                f"grasp offset of {self.part!r} must be T_obj_grasp, got {self.T_obj_grasp.name}"
            )

    @property
    def label(self) -> str:
        """``part``, or ``part@gripper``."""
        return self.part if self.gripper is None else f"{self.part}@{self.gripper}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "part": self.part,
            "gripper": self.gripper,
            "version": self.version,
            "T_obj_grasp": self.T_obj_grasp.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> GraspOffset:
        return cls(
            str(d["part"]),
            FramedTransform.from_dict(d["T_obj_grasp"]),
            int(d["version"]),
            None if d.get("gripper") is None else str(d["gripper"]),
        )


@dataclass(frozen=True, eq=False)
class CalibrationSet:
    """Intrinsics, hand-eye X and grasp offset of one camera, with their registry versions.

    - ``K``: (3, 3) camera matrix, pixels. ``distortion``: (n,) coefficients of ``model``.
    - ``image_size_px``: (width, height).
    - ``hand_eye``: X, ``T_base_cam`` (eye-to-hand) or ``T_flange_cam`` (eye-in-hand), metres.
    - ``T_obj_grasp``: the grasp frame in the object frame (users' "T_grasp_obj") of picks that
      name no part, or ``None``.
    - ``grasps``: the registered grasp offsets by part (and gripper), see :meth:`grasp_for`.
    - ``versions``: artefact kind -> version, e.g. ``{"intrinsics": 3, "hand-eye": 2}``.
    - ``tf_frames``: calwatch frame -> the cell's TF name (``{"base": "base_link"}``) for the
      frame ids of the pose and ``/tf`` messages (``[registry] tf_base_frame``, ...); the camera
      keeps its per-camera id ``cam-<serial>``, unique in a multi-camera file.
    """

    camera_serial: str
    K: NDArray[np.float64]
    distortion: NDArray[np.float64]
    image_size_px: tuple[int, int]
    hand_eye: FramedTransform
    versions: dict[str, int]
    model: RosDistortionModel = RosDistortionModel.PLUMB_BOB
    T_obj_grasp: FramedTransform | None = None
    lens: str = ""
    extra: dict[str, str] = field(default_factory=dict)
    grasps: tuple[GraspOffset, ...] = ()
    tf_frames: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        K = np.array(self.K, dtype=np.float64)
        if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
            raise InvalidInput(
                f"camera {self.camera_serial}: K must be a finite (3, 3) camera matrix with "
                f"positive focal lengths, got shape {K.shape}"
            )
        D = np.array(self.distortion, dtype=np.float64).reshape(-1)
        if D.size not in _N_COEFFS[self.model]:
            raise InvalidInput(
                f"camera {self.camera_serial}: {self.model.value} takes "
                f"{' or '.join(map(str, _N_COEFFS[self.model]))} coefficients, got {D.size}"
            )
        w, h = self.image_size_px
        if w <= 0 or h <= 0:
            raise InvalidInput(f"camera {self.camera_serial}: image size {w}x{h} is not positive")
        if (self.hand_eye.parent, self.hand_eye.child) not in (("base", "cam"), ("flange", "cam")):
            raise InvalidInput(
                f"camera {self.camera_serial}: hand-eye must be T_base_cam (eye-to-hand) or "
                f"T_flange_cam (eye-in-hand), got {self.hand_eye.name}"
            )
        if self.T_obj_grasp is not None and (
            (self.T_obj_grasp.parent, self.T_obj_grasp.child) != ("obj", "grasp")
        ):
            raise InvalidInput(f"grasp offset must be T_obj_grasp, got {self.T_obj_grasp.name}")
        K.setflags(write=False)
        D.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "distortion", D)
        object.__setattr__(self, "image_size_px", (int(w), int(h)))
        object.__setattr__(self, "versions", dict(self.versions))
        seen = set()
        for g in self.grasps:
            if (g.part, g.gripper) in seen:
                raise InvalidInput(
                    f"camera {self.camera_serial}: two grasp offsets for part {g.part!r}"
                    + ("" if g.gripper is None else f" with gripper {g.gripper!r}")
                )
            seen.add((g.part, g.gripper))
        object.__setattr__(self, "grasps", tuple(self.grasps))

    def grasp_for(self, part: str | None, gripper: str | None = None) -> GraspOffset | None:
        """The grasp offset of a pick of ``part`` with ``gripper``: the one registered for that
        part and gripper, else for the part with no gripper named; ``None`` when there is none
        (or no part is named: then :attr:`T_obj_grasp` applies)."""
        return select_grasp(self.grasps, part, gripper, _part_gripper)

    @property
    def setup(self) -> Setup:
        if self.hand_eye.parent == "base":
            return Setup.EYE_TO_HAND
        return Setup.EYE_IN_HAND

    def T_base_cam(self, T_base_flange: FramedTransform | None) -> FramedTransform:
        """The camera in the base frame at capture; eye-in-hand needs ``T_base_flange``."""
        if self.setup is Setup.EYE_TO_HAND:
            return self.hand_eye
        if T_base_flange is None:
            raise InvalidInput(
                f"camera {self.camera_serial} is eye-in-hand: the pick needs T_base_flange"
            )
        return T_base_flange @ self.hand_eye

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the attachment stored at the start of every pick-log file)."""
        return {
            "camera_serial": self.camera_serial,
            "lens": self.lens,
            "setup": self.setup.value,
            "K": self.K.tolist(),
            "distortion_model": self.model.value,
            "distortion": self.distortion.tolist(),
            "image_size_px": list(self.image_size_px),
            "hand_eye": self.hand_eye.to_dict(),
            "T_obj_grasp": None if self.T_obj_grasp is None else self.T_obj_grasp.to_dict(),
            "grasps": [g.to_dict() for g in self.grasps],
            "versions": dict(self.versions),
            "extra": dict(self.extra),
            "tf_frames": dict(self.tf_frames),
        }


def _part_gripper(g: GraspOffset) -> tuple[str | None, str | None]:
    return g.part, g.gripper
