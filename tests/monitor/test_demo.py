"""The README's main job: `calwatch demo` runs the whole story and leaves what it says.

The story is read from the session's ``demo --serve`` run (:mod:`tests.monitor.demokit`), which
differs from a plain run only in waiting at its end; ``--serve`` must not change the story.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from monitor.check.reanchor import METHOD
from registry.artefacts import ArtefactKind, StreamKey
from registry.history import Action
from registry.store import Registry
from registry.version_flags import provisional_reason
from tests.conftest import REPO
from tests.monitor.demokit import StoppedDemo


@pytest.mark.slow
def test_demo_tells_the_whole_story(served_demo: StoppedDemo, tmp_path: Path) -> None:
    """Read from the session's demo run (``--serve``, stopped by SIGTERM once it serves)."""
    work = served_demo.workdir
    assert served_demo.returncode == 0, served_demo.out
    out = served_demo.out
    # nudge -> alarm -> re-anchor -> a check through it ok -> verify confirms, before the
    # (optional) full recalibration -> uncommissioned -> re-commissioned ok
    assert "verdicts seen      ok -> alarm -> ok -> uncommissioned -> ok" in out
    steps = [
        "4. nudging the camera",
        "   next check: alarm",
        "5. re-anchoring X from the fiducial",
        "   hand-eye v2 (PROVISIONAL, active): re-anchored from fiducial reference v1",
        "   next check through hand-eye v2 against fiducial reference v1: ok",
        "6. verifying it from 3 robot poses",
        "   3 hold-out views: consistency",
        "   hand-eye v2: verified, confirmed",
        "7. optional, at the next planned stop: the full hand-eye recalibration",
        "   after re-commissioning: ok",
        "   hand-eye active before the recalibration: v2 (the verified re-anchor)",
    ]
    at = [out.find(s) for s in steps]
    assert -1 not in at and at == sorted(at), out
    assert re.search(r"X changed by \d+\.\d\d mm, 0\.[456]\d\d deg; 1-sigma \d+\.\d\d mm", out), out
    with Registry.open(f"sqlite:///{work / 'calwatch.db'}") as reg:
        he = StreamKey(kind=ArtefactKind.HAND_EYE, camera="SIM-DEMO-01", lens="c270-fixed-focus")
        versions = reg.versions(he)
        assert [v.version for v in versions] == [1, 2, 3]
        assert all(v.artefact.residuals is not None for v in versions)
        reanchored = versions[1].artefact
        assert reanchored.payload.provisional is True  # type: ignore[union-attr]
        assert reanchored.measured.method == METHOD  # type: ignore[union-attr]
        assert reanchored.lineage.previous_hand_eye_version == 1
        assert reanchored.lineage.fiducial_reference_version == 1
        confirms = [e for e in reg.history(he) if e.action is Action.CONFIRM]
        assert [e.version for e in confirms] == [2] and confirms[0].reason.startswith("verified:")
        assert provisional_reason(reg, versions[1]) is None
        assert versions[2].artefact.lineage.intrinsics_version == 1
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
