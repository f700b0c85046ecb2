"""Board-scale bias of the corner refinements, measured on exact renders.

    python -m tests.benchmarks.bench_board_scale [--views 16] [--cameras pinhole,strong]
        [--spec charuco:9x6:0.025:0.018:DICT_4X4_50:legacy] [--squares 20,32]
        [--blurs 0,0.7,1.2] [--renderers render2,sim]

For each camera, square size in the image (px) and optical blur (PSF sigma, px): ``--views``
random views of the board, rendered noise-free by ``tests.render2`` (and with ``sim`` by
``monitor.sim.render`` too, same poses), detected with each corner refinement, refined in the
distorted image (as before) and in locally undistorted patches (``detect_target(...,
camera=...)``). Per view the corner errors against the projected true corners are fitted as
``e = s * (uv - centre) + t`` (a scale about the board's centre in the image, and a shift);
the table prints the mean ``s`` over the views (1e-4) with its standard error, the RMS corner
error and the corners found (refined in the image).

The rows of one camera and square size share their views, so their scales are not independent:
a value repeated across blur levels is that view sample's, not a property of the refinement
until it outlives other seeds and more views. The ~-0.3e-4 of the ChArUco rows with ``opencv``
at 32 px squares (pinhole, 16 views, seed 7: -0.34, -0.27, -0.35 at blur 0 / 0.7 / 1.2, s.e.
0.12-0.18) is such a sample: at blur 0.7 with 48-64 views it is -0.09 +- 0.09 (seed 7),
+0.06 +- 0.09 (seed 11) and -0.17 +- 0.07 (seed 23): |s| below ~0.1e-4 (5 um along the
optical axis at 0.5 m). A fixed image-aligned ``cornerSubPix`` window that reaches the
markers is biased (+0.75 to +1.4e-4 at 11 px, -0.5 to -0.9e-4 at 8 px, on the same views);
OpenCV's ChArUco window (the distance to the nearest marker corner less 2 px) stays clear.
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
from registry.core.targets import CharucoSpec, ChessboardSpec, TargetSpec, parse_target_spec
from tests.render2.board import Board
from tests.render2.dataset import sample_rays
from tests.render2.lens import camera_named
from tests.render2.raster import render_radiance
from tests.render2.sensor import Sensor, expose
from tests.render2.views import random_view

Arr = NDArray[np.float64]
SPEC = "charuco:9x6:0.025:0.018:DICT_4X4_50:legacy"
BLURS = (0.0, 0.7, 1.2)
SQUARES_PX = (20.0, 32.0)


def fit_scale(truth: Arr, err: Arr) -> float:
    """Least-squares ``s`` of ``err = s * (truth - mean(truth)) + t`` (truth, err (N, 2))."""
    c = truth - truth.mean(axis=0)
    e = err - err.mean(axis=0)
    return float((c * e).sum() / (c * c).sum())


def view_scale(
    cam: CameraModel,
    spec: TargetSpec,
    img: NDArray[np.uint8],
    T: Arr,
    ref: CornerRefinement,
    patches: bool,
) -> tuple[float, float, int] | None:
    """(scale about the board centre, RMS px, n) of one detection, or None below 12 corners."""
    det = detect_target(img, spec, refinement=ref, camera=cam if patches else None)
    if det.n < 12:
        return None
    truth = cam.project(det.object_points @ T[:3, :3].T + T[:3, 3])
    e = det.image_points - truth
    return fit_scale(truth, e), float(np.sqrt((e**2).sum(axis=1).mean())), det.n


def _images(
    renderer: str, cam: CameraModel, spec: TargetSpec, views: list[Arr], rad: list[Arr], blur: float
) -> list[NDArray[np.uint8]]:
    if renderer == "render2":
        return [expose(r, Sensor(sigma_px=blur), None) for r in rad]
    board = Board(spec)
    black, white = 6 + 240 * board.black, 6 + 240 * board.white
    s = RenderSettings(black_dn=black, white_dn=white, blur_sigma_px=blur)
    tex, mrays = make_texture(spec), RayMap.for_camera(cam)
    return [
        render_scene(
            cam, [Placement(tex, FramedTransform("cam", "target", T))], settings=s, rays=mrays
        )
        for T in views
    ]


def run(
    camera: str,
    n_views: int,
    seed: int,
    text: str,
    squares_px: tuple[float, ...],
    blurs: tuple[float, ...],
    renderers: tuple[str, ...],
) -> None:
    cam = camera_named(camera)
    spec = parse_target_spec(text)
    assert isinstance(spec, CharucoSpec | ChessboardSpec)
    board = Board(spec)
    rays = sample_rays(camera, 5)
    print(f"\ncamera {camera}, {text}: {n_views} views per row, scale s in 1e-4 (mean +- s.e.)")
    print(
        f"  {'renderer':<8} {'sq px':>5} {'blur':>4} {'refinement':<9} "
        f"{'s in image':>14} {'s in patches':>14} {'rms px':>7} {'n':>4}"
    )
    rng = np.random.default_rng(seed)
    for sq in squares_px:
        views = [random_view(cam, board, rng, sq) for _ in range(n_views)]
        rad = [render_radiance(rays, board, T) for T in views]
        for blur in blurs:
            for renderer in renderers:
                imgs = _images(renderer, cam, spec, views, rad, blur)
                for ref in CornerRefinement:
                    cols = []
                    for patches in (False, True):
                        got = [
                            view_scale(cam, spec, im, T, ref, patches)
                            for im, T in zip(imgs, views, strict=True)
                        ]
                        cols.append(np.array([g for g in got if g is not None]))
                    if min(len(c) for c in cols) < 3:
                        print(f"  {renderer:<8} {sq:5.0f} {blur:4.1f} {ref.value:<9} (lost)")
                        continue
                    cells = []
                    for c in cols:
                        s = c[:, 0]
                        se = s.std(ddof=1) / np.sqrt(len(s)) * 1e4
                        cells.append(f"{s.mean() * 1e4:+6.2f} +-{se:5.2f}")
                    print(
                        f"  {renderer:<8} {sq:5.0f} {blur:4.1f} {ref.value:<9} {cells[0]} "
                        f"{cells[1]} {cols[0][:, 1].mean():7.3f} {cols[0][:, 2].mean():4.0f}",
                        flush=True,
                    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--views", type=int, default=16)
    parser.add_argument("--cameras", default="pinhole,strong")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--spec", default=SPEC)
    parser.add_argument("--squares", default=",".join(map(str, SQUARES_PX)))
    parser.add_argument("--blurs", default=",".join(map(str, BLURS)))
    parser.add_argument("--renderers", default="render2", help="render2 and/or sim")
    args = parser.parse_args()
    t0 = time.perf_counter()
    sq = tuple(float(x) for x in args.squares.split(","))
    bl = tuple(float(x) for x in args.blurs.split(","))
    rend = tuple(args.renderers.split(","))
    for name in args.cameras.split(","):
        run(name, args.views, args.seed, args.spec, sq, bl, rend)
    print(f"\n{time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
