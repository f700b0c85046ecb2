"""``solve_hand_eye``: the entry point of the hand-eye solve, as five named stages.

1. :func:`screen`: validate, drop weak views, judge the data (rotation diversity, inverted
   poses, rotation convention, units);
2. :func:`reject_outliers`: find and exclude outlying samples;
3. :func:`select_method`: run the seven OpenCV methods and pick the best;
4. :func:`refine_or_keep`: refine it by bundle adjustment with the noise levels estimated from
   the data and select by held-out prediction (never ground truth; :mod:`.refinement_stage`),
   or keep the closed-form pick;
5. :func:`package`: the spread between methods, sorted diagnostics, the frozen result.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform, check_T
from registry.core.handeye.diagnostics import (
    Code,
    Diagnostic,
    RotationDiversity,
    Severity,
    check_methods_agree,
    core_method_spread,
    rotation_diversity,
)
from registry.core.handeye.holdout import Holdout
from registry.core.handeye.intrinsics_share import IntrinsicsPrior, intrinsics_prior
from registry.core.handeye.methods import MethodSolution, run_methods
from registry.core.handeye.model import (
    Camera,
    RobotNoise,
    Setup,
    ViewObservation,
    as_pinhole,
    robot_side,
)
from registry.core.handeye.outliers import find_outliers
from registry.core.handeye.projection import Corners, pack_corners
from registry.core.handeye.refine import Loss, estimate_view_sigmas
from registry.core.handeye.refinement_stage import refine_and_choose
from registry.core.handeye.residuals import Residuals
from registry.core.handeye.result import (
    HandEyeResult,
    MethodResult,
    RefinementSummary,
    RejectedSample,
    Selection,
)
from registry.core.handeye.screen import screen_data, target_inverted_by_pixels, weak_views
from registry.errors import CalibrationError, InvalidInput

__all__ = [
    "Chosen",
    "Kept",
    "Screened",
    "package",
    "refine_or_keep",
    "reject_outliers",
    "screen",
    "select_method",
    "solve_hand_eye",
]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

MIN_VIEWS = 3


def _robot_arrays(robot_poses: Sequence[FramedTransform | ArrayLike]) -> tuple[Array, str]:
    mats, hands = [], set()
    for i, pose in enumerate(robot_poses):
        if isinstance(pose, FramedTransform):
            if pose.parent != "base":
                raise InvalidInput(
                    f"robot pose {i} is {pose.name}: expected T_base_flange (parent 'base')"
                )
            hands.add(pose.child)
            mats.append(pose.matrix)
        else:
            mats.append(check_T(pose, f"robot pose {i} (T_base_flange)"))
    if len(hands) > 1:
        raise InvalidInput(f"robot poses mix child frames {sorted(hands)}: expected one")
    return np.array(mats).reshape(-1, 4, 4), hands.pop() if hands else "flange"


def _rank_key(s: MethodSolution) -> float:
    assert s.residuals is not None
    r = s.residuals
    return r.reprojection_rms_px if r.reprojection_rms_px is not None else r.score_mm


def solve_hand_eye(
    setup: Setup,
    robot_poses: Sequence[FramedTransform | ArrayLike],
    observations: Sequence[ViewObservation | None],
    *,
    camera: Camera | CameraModel | None = None,
    robot_noise: RobotNoise | None = None,
    pixel_sigma_px: float | None = None,
    alternatives: Mapping[str, Sequence[ArrayLike]] | None = None,
    min_corners: int = 10,
    max_outliers: int | None = None,
    loss: Loss = Loss.SOFT_L1,
    do_refine: bool = True,
    pin_robot_noise: bool = False,
    intrinsics_std: Sequence[float] | None = None,
    intrinsics_covariance: ArrayLike | None = None,
) -> HandEyeResult:
    """Solve X for ``setup`` from robot poses and per-view target observations.

    ``robot_poses``: ``T_base_flange`` per view (FramedTransform with parent ``base``, or (4, 4)
    arrays, metres). ``observations``: one per robot pose, ``None`` where the target was not
    found; corners (``uv``, ``P_target``) need ``camera`` (a :class:`Camera` or a
    :class:`~registry.core.camera.CameraModel` of any distortion model). ``robot_noise``: the
    stated per-axis noise of the robot poses (default 0.1 mm / 0.02 deg): a weak prior of the
    noise estimated from the data (:mod:`.variance`), or, with ``pin_robot_noise``, the value
    used. ``pixel_sigma_px``: corner noise for every view; when None each view's is estimated
    from its own PnP residuals (either way its common scale is estimated). ``intrinsics_std``:
    standard deviations of the camera's (fx, fy, cx, cy, distortion...), propagated into X's
    covariance; None when unknown (then estimated as if K came from these views, said in the
    refinement summary), zeros for an exactly known camera. ``intrinsics_covariance``: instead,
    the full (4 + n, 4 + n) covariance of the camera's (fx, fy, cx, cy, distortion...) as
    calibrated (:class:`~registry.artefacts.IntrinsicsResiduals` ``covariance``). X is chosen
    among the refinement and the methods by leave-one-view-out prediction (:mod:`.select`).
    ``alternatives``: other readings of the same raw robot poses (name -> list of T_base_flange,
    e.g. from :func:`~registry.core.handeye.readings.alternative_readings`), used to name a
    rotation-convention mismatch. Views with fewer than ``min_corners`` corners (or than the
    most any view has, for small targets) are rejected as weak; up to ``max_outliers``
    (default ``max(2, N // 10)``) outlying samples are excluded.

    Raises :class:`InvalidInput` for malformed input and :class:`CalibrationError` when fewer
    than 3 views remain or every method fails. Error-level diagnostics do not raise: check
    ``result.ok`` (or ``result.raise_on_errors()``) before registering.
    """
    if not isinstance(setup, Setup):
        raise InvalidInput(f"setup {setup!r}: expected a Setup (eye-in-hand or eye-to-hand)")
    Tbf, hand = _robot_arrays(robot_poses)
    prior = intrinsics_prior(camera, intrinsics_std, intrinsics_covariance)
    data = screen(setup, Tbf, observations, camera, alternatives, min_corners)
    inliers, rejected, diags = reject_outliers(data, max_outliers)
    chosen = select_method(data, inliers, diags)
    refined = refine_or_keep(
        data,
        inliers,
        chosen,
        diags,
        do_refine=do_refine,
        robot_noise=robot_noise or RobotNoise(),
        pixel_sigma_px=pixel_sigma_px,
        loss=loss,
        pin_robot_noise=pin_robot_noise,
        intrinsics=prior,
    )
    return package(data, hand, chosen, refined, inliers, rejected)


@dataclass(frozen=True, eq=False)
class Screened:
    """The screen stage's findings: the views left after weak ones (``used``, indices into the
    caller's lists), the generic ``A``/``B`` of every view, the pinhole camera and observations
    the solve works on, the diagnostics so far and whether the data is structurally wrong
    (``structural``: no outlier search then)."""

    setup: Setup
    T_base_flange: Array
    observations: list[ViewObservation | None]
    camera: Camera | None
    used: list[int]
    weak: list[RejectedSample]
    A: Array
    B: Array
    diversity: RotationDiversity
    diagnostics: list[Diagnostic]
    structural: bool


@dataclass(frozen=True, eq=False)
class Chosen:
    """The select stage's closed-form pick on the inliers: every method's solution, the valid
    ones, the best by reprojection RMS (or consistency without pixels) and why."""

    solutions: list[MethodSolution]
    valid: list[MethodSolution]
    best: MethodSolution
    corners: Corners
    camera: Camera | None
    selection: Selection


@dataclass(frozen=True, eq=False)
class Kept:
    """The refine-or-keep stage's X, Y and residuals, with the selection and what the
    refinement found (``summary``/``holdout`` empty when it did not run)."""

    X: Array
    Y: Array
    residuals: Residuals
    selection: Selection
    summary: RefinementSummary | None
    holdout: tuple[Holdout, ...]
    diagnostics: list[Diagnostic]


def screen(
    setup: Setup,
    Tbf: Array,
    observations: Sequence[ViewObservation | None],
    camera: Camera | CameraModel | None,
    alternatives: Mapping[str, Sequence[ArrayLike]] | None,
    min_corners: int,
) -> Screened:
    """Validate the observations, drop weak views, and judge the data (rotation diversity,
    inverted poses, rotation convention, units). Raises :class:`InvalidInput` for malformed
    input and :class:`CalibrationError` when fewer than 3 views remain."""
    if len(observations) != len(Tbf):
        raise InvalidInput(
            f"{len(Tbf)} robot poses but {len(observations)} observations: expected one each"
        )
    for i, obs in enumerate(observations):
        if obs is not None:
            check_T(obs.T_cam_target, f"T_cam_target of view {i}")
            if obs.uv is not None and camera is None:
                raise InvalidInput("corner pixels given without a camera (K, dist)")
    pinhole: Camera | None = None
    views = list(observations)
    if camera is not None:
        pinhole, views = as_pinhole(camera, views)
    used, weak, diags = weak_views(views, min_corners)
    if len(used) < MIN_VIEWS:
        raise CalibrationError(
            f"only {len(used)} usable views of {len(Tbf)}: hand-eye needs at least {MIN_VIEWS}"
        )
    A_all = robot_side(setup, Tbf)
    B_all = np.array([o.T_cam_target if o is not None else np.eye(4) for o in views])
    alt_A: dict[str, Array] = {}
    for name, poses in (alternatives or {}).items():
        alt, _ = _robot_arrays(poses)
        if len(alt) != len(Tbf):
            raise InvalidInput(f"alternative {name!r} has {len(alt)} poses, expected {len(Tbf)}")
        alt_A[name] = robot_side(setup, alt)[used]
    used_obs = [o for o in (views[i] for i in used) if o is not None]
    flipped = target_inverted_by_pixels(B_all[used], used_obs, pinhole)
    diversity = rotation_diversity(A_all[used])
    data_diags, structural = screen_data(A_all[used], B_all[used], alt_A, setup, flipped, diversity)
    return Screened(
        setup,
        Tbf,
        views,
        pinhole,
        used,
        list(weak),
        A_all,
        B_all,
        diversity,
        [*diags, *data_diags],
        structural,
    )


def reject_outliers(
    data: Screened, max_outliers: int | None
) -> tuple[list[int], list[RejectedSample], list[Diagnostic]]:
    """Exclude up to ``max_outliers`` (default ``max(2, N // 10)``) outlying samples (none when
    the data is structurally wrong): the inlying view indices, every rejected sample (weak and
    outlying) and the diagnostics so far."""
    used = data.used
    inliers, rejected, diags = list(used), list(data.weak), list(data.diagnostics)
    if data.structural:
        return inliers, rejected, diags
    limit = max_outliers if max_outliers is not None else max(2, len(used) // 10)
    for out in find_outliers(data.A[used], data.B[used], limit):
        idx = used[out.index]
        inliers.remove(idx)
        why = f"leave-one-out residual {out.residual_mm:.1f} mm ({out.z:.0f} robust sigma)"
        rejected.append(RejectedSample(idx, f"outlier: {why}"))
        diags.append(
            Diagnostic(
                Code.SAMPLE_OUTLIER,
                Severity.WARNING,
                f"sample {idx} is an outlier ({why}): stale or unsynchronised robot pose? excluded",
            )
        )
    return inliers, rejected, diags


def select_method(data: Screened, inliers: list[int], diags: list[Diagnostic]) -> Chosen:
    """Run the seven OpenCV methods on the inliers and pick the best by reprojection RMS (or
    consistency score without corner pixels). Raises :class:`CalibrationError` when every
    method fails (naming each failure and the diagnostics so far)."""
    A, B = data.A[inliers], data.B[inliers]
    corners = pack_corners([o for o in (data.observations[i] for i in inliers) if o is not None])
    use_pixels = data.camera is not None and not corners.empty
    cam = data.camera if use_pixels else None
    solutions = run_methods(A, B, cam, corners if use_pixels else None)
    valid = [s for s in solutions if s.ok]
    if not valid:
        raise CalibrationError(
            "every hand-eye method failed: "
            + "; ".join(f"{s.method.value}: {s.failure}" for s in solutions)
            + "".join(f" [{d.code.value}] {d.message}" for d in diags)
        )
    best = min(valid, key=_rank_key)
    metric = "reprojection RMS" if use_pixels else "consistency score"
    unit = "px" if use_pixels else "mm"
    selection = Selection(
        best.method.value,
        f"lowest {metric} of {len(valid)} valid methods: {_rank_key(best):.3f} {unit}",
    )
    return Chosen(solutions, valid, best, corners, cam, selection)


def refine_or_keep(
    data: Screened,
    inliers: list[int],
    chosen: Chosen,
    diags: list[Diagnostic],
    *,
    do_refine: bool,
    robot_noise: RobotNoise,
    pixel_sigma_px: float | None,
    loss: Loss,
    pin_robot_noise: bool,
    intrinsics: IntrinsicsPrior,
) -> Kept:
    """Refine the best method by bundle adjustment and choose by held-out prediction
    (:func:`~.refinement_stage.refine_and_choose`), or keep the closed-form pick: without
    corner pixels, with ``do_refine`` off, or when the data has error-level diagnostics."""
    best = chosen.best
    assert best.X is not None and best.Y is not None and best.residuals is not None
    selection = chosen.selection
    data_errors = any(d.severity is Severity.ERROR for d in diags)
    if data_errors:
        selection = Selection(
            selection.method,
            selection.reason + "; not refined: the data has error-level diagnostics",
        )
    cam, corners = chosen.camera, chosen.corners
    if not (do_refine and cam is not None and not data_errors):
        return Kept(best.X, best.Y, best.residuals, selection, None, (), list(diags))
    A, B = data.A[inliers], data.B[inliers]
    sigma = (
        np.full(len(corners.uv), pixel_sigma_px)
        if pixel_sigma_px
        else estimate_view_sigmas(cam, B, corners)
    )
    stage = refine_and_choose(
        data.setup,
        data.T_base_flange[inliers],
        A,
        B,
        best,
        chosen.valid,
        cam,
        corners,
        robot_noise,
        sigma,
        loss,
        pin_robot_noise,
        intrinsics,
    )
    return Kept(
        stage.X,
        stage.Y,
        stage.residuals,
        stage.selection,
        stage.summary,
        stage.holdout,
        [*diags, *stage.diagnostics],
    )


def package(
    data: Screened,
    hand: str,
    chosen: Chosen,
    kept: Kept,
    inliers: list[int],
    rejected: list[RejectedSample],
) -> HandEyeResult:
    """The frozen result: framed X and Y, every method's result, the spread between methods,
    the diagnostics sorted by severity (and logged)."""
    solutions, X, res, selection = chosen.solutions, kept.X, kept.residuals, kept.selection
    spread = core_method_spread(solutions, X)
    diags = [
        *kept.diagnostics,
        *check_methods_agree(solutions, X, res.consistency_mean_mm, res.consistency_mean_deg),
    ]
    (xp, xc), (yp, yc) = data.setup.frames(hand)
    methods = tuple(
        MethodResult(
            s.method.value,
            None if s.X is None else FramedTransform(xp, xc, s.X),
            s.residuals,
            s.failure,
        )
        for s in solutions
    )
    order = {Severity.ERROR: 0, Severity.WARNING: 1, Severity.INFO: 2}
    diags.sort(key=lambda d: order[d.severity])
    log.info(
        "hand-eye %s: %s selected (%s), %d views used, %d rejected, %d diagnostics",
        data.setup.value,
        selection.method,
        selection.reason,
        len(inliers),
        len(rejected),
        len(diags),
    )
    for d in diags:
        log.log(
            logging.WARNING if d.severity is not Severity.INFO else logging.INFO,
            "hand-eye %s: %s",
            d.code.value,
            d.message,
        )
    return HandEyeResult(
        setup=data.setup,
        transform=FramedTransform(xp, xc, X),
        target=FramedTransform(yp, yc, kept.Y),
        residuals=res,
        methods=methods,
        selected=selection,
        rejected_samples=tuple(sorted(rejected, key=lambda r: r.index)),
        diagnostics=tuple(diags),
        refinement=kept.summary,
        method_spread=spread,
        diversity=data.diversity,
        views_used=tuple(inliers),
        holdout=kept.holdout,
    )
