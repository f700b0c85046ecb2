"""Replay a pick under another calibration: "would it have hit with the old X?".

The pick's recorded inputs (keypoints, model points, ``T_cam_obj``, ``T_base_flange``) are pushed
through another hand-eye X and/or other intrinsics:

- another X: ``T_base_cam' = X'`` (eye-to-hand) or ``T_base_flange @ X'`` (eye-in-hand), then
  ``T_base_obj' = T_base_cam' @ T_cam_obj`` and ``T_base_grasp' = T_base_obj' @ T_obj_grasp``;
- other intrinsics: ``T_cam_obj'`` is re-solved with PnP from the recorded keypoints (N, 2) px and
  their model points (N, 3) m, starting at the recorded pose.

The grasp offset is the one the pick used (``T_obj_grasp = T_base_obj^-1 @ T_base_grasp`` from the
record). Differences are between the recorded and the replayed poses, in mm and degrees.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from monitor.picklog.record import PickRecord
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput

__all__ = ["ReplayResult", "replay_pick", "solve_pnp"]


@dataclass(frozen=True)
class ReplayResult:
    """The pick's poses recomputed, and how far they moved from the recorded ones."""

    pick_id: str
    T_cam_obj: FramedTransform
    T_base_cam: FramedTransform
    T_base_obj: FramedTransform
    T_base_grasp: FramedTransform | None
    obj_shift_mm: float
    obj_rotation_deg: float
    grasp_shift_mm: float | None
    grasp_rotation_deg: float | None
    pnp_rms_px: float | None  # reprojection RMS of the re-solved pose (new intrinsics only)

    def to_dict(self) -> dict[str, Any]:
        return {
            "pick_id": self.pick_id,
            "T_cam_obj": self.T_cam_obj.to_dict(),
            "T_base_cam": self.T_base_cam.to_dict(),
            "T_base_obj": self.T_base_obj.to_dict(),
            "T_base_grasp": None if self.T_base_grasp is None else self.T_base_grasp.to_dict(),
            "obj_shift_mm": self.obj_shift_mm,
            "obj_rotation_deg": self.obj_rotation_deg,
            "grasp_shift_mm": self.grasp_shift_mm,
            "grasp_rotation_deg": self.grasp_rotation_deg,
            "pnp_rms_px": self.pnp_rms_px,
        }


def solve_pnp(
    uv_px: NDArray[np.float64],
    P_obj: NDArray[np.float64],
    camera: CameraModel,
    guess: FramedTransform,
) -> tuple[FramedTransform, float]:
    """``T_cam_obj`` from keypoints ``uv_px`` (N, 2) px and model points ``P_obj`` (N, 3) m under
    ``camera`` (:meth:`CameraModel.solve_pnp`, Levenberg-Marquardt in the image from ``guess``);
    and the reprojection RMS, px."""
    if len(uv_px) < 4:
        raise InvalidInput(f"re-solving the pose needs >= 4 keypoints, the pick has {len(uv_px)}")
    try:
        pnp = camera.solve_pnp(P_obj, uv_px, guess)
    except InvalidInput as exc:
        raise InvalidInput(
            f"PnP found no pose for the recorded keypoints under these intrinsics ({exc})"
        ) from exc
    return pnp.T, pnp.rms_px


def replay_pick(
    record: PickRecord, *, X: FramedTransform | None = None, intrinsics: CameraModel | None = None
) -> ReplayResult:
    """The pick of ``record`` under hand-eye ``X`` (``T_base_cam`` or ``T_flange_cam``; ``None``:
    the recorded one) and ``intrinsics`` (``None``: keep the recorded ``T_cam_obj``)."""
    T_cam_obj = record.T_cam_obj
    rms: float | None = None
    if intrinsics is not None:
        if record.P_obj is None:
            raise InvalidInput(
                f"pick {record.pick_id!r} has no model points: its pose cannot be re-solved "
                "under other intrinsics"
            )
        T_cam_obj, rms = solve_pnp(
            np.array(record.uv_px, dtype=np.float64),
            np.array(record.P_obj, dtype=np.float64),
            intrinsics,
            record.T_cam_obj,
        )
    if X is None:
        T_base_cam = record.T_base_cam
    elif (X.parent, X.child) == ("base", "cam"):
        T_base_cam = X
    elif (X.parent, X.child) == ("flange", "cam"):
        if record.T_base_flange is None:
            raise InvalidInput(
                f"pick {record.pick_id!r} has no robot pose T_base_flange: an eye-in-hand X "
                "cannot be applied"
            )
        T_base_cam = record.T_base_flange @ X
    else:
        raise InvalidInput(f"hand-eye X must be T_base_cam or T_flange_cam, got {X.name}")
    T_base_obj = T_base_cam @ T_cam_obj
    d_obj_m, d_obj_rad = record.T_base_obj.distance_to(T_base_obj)
    T_base_grasp = None
    d_grasp: tuple[float, float] | None = None
    if record.T_base_grasp is not None:
        T_obj_grasp = record.T_base_obj.inverse() @ record.T_base_grasp
        T_base_grasp = T_base_obj @ T_obj_grasp
        d_grasp = record.T_base_grasp.distance_to(T_base_grasp)
    return ReplayResult(
        pick_id=record.pick_id,
        T_cam_obj=T_cam_obj,
        T_base_cam=T_base_cam,
        T_base_obj=T_base_obj,
        T_base_grasp=T_base_grasp,
        obj_shift_mm=d_obj_m * 1e3,
        obj_rotation_deg=math.degrees(d_obj_rad),
        grasp_shift_mm=None if d_grasp is None else d_grasp[0] * 1e3,
        grasp_rotation_deg=None if d_grasp is None else math.degrees(d_grasp[1]),
        pnp_rms_px=rms,
    )
