"""Each diagnostic fires on its fault and stays quiet on clean data (seeded synthetic scenes)."""

from __future__ import annotations

import numpy as np
import pytest

from registry.core.frames import T_from_R_t, inv_T
from registry.core.handeye import Code, HandEyeResult, RobotNoise, Setup, Severity, solve_hand_eye
from registry.core.handeye.model import ViewObservation
from registry.core.handeye.readings import alternative_formats, alternative_readings
from registry.core.poses import PoseFormat, pose_from_T, poses_from_rows
from registry.core.rotations import R_from_euler, euler_from_R
from tests.registry.core.handeye.scenes import Scene, assert_close, make_scene

HIGH = RobotNoise(0.5, 0.1)


def scene(setup: Setup, seed: int = 3, n: int = 15, **kw: object) -> Scene:
    return make_scene(
        np.random.default_rng(seed), setup, n, robot_sigma_mm=0.5, robot_sigma_deg=0.1, **kw
    )  # type: ignore[arg-type]


def solve(sc: Scene, poses: np.ndarray | None = None, **kw: object) -> HandEyeResult:
    return solve_hand_eye(
        sc.setup,
        sc.T_base_flange if poses is None else poses,
        kw.pop("observations", sc.observations),  # type: ignore[arg-type]
        camera=sc.camera,
        robot_noise=HIGH,
        **kw,  # type: ignore[arg-type]
    )


def only(res: HandEyeResult, code: Code) -> str:
    found = [d for d in res.diagnostics if d.code is code]
    assert found, f"{code.value} not raised; got {[d.to_dict() for d in res.diagnostics]}"
    return found[0].message


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("seed", [3, 4])
def test_clean_data_is_quiet(setup: Setup, seed: int) -> None:
    sc = scene(setup, seed, 20)
    res = solve(sc)
    assert res.diagnostics == (), [d.to_dict() for d in res.diagnostics]
    assert res.ok and res.rejected_samples == ()
    assert res.selected.method == "refined"
    assert_close(res.transform.matrix, sc.X, 1.5, 0.15)


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("motion", ["single-axis", "translation-only"])
def test_degenerate_motion_is_refused(setup: Setup, motion: str) -> None:
    res = solve(scene(setup, motion=motion))
    diag = [d for d in res.diagnostics if d.code is Code.ROTATION_DIVERSITY_LOW]
    assert diag and diag[0].severity is Severity.ERROR
    assert not res.ok
    # Nothing else should be blamed on the data (the units check cannot run on one axis).
    assert Code.UNITS_MISMATCH not in res.codes()
    assert Code.TRANSFORM_INVERTED not in res.codes()


def test_small_rotations_warn_or_refuse() -> None:
    res = solve(scene(Setup.EYE_IN_HAND, motion="small"))
    assert Code.ROTATION_DIVERSITY_LOW in res.codes()
    assert Code.METHODS_DISAGREE in res.codes()


@pytest.mark.parametrize("setup", list(Setup))
def test_millimetres_read_as_metres_names_1000(setup: Setup) -> None:
    sc = scene(setup)
    poses = sc.T_base_flange.copy()
    poses[:, :3, 3] *= 1000.0
    res = solve(sc, poses)
    msg = only(res, Code.UNITS_MISMATCH)
    assert "1000x" in msg and "millimetres read as metres" in msg
    assert not res.ok


def test_metres_read_as_millimetres_names_0_001() -> None:
    sc = scene(Setup.EYE_TO_HAND)
    poses = sc.T_base_flange.copy()
    poses[:, :3, 3] /= 1000.0
    assert "0.001x" in only(solve(sc, poses), Code.UNITS_MISMATCH)


def _euler_readings(sc: Scene) -> dict[str, np.ndarray]:
    """The robot wrote KUKA A,B,C (intrinsic ZYX, deg); return several readings of the file."""
    abc = [euler_from_R(T[:3, :3], "ZYX", intrinsic=True, degrees=True) for T in sc.T_base_flange]

    def read(order: str, intrinsic: bool) -> np.ndarray:
        return np.array(
            [
                T_from_R_t(R_from_euler(a, order, intrinsic=intrinsic, degrees=True), T[:3, 3])
                for a, T in zip(abc, sc.T_base_flange, strict=True)
            ]
        )

    return {
        "kuka": read("ZYX", True),
        "fanuc": read("XYZ", False),  # W,P,R about fixed X,Y,Z
        "xyz-euler-XYZ-intrinsic-deg": read("XYZ", True),
        "xyz-euler-ZYX-extrinsic-deg": read("ZYX", False),
    }


@pytest.mark.parametrize("setup", list(Setup))
def test_kuka_read_as_fanuc_names_the_right_reading(setup: Setup) -> None:
    sc = scene(setup)
    readings = _euler_readings(sc)
    declared = readings.pop("fanuc")
    res = solve(sc, declared, alternatives=readings)
    msg = only(res, Code.ROTATION_CONVENTION_MISMATCH)
    assert "'kuka'" in msg
    assert Code.TRANSFORM_INVERTED not in res.codes()
    assert not res.ok
    # The same file declared correctly is clean, with the wrong readings offered as alternatives.
    readings = _euler_readings(sc)
    good = readings.pop("kuka")
    assert Code.ROTATION_CONVENTION_MISMATCH not in solve(sc, good, alternatives=readings).codes()


def test_wrong_rotation_without_alternatives_is_still_an_error() -> None:
    sc = scene(Setup.EYE_IN_HAND)
    declared = _euler_readings(sc)["xyz-euler-XYZ-intrinsic-deg"]
    res = solve(sc, declared)
    msg = only(res, Code.ROTATION_CONVENTION_MISMATCH)
    assert "Euler order" in msg
    assert not res.ok  # far above the limit: an error, not a warning


@pytest.mark.parametrize("setup", list(Setup))
def test_inverted_robot_poses(setup: Setup) -> None:
    sc = scene(setup)
    res = solve(sc, np.array([inv_T(T) for T in sc.T_base_flange]))
    msg = only(res, Code.TRANSFORM_INVERTED)
    assert msg.startswith("robot poses look inverted")
    assert not res.ok


@pytest.mark.parametrize("setup", list(Setup))
def test_inverted_target_poses_told_apart_by_the_pixels(setup: Setup) -> None:
    sc = scene(setup)
    obs = [ViewObservation.make(inv_T(o.T_cam_target), o.uv, o.P_target) for o in sc.observations]
    msg = only(solve(sc, observations=obs), Code.TRANSFORM_INVERTED)
    assert msg.startswith("target poses are inverted")


def test_inverted_target_poses_without_pixels_name_both_candidates() -> None:
    sc = scene(Setup.EYE_TO_HAND)
    obs = [ViewObservation.make(inv_T(o.T_cam_target)) for o in sc.observations]
    res = solve_hand_eye(sc.setup, sc.T_base_flange, obs, robot_noise=HIGH)
    msg = only(res, Code.TRANSFORM_INVERTED)
    assert "target poses look inverted" in msg and "robot poses look inverted" in msg


@pytest.mark.parametrize("setup", list(Setup))
@pytest.mark.parametrize("stale", [1, 7, 14])
def test_one_stale_pose_among_15_is_found_by_index(setup: Setup, stale: int) -> None:
    sc = scene(setup)
    poses = sc.T_base_flange.copy()
    poses[stale] = poses[stale - 1]  # the robot reported the previous pose
    res = solve(sc, poses)
    assert [r.index for r in res.rejected_samples] == [stale]
    assert f"sample {stale} " in only(res, Code.SAMPLE_OUTLIER)
    assert stale not in res.views_used
    assert res.ok  # excluded, so the result is usable
    assert_close(res.transform.matrix, sc.X, 2.0, 0.2)


def test_two_bad_samples_are_both_found() -> None:
    sc = scene(Setup.EYE_IN_HAND, n=20)
    poses = sc.T_base_flange.copy()
    poses[4] = poses[3]
    poses[12] = poses[12] @ T_from_R_t(np.eye(3), [0.03, 0.0, 0.0])  # 30 mm off
    res = solve(sc, poses)
    assert sorted(r.index for r in res.rejected_samples) == [4, 12]


def test_weak_views_are_reported_and_excluded() -> None:
    sc = scene(Setup.EYE_TO_HAND)
    obs: list[ViewObservation | None] = list(sc.observations)
    o = sc.observations[5]
    assert o.uv is not None and o.P_target is not None
    obs[5] = ViewObservation.make(o.T_cam_target, o.uv[:6], o.P_target[:6])
    obs[9] = None
    res = solve(sc, observations=obs)
    weak = [d for d in res.diagnostics if d.code is Code.WEAK_VIEW]
    assert [d.severity for d in weak] == [Severity.WARNING] * 2
    assert "view 5: only 6 corners (< 10)" in weak[0].message
    assert "view 9: target not detected" in weak[1].message
    assert [r.index for r in res.rejected_samples] == [5, 9]
    assert 5 not in res.views_used and 9 not in res.views_used
    assert res.ok


@pytest.mark.parametrize(
    ("written", "declared", "expected"),
    [
        ("kuka", "fanuc", "xyz-euler-ZYX-intrinsic-deg (kuka)"),
        ("fanuc", "kuka", "xyz-euler-XYZ-extrinsic-deg (fanuc)"),
        ("abb", "xyz-quat-xyzw", "xyz-quat-wxyz"),
        (
            "xyz-euler-XYZ-intrinsic-rad",
            "xyz-euler-XYZ-intrinsic-deg",
            "xyz-euler-XYZ-intrinsic-rad",
        ),
    ],
)
def test_pose_file_in_the_wrong_format_names_the_right_one(
    written: str, declared: str, expected: str
) -> None:
    sc = scene(Setup.EYE_IN_HAND, n=12)
    rows = [pose_from_T(T, PoseFormat.from_name(written), "mm") for T in sc.T_base_flange]
    fmt = PoseFormat.from_name(declared)
    poses = poses_from_rows(rows, fmt, "mm")
    res = solve(sc, np.array(poses), alternatives=alternative_readings(rows, fmt, "mm"))
    msg = only(res, Code.ROTATION_CONVENTION_MISMATCH)
    assert f"read as {expected!r}" in msg, msg


def test_alternative_formats_cover_the_usual_mixups() -> None:
    names = set(alternative_formats(PoseFormat.from_name("kuka")))
    assert "xyz-euler-XYZ-extrinsic-deg (fanuc)" in names
    assert "xyz-euler-ZYX-intrinsic-rad" in names  # degrees read as radians
    assert "xyz-euler-ZYX-intrinsic-deg (kuka)" not in names  # the declared one itself
    assert len(names) == 12 * 2 * 2 - 1 + 1
    assert set(alternative_formats(PoseFormat.from_name("matrix"))) == {"franka"}
