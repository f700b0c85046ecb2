"""``calwatch review verify|repair``: one line per file, --json, exit codes, no tracebacks."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from prometheus_client import CollectorRegistry

from cli.main import cli
from monitor.picklog import PickLogger
from tests.conftest import REPO
from tests.monitor.picklog import synth


@pytest.fixture
def good(tmp_path: Path) -> Path:
    rng = np.random.default_rng(41)
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        max_queued_frames=50,
        max_frame_wait_s=None,
    ) as lg:
        for i in range(5):
            lg.log(synth.pick(i, rng))
    (f,) = tmp_path.glob("*.mcap")
    return f


def run(*args: str) -> subprocess.CompletedProcess[str]:
    """The real console entry point (error mapping included), as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "cli", *args], capture_output=True, text=True, cwd=REPO, check=False
    )


def test_verify_ok_human_and_json(good: Path) -> None:
    res = CliRunner().invoke(cli, ["review", "verify", str(good)])
    assert res.exit_code == 0, res.output
    assert res.output == f"{good}: ok: 5 picks, 46 messages, 6 chunks\n"
    res = CliRunner().invoke(cli, ["review", "verify", "--json", str(good)])
    out = json.loads(res.output)
    assert out["ok"] is True and out["picks"] == 5
    assert out["statistics"]["message_count"] == out["messages"] == 46


def test_verify_truncated_corrupt_and_missing_files(good: Path, tmp_path: Path) -> None:
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(good.read_bytes()[:-100])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"\x00" * 64)
    res = run("review", "verify", str(good), str(torn), str(junk), str(tmp_path / "nope.mcap"))
    assert res.returncode == 11  # alarm: files fail verification (cli/exit_codes.py)
    lines = res.stdout.splitlines()
    assert lines[0].endswith(": ok: 5 picks, 46 messages, 6 chunks")
    assert lines[1].startswith(f"{torn}: FAILED: torn summary section at byte")
    assert "review repair" in lines[1]
    assert lines[2] == f"{junk}: FAILED: not an MCAP file (bad leading magic) at byte 0"
    assert (
        lines[3] == f"{tmp_path / 'nope.mcap'}: FAILED: cannot be read (No such file or directory)"
    )
    assert res.stderr.strip() == "calwatch: error: 3 of 4 files failed verification"
    assert "Traceback" not in res.stderr


def test_repair_renames_active_and_refuses_garbage(good: Path, tmp_path: Path) -> None:
    active = tmp_path / "picks-x.mcap.active"
    active.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"junk")
    res = run("review", "repair", "--json", str(active), str(junk))
    assert res.returncode == 1
    first, second = (json.loads(line) for line in res.stdout.splitlines())
    assert first["repaired"] is True and first["path"] == str(tmp_path / "picks-x.mcap")
    assert first["chunks"] >= 1
    assert second == {
        "error": f"{junk}: not an MCAP file (bad leading magic) at byte 0",
        "path": str(junk),
        "repaired": False,
    }
    assert "Traceback" not in res.stderr
    assert run("review", "verify", str(tmp_path / "picks-x.mcap")).returncode == 0
    res = run("review", "repair", str(tmp_path / "picks-x.mcap"))
    assert res.returncode == 0
    assert res.stdout == f"{tmp_path / 'picks-x.mcap'}: complete already, nothing to repair\n"


def test_review_needs_files() -> None:
    res = CliRunner().invoke(cli, ["review", "verify"])
    assert res.exit_code == 2
    assert "Missing argument 'FILES...'" in res.output


def test_repair_refuses_the_open_file_of_a_running_logger(tmp_path: Path) -> None:
    import threading

    rng = np.random.default_rng(42)
    written = threading.Event()
    with PickLogger(
        tmp_path,
        [synth.calibration()],
        registry=CollectorRegistry(),
        index_sink=lambda _: written.set(),
    ) as lg:
        lg.log(synth.pick(0, rng, with_frame=False))
        assert written.wait(10)
        (active,) = tmp_path.glob("*.mcap.active")
        res = CliRunner().invoke(cli, ["review", "repair", str(active)])
        assert res.exit_code == 1
        assert "NOT REPAIRED: a running pick logger is writing it" in res.output
        assert active.exists()
