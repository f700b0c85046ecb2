"""The re-anchor's covariance propagation against Monte Carlo, and the lens-change rules."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from registry.core.fiducial_measurement import FiducialMeasurement
from registry.core.focal_scale import FocalScale
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.lens_change import lens_change_evidence
from registry.core.reanchor import reanchor_hand_eye


def _m(T: FramedTransform, cov: np.ndarray) -> FiducialMeasurement:
    return FiducialMeasurement(T, cov, 0.0, (0.0, 0.0), 0, 0.0, (True,))


def _left(T: FramedTransform, e: np.ndarray) -> FramedTransform:
    R = Rotation.from_rotvec(e[:3]).as_matrix() @ T.R
    return FramedTransform(T.parent, T.child, T_from_R_t(R, T.t + e[3:]))


def test_propagated_covariance_matches_monte_carlo_both_setups() -> None:
    rng = np.random.default_rng(3)
    A = FramedTransform(
        "base", "fid", T_from_R_t(Rotation.random(random_state=1).as_matrix(), [0.6, -0.1, 0.0])
    )
    B = FramedTransform(
        "cam", "fid", T_from_R_t(Rotation.random(random_state=2).as_matrix(), [0.03, -0.02, 0.6])
    )
    L = rng.normal(size=(6, 6)) * 1e-4
    cov_A, cov_B = L @ L.T, np.diag([2e-4, 1e-4, 3e-4, 1e-4, 2e-4, 5e-4]) ** 2
    pose = FramedTransform(
        "base", "flange", T_from_R_t(Rotation.random(random_state=4).as_matrix(), [0.4, 0.1, 0.5])
    )
    for previous in (A @ B.inverse(), pose.inverse() @ A @ B.inverse()):
        ra = reanchor_hand_eye(_m(A, cov_A), _m(B, cov_B), previous, T_base_flange=pose)
        samples = []
        for _ in range(4000):
            a = _left(A, rng.multivariate_normal(np.zeros(6), cov_A))
            b = _left(B, rng.multivariate_normal(np.zeros(6), cov_B))
            X = a @ b.inverse() if previous.parent == "base" else pose.inverse() @ a @ b.inverse()
            E = ra.X.inverse() @ X  # right perturbation
            samples.append(np.concatenate([Rotation.from_matrix(E.R).as_rotvec(), E.t]))
        mc = np.cov(np.array(samples).T)
        d = np.sqrt(np.diag(ra.cov))
        assert np.allclose(mc / np.outer(d, d), ra.cov / np.outer(d, d), atol=0.08)


def test_a_focal_change_beyond_limit_and_sigma_is_a_lens_change() -> None:
    ev = lens_change_evidence(0.08, 0.08, FocalScale(1.012, 0.0005, 0.08, 100), 1.0, 0.0005)
    assert ev.changed and "focal length changed by +1.20 %" in ev.problems[0]
    # The same change within 3 sigma of a poorly resolving fiducial is not evidence, but noted.
    ev = lens_change_evidence(0.08, 0.08, FocalScale(1.012, 0.005, 0.08, 100), 1.0, 0.005)
    assert not ev.changed and "would go unseen" in ev.notes[0]
    # Below 0.5 % it is not a lens change even when significant.
    assert not lens_change_evidence(0.08, 0.08, FocalScale(1.004, 1e-4, 0.08, 9), 1.0, 1e-4).changed


def test_reprojection_above_its_commissioning_level_is_a_lens_change() -> None:
    ev = lens_change_evidence(0.13, 0.08, FocalScale(1.0, 1e-3, 0.13, 100), 1.0, 1e-3)
    assert ev.changed and "1.6x its commissioning level" in ev.problems[0]
    assert not lens_change_evidence(0.11, 0.08, FocalScale(1.0, 1e-3, 0.1, 9), 1.0, 1e-3).changed
    old = lens_change_evidence(0.3, None, FocalScale(1.0, 1e-3, 0.3, 9), None, None)
    assert not old.changed and len(old.notes) == 2  # an old reference: said, not guessed
