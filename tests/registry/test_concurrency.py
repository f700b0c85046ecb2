"""Two processes writing one registry at once (the daemon and the CLI), on a real SQLite file and
on PostgreSQL: no lost or duplicate versions, no "database is locked", an unbroken event chain."""

from __future__ import annotations

import itertools
import multiprocessing as mp

from registry.db.engine import make_engine
from registry.store import Registry
from tests.registry import factories as f

PER_PROCESS = 15


def _writer(url: str, offset: float, queue: mp.Queue) -> None:  # type: ignore[type-arg]
    try:
        engine = make_engine(url)
        reg = Registry(engine)
        numbers = [
            reg.register(f.intrinsics(1200.0 + offset + i)).version.version
            for i in range(PER_PROCESS)
        ]
        reg.register(f.grasp(part=f"p{int(offset)}"))
        engine.dispose()
        queue.put(("ok", numbers))
    except Exception as exc:  # reported to the parent, which fails the test
        queue.put(("error", repr(exc)))


def test_two_processes_register_into_one_stream(migrated_url: str) -> None:
    url = migrated_url
    engine = make_engine(url)
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_writer, args=(url, off, queue)) for off in (0.0, 100.0)]
    for p in procs:
        p.start()
    results = [queue.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(timeout=60)
    assert all(kind == "ok" for kind, _ in results), results
    numbers = sorted(n for _, ns in results for n in ns)
    assert numbers == list(range(1, 2 * PER_PROCESS + 1))
    reg = Registry(engine)
    versions = reg.versions(f.key("intrinsics"))
    assert [v.version for v in versions] == list(range(1, 2 * PER_PROCESS + 1))
    history = reg.history(f.key("intrinsics"))
    assert len(history) == 2 * PER_PROCESS
    # The active-pointer chain is unbroken: each event starts where the previous one ended.
    assert all(b.from_version == a.to_version for a, b in itertools.pairwise(history))
    assert len(reg.streams()) == 3
    engine.dispose()
