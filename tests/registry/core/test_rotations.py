from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from registry.core.frames import rotation_angle
from registry.core.rotations import (
    R_from_euler,
    R_from_q_wxyz,
    R_from_q_xyzw,
    R_from_rotvec,
    euler_from_R,
    q_wxyz_from_R,
    q_xyzw_from_R,
    rotvec_from_R,
)
from registry.errors import InvalidInput

rotvecs = st.lists(st.floats(-3.1, 3.1), min_size=3, max_size=3)
ORDERS = ["XYZ", "ZYX", "ZXY", "YXZ", "XZY", "YZX", "ZYZ", "XYX"]


def Rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def Ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


@given(rotvecs)
def test_quaternion_round_trips(rv: list[float]) -> None:
    R = R_from_rotvec(rv)
    np.testing.assert_allclose(R_from_q_wxyz(q_wxyz_from_R(R)), R, atol=1e-9)
    np.testing.assert_allclose(R_from_q_xyzw(q_xyzw_from_R(R)), R, atol=1e-9)
    q = q_wxyz_from_R(R)
    np.testing.assert_allclose(q_xyzw_from_R(R), [q[1], q[2], q[3], q[0]], atol=1e-12)
    assert q[0] >= 0


@given(rotvecs)
def test_rotvec_round_trip(rv: list[float]) -> None:
    R = R_from_rotvec(rv)
    np.testing.assert_allclose(R_from_rotvec(rotvec_from_R(R)), R, atol=1e-9)


@pytest.mark.parametrize("order", ORDERS)
@pytest.mark.parametrize("intrinsic", [True, False])
@given(angles=st.lists(st.floats(-1.2, 1.2), min_size=3, max_size=3))
def test_euler_round_trip(order: str, intrinsic: bool, angles: list[float]) -> None:
    R = R_from_euler(angles, order, intrinsic=intrinsic)
    back = R_from_euler(euler_from_R(R, order, intrinsic=intrinsic), order, intrinsic=intrinsic)
    # Within 1e-7 rad of SciPy's gimbal-lock threshold the proper orders (ZYZ, XYX) lose the
    # sign of a tiny middle angle; 1e-6 rad is still far below any robot's resolution.
    assert rotation_angle(back.T @ R) < 1e-6


def test_euler_convention_is_pinned() -> None:
    a, b, c = 0.3, -0.4, 0.5
    # Intrinsic Z, Y', X'': R = Rz(a) Ry(b) Rx(c) (KUKA A, B, C).
    np.testing.assert_allclose(
        R_from_euler([a, b, c], "ZYX", intrinsic=True), Rz(a) @ Ry(b) @ Rx(c), atol=1e-12
    )
    # Extrinsic (fixed) X, Y, Z: R = Rz(c) Ry(b) Rx(a) (Fanuc W, P, R).
    np.testing.assert_allclose(
        R_from_euler([a, b, c], "XYZ", intrinsic=False), Rz(c) @ Ry(b) @ Rx(a), atol=1e-12
    )
    np.testing.assert_allclose(
        R_from_euler([30, 0, 0], "ZYX", intrinsic=True, degrees=True), Rz(np.radians(30))
    )


def test_quaternion_order_is_pinned() -> None:
    # 90 degrees about z: w = cos 45, z = sin 45.
    h = np.sqrt(0.5)
    np.testing.assert_allclose(R_from_q_wxyz([h, 0, 0, h]), Rz(np.pi / 2), atol=1e-12)
    np.testing.assert_allclose(R_from_q_xyzw([0, 0, h, h]), Rz(np.pi / 2), atol=1e-12)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: R_from_q_wxyz([1, 0, 0, 0.5]), "norm 1.118"),
        (lambda: R_from_q_xyzw([0, 0, 0]), "4 values"),
        (lambda: R_from_rotvec([0, np.nan, 0]), "NaN"),
        (lambda: R_from_euler([0, 0, 0], "ZZY", intrinsic=True), "repeats an axis"),
        (lambda: R_from_euler([0, 0, 0], "ABC", intrinsic=True), "three of X, Y, Z"),
    ],
)
def test_bad_rotations_name_the_problem(call: object, message: str) -> None:
    with pytest.raises(InvalidInput, match=message):
        call()  # type: ignore[operator]
