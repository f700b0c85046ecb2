"""The README's main job: `calwatch demo` runs the whole story and leaves what it says."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from registry.artefacts import ArtefactKind, StreamKey
from registry.store import Registry
from tests.conftest import REPO


@pytest.mark.slow
def test_demo_tells_the_whole_story(tmp_path: Path) -> None:
    work = tmp_path / "demo"
    proc = subprocess.run(
        [sys.executable, "-m", "cli", "demo", "--workdir", str(work)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "verdicts seen      ok -> alarm -> uncommissioned -> ok" in proc.stdout
    with Registry.open(f"sqlite:///{work / 'calwatch.db'}") as reg:
        he = StreamKey(kind=ArtefactKind.HAND_EYE, camera="SIM-DEMO-01", lens="c270-fixed-focus")
        versions = reg.versions(he)
        assert [v.version for v in versions] == [1, 2]
        assert all(v.artefact.residuals is not None for v in versions)
        assert versions[1].artefact.lineage.intrinsics_version == 1
    for name in ("report-intrinsics.html", "report-hand-eye-initial.html"):
        assert "data:image/png;base64," in (work / name).read_text()
    verify = subprocess.run(
        [
            sys.executable,
            "-m",
            "cli",
            "review",
            "verify",
            "--json",
            *map(str, sorted((work / "picks").glob("*.mcap"))),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert verify.returncode == 0, verify.stdout + verify.stderr
    reports = [json.loads(line) for line in verify.stdout.splitlines() if line.strip()]
    assert sum(r["picks"] for r in reports) == 6 and all(r["ok"] for r in reports)
    db = f"sqlite:///{work / 'calwatch.db'}"
    listed = subprocess.run(
        [sys.executable, "-m", "cli", "--db", db, "review", "list", "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert listed.returncode == 0, listed.stderr
    ids = [row["pick_id"] for row in json.loads(listed.stdout)]
    assert sum(i.startswith("demo-") for i in ids) == 6  # the demo's picks are in the pick index
    # and the daemon's pick log indexed every check's frames (daemon-picks/)
    checks = [i for i in ids if i.startswith("check-")]
    assert checks and len(checks) + 6 == len(ids), ids
    assert list((work / "daemon-picks").glob("*.mcap"))
    # Running again replaces the earlier demo; a foreign directory is refused.
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("precious")
    proc = subprocess.run(
        [sys.executable, "-m", "cli", "demo", "--workdir", str(foreign)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 1 and "not a calwatch demo directory" in proc.stderr
    assert (foreign / "thesis.tex").read_text() == "precious"
