"""Robot pose formats: every round trip, and one worked example pinning each vendor preset.

The vendor examples build the expected matrix from elementary rotations written out here, not
through the code under test, so a convention slip in either place shows up.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from registry.core.frames import rotation_angle
from registry.core.poses import FORMAT_NAMES, PoseFormat, T_from_pose, pose_from_T, poses_from_rows
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidPoseFormat


def Rx(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Ry(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def Rz(deg: float) -> np.ndarray:
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def T(R: np.ndarray, t_m: list[float]) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = t_m
    return out


EULER_FORMATS = [
    f"xyz-euler-{order}-{kind}-{unit}"
    for order in ("ZYX", "XYZ", "ZYZ", "YXZ")
    for kind in ("intrinsic", "extrinsic")
    for unit in ("deg", "rad")
]
ALL_FORMATS = [*FORMAT_NAMES, *EULER_FORMATS]


@st.composite
def transforms(draw: st.DrawFn) -> np.ndarray:
    rv = draw(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
    t = draw(st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3))
    return T(R_from_rotvec(rv), t)


@pytest.mark.parametrize("name", ALL_FORMATS)
@pytest.mark.parametrize("units", ["m", "mm"])
@given(M=transforms())
def test_every_format_round_trips(name: str, units: str, M: np.ndarray) -> None:
    fmt = PoseFormat.from_name(name)
    row = pose_from_T(M, fmt, units)
    assert len(row) == fmt.n_values
    back = T_from_pose(row, fmt, units)
    np.testing.assert_allclose(back[:3, 3], M[:3, 3], atol=1e-9)
    # Within 1e-7 rad of SciPy's gimbal-lock threshold the proper orders (ZYZ) lose the sign of
    # a tiny middle angle: 1e-6 rad (1 um at 1 m) is still far below anything a robot reports.
    assert rotation_angle(back[:3, :3].T @ M[:3, :3]) < 1e-6


def test_kuka_preset_is_mm_and_intrinsic_zyx_degrees() -> None:
    # KUKA X Y Z A B C: A about Z, then B about the new Y', then C about the newest X''.
    row = [500.0, -200.0, 800.0, 30.0, -45.0, 60.0]
    expected = T(Rz(30) @ Ry(-45) @ Rx(60), [0.5, -0.2, 0.8])
    np.testing.assert_allclose(T_from_pose(row, PoseFormat.from_name("kuka")), expected, atol=1e-12)
    # A = 90: the flange x axis points along base +y.
    R = T_from_pose([0, 0, 0, 90, 0, 0], PoseFormat.from_name("kuka"))[:3, :3]
    np.testing.assert_allclose(R[:, 0], [0, 1, 0], atol=1e-12)


def test_fanuc_preset_is_mm_and_fixed_xyz_degrees() -> None:
    # Fanuc X Y Z W P R: W about fixed X, then P about fixed Y, then R about fixed Z.
    row = [500.0, -200.0, 800.0, 60.0, -45.0, 30.0]
    expected = T(Rz(30) @ Ry(-45) @ Rx(60), [0.5, -0.2, 0.8])
    np.testing.assert_allclose(
        T_from_pose(row, PoseFormat.from_name("fanuc")), expected, atol=1e-12
    )


def test_kuka_read_as_fanuc_gives_another_rotation_with_the_same_translation() -> None:
    # The classic mix-up: same numbers, angles in the other order.
    row = [500.0, -200.0, 800.0, 10.0, 20.0, 80.0]
    kuka = T_from_pose(row, PoseFormat.from_name("kuka"))
    fanuc = T_from_pose(row, PoseFormat.from_name("fanuc"))
    np.testing.assert_allclose(kuka[:3, 3], fanuc[:3, 3])
    assert np.degrees(rotation_angle(kuka[:3, :3].T @ fanuc[:3, :3])) > 100.0
    # Both are Rz @ Ry @ Rx: KUKA (A, B, C) is Fanuc (R, P, W) = (C, B, A) reversed.
    swapped = [500.0, -200.0, 800.0, 80.0, 20.0, 10.0]
    np.testing.assert_allclose(T_from_pose(swapped, PoseFormat.from_name("fanuc")), kuka)


def test_abb_preset_is_mm_and_scalar_first_quaternion() -> None:
    # ABB robtarget orientation [q1, q2, q3, q4] = [w, x, y, z]; tool0 pointing down is a
    # half turn about y: [0, 0, 1, 0].
    row = [600.0, 0.0, 400.0, 0.0, 0.0, 1.0, 0.0]
    np.testing.assert_allclose(
        T_from_pose(row, PoseFormat.from_name("abb")), T(Ry(180), [0.6, 0, 0.4]), atol=1e-12
    )
    h = np.sqrt(0.5)
    R = T_from_pose([0, 0, 0, h, 0, 0, h], PoseFormat.from_name("abb"))[:3, :3]
    np.testing.assert_allclose(R, Rz(90), atol=1e-12)


def test_ur_preset_is_metres_and_rotation_vector() -> None:
    # UR p[x, y, z, rx, ry, rz]: the TCP pointing down is a rotation of pi about y.
    row = [0.3, -0.1, 0.25, 0.0, np.pi, 0.0]
    np.testing.assert_allclose(
        T_from_pose(row, PoseFormat.from_name("ur")), T(Ry(180), [0.3, -0.1, 0.25]), atol=1e-12
    )
    R = T_from_pose([0, 0, 0, 0, 0, np.pi / 2], PoseFormat.from_name("ur"))[:3, :3]
    np.testing.assert_allclose(R, Rz(90), atol=1e-12)


def test_franka_is_column_major() -> None:
    M = T(Rz(90), [0.3, 0.0, 0.5])
    o_t_ee = M.T.reshape(-1).tolist()  # libfranka's O_T_EE array
    assert o_t_ee[12:15] == [0.3, 0.0, 0.5]
    np.testing.assert_allclose(T_from_pose(o_t_ee, PoseFormat.from_name("franka")), M)


def test_row_major_matrix_accepts_its_top_12_values() -> None:
    M = T(Rx(20), [0.1, 0.2, 0.3])
    fmt = PoseFormat.from_name("matrix")
    np.testing.assert_allclose(T_from_pose(M[:3].reshape(-1), fmt, "m"), M)


def test_stated_units_override_the_preset() -> None:
    row = [0.5, -0.2, 0.8, 30.0, -45.0, 60.0]
    np.testing.assert_allclose(
        T_from_pose(row, PoseFormat.from_name("kuka"), "m")[:3, 3], [0.5, -0.2, 0.8]
    )


@pytest.mark.parametrize(
    ("name", "row", "units", "message"),
    [
        ("kuka", [1, 2, 3, 4, 5], None, "has 5 values, expected 6"),
        ("xyz-rotvec", [1, 2, 3, 0, 0, 0], None, "has no units of its own"),
        ("xyz-rotvec", [1, 2, 3, 0, 0, 0], "inch", "unknown units 'inch'"),
        ("abb", [0, 0, 0, 1, 0, 0, 0.4], None, "norm 1.077"),
        ("ur", [0, 0, float("nan"), 0, 0, 0], None, "NaN"),
        ("matrix", np.diag([1, 1, -1, 1]).reshape(-1).tolist(), "m", "reflection"),
        ("ur", ["a", "b", "c", 0, 0, 0], None, "not numeric"),
    ],
)
def test_bad_rows_name_the_problem(
    name: str, row: list[object], units: str | None, message: str
) -> None:
    with pytest.raises(InvalidPoseFormat, match=message):
        T_from_pose(row, PoseFormat.from_name(name), units)


@pytest.mark.parametrize(
    ("name", "message"),
    [("motoman", "unknown pose format 'motoman'"), ("xyz-euler-XXY-intrinsic-deg", "repeats")],
)
def test_unknown_formats_are_refused(name: str, message: str) -> None:
    with pytest.raises(InvalidPoseFormat, match=message):
        PoseFormat.from_name(name)


def test_errors_over_many_rows_name_the_row() -> None:
    fmt = PoseFormat.from_name("ur")
    with pytest.raises(InvalidPoseFormat, match="pose 1: "):
        poses_from_rows([[0, 0, 0, 0, 0, 0], [0, 0, 0]], fmt)
