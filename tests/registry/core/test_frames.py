from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from registry.core.frames import FramedTransform, check_T, rotation_angle
from registry.core.rotations import R_from_rotvec
from registry.errors import FrameMismatch, InvalidInput, InvalidTransform

rotvecs = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3)
translations = st.lists(st.floats(-5.0, 5.0), min_size=3, max_size=3)


def make(parent: str, child: str, rv: list[float], t: list[float]) -> FramedTransform:
    return FramedTransform.from_R_t(parent, child, R_from_rotvec(rv), t)


@given(rotvecs, translations)
def test_inverse_composes_to_identity(rv: list[float], t: list[float]) -> None:
    T = make("base", "cam", rv, t)
    ident = T @ T.inverse()
    assert (ident.parent, ident.child) == ("base", "base")
    np.testing.assert_allclose(ident.matrix, np.eye(4), atol=1e-9)


@given(rotvecs, translations, rotvecs, translations, rotvecs, translations)
def test_composition_is_associative(
    r1: list[float],
    t1: list[float],
    r2: list[float],
    t2: list[float],
    r3: list[float],
    t3: list[float],
) -> None:
    a = make("base", "flange", r1, t1)
    b = make("flange", "cam", r2, t2)
    c = make("cam", "target", r3, t3)
    np.testing.assert_allclose(((a @ b) @ c).matrix, (a @ (b @ c)).matrix, atol=1e-9)


def test_composition_maps_points_right_to_left() -> None:
    T_base_flange = make("base", "flange", [0, 0, np.pi / 2], [1, 0, 0])
    T_flange_cam = make("flange", "cam", [0, 0, 0], [0, 0, 0.1])
    p_cam = np.array([0.0, 0.0, 1.0])
    T_base_cam = T_base_flange @ T_flange_cam
    assert T_base_cam.name == "T_base_cam"
    np.testing.assert_allclose(
        T_base_cam.apply(p_cam), T_base_flange.apply(T_flange_cam.apply(p_cam))
    )
    np.testing.assert_allclose(T_base_cam.apply(p_cam), [1.0, 0.0, 1.1], atol=1e-12)


def test_mismatched_frames_raise_a_named_error() -> None:
    with pytest.raises(FrameMismatch, match=r"T_base_cam @ T_flange_cam.*'cam' != 'flange'"):
        _ = make("base", "cam", [0, 0, 0], [0, 0, 0]) @ make("flange", "cam", [0, 0, 0], [0, 0, 0])


@pytest.mark.parametrize(
    ("matrix", "problem"),
    [
        (np.eye(3), r"shape is \(3, 3\)"),
        (np.full((4, 4), np.nan), "NaN"),
        (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
        (np.diag([1.0, 1.03, 1.0, 1.0]), "not orthonormal"),
        (np.vstack([np.eye(4)[:3], [0, 0, 1, 1]]), "last row"),
        ("nonsense", "not a numeric array"),
    ],
)
def test_invalid_matrices_are_refused_by_name(matrix: object, problem: str) -> None:
    with pytest.raises(InvalidTransform, match=rf"'T_base_cam'.*{problem}"):
        FramedTransform("base", "cam", matrix)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["Base", "tool_0", "", "1cam", "a" * 40])
def test_frame_names_are_short_lowercase_tokens(name: str) -> None:
    with pytest.raises(InvalidInput, match="frame name"):
        FramedTransform.identity(name, "cam")


def test_matrix_is_read_only_and_copied() -> None:
    src = np.eye(4)
    T = FramedTransform("base", "cam", src)
    src[0, 3] = 5.0
    assert T.t[0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        T.matrix[0, 3] = 1.0


def test_distance_between_transforms() -> None:
    a = make("base", "cam", [0, 0, 0], [0, 0, 0])
    b = make("base", "cam", [0, 0, np.radians(2.0)], [0.003, 0.004, 0])
    dt, dr = a.distance_to(b)
    assert dt == pytest.approx(0.005)
    assert np.degrees(dr) == pytest.approx(2.0)
    with pytest.raises(InvalidInput, match="frames differ"):
        a.distance_to(a.inverse())


@given(rotvecs)
def test_rotation_angle_matches_rotvec_norm(rv: list[float]) -> None:
    norm = float(np.linalg.norm(rv))
    expected = norm if norm <= np.pi else 2 * np.pi - norm
    assert rotation_angle(R_from_rotvec(rv)) == pytest.approx(expected, abs=1e-9)


def test_dict_round_trip_is_exact() -> None:
    T = make("flange", "cam", [0.1, -0.2, 0.3], [0.01, 0.02, 0.15])
    assert FramedTransform.from_dict(T.to_dict()) == T
    with pytest.raises(InvalidInput, match="missing 'child'"):
        FramedTransform.from_dict({"parent": "base", "matrix": np.eye(4).tolist()})


def test_check_T_returns_a_copy() -> None:
    src = np.eye(4)
    out = check_T(src)
    out[0, 0] = 2
    assert src[0, 0] == 1
