"""Re-anchoring on the virtual cell over 20 seeds per setup: a random 2 mm / 0.5 deg nudge,
re-anchor from the demo's board, and the corrected X against the truth: Mahalanobis distance
(chi-square(6) when the propagated covariance is right), the share within 3 sigma, errors and
sigmas, and the focal-scale resolution the lens-change test has on this camera.

Every seed is an independent draw: its own X, render noise, nudge and view of the board (the
check pose eye-in-hand, the board's place eye-to-hand: ``reanchorkit.vary_view``), so a view's
detector bias is not shared by all seeds (``--shared-view``: the scenario's one view, as before).

Run: ``nice -n 10 .venv/bin/python -m tests.benchmarks.bench_reanchor [--seeds 20]
[--shared-view]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from tests.monitor.reanchorkit import make_cell, nudge_fault, random_nudge


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--shared-view", action="store_true", help="every seed sees the same view")
    args = ap.parse_args()
    crit = chi2.ppf(0.9973, 6)
    for scenario in ("demo", "demo-eye-in-hand"):
        d2, err_mm, err_deg, sig_mm, res_focal, secs = [], [], [], [], [], []
        for seed in range(args.seeds):
            t0 = time.perf_counter()
            with tempfile.TemporaryDirectory() as tmp:
                cell = make_cell(Path(tmp), scenario, seed, own_view=not args.shared_view)
                cell.add(nudge_fault(cell, random_nudge(np.random.default_rng(1000 + seed))))
                cell.check()
                done = cell.reanchor()
                truth = cell.sim.X_at(cell.clock())
                d2.append(done.reanchored.mahalanobis(truth))
                dt, dr = done.reanchored.X.distance_to(truth)
                err_mm.append(dt * 1e3)
                err_deg.append(np.degrees(dr))
                sig_mm.append(max(done.reanchored.sigma_mm))
                if done.evidence.scale_change_sigma is not None:
                    res_focal.append(300.0 * done.evidence.scale_change_sigma)
                cell.registry.close()
            secs.append(time.perf_counter() - t0)
        d = np.array(d2)
        print(
            f"{scenario}: {args.seeds} seeds; Mahalanobis^2 mean {d.mean():.2f} (chi2(6): 6), "
            f"max {d.max():.1f}; within 3 sigma (< {crit:.1f}) {np.sum(d < crit)}/{d.size}; "
            f"error median {np.median(err_mm):.3f} mm / {np.median(err_deg):.4f} deg, max "
            f"{max(err_mm):.3f} mm; sigma (worst axis) median {np.median(sig_mm):.3f} mm; "
            f"focal-scale resolution (3 sigma) median {np.median(res_focal):.2f} %; "
            f"{np.median(secs):.1f} s per seed"
        )


if __name__ == "__main__":
    main()
