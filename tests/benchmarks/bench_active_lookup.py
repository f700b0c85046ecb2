"""``active_at`` with 10,000 versions in one stream, on SQLite and PostgreSQL; and the pick
log's per-pick change mark (``Registry.last_event_id``) over those events.

    python -m tests.benchmarks.bench_active_lookup [--versions 10000] [--lookups 2000]

Rows are bulk-inserted (versions and events as the Registry writes them, one event per version
plus a rollback every 50), then random times are looked up. The baseline, measured in the same
run on the same engine, is a ``SELECT 1`` round trip through a fresh connection and transaction
(what every Registry call pays anyway); results are printed as medians, p99 and ratios.
"""

from __future__ import annotations

import argparse
import random
import statistics
import tempfile
import time
import uuid
from collections.abc import Callable
from pathlib import Path

from sqlalchemy import Engine, create_engine, text

from registry.artefacts import canonical_json
from registry.db import migrate
from registry.db.engine import make_engine
from registry.db.tables import events, streams, versions
from registry.store import Registry
from tests.registry import factories as f
from tests.registry.dbs import PG_URL, pg_available

T0 = 1_767_225_600 * 10**9


def populate(engine: Engine, n: int, camera: str = f.CAMERA) -> tuple[int, int]:
    """One intrinsics stream with ``n`` versions; returns the time span of its events (ns)."""
    key = f.key("intrinsics", camera=camera)
    with engine.begin() as conn:
        sid = conn.execute(
            streams.insert().values(
                kind=key.kind.value, camera=key.camera, lens=key.lens, part="", gripper="",
                created_ns=T0,
            )
        ).inserted_primary_key[0]  # fmt: skip
        vrows, erows, active = [], [], None
        stack: list[int] = []
        t = T0
        for i in range(1, n + 1):
            art = f.intrinsics(fx=1000.0 + i * 1e-3, camera=camera)
            t += 60 * 10**9
            vrows.append(
                {
                    "stream_id": sid, "version": i, "content_hash": art.content_hash(),
                    "gate_failures": "", "author": "bench", "reason": "bench", "created_ns": t,
                    "software_version": "bench", "opencv_version": "bench", "dataset_hash": None,
                    "lineage_intrinsics_version": None, "lineage_hand_eye_version": None,
                    "body": canonical_json(art.model_dump(mode="json")),
                }
            )  # fmt: skip
            erows.append(_event(sid, "register", i, active, i, t))
            stack.append(i)
            active = i
            if i % 50 == 0 and len(stack) > 1:
                t += 10**9
                stack.pop()
                erows.append(_event(sid, "rollback", stack[-1], active, stack[-1], t))
                active = stack[-1]
        conn.execute(versions.insert(), vrows)
        conn.execute(events.insert(), erows)
    return T0, t


def _event(sid: int, action: str, v: int, frm: int | None, to: int, t: int) -> dict[str, object]:
    return {
        "stream_id": sid, "action": action, "version": v, "from_version": frm, "to_version": to,
        "forced": False, "author": "bench", "reason": "bench", "at_ns": t,
    }  # fmt: skip


def timed(fn: Callable[[], object], n: int) -> list[float]:
    out = []
    for _ in range(n):
        start = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - start) / 1e3)
    return out


def p99(xs: list[float]) -> float:
    return sorted(xs)[int(0.99 * (len(xs) - 1))]


def run(name: str, engine: Engine, n_versions: int, n_lookups: int) -> None:
    migrate.upgrade(engine)
    t_start = time.perf_counter()
    lo, hi = populate(engine, n_versions)
    lo += 60 * 10**9  # the first event
    fill_s = time.perf_counter() - t_start
    small_lo, small_hi = populate(engine, 100, camera="small")
    reg = Registry(engine)
    key = f.key("intrinsics")
    small = f.key("intrinsics", camera="small")
    rng = random.Random(7)

    def select1() -> None:
        with engine.connect() as conn, conn.begin():
            conn.execute(text("SELECT 1")).scalar_one()

    def lookup() -> None:
        v = reg.active_at(key, rng.randrange(lo, hi))
        assert v is not None

    def mark() -> None:
        assert reg.last_event_id() is not None

    def lookup_small() -> None:
        assert reg.active_at(small, rng.randrange(small_lo + 60 * 10**9, small_hi)) is not None

    for fn in (select1, lookup, lookup_small, mark):  # warm the pool and the caches
        timed(fn, 50)
    base = timed(select1, n_lookups)
    got = timed(lookup, n_lookups)
    few = timed(lookup_small, n_lookups)
    marks = timed(mark, n_lookups)
    mb, ml = statistics.median(base), statistics.median(got)
    print(
        f"{name:10} {n_versions} versions (filled in {fill_s:.1f} s): "
        f"active_at median {ml:.0f} us, p99 {p99(got):.0f} us | "
        f"SELECT 1 median {mb:.0f} us, p99 {p99(base):.0f} us | "
        f"ratio median {ml / mb:.1f}x, p99 {p99(got) / p99(base):.1f}x | "
        f"10,000 vs 100 versions: median {ml / statistics.median(few):.2f}x"
    )
    mm = statistics.median(marks)
    with engine.connect() as conn:
        explain = "EXPLAIN QUERY PLAN" if engine.dialect.name == "sqlite" else "EXPLAIN"
        plan = [str(r[-1]) for r in conn.execute(text(f"{explain} SELECT max(id) FROM events"))]
    print(
        f"{name:10} pick-log change mark (last_event_id, per pick): median {mm:.0f} us, "
        f"p99 {p99(marks):.0f} us | ratio to SELECT 1 median {mm / mb:.1f}x | plan: "
        + "; ".join(p.strip() for p in plan)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--versions", type=int, default=10_000)
    parser.add_argument("--lookups", type=int, default=2_000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        engine = make_engine(f"sqlite:///{Path(tmp) / 'bench.db'}")
        run("sqlite", engine, args.versions, args.lookups)
        engine.dispose()
    if not pg_available():
        print(f"postgresql skipped: not reachable at {PG_URL}")
        return
    schema = f"calwatch_bench_{uuid.uuid4().hex[:8]}"
    admin = create_engine(PG_URL)
    with admin.begin() as conn:
        conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    try:
        engine = make_engine(f"{PG_URL}?options=-csearch_path%3D{schema}")
        run("postgresql", engine, args.versions, args.lookups)
        engine.dispose()
    finally:
        with admin.begin() as conn:
            conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
        admin.dispose()


if __name__ == "__main__":
    main()
