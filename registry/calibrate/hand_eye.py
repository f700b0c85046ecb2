"""Hand-eye from robot poses and target images (or a ROS-Industrial dataset), with the artefact."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from registry.artefacts import (
    Artefact,
    ArtefactKind,
    HandEyePayload,
    HandEyeResiduals,
    Lineage,
    StreamKey,
)
from registry.batch_detect import ImageDetection, detect_images
from registry.calibrate.dataset import dataset_hash
from registry.calibrate.target_search import check_target_found
from registry.core.camera import CameraModel
from registry.core.corner_space import CornerSpace
from registry.core.detect import CornerRefinement
from registry.core.frames import FramedTransform
from registry.core.handeye import (
    HandEyeResult,
    RobotNoise,
    Setup,
    ViewObservation,
    alternative_readings,
    observation_from_corners,
    solve_hand_eye,
)
from registry.core.poses import PoseFormat, Units, pose_from_T
from registry.core.targets import TargetSpec, parse_target_spec
from registry.detection_cache import DetectionCache
from registry.errors import InvalidInput
from registry.io.images import list_images, read_grey
from registry.io.pose_pairing import Pairing, order_for_dir, order_for_table
from registry.io.poses import poses_of_table, read_pose_dir, read_pose_table
from registry.io.ros_industrial import read_ros_industrial_dataset

__all__ = [
    "HandEyeInputs",
    "HandEyeRun",
    "hand_eye_artefact",
    "inputs_from_files",
    "inputs_from_ros_industrial",
    "run_hand_eye",
]


@dataclass(frozen=True)
class HandEyeInputs:
    """What a hand-eye solve is made from.

    ``poses`` are ``T_base_flange`` (4, 4) m, one per image; ``rows``/``fmt``/``units`` are the
    raw pose rows as read (for naming a convention mismatch; None when the source had no rows);
    ``hashed`` are the files whose content identifies the dataset; ``pairing`` says how poses
    were paired with images; ``intrinsics_covariance`` the full covariance of the camera's
    (fx, fy, cx, cy, distortion...) stored with its intrinsics (None when they have none:
    imported, or registered before calwatch stored it; X's sigma then derives the intrinsics'
    share from the views).
    """

    setup: Setup
    images: tuple[Path, ...]
    poses: tuple[NDArray[np.float64], ...]
    spec: TargetSpec
    camera: CameraModel
    rows: tuple[tuple[float, ...], ...] | None
    fmt: PoseFormat
    units: Units
    hashed: tuple[Path, ...]
    pairing: Pairing = Pairing.IN_ORDER
    intrinsics_covariance: NDArray[np.float64] | None = None


@dataclass(frozen=True)
class HandEyeRun:
    """A solve and what it was made from; ``observations[i]`` is view i's PnP pose and corners
    (``None`` where the target was not found)."""

    inputs: HandEyeInputs
    detections: tuple[ImageDetection, ...]
    observations: tuple[ViewObservation | None, ...]
    result: HandEyeResult
    dataset_hash: str


def inputs_from_files(
    setup: Setup,
    images: str | Path,
    poses_file: Path,
    fmt: PoseFormat,
    units: Units | str | None,
    spec: TargetSpec,
    camera: CameraModel,
) -> HandEyeInputs:
    """Images (natural order) paired one-to-one with the rows of a pose file, or with the files
    of a pose directory (one pose per file): by image name or index where the poses carry one,
    else in order (see :mod:`registry.io.pose_pairing`)."""
    files = list_images(images)
    stated = fmt.units_or(units)
    pose_files: tuple[Path, ...] = (poses_file,)
    if poses_file.is_dir():
        poses, rows, found = read_pose_dir(poses_file, fmt, stated)
        pose_files = tuple(found)
        order, pairing = order_for_dir(poses_file, found, files)
    else:
        try:
            text = poses_file.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InvalidInput(f"cannot read pose file {poses_file}: {exc}") from exc
        table = read_pose_table(text, fmt, stated, source=str(poses_file))
        poses = poses_of_table(table, fmt, stated)
        rows = [list(r.values) for r in table.rows]
        order, pairing = order_for_table(table, files)
    poses = [poses[k] for k in order]
    rows = [rows[k] for k in order]
    return HandEyeInputs(
        setup,
        tuple(files),
        tuple(poses),
        spec,
        camera,
        tuple(tuple(r) for r in rows),
        fmt,
        stated,
        (*files, *pose_files),
        pairing,
    )


def inputs_from_ros_industrial(root: Path) -> HandEyeInputs:
    """The ``industrial_calibration`` layout: cal_data.yaml, images/, poses/ (see
    :mod:`registry.io.ros_industrial`); intrinsics from cal_data.yaml."""
    ds = read_ros_industrial_dataset(root)
    first = read_grey(ds.images[0])
    camera = CameraModel(ds.K, ds.distortion, (first.shape[1], first.shape[0]))
    fmt = PoseFormat.from_name("xyz-quat-xyzw")
    poses = tuple(T.matrix.copy() for T in ds.poses)
    rows = tuple(tuple(pose_from_T(T, fmt, Units.M)) for T in poses)
    setup = Setup.EYE_TO_HAND if ds.eye_to_hand else Setup.EYE_IN_HAND
    pose_files = tuple(sorted((root / "poses").glob("*.yaml")))
    return HandEyeInputs(
        setup,
        ds.images,
        poses,
        parse_target_spec(ds.target_spec),
        camera,
        rows,
        fmt,
        Units.M,
        (root / "cal_data.yaml", *ds.images, *pose_files),
        Pairing.BY_NAME,  # cal_data.yaml names each view's image and pose file
    )


def run_hand_eye(
    inputs: HandEyeInputs,
    *,
    robot_noise: RobotNoise | None = None,
    pin_robot_noise: bool = False,
    workers: int | None = None,
    refinement: CornerRefinement = CornerRefinement.OPENCV,
    on_progress: Callable[[int], None] | None = None,
    cache: DetectionCache | None = None,
    corner_space: CornerSpace = CornerSpace.IMAGE,
) -> HandEyeRun:
    """Detect the target in every image, estimate each view's pose, and solve X.

    ``corner_space``: refine corners in the distorted image, or in patches undistorted with
    ``inputs.camera`` (removes the board-scale bias of distortion; see
    :mod:`registry.core.corner_space`). ``robot_noise``: the stated robot noise, a prior of the
    noise estimated from the data (used as is with ``pin_robot_noise``). The intrinsics' share
    of X's sigma uses ``inputs.intrinsics_covariance``, or is derived from the views when there
    is none (the refinement summary says which)."""
    found = detect_images(
        inputs.images,
        inputs.spec,
        workers=workers,
        refinement=refinement,
        on_progress=on_progress,
        cache=cache,
        camera=inputs.camera if corner_space is CornerSpace.UNDISTORTED else None,
    )
    size = inputs.camera.image_size
    for d in found:
        if d.image_size is not None and d.image_size != size:
            raise InvalidInput(
                f"{d.path.name} is {d.image_size[0]}x{d.image_size[1]} px but the intrinsics are "
                f"for {size[0]}x{size[1]} px"
            )
    check_target_found(found, inputs.spec)
    observations: list[ViewObservation | None] = []
    for d in found:
        det = d.detection
        observations.append(
            None
            if det is None or not det.found
            else observation_from_corners(det.image_points, det.object_points, inputs.camera)
        )
    alternatives: dict[str, Sequence[NDArray[np.float64]]] | None = None
    if inputs.rows is not None:
        alternatives = dict(alternative_readings(inputs.rows, inputs.fmt, inputs.units))
    result = solve_hand_eye(
        inputs.setup,
        list(inputs.poses),
        observations,
        camera=inputs.camera,
        robot_noise=robot_noise,
        alternatives=alternatives,
        pin_robot_noise=pin_robot_noise,
        intrinsics_covariance=inputs.intrinsics_covariance,
    )
    noise = robot_noise or RobotNoise()
    settings = (
        f"hand-eye|{inputs.setup.value}|{inputs.spec.to_string()}|{inputs.fmt.name}|"
        f"{inputs.units.value}|noise={noise.sigma_mm}mm,{noise.sigma_deg}deg"
        f"{',pinned' if pin_robot_noise else ''}|"
        f"K={inputs.camera.K.tolist()}|dist={inputs.camera.dist.tolist()}|"
        f"refinement={refinement.value}"
        + ("" if corner_space is CornerSpace.IMAGE else f"|corners={corner_space.value}")
    )
    return HandEyeRun(
        inputs,
        tuple(found),
        tuple(observations),
        result,
        dataset_hash(inputs.hashed, settings=settings),
    )


def hand_eye_artefact(
    run: HandEyeRun, camera: str, lens: str, *, robot: str, cell: str, intrinsics_version: int
) -> Artefact:
    """The registrable hand-eye artefact of ``run`` (lineage: the intrinsics it was solved with)."""
    r = run.result
    res = r.residuals
    if res.reprojection_rms_px is None:  # every image-based solve has corner pixels
        raise InvalidInput("hand-eye result has no reprojection residual: solved without corners")
    X = r.transform
    refined = r.refinement if r.selected.method == "refined" else None
    if refined is not None and not np.all(np.isfinite([*refined.x_sigma_mm, *refined.x_sigma_deg])):
        refined = None  # a singular information matrix: no uncertainty to claim
    return Artefact(
        key=StreamKey(kind=ArtefactKind.HAND_EYE, camera=camera, lens=lens),
        payload=HandEyePayload(
            setup=r.setup,
            transform=FramedTransform(X.parent, X.child, X.matrix),
            robot=robot,
            cell=cell,
        ),
        residuals=HandEyeResiduals(
            consistency_mean_mm=res.consistency_mean_mm,
            consistency_max_mm=res.consistency_max_mm,
            consistency_mean_deg=res.consistency_mean_deg,
            consistency_max_deg=res.consistency_max_deg,
            reprojection_rms_px=res.reprojection_rms_px,
            method_spread_mm=r.method_spread.max_mm,
            method_spread_deg=r.method_spread.max_deg,
            rotation_diversity=r.diversity.ratio,
            poses_used=len(r.views_used),
            poses_rejected=len(run.inputs.poses) - len(r.views_used),
            method=r.selected.method,
            method_reason=r.selected.reason,
            x_sigma_mm=None if refined is None else max(refined.x_sigma_mm),
            x_sigma_deg=None if refined is None else max(refined.x_sigma_deg),
            x_sigma_bound_mm=None if refined is None else max(refined.x_sigma_data_mm),
            x_sigma_bound_deg=None if refined is None else max(refined.x_sigma_data_deg),
            x_sigma_intrinsics_mm=None if refined is None else max(refined.x_sigma_intrinsics_mm),
            x_sigma_intrinsics_deg=None if refined is None else max(refined.x_sigma_intrinsics_deg),
            intrinsics_covariance=None if refined is None else refined.intrinsics_source,
        ),
        lineage=Lineage(intrinsics_version=intrinsics_version),
    )
