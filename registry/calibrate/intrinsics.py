"""Intrinsics from a folder or glob of target images, with diagnostics and the artefact."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    IntrinsicsPayload,
    IntrinsicsResiduals,
    StreamKey,
)
from registry.batch_detect import ImageDetection, detect_images
from registry.calibrate.dataset import dataset_hash
from registry.calibrate.target_search import check_target_found
from registry.core.detect import CornerRefinement
from registry.core.distortion import DistortionModel
from registry.core.intrinsics import IntrinsicsSolution, ViewPoints, solve_intrinsics
from registry.core.targets import TargetSpec
from registry.detection_cache import DetectionCache
from registry.errors import CalibrationError

__all__ = ["IntrinsicsRun", "intrinsics_artefact", "run_intrinsics"]


@dataclass(frozen=True)
class IntrinsicsRun:
    """Everything one ``calibrate intrinsics`` produced: detections, solution, findings."""

    spec: TargetSpec
    detections: tuple[ImageDetection, ...]
    solution: IntrinsicsSolution
    diagnostics: tuple[dict[str, str], ...]
    dataset_hash: str


def _diag(code: str, severity: str, message: str) -> dict[str, str]:
    return {"code": code, "severity": severity, "message": message}


def run_intrinsics(
    images: Sequence[Path],
    spec: TargetSpec,
    *,
    model: DistortionModel = DistortionModel.RADTAN5,
    fix_aspect_ratio: bool = False,
    reject_outliers: bool = True,
    workers: int | None = None,
    refinement: CornerRefinement = CornerRefinement.OPENCV,
    on_progress: Callable[[int], None] | None = None,
    cache: DetectionCache | None = None,
) -> IntrinsicsRun:
    """Detect ``spec`` in ``images`` (in parallel), calibrate, and collect the diagnostics."""
    found = detect_images(
        images, spec, workers=workers, refinement=refinement, on_progress=on_progress, cache=cache
    )
    diagnostics: list[dict[str, str]] = []
    sizes = {d.image_size for d in found if d.image_size is not None}
    if len(sizes) > 1:
        raise CalibrationError(
            f"images have different sizes {sorted(sizes)}: one calibration is for one image size"
        )
    if not sizes:
        raise CalibrationError(f"none of the {len(images)} images could be read")
    check_target_found(found, spec)
    views = []
    for d in found:
        name = d.path.name
        if d.detection is None:
            diagnostics.append(_diag("unreadable-image", "warning", d.error or name))
        elif not d.detection.found:
            diagnostics.append(_diag("target-not-found", "info", f"{name}: no {spec.kind} found"))
        elif d.detection.weak:
            diagnostics.append(
                _diag(
                    "weak-view",
                    "warning",
                    f"{name}: {d.detection.n} corners (< {d.detection.min_corners}), dropped",
                )
            )
        else:
            views.append(ViewPoints(name, d.detection.object_points, d.detection.image_points))
    (size,) = sizes
    sol = solve_intrinsics(
        views,
        size,
        model=model,
        fix_aspect_ratio=fix_aspect_ratio,
        reject_outliers=reject_outliers,
    )
    for r in sol.views_rejected:
        diagnostics.append(_diag("view-outlier", "warning", f"{r.name}: {r.reason}"))
    for w in sol.warnings:
        if w.startswith("poor image coverage"):
            diagnostics.append(_diag("coverage-low", "warning", w))
    if sol.quality.value == "poor":
        diagnostics.append(
            _diag(
                "reprojection-high",
                "error",
                f"RMS reprojection error {sol.rms_px:.3f} px is above the 0.5 px acceptance limit",
            )
        )
    settings = (
        f"intrinsics|{spec.to_string()}|{model.value}|fix_aspect={fix_aspect_ratio}|"
        f"refinement={refinement.value}"
    )
    return IntrinsicsRun(
        spec=spec,
        detections=tuple(found),
        solution=sol,
        diagnostics=tuple(diagnostics),
        dataset_hash=dataset_hash(images, settings=settings),
    )


def intrinsics_artefact(run: IntrinsicsRun, camera: str, lens: str) -> Artefact:
    """The registrable artefact of ``run`` for camera serial ``camera`` and ``lens``."""
    sol = run.solution
    K = tuple(tuple(float(x) for x in row) for row in sol.K)
    return Artefact(
        key=StreamKey(kind=ArtefactKind.INTRINSICS, camera=camera, lens=lens),
        payload=IntrinsicsPayload(
            K=K,
            distortion_model=sol.model,
            distortion=tuple(float(d) for d in sol.distortion),
            image_width_px=sol.image_size[0],
            image_height_px=sol.image_size[1],
            target_spec=run.spec.to_string(),
        ),
        residuals=IntrinsicsResiduals(
            rms_px=sol.rms_px,
            per_view_px=tuple(sol.per_view_rms_px[n] for n in sol.views_used),
            views_used=len(sol.views_used),
            views_rejected=len(sol.views_rejected),
            coverage=sol.coverage,
            covariance=None
            if sol.covariance is None
            else tuple(tuple(float(x) for x in row) for row in sol.covariance),
        ),
    )
