"""Review benchmark: ``review show`` by pick id in a 100,000-pick archive, and ``review list`` for
a one-minute window at 10,000 vs 100,000 picks.

    python -m tests.benchmarks.bench_review [--picks 100000] [--small 10000] [--pg URL]

The archives are written by a real ``PickLogger`` (small 64x48 frames, 10 ms apart, files
rotated every 8 MiB) feeding a real ``PickIndex`` in a fresh SQLite file (or, with ``--pg URL``, a
fresh schema in that PostgreSQL database, dropped afterwards). Baseline, measured in the same
run: a ``SELECT 1`` round trip on the same engine. Targets (issue 6): show <= 50 ms; list (1 min)
at 100k within 1.5x of list (1 min) at 10k.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
from prometheus_client import CollectorRegistry
from sqlalchemy import create_engine, text

from monitor.picklog import Pick, PickLogger, PickOutcome, Rotation
from monitor.picklog.index import PickIndex
from monitor.review import last_check_before, list_picks, load_pick, lookup_pick
from registry.core.frames import FramedTransform
from registry.db import migrate
from registry.db.engine import make_engine
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.monitor.picklog import synth

T0 = synth.T0_NS
STEP_NS = 10_000_000  # 10 ms between picks: 6,000 picks in a minute


def build(url: str, directory: Path, n: int) -> float:
    """Log ``n`` picks with the index on; return seconds taken."""
    rng = np.random.default_rng(1)
    frame = rng.integers(0, 255, size=(48, 64), dtype=np.uint8)
    T = FramedTransform.from_R_t("cam", "obj", np.eye(3), [0.0, 0.0, 0.6])
    P = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0], [0.05, 0.05, 0]], float)
    uv = np.array([[10, 10], [50, 10], [10, 40], [50, 40]], float)
    t = time.perf_counter()
    sink = PickIndex(url, registry=CollectorRegistry(), batch_size=2000)
    with PickLogger(
        directory,
        [synth.calibration()],
        registry=CollectorRegistry(),
        max_frame_wait_s=None,
        max_queued_frames=256,
        max_queued_picks=1 << 20,
        rotation=Rotation(max_bytes=8 << 20),
        index_sink=sink,
    ) as lg:
        for i in range(n):
            lg.log(
                Pick(
                    pick_id=f"p{i:07d}",
                    time_ns=T0 + i * STEP_NS,
                    camera_serial="cam0",
                    T_cam_obj=T,
                    frame=frame,
                    uv_px=uv,
                    P_obj=P,
                    inliers=4,
                    reprojection_rms_px=0.2,
                    outcome=PickOutcome.SUCCESS if i % 7 else PickOutcome.MISS,
                )
            )
            if lg.queue_depth > 20_000:
                time.sleep(0.05)
    sink.close()
    return time.perf_counter() - t


def timed(fn: Callable[[], object], repeat: int) -> list[float]:
    fn()  # warm caches (page cache, connection pool)
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def ms(xs: list[float]) -> str:
    return f"median {statistics.median(xs) * 1e3:.2f} ms, max {max(xs) * 1e3:.2f} ms"


def fresh_url(pg: str | None, directory: Path, name: str, schemas: list[str]) -> str:
    """A new SQLite file, or a new schema in the PostgreSQL database ``pg``."""
    if pg is None:
        return f"sqlite:///{directory}/{name}.db"
    schema = f"calwatch_bench_{uuid.uuid4().hex[:8]}_{name}"
    admin = create_engine(pg)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    admin.dispose()
    schemas.append(schema)
    return f"{pg}{'&' if '?' in pg else '?'}options=-csearch_path%3D{schema}"


def drop_schemas(pg: str | None, schemas: list[str]) -> None:
    if pg is None or not schemas:
        return
    admin = create_engine(pg)
    with admin.begin() as conn:
        for schema in schemas:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
    admin.dispose()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--picks", type=int, default=100_000)
    ap.add_argument("--small", type=int, default=10_000)
    ap.add_argument(
        "--pg", default=None, help="a PostgreSQL URL: archives in new schemas (default: SQLite)"
    )
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args()
    rng = np.random.default_rng(5)
    schemas: list[str] = []
    try:
        run(args, rng, schemas)
    finally:
        drop_schemas(args.pg, schemas)


def run(args: argparse.Namespace, rng: np.random.Generator, schemas: list[str]) -> None:
    with tempfile.TemporaryDirectory(dir="/tmp") as tmp:
        root = Path(tmp)
        urls = {}
        for n in (args.small, args.picks):
            url = fresh_url(args.pg, root, f"idx{n}", schemas)
            engine = make_engine(url)
            migrate.upgrade(engine)
            engine.dispose()
            (root / str(n)).mkdir()
            secs = build(url, root / str(n), n)
            files = len(list((root / str(n)).glob("*.mcap")))
            print(f"archive {n} picks: {files} files, written+indexed in {secs:.1f} s")
            urls[n] = url
        big = urls[args.picks]
        engine = make_engine(big)

        def select1() -> None:
            with engine.connect() as conn:
                conn.execute(text("SELECT 1")).scalar_one()

        base = timed(select1, args.repeat)
        print(f"baseline SELECT 1 round trip: {ms(base)}")
        ids = [f"p{int(i):07d}" for i in rng.integers(0, args.picks, args.repeat)]
        reg = Registry(engine)

        def show_fn(ids: list[str] = ids) -> None:
            pid = ids.pop()
            ids.insert(0, pid)
            e = lookup_pick(engine, pid)
            stored = load_pick(e)
            assert stored.record.pick_id == pid and stored.complete
            reg.streams(camera=e.camera)
            last_check_before(engine, e.camera, e.time_ns)

        show = timed(show_fn, args.repeat)
        m_show = statistics.median(show)
        print(
            f"review show (API: index + seek + registry + check) in {args.picks} picks: "
            f"{ms(show)}  = {m_show / statistics.median(base):.1f}x SELECT 1  (target <= 50 ms)"
        )
        cli = timed(
            lambda: calwatch("--db", big, "review", "show", ids[0], "--json"),
            max(5, args.repeat // 3),
        )
        print(f"review show (whole CLI command in-process, registry open included): {ms(cli)}")
        since = T0 + 20 * 1_000_000_000  # the same minute in both archives: 6,000 picks
        until = since + 60 * 1_000_000_000
        engines = {n: make_engine(url) for n, url in urls.items()}
        times: dict[int, list[float]] = {n: [] for n in urls}
        for _ in range(args.repeat + 1):  # interleaved, so load on the shared CPU hits both
            for n, eng in engines.items():
                t = time.perf_counter()
                rows = list_picks(eng, since_ns=since, until_ns=until)
                times[n].append(time.perf_counter() - t)
                assert len(rows) == 6000
        window = {}
        for n, eng in engines.items():
            window[n] = statistics.median(times[n][1:])
            print(f"review list 1-minute window (6000 rows) at {n} picks: {ms(times[n][1:])}")
            eng.dispose()
        ratio = window[args.picks] / window[args.small]
        print(
            f"list ratio {args.picks} / {args.small} picks: {ratio:.2f}x  (target <= 1.5x); "
            f"vs SELECT 1: {window[args.picks] / statistics.median(base):.0f}x"
        )
        engine.dispose()


if __name__ == "__main__":
    main()
