"""Pick-log benchmark: log() caller latency and sustained throughput for 5 MP frames.

    python -m tests.benchmarks.bench_picklog [--frames N]

Every figure is measured in this run and reported as a ratio against a baseline measured in the
same run on the same frames: PNG (and JPEG) encoding alone, one thread and the encoder pool's
threads. Targets (issue 6): log() median <= 2 ms and p99 <= 10 ms; logger throughput with PNG
>= 0.8x PNG encoding alone.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np
from prometheus_client import CollectorRegistry

from monitor.picklog import (
    EncoderKind,
    FrameFormat,
    Pick,
    PickCalibration,
    PickLogger,
    encode_frame,
)
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform

W, H = 2448, 2048  # 5 MP, a common machine-vision sensor (e.g. Sony IMX264)


def make_frames(n: int, seed: int = 0) -> list[np.ndarray]:
    """Grey frames with structure like a bin of parts: gradient, shapes, sensor noise."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:H, 0:W]
    base = ((x * 0.05 + y * 0.03) % 256).astype(np.uint8)
    frames = []
    for _ in range(n):
        img = base.copy()
        for _ in range(12):
            c = (int(rng.integers(0, W)), int(rng.integers(0, H)))
            cv2.circle(img, c, int(rng.integers(40, 300)), int(rng.integers(0, 255)), -1)
        img = cv2.add(img, rng.integers(0, 8, size=img.shape, dtype=np.uint8))
        frames.append(img)
    return frames


def calibration() -> PickCalibration:
    K = np.array([[2400.0, 0, W / 2], [0, 2400.0, H / 2], [0, 0, 1]])
    X = FramedTransform.from_R_t("base", "cam", np.diag([1.0, -1.0, -1.0]), [0.5, 0.0, 1.2])
    cam = CameraModel(K, np.zeros(5), (W, H))
    return PickCalibration("bench0", cam, X, {"intrinsics": 1, "hand-eye": 1})


def pick(i: int, frame: np.ndarray) -> Pick:
    T = FramedTransform.from_R_t("cam", "obj", np.eye(3), [0.01 * (i % 7), 0.0, 0.8])
    uv = np.array([[100.0 + i % 50, 200.0], [300.0, 400.0], [500.0, 600.0], [700.0, 800.0]])
    return Pick(
        f"b{i:06d}",
        time.time_ns(),
        "bench0",
        T,
        frame=frame,
        uv_px=uv,
        inliers=4,
        reprojection_rms_px=0.2,
    )


def encode_alone(frames: list[np.ndarray], fmt: FrameFormat, threads: int, n: int) -> float:
    """Frames per second of encoding alone."""
    t = time.perf_counter()
    if threads == 1:
        for i in range(n):
            encode_frame(frames[i % len(frames)], fmt)
    else:
        with ThreadPoolExecutor(threads) as ex:
            list(ex.map(lambda i: encode_frame(frames[i % len(frames)], fmt), range(n)))
    return n / (time.perf_counter() - t)


def logger_throughput(
    frames: list[np.ndarray], fmt: FrameFormat, kind: EncoderKind, n: int, d: Path
) -> tuple[float, float]:
    """(frames per second from the first log() to the last pick written, frames dropped).

    The file's finish (summary, final fsync of the whole file) is not part of the sustained
    rate; the periodic fsync (its own thread) and every write are."""
    reg = CollectorRegistry()
    written: list[float] = []
    lg = PickLogger(
        d,
        [calibration()],
        registry=reg,
        frame_format=fmt,
        encoder_kind=kind,
        max_queued_frames=n,
        max_frame_wait_s=None,
        index_sink=lambda _: written.append(time.perf_counter()),
    )
    t = time.perf_counter()
    for i in range(n):
        lg.log(pick(i, frames[i % len(frames)]))
    lg.close()
    assert len(written) == n
    fps = n / (written[-1] - t)
    dropped = sum(
        s.value
        for m in reg.collect()
        if m.name == "calwatch_pick_frames_dropped"
        for s in m.samples
        if s.name.endswith("_total")
    )
    return fps, dropped


def caller_latency(
    frames: list[np.ndarray],
    rate_hz: float,
    seconds: float,
    d: Path,
    fmt: FrameFormat = FrameFormat.PNG,
) -> tuple[np.ndarray, float, float]:
    """log() latencies (ms) at ``rate_hz`` with the default logger; (lat, logged, dropped)."""
    reg = CollectorRegistry()
    lat = []
    with PickLogger(d, [calibration()], registry=reg, frame_format=fmt) as lg:
        period = 1.0 / rate_hz
        t_next = time.perf_counter()
        i = 0
        t_end = t_next + seconds
        while time.perf_counter() < t_end:
            p = pick(i, frames[i % len(frames)])
            t = time.perf_counter()
            lg.log(p)
            lat.append((time.perf_counter() - t) * 1e3)
            i += 1
            t_next += period
            time.sleep(max(0.0, t_next - time.perf_counter()))
    logged = reg.get_sample_value("calwatch_picks_logged_total", {"camera": "bench0"}) or 0.0
    dropped = sum(
        reg.get_sample_value(
            "calwatch_pick_frames_dropped_total", {"camera": "bench0", "reason": r}
        )
        or 0.0
        for r in ("overload", "late")
    )
    return np.array(lat), logged, dropped


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=16, help="frames per throughput measurement")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved baseline/logger rounds")
    ap.add_argument("--seconds", type=float, default=10.0, help="duration of the latency run")
    args = ap.parse_args()
    n = args.frames
    frames = make_frames(6)
    print(
        f"frames: {W}x{H} grey uint8 ({W * H / 1e6:.1f} MP), {n} per measurement, "
        f"cv2 {cv2.__version__}, {cv2.getNumberOfCPUs()} CPUs; the machine is shared, so "
        "each round measures its baseline right before the logger"
    )
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        ratios: dict[str, list[float]] = {"png": [], "jpeg": []}
        for r in range(args.rounds):
            png1 = encode_alone(frames, FrameFormat.PNG, 1, n)
            png2 = encode_alone(frames, FrameFormat.PNG, 2, n)
            fps, dropped = logger_throughput(
                frames, FrameFormat.PNG, EncoderKind.THREAD, n, root / f"png{r}"
            )
            ratios["png"].append(fps / png2)
            print(
                f"round {r}: PNG alone 1 thread {png1:.2f} fps, 2 threads {png2:.2f} fps; "
                f"logger {fps:.2f} fps = {fps / png2:.2f}x alone (2 threads), "
                f"{fps / png1:.2f}x 1 thread, {dropped:.0f} dropped"
            )
            jpg2 = encode_alone(frames, FrameFormat.JPEG, 2, n)
            fps, dropped = logger_throughput(
                frames, FrameFormat.JPEG, EncoderKind.THREAD, n, root / f"jpg{r}"
            )
            ratios["jpeg"].append(fps / jpg2)
            print(
                f"round {r}: JPEG q95 alone 2 threads {jpg2:.1f} fps; logger {fps:.1f} fps = "
                f"{fps / jpg2:.2f}x alone, {dropped:.0f} dropped"
            )
        for fmt, rs in ratios.items():
            print(
                f"throughput {fmt}: logger / encoding alone (2 threads), median of "
                f"{len(rs)} rounds = {np.median(rs):.2f}x (target >= 0.8 for png)"
            )
        png2 = encode_alone(frames, FrameFormat.PNG, 2, n)
        fps, _ = logger_throughput(frames, FrameFormat.PNG, EncoderKind.PROCESS, n, root / "pp")
        print(f"process-pool encoder, PNG: {fps:.2f} fps = {fps / png2:.2f}x alone (2 threads)")
        rate = 0.8 * png2
        lat, logged, dropped = caller_latency(frames, rate, args.seconds, root / "lat")
        print(
            f"log() latency at {rate:.1f} picks/s (0.8x PNG capacity), {len(lat)} calls: "
            f"median {np.median(lat):.3f} ms (target <= 2), p99 {np.percentile(lat, 99):.3f} ms "
            f"(target <= 10), max {lat.max():.2f} ms; {logged:.0f} logged, {dropped:.0f} frames "
            "dropped"
        )
        jpg2 = encode_alone(frames, FrameFormat.JPEG, 2, n)
        rate = 0.8 * jpg2
        lat, logged, dropped = caller_latency(
            frames, rate, args.seconds, root / "latj", FrameFormat.JPEG
        )
        print(
            f"log() latency, JPEG, at {rate:.1f} picks/s (0.8x JPEG capacity), {len(lat)} "
            f"calls: median {np.median(lat):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms, "
            f"max {lat.max():.2f} ms; {logged:.0f} logged, {dropped:.0f} frames dropped"
        )
        lat, logged, dropped = caller_latency(frames, 4 * png2, args.seconds / 2, root / "over")
        print(
            f"log() latency at {4 * png2:.1f} picks/s (4x overload), {len(lat)} calls: "
            f"median {np.median(lat):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms; "
            f"{logged:.0f} logged, {dropped:.0f} frames dropped (metadata kept)"
        )


if __name__ == "__main__":
    main()
