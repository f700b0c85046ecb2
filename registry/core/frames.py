"""Framed rigid transforms: ``T_a_b``, the pose of frame ``b`` expressed in frame ``a``.

``p_a = T_a_b @ p_b``; compositions cancel inner names (``T_base_cam = T_base_flange @
T_flange_cam``). Matrices are 4x4 homogeneous, float64, right-handed, column vectors, translation
in metres. A :class:`FramedTransform` carries ``parent`` (a) and ``child`` (b) with the matrix, like
a ROS ``TransformStamped``; ``@`` checks that the inner frames match and raises
:class:`~registry.errors.FrameMismatch` otherwise.

Plain-array helpers (``check_T``, ``T_from_R_t``, ``inv_T``) are for numeric code inside a module.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.errors import FrameMismatch, InvalidInput, InvalidTransform

__all__ = [
    "FRAME_NAME",
    "FramedTransform",
    "T_from_R_t",
    "check_T",
    "check_frame_name",
    "compose",
    "inv_T",
    "rotation_angle",
]

FRAME_NAME = re.compile(r"^[a-z][a-z0-9]{0,31}$")
"""Frame names: short lowercase tokens without underscores (``base``, ``flange``, ``cam``)."""

ORTHONORMAL_TOL = 1e-6
"""Largest ``|R^T R - I|`` (max abs entry) accepted as a rotation."""

Mat4 = NDArray[np.float64]


def check_frame_name(name: str) -> str:
    """Return ``name`` if it is a valid frame name, else raise :class:`InvalidInput`."""
    if not isinstance(name, str) or not FRAME_NAME.match(name):
        raise InvalidInput(
            f"invalid frame name {name!r}: expected a short lowercase token without underscores "
            "(e.g. 'base', 'flange', 'cam', 'target')"
        )
    return name


def check_T(T: ArrayLike, name: str = "T") -> Mat4:
    """Validate a 4x4 homogeneous rigid transform and return it as a float64 copy.

    Checks shape (4, 4), finiteness, orthonormal rotation block with det +1 and the last row
    ``[0, 0, 0, 1]``. ``name`` is used in the error message.
    """
    try:
        M = np.array(T, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidTransform(name, f"not a numeric array ({exc})") from exc
    if M.shape != (4, 4):
        raise InvalidTransform(name, f"shape is {M.shape}, expected (4, 4)")
    if not np.all(np.isfinite(M)):
        raise InvalidTransform(name, "contains NaN or infinity")
    if np.max(np.abs(M[3] - (0.0, 0.0, 0.0, 1.0))) > 1e-12:
        raise InvalidTransform(name, f"last row is {M[3].tolist()}, expected [0, 0, 0, 1]")
    R = M[:3, :3]
    err = float(np.max(np.abs(R.T @ R - np.eye(3))))
    if err > ORTHONORMAL_TOL:
        raise InvalidTransform(name, f"rotation block is not orthonormal (|R^T R - I| = {err:.1e})")
    det = float(np.linalg.det(R))
    if det < 0:
        raise InvalidTransform(name, f"rotation block is a reflection (det = {det:.3f})")
    return M


def T_from_R_t(R: ArrayLike, t: ArrayLike) -> Mat4:
    """4x4 transform from rotation ``R`` (3, 3) and translation ``t`` (3,) in metres."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64)
    T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def inv_T(T: Mat4) -> Mat4:
    """Inverse of a rigid transform (exact: ``R^T``, ``-R^T t``)."""
    R = T[:3, :3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def rotation_angle(R: NDArray[np.float64]) -> float:
    """Angle in radians of rotation matrix ``R`` (3, 3), numerically safe near 0 and pi."""
    # atan2 of |axis * sin| and cos is well conditioned everywhere, unlike arccos near 0.
    s = np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / 2.0
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.arctan2(s, c))


@dataclass(frozen=True, eq=False)
class FramedTransform:
    """``T_parent_child``: the pose of frame ``child`` expressed in frame ``parent``.

    ``matrix`` is a read-only (4, 4) float64 array, translation in metres.
    """

    parent: str
    child: str
    matrix: Mat4 = field(repr=False)

    def __post_init__(self) -> None:
        check_frame_name(self.parent)
        check_frame_name(self.child)
        M = check_T(self.matrix, self.name)
        M.setflags(write=False)
        object.__setattr__(self, "matrix", M)

    @property
    def name(self) -> str:
        """``T_parent_child``."""
        return f"T_{self.parent}_{self.child}"

    @property
    def R(self) -> NDArray[np.float64]:
        """Rotation block (3, 3)."""
        return self.matrix[:3, :3]

    @property
    def t(self) -> NDArray[np.float64]:
        """Translation (3,), metres, of the child origin in the parent frame."""
        return self.matrix[:3, 3]

    @classmethod
    def from_R_t(cls, parent: str, child: str, R: ArrayLike, t: ArrayLike) -> FramedTransform:
        return cls(parent, child, T_from_R_t(R, t))

    @classmethod
    def identity(cls, parent: str, child: str) -> FramedTransform:
        return cls(parent, child, np.eye(4))

    def inverse(self) -> FramedTransform:
        """``T_child_parent``."""
        return FramedTransform(self.child, self.parent, inv_T(self.matrix))

    def __matmul__(self, other: FramedTransform) -> FramedTransform:
        """``T_a_b @ T_b_c -> T_a_c``; raises :class:`FrameMismatch` unless inner frames agree."""
        if not isinstance(other, FramedTransform):
            return NotImplemented
        return compose(self, other)

    def apply(self, P_child: ArrayLike) -> NDArray[np.float64]:
        """Map points ``P_child`` (N, 3) or (3,), metres, into the parent frame."""
        P = np.asarray(P_child, dtype=np.float64)
        return P @ self.R.T + self.t

    def distance_to(self, other: FramedTransform) -> tuple[float, float]:
        """Translation (m) and rotation (rad) distance to ``other`` with the same frames.

        Translation is ``|t_self - t_other|``; rotation is the angle of ``R_self^T R_other``.
        """
        if (self.parent, self.child) != (other.parent, other.child):
            raise InvalidInput(f"cannot compare {self.name} with {other.name}: frames differ")
        dt = float(np.linalg.norm(self.t - other.t))
        return dt, rotation_angle(self.R.T @ other.R)

    def to_dict(self) -> dict[str, Any]:
        """``{"parent", "child", "matrix"}`` with the matrix as 4 row lists (row-major)."""
        return {"parent": self.parent, "child": self.child, "matrix": self.matrix.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FramedTransform:
        try:
            return cls(str(data["parent"]), str(data["child"]), np.asarray(data["matrix"]))
        except KeyError as exc:
            raise InvalidInput(
                f"framed transform is missing {exc.args[0]!r}: expected parent, child, matrix"
            ) from exc

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FramedTransform):
            return NotImplemented
        return (
            self.parent == other.parent
            and self.child == other.child
            and bool(np.array_equal(self.matrix, other.matrix))
        )

    def __hash__(self) -> int:
        return hash((self.parent, self.child, self.matrix.tobytes()))

    def __repr__(self) -> str:
        x, y, z = self.t
        return f"FramedTransform({self.name}, t=[{x:.6f}, {y:.6f}, {z:.6f}] m)"


def compose(a_b: FramedTransform, b_c: FramedTransform) -> FramedTransform:
    """``T_a_c = T_a_b @ T_b_c``, checking that the inner frames cancel."""
    if a_b.child != b_c.parent:
        raise FrameMismatch(a_b.name, b_c.name, a_b.child, b_c.parent)
    M = a_b.matrix @ b_c.matrix
    # Re-orthonormalise so long chains do not drift out of SO(3) by round-off.
    U, _, Vt = np.linalg.svd(M[:3, :3])
    M[:3, :3] = U @ Vt
    return FramedTransform(a_b.parent, b_c.child, M)
