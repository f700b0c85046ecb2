"""`calwatch doctor`: versions, OpenCV video I/O, config, database, directories; exit 1 on a
problem."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO
from tests.monitor.cellkit import migrated_sqlite


def doctor(*args: str) -> tuple[int, list[dict[str, object]]]:
    r = subprocess.run(
        [sys.executable, "-m", "cli", *args, "doctor", "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    return r.returncode, [json.loads(line) for line in r.stdout.splitlines()]


def test_a_usable_setup_is_all_ok(tmp_path: Path) -> None:
    url = migrated_sqlite(tmp_path / "calwatch.db")
    config = tmp_path / "calwatch.toml"
    config.write_text(
        f'[registry]\ndb_url = "{url}"\ndata_dir = "{tmp_path}"\n'
        f'[picklog]\ndirectory = "{tmp_path / "picks"}"\n'
        '[[monitor.cameras]]\nserial = "C1"\nlens = "l"\n'
        f'source = "files:{tmp_path}/"\nfiducial = "aruco:DICT_5X5_250:7:0.1"\n'
    )
    code, found = doctor("--config", str(config))
    by = {f["topic"]: f for f in found}
    assert code == 0, found
    assert all(f["ok"] for f in found), found
    assert "GStreamer" in str(by["opencv"]["detail"]) and "Python" in str(by["calwatch"]["detail"])
    assert "reachable, schema current" in str(by["database"]["detail"])
    assert "capture-tool directory" in str(by["camera C1"]["detail"])
    assert "missing, creatable" in str(by["pick log"]["detail"])


def test_problems_are_named_and_exit_1(tmp_path: Path) -> None:
    config = tmp_path / "calwatch.toml"
    config.write_text(
        f'[registry]\ndb_url = "sqlite:///{tmp_path / "none.db"}"\n'
        f'data_dir = "/proc/calwatch"\n'
        '[[monitor.cameras]]\nserial = "C1"\nlens = "l"\nsource = "opencv:/dev/nocam9"\n'
        'fiducial = "aruco:DICT_5X5_250:7:0.1"\n'
    )
    code, found = doctor("--config", str(config))
    bad = {f["topic"]: f["detail"] for f in found if not f["ok"]}
    assert code == 1
    assert "calwatch db upgrade" in str(bad["database"])
    assert "not present" in str(bad["camera C1"])
    assert "cannot write" in str(bad["data directory"])
    code, found = doctor("--config", str(tmp_path / "missing.toml"))
    assert code == 1 and "does not exist" in str(found[-1]["detail"])
