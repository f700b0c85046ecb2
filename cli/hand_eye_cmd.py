"""``calwatch calibrate hand-eye``: X from robot poses and target images, or a ROS-I dataset."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import click
import numpy as np
from numpy.typing import NDArray

from cli.context import CliContext
from cli.exit_codes import EXIT_CODES_HELP
from cli.registry_opts import db_target, open_registry, sqlite_path
from cli.render import json_option, table
from cli.solved import (
    cache_report,
    check_report_path,
    corner_space_option,
    detection_cache,
    finish,
    register_solved,
    report_gates,
    solve_options,
    start_report,
)
from registry.artefacts import ArtefactKind, IntrinsicsPayload, StreamKey
from registry.calibrate.hand_eye import (
    HandEyeInputs,
    HandEyeRun,
    hand_eye_artefact,
    inputs_from_files,
    inputs_from_ros_industrial,
    run_hand_eye,
)
from registry.core.camera import CameraModel
from registry.core.corner_space import CornerSpace
from registry.core.detect import CornerRefinement
from registry.core.handeye import RobotNoise, Setup
from registry.core.poses import PoseFormat
from registry.core.targets import parse_target_spec
from registry.errors import InvalidInput
from registry.io.intrinsics_file import (
    camera_model_from_payload,
    load_intrinsics,
    stored_covariance,
)
from registry.registration import check_force_reason
from registry.report.hand_eye import (
    HOLDOUT_HEADER,
    METHOD_HEADER,
    NOISE_HEADER,
    add_hand_eye_section,
    holdout_rows,
    method_rows,
    noise_rows,
    sigma_split,
)

__all__ = ["hand_eye"]


def _no_intrinsics(camera: str, lens: str) -> InvalidInput:
    return InvalidInput(
        f"no intrinsics for camera {camera} lens {lens}: run `calwatch calibrate intrinsics "
        f"--camera {camera} --lens {lens} --target SPEC --images DIR --register`, or pass "
        "`--intrinsics FILE`"
    )


def _registered_intrinsics(
    obj: CliContext, camera: str, lens: str, which: str
) -> tuple[CameraModel, int, NDArray[np.float64] | None]:
    """The registered intrinsics (``active`` or a version) for ``camera``/``lens``, with the
    covariance stored with them (None when they have none); a fresh machine (no embedded
    registry yet) or a camera without intrinsics gets the same advice."""
    target, _ = db_target(obj)
    path = sqlite_path(target.url)
    if target.embedded_default and path is not None and not path.exists():
        raise _no_intrinsics(camera, lens)
    key = StreamKey(kind=ArtefactKind.INTRINSICS, camera=camera, lens=lens)
    with open_registry(obj) as reg:
        if key not in reg.streams(camera=camera, kind=ArtefactKind.INTRINSICS):
            raise _no_intrinsics(camera, lens)
        v = reg.active(key) if which == "active" else reg.get(key, int(which))
    if v is None:
        raise InvalidInput(
            f"no active intrinsics for camera {camera} lens {lens} (versions exist, none is "
            f"active): run `calwatch activate intrinsics --camera {camera} --lens {lens} "
            "--version N --reason TEXT`, or pass `--intrinsics VERSION` or `--intrinsics FILE`"
        )
    assert isinstance(v.artefact.payload, IntrinsicsPayload)
    return camera_model_from_payload(v.artefact.payload), v.version, stored_covariance(v.artefact)


def _missing(names: list[str]) -> str:
    """``--a``, ``--a and --b``, ``--a, --b and --c``."""
    return names[0] if len(names) == 1 else f"{', '.join(names[:-1])} and {names[-1]}"


def _check_file_options(*values: object) -> None:
    """Without --dataset, the five options that say what to solve from are all needed."""
    names = ("--setup", "--target", "--images", "--poses", "--pose-format")
    missing = [n for n, v in zip(names, values, strict=True) if v is None]
    if missing:
        word = "option" if len(missing) == 1 else "options"
        raise click.UsageError(
            f"missing {word} {_missing(missing)}: without --dataset, calibrate hand-eye needs "
            "--setup, --target, --images, --poses and --pose-format"
        )


def _text(run: HandEyeRun) -> str:
    r = run.result
    res = r.residuals
    t = r.transform.t * 1000
    lines = [
        f"hand-eye ({r.setup.value}) {r.transform.name} from {len(r.views_used)} of "
        f"{len(run.inputs.poses)} poses (paired with the images {run.inputs.pairing.value})",
        f"  t = [{t[0]:.2f}, {t[1]:.2f}, {t[2]:.2f}] mm; selected {r.selected.method}: "
        f"{r.selected.reason}",
        f"  consistency mean {res.consistency_mean_mm:.2f} mm / {res.consistency_mean_deg:.3f} deg"
        f", max {res.consistency_max_mm:.2f} mm / {res.consistency_max_deg:.3f} deg; "
        f"reprojection {res.reprojection_rms_px or float('nan'):.3f} px RMS",
        f"  method spread {r.method_spread.max_mm:.2f} mm / {r.method_spread.max_deg:.3f} deg; "
        f"rotation diversity {r.diversity.ratio:.3f} (range {r.diversity.range_deg:.0f} deg)",
    ]
    if (uncertainty := r.x_uncertainty()) is not None:
        lines.append(f"  predicted 1-sigma of X along the camera axes x, y, z: {uncertainty}")
    if (split := sigma_split(run)) is not None:
        lines.append(f"  largest-axis 1-sigma {split}")
    if rows := noise_rows(run):
        lines.append(table(NOISE_HEADER, rows))
    if rows := holdout_rows(run):
        lines.append(table(HOLDOUT_HEADER, rows))
    lines.append(table(METHOD_HEADER, method_rows(run)))
    if r.diagnostics:
        lines.append(
            table(
                ["severity", "code", "message"],
                [[d.severity.value, d.code.value, d.message] for d in r.diagnostics],
            )
        )
    return "\n".join(lines)


@click.command("hand-eye", epilog=EXIT_CODES_HELP)
@click.option("--camera", default=None, help="Camera serial (needed to --register).")
@click.option("--lens", default=None, help="Lens (needed to --register).")
@click.option("--setup", type=click.Choice([s.value for s in Setup]), default=None)
@click.option("--target", "target_text", default=None, help="Target spec.")
@click.option("--images", default=None, help="Folder or glob of images, one per pose.")
@click.option(
    "--poses",
    "poses_file",
    type=click.Path(exists=True, path_type=Path),
    default=None,
    help="Robot poses T_base_flange: a file with one row per image, or a directory with one "
    "file per image (e.g. a 4x4 matrix each). Rows pair with images by the file's image-name "
    "column (header image/file/name, or a first column of names), by an index column (the "
    "number in each image's name), else in order (also with a timestamp column); pose files "
    "by their names (000.txt for 000.png), else in natural order. What does not pair is "
    "refused, named.",
)
@click.option(
    "--pose-format",
    default=None,
    help="How a pose row is written (stated, never guessed): matrix = 16 numbers, the 4x4 "
    "T_base_flange row-major (r11 r12 r13 tx r21 r22 r23 ty r31 r32 r33 tz 0 0 0 1), or its "
    "first 12 (3x4 [R|t]); franka = 16 column-major (O_T_EE); xyz-quat-wxyz, xyz-quat-xyzw, "
    "xyz-rotvec, xyz-euler-<ORDER>-<intrinsic|extrinsic>-<deg|rad>; presets ur (m, rotvec), "
    "kuka (mm, A B C deg), abb (mm, q wxyz), fanuc (mm, W P R deg).",
)
@click.option(
    "--units",
    type=click.Choice(["m", "mm"]),
    default=None,
    help="Translation units of the poses (vendor presets have their own).",
)
@click.option(
    "--dataset",
    type=click.Path(exists=True, file_okay=False, path_type=Path),
    default=None,
    help="A ROS-Industrial industrial_calibration dataset folder.",
)
@click.option(
    "--intrinsics",
    "intrinsics_src",
    default=None,
    help="active | VERSION (registered) | FILE. Default: active, or the dataset's.",
)
@click.option(
    "--robot-noise-mm",
    type=float,
    default=0.1,
    show_default=True,
    help="Stated robot translation noise (1-sigma per axis): a weak prior of the noise "
    "estimated from the data, unless --pin-robot-noise.",
)
@click.option(
    "--robot-noise-deg",
    type=float,
    default=0.02,
    show_default=True,
    help="Stated robot rotation noise (1-sigma per axis), as --robot-noise-mm.",
)
@click.option(
    "--pin-robot-noise",
    is_flag=True,
    help="Use the stated robot noise as is instead of estimating it from the data.",
)
@click.option("--robot", default="robot", show_default=True, help="Robot name (artefact).")
@click.option("--cell", default="cell", show_default=True, help="Cell name (artefact).")
@corner_space_option
@solve_options
@json_option
@click.pass_obj
def hand_eye(
    obj: CliContext,
    /,
    camera: str | None,
    lens: str | None,
    setup: str | None,
    target_text: str | None,
    images: str | None,
    poses_file: Path | None,
    pose_format: str | None,
    units: str | None,
    dataset: Path | None,
    intrinsics_src: str | None,
    robot_noise_mm: float,
    robot_noise_deg: float,
    pin_robot_noise: bool,
    robot: str,
    cell: str,
    corner_space: str,
    corner_refinement: str,
    workers: int | None,
    no_detection_cache: bool,
    do_register: bool,
    no_activate: bool,
    force: bool,
    reason: str | None,
    report_path: Path | None,
    as_json: bool,
) -> None:
    """Solve the hand-eye transform X with every OpenCV method, refine it, and diagnose it."""
    if do_register and not (camera and lens):
        raise InvalidInput("--register needs --camera and --lens")
    check_force_reason(force, reason)
    if dataset is None:
        _check_file_options(setup, target_text, images, poses_file, pose_format)
    check_report_path(report_path)
    intr_version: int | None = None
    camera_model: CameraModel | None = None
    intr_cov: NDArray[np.float64] | None = None
    src = intrinsics_src or (None if dataset else "active")
    if src is not None and (src == "active" or src.isdigit()):
        if not (camera and lens):
            raise click.UsageError(
                "the target is detected with the camera's intrinsics: pass --camera and --lens "
                "to use the registered ones, or --intrinsics FILE"
            )
        camera_model, intr_version, intr_cov = _registered_intrinsics(obj, camera, lens, src)
    elif src is not None:
        loaded = load_intrinsics(Path(src))  # a calwatch JSON carries its covariance
        camera_model, intr_cov = loaded.camera, loaded.covariance
    inputs: HandEyeInputs
    if dataset is not None:
        inputs = inputs_from_ros_industrial(dataset)
        if camera_model is not None:
            inputs = replace(inputs, camera=camera_model)
    else:
        assert camera_model is not None and poses_file is not None and images is not None
        assert setup is not None
        inputs = inputs_from_files(
            Setup(setup),
            images,
            poses_file,
            PoseFormat.from_name(str(pose_format)),
            units,
            parse_target_spec(str(target_text)),
            camera_model,
        )
    inputs = replace(inputs, intrinsics_covariance=intr_cov)
    if do_register and intr_version is None:
        raise InvalidInput(
            "--register needs registered intrinsics (lineage): register them and pass "
            "--intrinsics active or a version number"
        )
    noise = RobotNoise(robot_noise_mm, robot_noise_deg)
    cache = detection_cache(obj, no_detection_cache)
    with click.progressbar(
        length=len(inputs.images), label="detecting", file=sys.stderr, hidden=as_json
    ) as bar:
        run = run_hand_eye(
            inputs,
            robot_noise=noise,
            pin_robot_noise=pin_robot_noise,
            workers=workers,
            refinement=CornerRefinement(corner_refinement),
            on_progress=bar.update,
            cache=cache,
            corner_space=CornerSpace(corner_space),
        )
    r = run.result
    out: dict[str, Any] = {
        **r.to_dict(),
        "dataset_hash": run.dataset_hash,
        "poses_paired": inputs.pairing.value,
    }
    cache_report(cache, out, as_json)
    diagnostics = [d.to_dict() for d in r.diagnostics]
    refused = None
    if do_register:
        assert camera and lens and intr_version is not None
        registered, refused = register_solved(
            obj,
            hand_eye_artefact(
                run, camera, lens, robot=robot, cell=cell, intrinsics_version=intr_version
            ),
            diagnostics,
            reason=reason,
            default_reason=f"solved from {len(inputs.poses)} poses",
            no_activate=no_activate,
            force=force,
            dataset_hash=run.dataset_hash,
        )
        if registered is not None:
            out["registered"] = registered
    if report_path is not None:  # after registering: the report names the version
        if intr_version is not None:
            used = f"intrinsics version {intr_version} of {camera}/{lens} (registry)"
        elif src is not None:
            used = f"file {src} (not a registry version)"
        else:
            used = "the dataset's own camera file (not a registry version)"
        report = start_report(
            f"calwatch hand-eye: camera {camera or '-'}, lens {lens or '-'}",
            out,
            camera=camera or "-",
            lens=lens or "-",
            target=inputs.spec.to_string(),
            dataset_hash=run.dataset_hash,
            versions=(("intrinsics solved with", used),),
        )
        add_hand_eye_section(report, run, report_gates(obj))
        out["report"] = str(report.write(report_path))

    finish(
        out,
        as_json,
        lambda: _text(run),
        kind="hand-eye",
        refused=refused,
        diagnostics=diagnostics,
        force=force,
    )
