"""SIGKILL a process logging under load at 20 seeded random moments; after repair every pick
logged more than the fsync interval before a kill is complete in both readers, nothing is
garbled, and each start continues in a new file."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from monitor.picklog import read_picks, repair_leftovers, verify_file
from tests.conftest import REPO

KILLS = 20
FSYNC_S = 0.2  # the default


@pytest.mark.slow
def test_sigkill_at_random_moments(tmp_path: Path, node_reader: Any) -> None:
    rng = np.random.default_rng(2024)
    d = tmp_path / "log"
    required: dict[str, float] = {}  # logged more than FSYNC_S before a kill -> age at kill (s)
    logged: set[str] = set()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    for k in range(KILLS):
        child = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "tests.monitor.picklog.crash_child",
                str(d),
                str(k),
                str(FSYNC_S),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            cwd=REPO,
            env=env,
            start_new_session=True,  # its own process group: the kill takes the encoder threads too
        )
        assert child.stdout is not None
        assert child.stdout.readline().strip() == "ready", (
            child.stderr.read() if child.stderr else ""
        )
        time.sleep(float(rng.uniform(0.1, 0.6)))
        kill_ns = time.monotonic_ns()
        os.killpg(child.pid, signal.SIGKILL)
        out, err = child.communicate(timeout=30)
        assert child.returncode == -signal.SIGKILL, err
        lines = [line.split() for line in out.split("\n")[:-1]]  # complete lines only
        assert lines, f"kill {k}: the child logged nothing"
        bad = [line for line in lines if len(line) != 2]
        assert not bad, bad[:3]
        for pick_id, t_ns in lines:
            logged.add(pick_id)
            if kill_ns - int(t_ns) > FSYNC_S * 1e9:
                required[pick_id] = (kill_ns - int(t_ns)) / 1e9
        # the next start: leftover repaired and renamed, a new file for the new run
        assert len(list(d.glob("*.mcap.active"))) == 1
    reports = repair_leftovers(d)  # what the next start would do for the last run
    assert len(reports) == 1
    files = sorted(d.glob("*.mcap"))
    assert len(files) == KILLS  # one file per run, none overwritten
    assert not list(d.glob("*.corrupt"))
    seen_py: dict[str, bool] = {}
    seen_js: set[str] = set()
    for f in files:
        v = verify_file(f)
        assert v.ok, (f, v.problems)
        for s in read_picks(f):
            assert s.record.pick_id not in seen_py, "a pick stored twice"
            seen_py[s.record.pick_id] = s.complete
        out = node_reader("indexed", f)
        assert out["returncode"] == 0, out
        assert out["messages"] == out["statistics"]["message_count"]
        for p in out["picks"].values():
            assert sorted(p["topics"]) == sorted(p["expected_topics"]), p  # complete, in JS too
            seen_js.add(p["pick_id"])
    assert all(seen_py.values())  # nothing garbled or partial
    missing_py = set(required) - set(seen_py)
    missing_js = set(required) - seen_js
    ages = sorted(required[p] for p in missing_py)
    assert not missing_py, f"{len(missing_py)} picks lost: {sorted(missing_py)[:5]}, ages {ages}"
    assert not missing_js, f"{len(missing_js)} picks lost in the JS reader"
    assert len(logged - set(seen_py)) <= KILLS * 60  # the unsynced tail is small
    assert len(required) >= 5 * KILLS  # there was load: picks old enough to be required
