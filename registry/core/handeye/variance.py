"""Noise levels estimated from the data: iterated variance-component estimation.

The bundle adjustment (:mod:`.refine`) weights three groups of residuals by three noise levels:
the corners (per-view pixel sigmas from the PnP residuals, times a common factor), the robot's
rotation and its translation (the prior on each pose correction). Users rarely know the robot's
noise, and an uncertainty computed from a wrong guess is a lie, so each level is a variance
component estimated from the residuals (Förstner / Helmert): after a solve with the current
levels,

    s_k^2 = sum_k e^2 / redundancy_k,
    log sigma_k^2 <- (redundancy_k log s_k^2 + nu0 log sigma0_k^2) / (redundancy_k + nu0)

where ``e`` are group k's residuals in physical units, ``redundancy_k = n_k - tr(H_kk)`` (``H``
the hat matrix of the normalised problem: for a prior row the leverage is its diagonal entry of
``(J^T J)^-1``) and ``sigma0_k`` the stated value, a weak prior of ``nu0`` degrees of freedom,
geometric so that a stated value 20x off pulls the estimate by a few per cent only (an
arithmetic, inverse-gamma prior of the same weight pulls it by 2-4x). The solve is repeated,
warm-started, until the levels settle.

Where the data cannot separate a component from the others (too little redundancy: few poses,
or corner noise so large that it explains the robot's), the estimate is not trusted: the level
used is the larger of stated and estimated, with a diagnostic, so the uncertainty is widened and
never narrowed. A pinned component keeps its stated value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from registry.core.handeye.model import Camera, RobotNoise, Setup
from registry.core.handeye.projection import Corners
from registry.core.handeye.refine import Loss, Refinement, refine

__all__ = ["NoiseComponent", "NoiseEstimate", "estimate_noise", "group_fit"]

Array = NDArray[np.float64]

PRIOR_DOF = 0.5
"""Weight of the stated value, in degrees of freedom (weak: 20 poses give a robot component 60
rows and a redundancy of 20-50)."""
MIN_REDUNDANCY = 8.0
"""A component with less redundancy is not separable: its sigma estimate would scatter by more
than ~25 % (1 / sqrt(2 r))."""
START_FACTOR = 10.0
"""The robot levels start at this multiple of the stated ones."""
MAX_ITERATIONS = 12
TOLERANCE = 0.01
"""Stop when no level changes by more than this fraction."""


@dataclass(frozen=True)
class NoiseComponent:
    """One noise level: ``stated`` (the prior; for corners the PnP residuals' RMS),
    ``estimated`` from the data, ``used`` by the covariance (``estimated`` widened by the
    Student-t factor ``sqrt(r / (r - 2))`` of its redundancy r, or the larger of that and
    ``stated`` when not ``separable``, or ``stated`` when ``pinned``), in ``unit``;
    ``redundancy`` of its ``rows`` residuals."""

    name: str
    unit: str
    stated: float
    estimated: float
    used: float
    redundancy: float
    rows: int
    separable: bool
    pinned: bool

    def to_dict(self) -> dict[str, float | int | str | bool]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class NoiseEstimate:
    """The three components (``corners`` px, ``robot_rotation`` deg, ``robot_translation``
    mm), the iterations run and whether the levels settled."""

    components: tuple[NoiseComponent, ...]
    iterations: int
    converged: bool

    def component(self, name: str) -> NoiseComponent:
        return next(c for c in self.components if c.name == name)

    @property
    def robot_noise(self) -> RobotNoise:
        """The robot noise the final refinement used."""
        return RobotNoise(
            self.component("robot_translation").used, self.component("robot_rotation").used
        )


@dataclass(frozen=True)
class GroupFit:
    """Sum of squared normalised residuals and redundancy of one residual group."""

    sum_sq: float
    redundancy: float
    rows: int


def group_fit(ref: Refinement) -> dict[str, GroupFit]:
    """Per group (``corners``, ``robot_rotation``, ``robot_translation``) of ``ref``'s
    normalised residuals: sum of squares and redundancy (rows minus hat-matrix trace)."""
    m = ref.bundle.m_pix
    r = ref.residuals
    lev = np.diag(ref.info_inv)[12:]
    if not np.all(np.isfinite(lev)):
        lev = np.ones_like(lev)
    prior = r[m:].reshape(-1, 6)
    lev6 = lev.reshape(-1, 6)
    n_par = ref.info_inv.shape[0]
    return {
        "corners": GroupFit(float(np.sum(r[:m] ** 2)), m - n_par + float(np.sum(lev)), m),
        "robot_rotation": GroupFit(
            float(np.sum(prior[:, :3] ** 2)), float(np.sum(1.0 - lev6[:, :3])), lev6[:, :3].size
        ),
        "robot_translation": GroupFit(
            float(np.sum(prior[:, 3:] ** 2)), float(np.sum(1.0 - lev6[:, 3:])), lev6[:, 3:].size
        ),
    }


def _update(sigma: float, stated: float, fit: GroupFit) -> float:
    """The new level from the residuals at ``sigma`` and the prior ``stated``."""
    red = max(fit.redundancy, 0.0)
    s2 = max(fit.sum_sq * sigma**2 / max(red, 1e-12), 1e-30)
    log_v = (red * np.log(s2) + PRIOR_DOF * np.log(stated**2)) / (red + PRIOR_DOF)
    return float(np.sqrt(np.exp(log_v)))


def estimate_noise(
    setup: Setup,
    T_base_flange: Array,
    X0: Array,
    Y0: Array,
    camera: Camera,
    corners: Corners,
    stated: RobotNoise,
    view_sigma_px: Array,
    loss: Loss = Loss.SOFT_L1,
    pin_robot_noise: bool = False,
) -> tuple[Refinement, NoiseEstimate]:
    """Refine X with noise levels estimated from the data (see the module docstring).

    Arguments as for :func:`~.refine.refine`; ``view_sigma_px`` (M,) the per-corner sigmas whose
    common factor is estimated; ``stated`` the prior (kept as is for the robot when
    ``pin_robot_noise``). Returns the refinement with the levels used, and the estimate.
    """
    sig = np.broadcast_to(np.asarray(view_sigma_px, dtype=np.float64), (len(corners.uv),))
    stated_v = {
        "corners": 1.0,
        "robot_rotation": stated.sigma_deg,
        "robot_translation": stated.sigma_mm,
    }
    # Start the robot levels well above the stated ones: from above, the corrections are set by
    # the pixels and the first estimate is already close; from below they are held by the
    # prior (redundancy near 0) and the iteration crawls.
    level = {
        k: v * (1.0 if k == "corners" or pin_robot_noise else START_FACTOR)
        for k, v in stated_v.items()
    }

    def solve(lv: dict[str, float], start: Refinement | None) -> Refinement:
        noise = RobotNoise(lv["robot_translation"], lv["robot_rotation"])
        X, Y, c0 = (X0, Y0, None) if start is None else (start.X, start.Y, start.corrections)
        return refine(
            setup,
            T_base_flange,
            X,
            Y,
            camera,
            corners,
            noise,
            sig * lv["corners"],
            loss,
            corrections0=c0,
        )

    ref = solve(level, None)
    converged, it = False, 0
    while it < MAX_ITERATIONS:
        it += 1
        fits = group_fit(ref)
        new = {k: _update(level[k], stated_v[k], fits[k]) for k in level}
        if pin_robot_noise:
            new["robot_rotation"], new["robot_translation"] = stated.sigma_deg, stated.sigma_mm
        change = max(abs(new[k] / level[k] - 1.0) for k in level)
        level = new
        ref = solve(level, ref)
        if change < TOLERANCE:
            converged = True
            break
    fits = group_fit(ref)
    used = dict(level)
    separable = {k: fits[k].redundancy >= MIN_REDUNDANCY for k in level}
    for k in ("robot_rotation", "robot_translation"):
        if pin_robot_noise:
            continue
        # A level estimated from r degrees of freedom is itself uncertain; X's error then follows
        # a Student t, whose variance is r / (r - 2) times the plug-in one: use that (1.08x in
        # sigma at r = 14, the robot translation's redundancy with 20 poses at low noise).
        r = fits[k].redundancy
        used[k] = level[k] * float(np.sqrt(r / (r - 2.0))) if r > 4.0 else level[k]
        if not separable[k]:
            used[k] = max(used[k], stated_v[k])
    if used != level:
        ref = solve(used, ref)
    pix_rms = float(np.sqrt(np.mean(sig**2)))
    comps = tuple(
        NoiseComponent(
            name=k,
            unit={"corners": "px", "robot_rotation": "deg", "robot_translation": "mm"}[k],
            stated=stated_v[k] * (pix_rms if k == "corners" else 1.0),
            estimated=level[k] * (pix_rms if k == "corners" else 1.0),
            used=used[k] * (pix_rms if k == "corners" else 1.0),
            redundancy=fits[k].redundancy,
            rows=fits[k].rows,
            separable=separable[k],
            pinned=pin_robot_noise and k != "corners",
        )
        for k in ("corners", "robot_rotation", "robot_translation")
    )
    return ref, NoiseEstimate(comps, it, converged)
