"""A rendered eye-in-hand hand-eye set of the second renderer, cached on disk.

``hand_eye_set(seed)`` draws a cell (:mod:`tests.render2.rig`), renders its views with the
default image formation (:data:`HAND_EYE_SENSOR`, :data:`HAND_EYE_LIGHTING`) and returns the
images with the truth. Sets are cached as ``.npz`` under ``$CALWATCH_BENCH_CACHE`` (default
``~/.cache/calwatch-bench``), keyed by a hash of everything that shapes the images (renderer
version, seed, camera, board, views, sensor, lighting); a rerun loads instead of rendering.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.targets import CharucoSpec, parse_target_spec
from tests.render2.board import Board
from tests.render2.lens import camera_named
from tests.render2.raster import Lighting, SampleRays, render_radiance
from tests.render2.rig import make_cell
from tests.render2.sensor import Sensor, expose

__all__ = [
    "BOARD",
    "HAND_EYE_LIGHTING",
    "HAND_EYE_SENSOR",
    "HandEyeSet",
    "cache_dir",
    "hand_eye_set",
    "sample_rays",
]

Arr = NDArray[np.float64]
VERSION = 1
"""Bump when the renderer's output changes: old cache entries are then ignored."""
BOARD = "charuco:9x6:0.025:0.018:DICT_4X4_50:legacy"
"""The second renderer's board: 9x6 squares (even rows: OpenCV's legacy layout), 25/18 mm."""
HAND_EYE_SENSOR = Sensor(
    sigma_px=0.6,
    defocus_px=0.5,
    full_well_e=9000.0,
    read_noise_e=8.0,
    dn_per_e=240.0 / 9000.0,
)
"""Slight defocus and blur, shot noise of a 9000 e- well, 8 e- read noise, 8-bit."""
HAND_EYE_LIGHTING = Lighting(gradient=0.25, gradient_angle_rad=0.7, vignette_power=2.0)


@dataclass(frozen=True, eq=False)
class HandEyeSet:
    """``images`` (N, H, W) uint8 and the truth: ``X`` T_flange_cam, ``T_base_board``,
    ``T_cam_board`` and ``T_base_flange`` (N, 4, 4) m; ``camera`` the true intrinsics."""

    camera: CameraModel
    spec: CharucoSpec
    images: NDArray[np.uint8]
    X: Arr
    T_base_board: Arr
    T_cam_board: Arr
    T_base_flange: Arr


def cache_dir() -> Path:
    """Where rendered sets are kept (created on first use)."""
    root = os.environ.get("CALWATCH_BENCH_CACHE") or str(Path.home() / ".cache" / "calwatch-bench")
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def _key(seed: int, camera: str, n_views: int, sensor: Sensor, lighting: Lighting, S: int) -> str:
    cam = camera_named(camera).to_dict()
    blob = json.dumps(
        [VERSION, seed, cam, BOARD, n_views, asdict(sensor), asdict(lighting), S], sort_keys=True
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


_RAYS: dict[tuple[str, int], SampleRays] = {}


def sample_rays(camera: str, S: int) -> SampleRays:
    """The :class:`SampleRays` of a named camera, from memory, the disk cache, or solved."""
    if (camera, S) in _RAYS:
        return _RAYS[(camera, S)]
    cam = camera_named(camera)
    blob = json.dumps([VERSION, cam.to_dict(), S], sort_keys=True)
    path = cache_dir() / f"render2-rays-{hashlib.sha256(blob.encode()).hexdigest()[:16]}.npz"
    if path.exists():
        with np.load(path) as z:
            rays = SampleRays(cam, S, z["x"], z["y"], z["cx"], z["cy"])
    else:
        rays = SampleRays.for_camera(cam, S)
        _atomic_savez(path, x=rays.x, y=rays.y, cx=rays.cx, cy=rays.cy)
    _RAYS[(camera, S)] = rays
    return rays


def _atomic_savez(path: Path, **arrays: NDArray[np.generic]) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    with os.fdopen(fd, "wb") as f:
        np.savez(f, **arrays)  # type: ignore[arg-type]
    os.replace(tmp, path)


def hand_eye_set(
    seed: int,
    camera: str = "strong",
    n_views: int = 18,
    *,
    sensor: Sensor = HAND_EYE_SENSOR,
    lighting: Lighting = HAND_EYE_LIGHTING,
    S: int = 4,
    use_cache: bool = True,
) -> HandEyeSet:
    """The rendered set of ``seed`` (from the cache when present)."""
    cam = camera_named(camera)
    spec = parse_target_spec(BOARD)
    assert isinstance(spec, CharucoSpec)
    path = cache_dir() / f"render2-{_key(seed, camera, n_views, sensor, lighting, S)}.npz"
    if use_cache and path.exists():
        with np.load(path) as z:
            return HandEyeSet(cam, spec, z["images"], z["X"], z["Tbb"], z["Tcb"], z["Tbf"])
    board = Board(spec)
    rng = np.random.default_rng(30_000 + seed)
    cell = make_cell(cam, board, rng, n_views)
    rays = sample_rays(camera, S)
    images = np.array(
        [expose(render_radiance(rays, board, T, lighting), sensor, rng) for T in cell.T_cam_board]
    )
    if use_cache:
        _atomic_savez(
            path,
            images=images,
            X=cell.X,
            Tbb=cell.T_base_board,
            Tcb=cell.T_cam_board,
            Tbf=cell.T_base_flange,
        )
    return HandEyeSet(
        cam, spec, images, cell.X, cell.T_base_board, cell.T_cam_board, cell.T_base_flange
    )
