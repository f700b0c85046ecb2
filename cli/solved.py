"""Registering what a ``calibrate`` command solved, shared by intrinsics and hand-eye."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

import click

from cli.context import CliContext
from cli.registry_opts import open_registry
from cli.render import emit, short_hash
from registry.artefacts import Artefact
from registry.core.corner_space import CornerSpace
from registry.core.detect import CornerRefinement
from registry.detection_cache import DetectionCache
from registry.errors import CalibrationRefused, CalwatchError, InvalidInput
from registry.gates import GateThresholds
from registry.provenance import opencv_version, software_version
from registry.registration import error_codes, register_solution, screen_solution
from registry.report.html import HtmlReport
from registry.report.provenance import ReportProvenance, add_provenance
from registry.settings import load_registry_settings, resolve_data_dir

__all__ = [
    "DEFAULT_CORNER_SPACE",
    "cache_report",
    "check_report_path",
    "corner_space_option",
    "detection_cache",
    "finish",
    "register_solved",
    "report_gates",
    "solve_options",
    "start_report",
]

F = TypeVar("F", bound=Callable[..., Any])


def solve_options(fn: F) -> F:
    """The options every ``calibrate`` command shares: corner refinement, detection threads,
    registering, report."""
    for opt in reversed(
        [
            click.option(
                "--corner-refinement",
                type=click.Choice([r.value for r in CornerRefinement]),
                default=CornerRefinement.OPENCV.value,
                show_default=True,
                help="opencv (default; choose it for hand-eye and to reproduce published "
                "calibrations): OpenCV's cornerSubPix pipeline, no board-scale bias on X. "
                "calwatch (choose it for ChArUco intrinsics when the focal length matters most): "
                "saddle refinement, lower corner noise (0.024 vs 0.037 px) and a third of the "
                "focal-length error, but it shrinks each board's image by ~1e-4, which doubles "
                "X's translation error (see docs/accuracy.md).",
            ),
            click.option(
                "--workers", type=int, default=None, help="Detection threads (default: cores)."
            ),
            click.option(
                "--no-detection-cache",
                is_flag=True,
                help="Detect every image again instead of reusing the detections cached under "
                "the data directory (by image content, target, refinement and detector version).",
            ),
            click.option(
                "--register", "do_register", is_flag=True, help="Store the result in the registry."
            ),
            click.option(
                "--no-activate", is_flag=True, help="With --register: store without activating."
            ),
            click.option(
                "--force", is_flag=True, help="Register despite error diagnostics (needs --reason)."
            ),
            click.option(
                "--reason", default=None, help="Why this calibration (recorded with --register)."
            ),
            click.option(
                "--report",
                "report_path",
                default=None,
                type=click.Path(dir_okay=False, path_type=Path),
                help="Write a self-contained HTML report here.",
            ),
        ]
    ):
        fn = opt(fn)
    return fn


DEFAULT_CORNER_SPACE = CornerSpace.IMAGE
"""The hand-eye default, chosen by ``tests/benchmarks/bench_corner_space``
(see docs/accuracy.md)."""


def corner_space_option(fn: F) -> F:
    """``--corner-space image|undistorted`` (commands that know the intrinsics before detecting)."""
    return click.option(
        "--corner-space",
        type=click.Choice([s.value for s in CornerSpace]),
        default=DEFAULT_CORNER_SPACE.value,
        show_default=True,
        help="Where corners are refined. image: in the distorted image, where lens distortion "
        "bends the board's edges and both refinements push corners outward (barrel: the board's "
        "image grows ~0.5e-4 at k1 = -0.35). undistorted: in small patches resampled into "
        "undistorted coordinates with the intrinsics, which removes that bias "
        "(see docs/accuracy.md).",
    )(fn)


def detection_cache(obj: CliContext, disabled: bool) -> DetectionCache | None:
    """The detection cache under the data directory (``None`` with ``--no-detection-cache``)."""
    if disabled:
        return None
    settings = load_registry_settings(obj.config_path)
    return DetectionCache(resolve_data_dir(settings) / "detections")


def cache_report(cache: DetectionCache | None, out: dict[str, Any], quiet: bool) -> None:
    """Say how many detections were reused: in ``out`` (JSON) and, unless ``quiet``, on stderr."""
    if cache is None:
        return
    total = cache.hits + cache.misses + cache.rejected
    out["detection_cache"] = {
        "directory": str(cache.directory),
        "reused": cache.hits,
        "detected": cache.misses + cache.rejected,
        "untrusted_entries": cache.rejected,
    }
    if not quiet:
        click.echo(
            f"detections: {cache.hits} of {total} images reused from {cache.directory}",
            err=True,
        )


def check_report_path(path: Path | None) -> None:
    """Refuse a ``--report`` path whose folder does not exist, before anything is solved or
    registered (so nothing is registered for a report that cannot be written)."""
    if path is not None and not path.parent.is_dir():
        raise InvalidInput(f"--report {path}: folder {path.parent} does not exist")


def report_gates(obj: CliContext) -> GateThresholds:
    """The acceptance gates the registry applies (``[registry]`` of the config), for the
    report's verdict."""
    return load_registry_settings(obj.config_path).gates()


def start_report(
    title: str,
    out: dict[str, Any],
    *,
    camera: str,
    lens: str,
    target: str,
    dataset_hash: str,
    versions: tuple[tuple[str, str], ...] = (),
) -> HtmlReport:
    """A report opened with its provenance: now (UTC), calwatch and OpenCV versions, camera,
    target, dataset hash, the registry ``versions`` it used and the version it was registered
    as (``out["registered"]``, after :func:`register_solved`)."""
    registered = out.get("registered")
    if registered is None:
        as_row = ("registered as", "not registered")
    else:
        state = registered["status"] + (", activated" if registered["activated"] else "")
        as_row = (
            "registered as",
            f"version {registered['version']} {short_hash(registered['content_hash'])} ({state})",
        )
    report = HtmlReport(title)
    add_provenance(
        report,
        ReportProvenance(
            created_ns=time.time_ns(),
            software=software_version(),
            opencv=opencv_version(),
            camera=camera,
            lens=lens,
            target=target,
            dataset_hash=dataset_hash,
            versions=(*versions, as_row),
        ),
    )
    return report


def register_solved(
    obj: CliContext,
    artefact: Artefact,
    diagnostics: Sequence[Mapping[str, str]],
    *,
    reason: str | None,
    default_reason: str,
    no_activate: bool,
    force: bool,
    dataset_hash: str,
) -> tuple[dict[str, Any] | None, CalwatchError | None]:
    """Register ``artefact`` under the policy (:func:`registry.registration.register_solution`);
    returns what to print (``None``: nothing stored) and the refusal to raise after the output
    is shown (the user needs to see why). A refused solution does not open the registry."""
    if (refused := screen_solution(diagnostics, force=force, reason=reason)) is not None:
        return None, refused
    with open_registry(obj, create_default=True) as reg:
        done = register_solution(
            reg,
            artefact,
            diagnostics,
            reason=reason,
            force=force,
            default_reason=default_reason,
            activate=not no_activate,
            dataset_hash=dataset_hash,
        )
    if done.stored is None:
        return None, done.refusal
    v = done.stored.version
    shown = {
        "version": v.version,
        "content_hash": v.content_hash,
        "status": v.status.value,
        "activated": done.stored.activated,
        "gate_failures": list(done.stored.report.failures),
    }
    return shown, done.refusal


def finish(
    out: dict[str, Any],
    as_json: bool,
    summary: Callable[[], str],
    *,
    kind: str,
    refused: CalwatchError | None,
    diagnostics: Sequence[Mapping[str, str]],
    force: bool,
) -> None:
    """Print the result (then what was registered and the report path), and only then raise:
    the registration's refusal, or (not registering) error diagnostics without ``--force``."""

    def human() -> str:
        text = summary()
        if "registered" in out:
            r = out["registered"]
            text += (
                f"\nregistered {kind} version {r['version']} "
                f"{short_hash(r['content_hash'])} ({r['status']})"
            )
        if "report" in out:
            text += f"\nreport: {out['report']}"
        return text

    emit(out, as_json, human)
    if refused is not None:
        raise refused
    if (codes := error_codes(diagnostics)) and not force:
        raise CalibrationRefused(codes, "not trustworthy")
