"""``calwatch sim dataset intrinsics|hand-eye``: ground-truth datasets from the virtual cell."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from monitor.sim.dataset import (
    HandEyeOptions,
    camera_from_options,
    generate_hand_eye_dataset,
    generate_intrinsics_dataset,
)
from monitor.sim.presets import CAMERA_PRESETS
from monitor.sim.robot import Degenerate
from registry.core.mount import Setup
from registry.core.poses import PoseFormat
from registry.core.targets import parse_target_spec

__all__ = ["sim"]

_camera_options = [
    click.option(
        "--camera-preset",
        type=click.Choice(sorted(CAMERA_PRESETS)),
        default=None,
        help="Simulated camera (default webcam-640).",
    ),
    click.option(
        "--camera",
        "camera_file",
        type=click.Path(exists=True, dir_okay=False, path_type=Path),
        default=None,
        help="Intrinsics file: calwatch JSON, OpenCV FileStorage YAML, or a JSON of K, dist, "
        "image_size.",
    ),
]


F = TypeVar("F", bound=Callable[..., Any])


def _with_camera(f: F) -> F:
    for opt in reversed(_camera_options):
        f = opt(f)
    return f


@click.group()
def sim() -> None:
    """The virtual cell: simulated cameras, robot and faults with known ground truth."""


@sim.group()
def dataset() -> None:
    """Generate calibration datasets (PNG views, robot poses, ground_truth.json)."""


@dataset.command("intrinsics")
@click.option(
    "--target",
    "target",
    required=True,
    help="Target spec, e.g. charuco:5x7:0.04:0.02:DICT_6X6_250.",
)
@click.option("--views", type=click.IntRange(min=3), required=True, help="Number of views.")
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="New output directory.",
)
@_with_camera
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same dataset)."
)
def intrinsics_cmd(
    target: str,
    views: int,
    out: Path,
    camera_preset: str | None,
    camera_file: Path | None,
    seed: int,
) -> None:
    """Views of a target spread over the image, for `calwatch calibrate intrinsics`."""
    spec = parse_target_spec(target)
    info = camera_from_options(camera_preset, camera_file, Setup.EYE_IN_HAND)
    res = generate_intrinsics_dataset(out, info, spec, views, seed)
    w, h = info.intrinsics.image_size
    click.echo(
        f"wrote {res.n_views} views ({w}x{h}) of {spec.to_string()} to {out} in {res.seconds:.1f} s"
    )
    click.echo(f"ground truth: {out / 'ground_truth.json'} (fx {info.intrinsics.fx:.2f} px)")


@dataset.command("hand-eye")
@click.option(
    "--setup", type=click.Choice([s.value for s in Setup]), required=True, help="Camera mount."
)
@click.option("--target", "target", required=True, help="Target spec.")
@click.option(
    "--poses", "n_poses", type=click.IntRange(min=3), required=True, help="Number of robot poses."
)
@click.option(
    "--pose-format",
    required=True,
    help="Pose file format (matrix, franka, xyz-quat-wxyz, ur, kuka, ...).",
)
@click.option(
    "--units",
    type=click.Choice(["mm", "m"]),
    default=None,
    help="Translation units (default: the preset's).",
)
@click.option(
    "--robot-noise-mm",
    type=float,
    default=0.0,
    show_default=True,
    help="Reported pose noise per axis, mm.",
)
@click.option(
    "--robot-noise-deg",
    type=float,
    default=0.0,
    show_default=True,
    help="Reported rotation noise, deg.",
)
@click.option(
    "--outliers",
    type=click.IntRange(min=0),
    default=0,
    show_default=True,
    help="Stale poses to inject.",
)
@click.option(
    "--degenerate",
    type=click.Choice([d.value for d in Degenerate]),
    default=None,
    help="Deliberately poor motion.",
)
@click.option(
    "--out",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="New output directory.",
)
@_with_camera
@click.option(
    "--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same dataset)."
)
def hand_eye_cmd(
    setup: str,
    target: str,
    n_poses: int,
    pose_format: str,
    units: str | None,
    robot_noise_mm: float,
    robot_noise_deg: float,
    outliers: int,
    degenerate: str | None,
    out: Path,
    camera_preset: str | None,
    camera_file: Path | None,
    seed: int,
) -> None:
    """Robot poses in the requested format plus the views they give, with known X."""
    spec = parse_target_spec(target)
    fmt = PoseFormat.from_name(pose_format)
    stated = fmt.units_or(units)
    mount = Setup(setup)
    info = camera_from_options(camera_preset, camera_file, mount)
    opts = HandEyeOptions(
        mount,
        n_poses,
        fmt,
        stated,
        robot_noise_mm,
        robot_noise_deg,
        outliers,
        Degenerate(degenerate) if degenerate else None,
    )
    res = generate_hand_eye_dataset(out, info, spec, opts, seed)
    click.echo(
        f"wrote {res.n_views} {setup} views and poses.csv ({fmt.name}, {stated.value}) "
        f"to {out} in {res.seconds:.1f} s"
    )
    click.echo(f"ground truth: {out / 'ground_truth.json'}; intrinsics: {out / 'intrinsics.json'}")
