"""Per-view corner noise: measured from each view's PnP residuals and used to weight its pixels.

Scenes whose views differ in corner noise (0.05 px and 0.4 px, alternating, as near and far or
sharp and blurred views do): the estimate recovers each view's noise, and weighting by it gives
a better X than one pooled sigma (the maximum-likelihood weighting).
"""

from __future__ import annotations

import cv2
import numpy as np

from registry.core.frames import T_from_R_t
from registry.core.handeye import RobotNoise, Setup, solve_hand_eye
from registry.core.handeye.model import ViewObservation
from registry.core.handeye.projection import pack_corners
from registry.core.handeye.refine import estimate_view_sigmas
from tests.registry.core.handeye.scenes import Scene, board_points, make_scene, x_error

SIGMAS = (0.05, 0.4)


def _heteroscedastic(seed: int) -> tuple[Scene, list[ViewObservation], np.ndarray]:
    rng = np.random.default_rng(seed)
    sc = make_scene(rng, Setup.EYE_IN_HAND, 20, pixel_sigma_px=0.0)
    P = board_points()
    observations, truth = [], []
    for i, B in enumerate(sc.B_true):
        sigma = SIGMAS[i % 2]
        uv, _ = cv2.projectPoints(
            P, cv2.Rodrigues(B[:3, :3])[0], B[:3, 3], sc.camera.K, sc.camera.dist
        )
        uv = uv.reshape(-1, 2) + rng.normal(scale=sigma, size=(len(P), 2))
        ok, rv, tv = cv2.solvePnP(P, uv, sc.camera.K, sc.camera.dist)
        assert ok
        T = T_from_R_t(cv2.Rodrigues(rv)[0], tv.reshape(3))
        observations.append(ViewObservation.make(T, uv, P))
        truth.append(sigma)
    return sc, observations, np.array(truth)


def test_each_views_noise_is_measured() -> None:
    sc, obs, truth = _heteroscedastic(1)
    corners = pack_corners(obs)
    B = np.array([o.T_cam_target for o in obs])
    per_corner = estimate_view_sigmas(sc.camera, B, corners)
    per_view = np.array([per_corner[corners.view == v][0] for v in corners.views])
    # 48 corners, 90 degrees of freedom per view: within 25 % (shrinkage pulls a little)
    assert np.all(np.abs(per_view / truth - 1) < 0.25), per_view


def test_weighting_each_view_by_its_noise_beats_one_pooled_sigma() -> None:
    per_view_err, pooled_err = [], []
    for seed in range(8):
        sc, obs, _ = _heteroscedastic(100 + seed)
        kw = dict(camera=sc.camera, robot_noise=RobotNoise(0.05, 0.01))
        corners = pack_corners(obs)
        B = np.array([o.T_cam_target for o in obs])
        pooled = float(np.sqrt(np.mean(estimate_view_sigmas(sc.camera, B, corners) ** 2)))
        a = solve_hand_eye(Setup.EYE_IN_HAND, sc.T_base_flange, obs, **kw)  # type: ignore[arg-type]
        b = solve_hand_eye(
            Setup.EYE_IN_HAND,
            sc.T_base_flange,
            obs,
            pixel_sigma_px=pooled,
            **kw,  # type: ignore[arg-type]
        )
        per_view_err.append(x_error(a.transform.matrix, sc.X)[0])
        pooled_err.append(x_error(b.transform.matrix, sc.X)[0])
    assert np.median(per_view_err) < 0.8 * np.median(pooled_err), (per_view_err, pooled_err)
