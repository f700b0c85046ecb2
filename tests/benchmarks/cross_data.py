"""The two renderers' eye-in-hand data sets for the cross benchmark, behind one interface.

``virtual_cell_set(seed)``: the virtual cell (``monitor.sim``) as ``bench_handeye_rendered``
makes it: the webcam-640 preset (k1 = -0.31), ChArUco 7x5 30/22 mm DICT_5X5_100, 20 views, the
sim's rig and robot noise model. ``render2_set(seed)``: :mod:`tests.render2` (strong radtan
k1 = -0.35 by default, ChArUco 9x6 25/18 mm DICT_4X4_50 legacy, 18 views, robot poses reported
as KUKA rows and read back through calwatch's ``kuka`` preset). Both are cached under
:func:`tests.render2.dataset.cache_dir`; detections are not cached (they change with the
detector).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from monitor.sim.dataset import dataset_settings
from monitor.sim.presets import camera_preset
from monitor.sim.render import Placement, RayMap, make_background, render_scene
from monitor.sim.robot import add_pose_noise, make_rig, sample_poses
from monitor.sim.textures import make_texture
from registry.core.camera import CameraModel
from registry.core.detect import detect_target
from registry.core.handeye import Setup, ViewObservation, observation_from_corners
from registry.core.poses import PoseFormat, poses_from_rows
from registry.core.targets import TargetSpec, parse_target_spec
from tests.render2.dataset import cache_dir, hand_eye_set
from tests.render2.rig import kuka_rows, noisy_poses

__all__ = ["RENDERERS", "CrossSet", "render2_set", "virtual_cell_set"]

Arr = NDArray[np.float64]
SIM_TARGET = "charuco:7x5:0.03:0.022:DICT_5X5_100"
SIM_VIEWS = 20
_SIM_SOURCES = ("render.py", "robot.py", "textures.py", "dataset.py", "presets.py")


@dataclass(frozen=True, eq=False)
class CrossSet:
    """Images, the true ``X`` and poses, and how the robot reports its poses at a noise level."""

    name: str
    camera: CameraModel
    spec: TargetSpec
    images: NDArray[np.uint8]
    X: Arr
    T_base_flange: Arr
    report: Callable[[np.random.Generator, float, float], Arr]

    def observations(self, undistorted: bool = True) -> list[ViewObservation | None]:
        """Detect (the library's default refinement; in undistorted patches unless
        ``undistorted`` is False) and PnP every view with the true intrinsics."""
        out = []
        for img in self.images:
            det = detect_target(img, self.spec, camera=self.camera if undistorted else None)
            out.append(observation_from_corners(det.image_points, det.object_points, self.camera))
        return out


def _sim_key(seed: int) -> str:
    root = Path(__file__).resolve().parents[2] / "monitor" / "sim"
    src = b"".join((root / name).read_bytes() for name in _SIM_SOURCES)
    blob = json.dumps([seed, SIM_TARGET, SIM_VIEWS]).encode() + src
    return hashlib.sha256(blob).hexdigest()[:16]


def virtual_cell_set(seed: int) -> CrossSet:
    """The virtual cell's set of ``seed`` (cached; re-rendered when monitor.sim changes)."""
    cam = camera_preset("webcam-640", mount=Setup.EYE_IN_HAND).intrinsics
    spec = parse_target_spec(SIM_TARGET)
    path = cache_dir() / f"sim-{_sim_key(seed)}.npz"
    rng = np.random.default_rng(2000 + seed)
    rig = make_rig(Setup.EYE_IN_HAND, rng)
    poses = sample_poses(rig, cam, spec, SIM_VIEWS, rng)
    if path.exists():
        with np.load(path) as z:
            images = z["images"]
    else:
        rays, bg, tex = (
            RayMap.for_camera(cam),
            make_background(cam.image_size, rng),
            make_texture(spec),
        )
        images = np.array(
            [
                render_scene(
                    cam,
                    [Placement(tex, rig.T_cam_target(p))],
                    settings=dataset_settings(),
                    rng=rng,
                    background=bg,
                    rays=rays,
                )
                for p in poses
            ]
        )
        tmp = path.with_suffix(".tmp.npz")
        np.savez_compressed(tmp, images=images)
        tmp.replace(path)

    def report(r: np.random.Generator, sigma_mm: float, sigma_deg: float) -> Arr:
        got = add_pose_noise(poses, r, noise_m=sigma_mm * 1e-3, noise_rad=np.radians(sigma_deg))
        return np.array([s.reported.matrix for s in got])

    return CrossSet(
        "virtual cell", cam, spec, images, rig.X.matrix, np.array([p.matrix for p in poses]), report
    )


def render2_set(seed: int, camera: str = "strong", n_views: int = 18) -> CrossSet:
    """The second renderer's set of ``seed``; poses are reported as KUKA rows (mm, deg)."""
    hs = hand_eye_set(seed, camera, n_views)
    kuka = PoseFormat.from_name("kuka")

    def report(r: np.random.Generator, sigma_mm: float, sigma_deg: float) -> Arr:
        rows = kuka_rows(noisy_poses(hs.T_base_flange, r, sigma_mm, sigma_deg))
        return np.array(poses_from_rows(rows, kuka))

    return CrossSet(
        f"render2 ({camera})", hs.camera, hs.spec, hs.images, hs.X, hs.T_base_flange, report
    )


RENDERERS: dict[str, Callable[[int], CrossSet]] = {
    "sim": virtual_cell_set,
    "render2": render2_set,
}
