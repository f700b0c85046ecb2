"""Dataset generator: rendered calibration views, a robot pose file and ``ground_truth.json``.

A dataset directory holds ``view_000.png`` ..., for hand-eye a poses file ``poses.csv`` in the
requested format (written by :mod:`registry.io.poses`, the same module that reads it) and the
camera's true intrinsics ``intrinsics.json`` (what ``calwatch calibrate hand-eye --intrinsics``
reads), and
``ground_truth.json``: camera (K, distortion, image size, serial, lens), target spec, X with its
frames, ``T_base_target`` (eye-in-hand) or ``T_flange_target`` (eye-to-hand), per view
``T_cam_target`` and the true and reported ``T_base_flange``, and the noise levels. The
directory is written under a temporary name and renamed at the end: an interrupted or failed run
leaves nothing half-written.
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from monitor.sim.cell import CameraInfo
from monitor.sim.presets import camera_preset
from monitor.sim.render import Placement, RayMap, RenderSettings, make_background, render_scene
from monitor.sim.robot import (
    Degenerate,
    Rig,
    RobotSample,
    Setup,
    add_pose_noise,
    make_rig,
    sample_poses,
)
from monitor.sim.textures import make_texture
from registry.core.camera import CameraModel
from registry.core.poses import PoseFormat, Units
from registry.core.targets import TargetSpec
from registry.errors import InvalidInput
from registry.io.intrinsics_file import load_intrinsics_file
from registry.io.poses import format_pose_text

__all__ = [
    "DatasetResult",
    "HandEyeOptions",
    "camera_from_options",
    "dataset_settings",
    "generate_hand_eye_dataset",
    "generate_intrinsics_dataset",
]

log = logging.getLogger(__name__)

GROUND_TRUTH = "ground_truth.json"
INTRINSICS_FILE = "intrinsics.json"
POSES_FILE = "poses.csv"


@dataclass(frozen=True)
class DatasetResult:
    """What was written."""

    out: Path
    n_views: int
    seconds: float


@dataclass(frozen=True)
class HandEyeOptions:
    """Hand-eye dataset options (robot noise in mm / deg at the edge, SI inside)."""

    setup: Setup
    n_poses: int
    pose_format: PoseFormat
    units: Units
    robot_noise_mm: float = 0.0
    robot_noise_deg: float = 0.0
    outliers: int = 0
    degenerate: Degenerate | None = None


def dataset_settings() -> RenderSettings:
    """Image formation of generated datasets: slight optical blur, read and shot noise, some
    vignetting and an illumination gradient (looks like a real capture)."""
    return RenderSettings(
        blur_sigma_px=0.6,
        read_noise_dn=1.2,
        shot_gain_e_per_dn=10.0,
        gradient=0.12,
        vignetting=0.18,
    )


def _camera_json(info: CameraInfo) -> dict[str, Any]:
    cam = info.intrinsics
    d = cam.to_dict()
    model = "fisheye" if cam.is_fisheye else f"radtan{len(cam.dist)}"
    return {
        "serial": info.serial,
        "lens": info.lens,
        "model": info.model,
        "mount": info.mount.value,
        "K": d["K"],
        "distortion_model": model,
        "distortion": d["dist"],
        "image_size": d["image_size"],
    }


def _settings_json(s: RenderSettings) -> dict[str, Any]:
    return {
        "blur_sigma_px": s.blur_sigma_px,
        "read_noise_dn": s.read_noise_dn,
        "shot_gain_e_per_dn": s.shot_gain_e_per_dn,
        "gradient": s.gradient,
        "vignetting": s.vignetting,
    }


class _Staging:
    """Write into ``<out>.tmp-*`` beside ``out``; rename on success, delete on failure."""

    def __init__(self, out: Path) -> None:
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise InvalidInput(f"output directory {out} exists and is not empty")
        self.out = out
        out.parent.mkdir(parents=True, exist_ok=True)
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))

    def __enter__(self) -> Path:
        return self.tmp

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        if self.out.exists():
            self.out.rmdir()
        self.tmp.rename(self.out)


def _render_views(
    tmp: Path,
    camera: CameraModel,
    spec: TargetSpec,
    views: list[Any],
    rng: np.random.Generator,
    settings: RenderSettings,
) -> list[str]:
    rays = RayMap.for_camera(camera)
    bg = make_background(camera.image_size, rng)
    tex = make_texture(spec)
    names = []
    for i, T_cam_target in enumerate(views):
        img = render_scene(
            camera,
            [Placement(tex, T_cam_target)],
            settings=settings,
            rng=rng,
            background=bg,
            rays=rays,
        )
        name = f"view_{i:03d}.png"
        if not cv2.imwrite(str(tmp / name), img):
            raise OSError(f"cannot write {tmp / name}")
        names.append(name)
    return names


def generate_intrinsics_dataset(
    out: Path,
    info: CameraInfo,
    spec: TargetSpec,
    n_views: int,
    seed: int,
    settings: RenderSettings | None = None,
) -> DatasetResult:
    """Views of ``spec`` spread over the whole image for an intrinsics calibration."""
    if n_views < 3:
        raise InvalidInput(f"an intrinsics dataset needs at least 3 views, got {n_views}")
    t0 = time.perf_counter()
    s = settings or dataset_settings()
    rng = np.random.default_rng(seed)
    rig = make_rig(Setup.EYE_IN_HAND, rng)
    poses = sample_poses(rig, info.intrinsics, spec, n_views, rng, spread=0.6)
    views = [rig.T_cam_target(p) for p in poses]
    with _Staging(out) as tmp:
        names = _render_views(tmp, info.intrinsics, spec, views, rng, s)
        truth = {
            "calwatch_sim_dataset": 1,
            "kind": "intrinsics",
            "seed": seed,
            "camera": _camera_json(info),
            "target": spec.to_string(),
            "image_noise": _settings_json(s),
            "views": [
                {"image": n, "T_cam_target": v.to_dict()} for n, v in zip(names, views, strict=True)
            ],
        }
        (tmp / GROUND_TRUTH).write_text(json.dumps(truth, indent=1) + "\n")
    return DatasetResult(out, n_views, time.perf_counter() - t0)


def generate_hand_eye_dataset(
    out: Path,
    info: CameraInfo,
    spec: TargetSpec,
    opts: HandEyeOptions,
    seed: int,
    settings: RenderSettings | None = None,
    rig: Rig | None = None,
) -> DatasetResult:
    """Robot poses (as the controller reports them, in ``opts.pose_format``) and the views.

    ``rig``: the cell's true X and fixed target (e.g. a :class:`VirtualCell`'s, so the dataset
    calibrates that cell); by default a random rig drawn from ``seed``."""
    if opts.n_poses < 3:
        raise InvalidInput(f"a hand-eye dataset needs at least 3 poses, got {opts.n_poses}")
    if opts.robot_noise_mm < 0 or opts.robot_noise_deg < 0:
        raise InvalidInput("robot noise must be >= 0 (mm, deg)")
    if not 0 <= opts.outliers < opts.n_poses:
        raise InvalidInput(f"outliers must be in 0..{opts.n_poses - 1}, got {opts.outliers}")
    t0 = time.perf_counter()
    s = settings or dataset_settings()
    rng = np.random.default_rng(seed)
    drawn = make_rig(opts.setup, rng)
    if rig is None:
        rig = drawn
    elif rig.setup is not opts.setup:
        raise InvalidInput(f"the rig is {rig.setup.value}, the dataset {opts.setup.value}")
    poses = sample_poses(rig, info.intrinsics, spec, opts.n_poses, rng, degenerate=opts.degenerate)
    samples: list[RobotSample] = add_pose_noise(
        poses,
        rng,
        noise_m=opts.robot_noise_mm * 1e-3,
        noise_rad=np.radians(opts.robot_noise_deg),
        outliers=opts.outliers,
    )
    views = [rig.T_cam_target(p) for p in poses]
    pose_text = format_pose_text(
        [smp.reported.matrix for smp in samples], opts.pose_format, opts.units
    )
    fixed = "T_base_target" if opts.setup is Setup.EYE_IN_HAND else "T_flange_target"
    with _Staging(out) as tmp:
        names = _render_views(tmp, info.intrinsics, spec, views, rng, s)
        (tmp / POSES_FILE).write_text(pose_text)
        (tmp / INTRINSICS_FILE).write_text(json.dumps(info.intrinsics.to_dict(), indent=1) + "\n")
        truth = {
            "calwatch_sim_dataset": 1,
            "kind": "hand-eye",
            "seed": seed,
            "setup": opts.setup.value,
            "camera": _camera_json(
                CameraInfo(info.serial, info.lens, info.model, opts.setup, info.intrinsics)
            ),
            "target": spec.to_string(),
            "X": rig.X.to_dict(),
            fixed: rig.T_fixed.to_dict(),
            "poses_file": POSES_FILE,
            "pose_format": opts.pose_format.name,
            "units": opts.units.value,
            "degenerate": opts.degenerate.value if opts.degenerate else None,
            "robot_noise": {"mm": opts.robot_noise_mm, "deg": opts.robot_noise_deg},
            "outliers": [i for i, smp in enumerate(samples) if smp.stale],
            "image_noise": _settings_json(s),
            "views": [
                {
                    "image": n,
                    "T_cam_target": v.to_dict(),
                    "T_base_flange_true": smp.true.to_dict(),
                    "T_base_flange_reported": smp.reported.to_dict(),
                    "stale": smp.stale,
                }
                for n, v, smp in zip(names, views, samples, strict=True)
            ],
        }
        (tmp / GROUND_TRUTH).write_text(json.dumps(truth, indent=1) + "\n")
    return DatasetResult(out, opts.n_poses, time.perf_counter() - t0)


def camera_from_options(preset: str | None, camera_file: Path | None, mount: Setup) -> CameraInfo:
    """The camera for a dataset: a preset (default ``webcam-640``) or a file."""
    if preset and camera_file:
        raise InvalidInput("give either --camera-preset or --camera, not both")
    if camera_file is not None:
        cam = load_intrinsics_file(camera_file)
        return CameraInfo(f"SIM-{camera_file.stem}", "from-file", "file", mount, cam)
    return camera_preset(preset or "webcam-640", mount=mount)
