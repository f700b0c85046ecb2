"""The refinement stage of the solve: estimate the noise, refine, propagate the intrinsics'
error, score every candidate on held-out views, and choose.

Called by :func:`~.solve.solve_hand_eye` once the closed-form methods have run on the inlying
views; returns the chosen X with its residuals, the selection and its reason, the refinement
summary and the held-out figures of every candidate, and the diagnostics it found.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.diagnostics import Code, Diagnostic, Severity
from registry.core.handeye.holdout import Holdout, holdout_method, holdout_refined
from registry.core.handeye.intrinsics_share import (
    IntrinsicsPrior,
    intrinsics_parameters,
    intrinsics_x_covariance,
    sigma_from_std,
    views_intrinsics_covariance,
)
from registry.core.handeye.methods import MethodSolution
from registry.core.handeye.model import Camera, RobotNoise, Setup
from registry.core.handeye.projection import Corners
from registry.core.handeye.refine import Loss, Refinement
from registry.core.handeye.residuals import Residuals, compute_residuals
from registry.core.handeye.result import RefinementSummary, Selection
from registry.core.handeye.select import choose, significantly_better
from registry.core.handeye.variance import NoiseEstimate, estimate_noise

__all__ = ["Stage", "refine_and_choose"]

Array = NDArray[np.float64]

PRIOR_RMS_LIMIT = 3.0
"""Pinned robot noise: corrections larger than this many stated sigmas (RMS) mean it is too low."""
NOISE_MODEL_MATERIAL = 0.2
"""The stated robot noise replaces the estimate only when its refinement predicts held-out views
at least this much better (ROS-I ABB set: 55 %); on data whose robot noise is what was estimated
the two differ by a few per cent, and the one fitted closer to the measured poses wins that."""
UNDERSTATED_FACTOR = 2.0
"""An estimated robot noise this many times the stated one is worth a note."""


@dataclass(frozen=True)
class Stage:
    """What the stage decided: X, Y (4, 4) and residuals of the chosen candidate."""

    X: Array
    Y: Array
    residuals: Residuals
    selection: Selection
    summary: RefinementSummary | None
    holdout: tuple[Holdout, ...]
    diagnostics: tuple[Diagnostic, ...]


def _triple(v: Array) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _sigmas(cov: Array) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(mm, deg) 1-sigma per axis of a (6, 6) covariance (rad, m)."""
    d = np.sqrt(np.maximum(np.diag(cov), 0.0))
    return _triple(1000.0 * d[3:]), _triple(np.degrees(d[:3]))


def _noise_diagnostics(
    est: NoiseEstimate, stated: RobotNoise, ref: Refinement, stated_adopted: bool
) -> list[Diagnostic]:
    out = []
    for c in est.components:
        if c.name == "corners" or c.pinned or (stated_adopted and c.separable):
            continue
        if not c.separable:
            out.append(
                Diagnostic(
                    Code.NOISE_NOT_SEPARABLE,
                    Severity.WARNING,
                    f"{c.name.replace('_', ' ')} noise cannot be told apart from the others "
                    f"(redundancy {c.redundancy:.1f} of {c.rows} rows): estimated "
                    f"{c.estimated:.3g} {c.unit}, stated {c.stated:.3g} {c.unit}; X's sigma uses "
                    f"the larger, {c.used:.3g} {c.unit} (more poses would separate them)",
                )
            )
        elif c.estimated > UNDERSTATED_FACTOR * c.stated:
            out.append(
                Diagnostic(
                    Code.ROBOT_NOISE_UNDERSTATED,
                    Severity.INFO,
                    f"{c.name.replace('_', ' ')} noise estimated from the data "
                    f"{c.estimated:.3g} {c.unit}, {c.estimated / c.stated:.1f}x the stated "
                    f"{c.stated:.3g} {c.unit}: the estimate is used",
                )
            )
    if any(c.pinned for c in est.components) and ref.prior_rms > PRIOR_RMS_LIMIT:
        out.append(
            Diagnostic(
                Code.ROBOT_NOISE_UNDERSTATED,
                Severity.WARNING,
                f"robot poses had to move {ref.prior_rms:.1f} sigma RMS (pinned noise "
                f"{stated.sigma_mm} mm / {stated.sigma_deg} deg is too small, or the poses are "
                "not synchronised with the images)",
            )
        )
    return out


def _intrinsics_sigma(
    prior: IntrinsicsPrior, camera: Camera, ref: Refinement, B: Array, corners: Corners
) -> tuple[Array, str]:
    """The intrinsics' covariance for X's sigma and the sentence saying where it came from."""
    if prior.sigma_k is not None:
        return prior.sigma_k, "stored with the intrinsics (the calibration's full covariance)"
    if prior.std is not None:
        return sigma_from_std(prior.std, intrinsics_parameters(camera)), "given"
    # Said in the summary (and the CLI, JSON and report), not as a diagnostic: it is the
    # usual case, and clean data stays quiet.
    why = prior.note or "none stored with the intrinsics"
    return views_intrinsics_covariance(ref.bundle, B[corners.views]), (
        f"{why}: derived from the {len(corners.views)} hand-eye views as if K were "
        "calibrated from them"
    )


def refine_and_choose(
    setup: Setup,
    T_base_flange: Array,
    A: Array,
    B: Array,
    start: MethodSolution,
    valid: Sequence[MethodSolution],
    camera: Camera,
    corners: Corners,
    stated: RobotNoise,
    view_sigma_px: Array,
    loss: Loss,
    pin_robot_noise: bool,
    intrinsics: IntrinsicsPrior,
) -> Stage:
    """Refine from ``start`` (the best method), then choose between it and ``valid`` methods.

    ``T_base_flange`` (N, 4, 4) measured poses and ``A``, ``B`` (N, 4, 4) of the inlying views,
    indexed like ``corners.view``. ``intrinsics``: the intrinsics' covariance, stored or stated, or
    to be derived from these views (:func:`~.intrinsics_share.intrinsics_prior`; the summary
    says which).
    """
    assert start.X is not None and start.Y is not None
    diags: list[Diagnostic] = []

    def run(pin: bool) -> tuple[Refinement, NoiseEstimate]:
        assert start.X is not None and start.Y is not None
        return estimate_noise(
            setup,
            T_base_flange,
            start.X,
            start.Y,
            camera,
            corners,
            stated,
            view_sigma_px,
            loss,
            pin,
        )

    ref, est = run(pin_robot_noise)
    stated_adopted = False
    refined = holdout_refined(ref, A, B, corners) if ref.success else None
    robot = [est.component("robot_rotation"), est.component("robot_translation")]
    if refined is not None and any(c.estimated > UNDERSTATED_FACTOR * c.stated for c in robot):
        # The estimate explains the residuals by independent per-pose robot noise. Errors of
        # another kind (camera model, synchronisation) can look alike and then the estimate
        # predicts worse: the stated noise is the alternative, and held-out views decide.
        alt, alt_est = run(True)
        alt_h = holdout_refined(alt, A, B, corners) if alt.success else None
        if alt_h is not None and significantly_better(alt_h, refined, NOISE_MODEL_MATERIAL):
            diags.append(
                Diagnostic(
                    Code.ROBOT_NOISE_UNDERSTATED,
                    Severity.WARNING,
                    "robot noise estimated from the data "
                    f"{robot[1].estimated:.3g} mm / {robot[0].estimated:.3g} deg, but the "
                    f"refinement with the stated {stated.sigma_mm} mm / {stated.sigma_deg} deg "
                    f"predicts held-out views better ({alt_h.rms_px:.3f} vs "
                    f"{refined.rms_px:.3f} px): the residuals are not independent robot noise "
                    "(camera model? synchronisation?); the stated noise is used",
                )
            )
            keep = {c.name: c for c in robot}
            comps = tuple(
                replace(
                    c,
                    estimated=keep[c.name].estimated,
                    separable=keep[c.name].separable,
                    pinned=False,
                )
                if c.name in keep
                else c
                for c in alt_est.components
            )
            ref, refined, stated_adopted = alt, alt_h, True
            est = replace(alt_est, components=comps)
    _, ref_res = compute_residuals(A, B, ref.X, ref.Y, camera, corners)
    diags += _noise_diagnostics(est, stated, ref, stated_adopted)
    sigma_k, k_source = _intrinsics_sigma(intrinsics, camera, ref, B, corners)
    cov_k = intrinsics_x_covariance(ref.bundle, ref.p, ref.info_inv, sigma_k)
    cov = ref.x_covariance + cov_k
    corr_mm = 1000.0 * np.linalg.norm(ref.corrections[:, 3:], axis=1)
    corr_deg = np.degrees(np.linalg.norm(ref.corrections[:, :3], axis=1))
    (data_mm, data_deg), (k_mm, k_deg), (tot_mm, tot_deg) = (
        _sigmas(ref.x_covariance),
        _sigmas(cov_k),
        _sigmas(cov),
    )
    summary = RefinementSummary(
        start=start.method.value,
        success=ref.success,
        message=ref.message,
        rms_px=ref.rms_px,
        prior_rms=ref.prior_rms,
        max_correction_mm=float(corr_mm.max()),
        max_correction_deg=float(corr_deg.max()),
        pixel_sigma_px=est.component("corners").used,
        x_sigma_mm=tot_mm,
        x_sigma_deg=tot_deg,
        x_covariance=tuple(tuple(float(v) for v in row) for row in cov),
        noise=est.components,
        noise_iterations=est.iterations,
        noise_converged=est.converged,
        x_sigma_data_mm=data_mm,
        x_sigma_data_deg=data_deg,
        x_sigma_intrinsics_mm=k_mm,
        x_sigma_intrinsics_deg=k_deg,
        intrinsics_covariance=k_source,
        intrinsics_source=intrinsics.source.value,
    )
    scores = [holdout_method(s.method, A, B, camera, corners) for s in valid]
    choice = choose(refined, scores)
    if not ref.success:
        diags.append(
            Diagnostic(
                Code.REFINEMENT_FAILED,
                Severity.WARNING,
                f"refinement did not converge ({ref.message}): not a candidate",
            )
        )
    if choice.name == "refined":
        X, Y, res = ref.X, ref.Y, ref_res
        if choice.kept_worse:
            diags.append(Diagnostic(Code.HOLDOUT_WORSE, Severity.INFO, choice.reason))
    else:
        chosen = next(s for s in valid if s.method.value == choice.name)
        assert chosen.X is not None and chosen.Y is not None and chosen.residuals is not None
        X, Y, res = chosen.X, chosen.Y, chosen.residuals
        if refined is not None:
            diags.append(
                Diagnostic(
                    Code.HOLDOUT_WORSE,
                    Severity.WARNING,
                    f"the refined X predicts held-out views worse than {choice.name}: "
                    f"{choice.name} selected",
                )
            )
    holdout = tuple([*([refined] if refined is not None else []), *scores])
    return Stage(X, Y, res, Selection(choice.name, choice.reason), summary, holdout, tuple(diags))
