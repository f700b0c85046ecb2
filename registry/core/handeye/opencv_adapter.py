"""The one place that translates between calwatch frames and OpenCV's hand-eye names.

OpenCV names transforms "a2b" for the pose of a in b, the other way round from ``T_b_a``:

- ``cv2.calibrateHandEye(R_gripper2base, t_gripper2base, R_target2cam, t_target2cam)`` returns
  ``cam2gripper``. Eye-in-hand: ``gripper2base = T_base_flange``, ``target2cam = T_cam_target``,
  ``cam2gripper = T_flange_cam``. Eye-to-hand: pass the inverted robot poses ``T_flange_base`` as
  ``gripper2base`` and the result is ``T_base_cam``. In the generic form ``A_i X B_i = Y`` of
  :mod:`registry.core.handeye.model` that is simply ``gripper2base = A_i``, ``target2cam = B_i``,
  result ``X``.
- ``cv2.calibrateRobotWorldHandEye(R_world2cam, t_world2cam, R_base2gripper, t_base2gripper)``
  solves ``world2cam = gripper2cam @ base2gripper @ world2base`` and returns ``base2world`` and
  ``gripper2cam``. Generically ``world2cam = B_i``, ``base2gripper = A_i^-1``; results
  ``X = gripper2cam^-1``, ``Y = base2world^-1``. It asserts on (3,) translations: pass (3, 1).

Results are returned raw (possibly NaN or a reflection); :mod:`methods` validates them.
"""

from __future__ import annotations

import enum

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.frames import T_from_R_t, inv_T

__all__ = ["Method", "solve_ax_xb", "solve_ax_xb_y"]

Array = NDArray[np.float64]


class Method(enum.Enum):
    """The seven OpenCV hand-eye methods: five AX=XB and two robot-world (AX=ZB)."""

    TSAI = "tsai"
    PARK = "park"
    HORAUD = "horaud"
    ANDREFF = "andreff"
    DANIILIDIS = "daniilidis"
    SHAH = "shah"
    LI = "li"

    @property
    def robot_world(self) -> bool:
        """True for the methods of ``cv2.calibrateRobotWorldHandEye`` (they also solve Y)."""
        return self in (Method.SHAH, Method.LI)

    @property
    def cv_flag(self) -> int:
        return int(
            {
                Method.TSAI: cv2.CALIB_HAND_EYE_TSAI,
                Method.PARK: cv2.CALIB_HAND_EYE_PARK,
                Method.HORAUD: cv2.CALIB_HAND_EYE_HORAUD,
                Method.ANDREFF: cv2.CALIB_HAND_EYE_ANDREFF,
                Method.DANIILIDIS: cv2.CALIB_HAND_EYE_DANIILIDIS,
                Method.SHAH: cv2.CALIB_ROBOT_WORLD_HAND_EYE_SHAH,
                Method.LI: cv2.CALIB_ROBOT_WORLD_HAND_EYE_LI,
            }[self]
        )


def _split(Ts: Array) -> tuple[list[Array], list[Array]]:
    """Rotations (3, 3) and translations as (3, 1) columns, as both OpenCV functions accept."""
    return [np.ascontiguousarray(T[:3, :3]) for T in Ts], [
        np.ascontiguousarray(T[:3, 3].reshape(3, 1)) for T in Ts
    ]


def solve_ax_xb(A: Array, B: Array, method: Method) -> Array:
    """X (4, 4) from ``A_i X B_i = Y`` with ``cv2.calibrateHandEye``.

    ``A`` (N, 4, 4) robot side, ``B`` (N, 4, 4) ``T_cam_target``, metres. Raw result: may hold
    NaN or a reflection when the motion is degenerate. Raises ``cv2.error`` on bad input.
    """
    if method.robot_world:
        raise ValueError(f"{method.value} is a robot-world method: use solve_ax_xb_y")
    R_gripper2base, t_gripper2base = _split(A)
    R_target2cam, t_target2cam = _split(B)
    R_cam2gripper, t_cam2gripper = cv2.calibrateHandEye(
        R_gripper2base, t_gripper2base, R_target2cam, t_target2cam, method=method.cv_flag
    )
    return T_from_R_t(R_cam2gripper, t_cam2gripper)


def solve_ax_xb_y(A: Array, B: Array, method: Method) -> tuple[Array, Array]:
    """(X, Y), each (4, 4), from ``A_i X B_i = Y`` with ``cv2.calibrateRobotWorldHandEye``."""
    if not method.robot_world:
        raise ValueError(f"{method.value} is an AX=XB method: use solve_ax_xb")
    R_world2cam, t_world2cam = _split(B)
    R_base2gripper, t_base2gripper = _split(np.array([inv_T(T) for T in A]))
    R_base2world, t_base2world, R_gripper2cam, t_gripper2cam = cv2.calibrateRobotWorldHandEye(
        R_world2cam, t_world2cam, R_base2gripper, t_base2gripper, method=method.cv_flag
    )
    X = inv_T(T_from_R_t(R_gripper2cam, t_gripper2cam))
    Y = inv_T(T_from_R_t(R_base2world, t_base2world))
    return X, Y
