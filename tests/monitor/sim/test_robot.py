"""Simulated robot: rig frames, pose sampling diversity, degenerate sets, noise and outliers."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from monitor.sim.presets import camera_preset
from monitor.sim.robot import Degenerate, Rig, add_pose_noise, make_rig, sample_poses
from registry.core.frames import FramedTransform, rotation_angle
from registry.core.mount import Setup
from registry.core.targets import parse_target_spec
from registry.errors import InvalidInput

CAM = camera_preset("webcam-640").intrinsics
SPEC = parse_target_spec("charuco:5x7:0.03:0.015:DICT_6X6_250")


def relative_axes(poses: list[FramedTransform]) -> np.ndarray:
    """Unit rotation axes of the relative flange motions between consecutive poses."""
    out = []
    for a, b in itertools.pairwise(poses):
        R = (a.inverse() @ b).R
        w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
        if np.linalg.norm(w) > 1e-9:
            out.append(w / np.linalg.norm(w))
    return np.array(out)


@pytest.mark.parametrize("setup", list(Setup))
def test_rig_round_trip_and_visibility(setup: Setup) -> None:
    rng = np.random.default_rng(1)
    rig = make_rig(setup, rng)
    poses = sample_poses(rig, CAM, SPEC, 12, rng)
    for p in poses:
        T = rig.T_cam_target(p)
        assert np.allclose(rig.T_base_flange_for(T).matrix, p.matrix, atol=1e-12)
        uv = CAM.project_target(SPEC.object_points(), T)
        assert (uv > 0).all() and (uv < [640, 480]).all()
    if setup is Setup.EYE_IN_HAND:  # the true chain: T_base_target = T_base_flange X T_cam_target
        chain = poses[0] @ rig.X @ rig.T_cam_target(poses[0])
        assert np.allclose(chain.matrix, rig.T_fixed.matrix)


def test_good_set_has_rotation_diversity_and_tilts() -> None:
    rng = np.random.default_rng(2)
    rig = make_rig(Setup.EYE_IN_HAND, rng)
    poses = sample_poses(rig, CAM, SPEC, 15, rng)
    axes = relative_axes(poses)
    eig = np.linalg.eigvalsh(axes.T @ axes / len(axes))
    assert eig.min() > 0.1  # axes spread in 3-D, not about one axis
    tilts = []
    for p in poses:
        z_cam_in_target = rig.T_cam_target(p).inverse().R[:, 2]
        tilts.append(np.degrees(np.arccos(abs(z_cam_in_target[2]))))
    assert max(tilts) > 18 and np.median(tilts) > 15


@pytest.mark.parametrize("setup", list(Setup))
def test_degenerate_sets(setup: Setup) -> None:
    rng = np.random.default_rng(3)
    rig = make_rig(setup, rng)
    single = sample_poses(rig, CAM, SPEC, 8, rng, degenerate=Degenerate.SINGLE_AXIS)
    axes = relative_axes(single)
    assert np.abs(np.abs(axes @ axes[0]) - 1).max() < 1e-9  # one axis only
    trans = sample_poses(rig, CAM, SPEC, 8, rng, degenerate=Degenerate.TRANSLATION_ONLY)
    assert max(rotation_angle((trans[0].inverse() @ p).R) for p in trans) < 1e-9
    assert np.ptp([p.t for p in trans], axis=0).max() > 0.01


def test_noise_and_stale_outliers() -> None:
    rng = np.random.default_rng(4)
    rig = make_rig(Setup.EYE_TO_HAND, rng)
    poses = sample_poses(rig, CAM, SPEC, 30, rng)
    samples = add_pose_noise(poses, rng, noise_m=0.5e-3, noise_rad=np.radians(0.1), outliers=2)
    stale = [i for i, s in enumerate(samples) if s.stale]
    assert len(stale) == 2 and 0 not in stale
    for i in stale:
        assert samples[i].reported is samples[i - 1].reported
    good = [s for s in samples if not s.stale]
    dt = np.array([s.reported.t - s.true.t for s in good])
    dr = np.array([rotation_angle((s.true.inverse() @ s.reported).R) for s in good])
    assert 0.3e-3 < dt.std() < 0.7e-3
    assert 0.08 < np.degrees(np.sqrt((dr**2).mean() / 3)) < 0.13
    with pytest.raises(InvalidInput, match="outliers"):
        add_pose_noise(poses[:3], rng, outliers=3)


def test_rig_frames_checked() -> None:
    bad = FramedTransform("base", "cam", np.eye(4))
    with pytest.raises(InvalidInput, match="eye-in-hand rig"):
        Rig(Setup.EYE_IN_HAND, bad, FramedTransform("base", "target", np.eye(4)))
