"""Board-scale bias of the corner refinements, measured on exact renders of both renderers.

    python -m tests.benchmarks.bench_board_scale [--views 24] [--cameras pinhole,strong]

For each camera, square size in the image (px) and optical blur (PSF sigma, px): ``--views``
random views of the 9x6 ChArUco board (25/18 mm, DICT_4X4_50, legacy), rendered noise-free by
``tests.render2`` (and by ``monitor.sim.render``, same poses: the two must agree), detected with
each corner refinement. Per view, the corner errors against the projected true corners are
fitted as ``e = s * (uv - centre) + t`` (a scale about the board's centre in the image and a
shift); the table prints the mean scale ``s`` over views (1e-4) with its standard error, the
mean RMS corner error, and the scale measured in undistorted normalised coordinates (the
distortion's share: the same fit after mapping both point sets through the exact inverse).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from numpy.typing import NDArray

from monitor.sim.render import Placement, RayMap, RenderSettings, render_scene
from monitor.sim.textures import make_texture
from registry.core.camera import CameraModel
from registry.core.detect import CornerRefinement, detect_target
from registry.core.frames import FramedTransform
from registry.core.targets import CharucoSpec, parse_target_spec
from tests.render2.board import Board
from tests.render2.dataset import sample_rays
from tests.render2.lens import camera_named
from tests.render2.raster import render_radiance
from tests.render2.sensor import Sensor, expose
from tests.render2.views import random_view

Arr = NDArray[np.float64]
SPEC = "charuco:9x6:0.025:0.018:DICT_4X4_50:legacy"
BLURS = (0.0, 0.6, 1.2)
SQUARES_PX = (18.0, 30.0)


def fit_scale(truth: Arr, err: Arr) -> float:
    """Least-squares ``s`` of ``err = s * (truth - mean(truth)) + t`` (truth, err (N, 2))."""
    c = truth - truth.mean(axis=0)
    e = err - err.mean(axis=0)
    return float((c * e).sum() / (c * c).sum())


def view_scale(
    cam: CameraModel, spec: CharucoSpec, img: NDArray[np.uint8], T: Arr, ref: CornerRefinement
) -> tuple[float, float, float, int] | None:
    """(scale in px, scale in undistorted coordinates, RMS px, n) of one detection."""
    det = detect_target(img, spec, refinement=ref)
    if det.n < 12:
        return None
    P = det.object_points @ T[:3, :3].T + T[:3, 3]
    truth = cam.project(P)
    e = det.image_points - truth
    xy_t = P[:, :2] / P[:, 2:]
    xy_d = cam.undistort_points(det.image_points)
    s_und = fit_scale(xy_t, xy_d - xy_t)
    return fit_scale(truth, e), s_und, float(np.sqrt((e**2).sum(axis=1).mean())), det.n


def run(
    camera: str,
    n_views: int,
    seed: int,
    text: str = SPEC,
    squares_px: tuple[float, ...] = SQUARES_PX,
    blurs: tuple[float, ...] = BLURS,
) -> None:
    cam = camera_named(camera)
    spec = parse_target_spec(text)
    assert isinstance(spec, CharucoSpec)
    board = Board(spec)
    rays = sample_rays(camera, 5)
    mrays = RayMap.for_camera(cam)
    tex = make_texture(spec)
    black, white = 6 + 240 * board.black, 6 + 240 * board.white
    print(f"\ncamera {camera}, {text}: {n_views} views per row, scale s in 1e-4 (mean +- s.e.)")
    head = f"  {'renderer':<8} {'sq px':>5} {'blur':>4} {'refinement':<9}"
    print(head + f" {'s px':>14} {'s undist':>14} {'rms px':>7} {'n':>4}")
    rng = np.random.default_rng(seed)
    for sq in squares_px:
        views = [random_view(cam, board, rng, sq) for _ in range(n_views)]
        rad = [render_radiance(rays, board, T) for T in views]
        for blur in blurs:
            for renderer in ("render2", "sim"):
                imgs = []
                for T, r in zip(views, rad, strict=True):
                    if renderer == "render2":
                        imgs.append(expose(r, Sensor(sigma_px=blur), None))
                    else:
                        s = RenderSettings(black_dn=black, white_dn=white, blur_sigma_px=blur)
                        place = Placement(tex, FramedTransform("cam", "target", T))
                        imgs.append(render_scene(cam, [place], settings=s, rays=mrays))
                for ref in CornerRefinement:
                    got = [
                        view_scale(cam, spec, im, T, ref) for im, T in zip(imgs, views, strict=True)
                    ]
                    ok = np.array([g for g in got if g is not None])
                    if len(ok) < 3:
                        print(f"  {renderer:<8} {sq:5.0f} {blur:4.1f} {ref.value:<9} (lost)")
                        continue
                    s, su, rms, n = ok.T
                    se = s.std(ddof=1) / np.sqrt(len(s)) * 1e4
                    seu = su.std(ddof=1) / np.sqrt(len(su)) * 1e4
                    print(
                        f"  {renderer:<8} {sq:5.0f} {blur:4.1f} {ref.value:<9} "
                        f"{s.mean() * 1e4:+6.2f} +-{se:5.2f} {su.mean() * 1e4:+6.2f} +-{seu:5.2f} "
                        f"{rms.mean():7.3f} {n.mean():4.0f}",
                        flush=True,
                    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--views", type=int, default=24)
    parser.add_argument("--cameras", default="pinhole,strong")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--spec", default=SPEC)
    parser.add_argument("--squares", default=",".join(map(str, SQUARES_PX)))
    parser.add_argument("--blurs", default=",".join(map(str, BLURS)))
    args = parser.parse_args()
    t0 = time.perf_counter()
    sq = tuple(float(x) for x in args.squares.split(","))
    bl = tuple(float(x) for x in args.blurs.split(","))
    for name in args.cameras.split(","):
        run(name, args.views, args.seed, args.spec, sq, bl)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
