"""Fault suite: non-finite and absurd numbers at the registry's boundaries.

A finite number is not yet a sensible one: ``-1e308`` mm passed every finiteness check,
registered as a hand-eye with gates "good", and ``diff --json`` then died on the infinity its
difference overflowed to. And one stored row holding a non-finite number took a whole ``--json``
listing down (exit 3).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from sqlalchemy import insert

from registry.core.poses import PoseFormat
from registry.db.engine import make_engine
from registry.db.monitor_tables import picks
from registry.errors import InvalidPoseFormat
from registry.io.calwatch_json import dump_artefact
from registry.io.poses import read_pose_file
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.registry import factories as f
from tests.registry.dbs import snapshot

KEYF = ["--camera", f.CAMERA, "--lens", f.LENS]
HE = ["--setup", "eye-in-hand", "--robot", "kr10", "--cell", "c3"]
HE_RESIDUALS = [
    *("--consistency-mean-mm", "0.6", "--consistency-max-mm", "1.2"),
    *("--consistency-mean-deg", "0.1", "--consistency-max-deg", "0.2"),
    *("--reprojection-rms-px", "0.3", "--method-spread-mm", "0.4"),
    *("--method-spread-deg", "0.05", "--rotation-diversity", "0.4"),
    *("--poses-used", "15", "--method", "park", "--method-reason", "smallest spread"),
]


def _with_intrinsics(url: str) -> None:
    with Registry.open(url) as reg:
        reg.register(f.intrinsics())


def test_a_pose_row_of_minus_1e308_mm_is_refused_naming_value_and_units(
    migrated_url: str, tmp_path: Path
) -> None:
    """Fault: ``register hand-eye --format pose --pose-format kuka`` of the row
    ``-1e308 -1e308 -1e308 10 20 30`` (finite, absurd). Must hold: exit 1 with a message naming
    the translation's length in mm and m and the 100 m bound; nothing registered."""
    _with_intrinsics(migrated_url)
    row = tmp_path / "x.csv"
    row.write_text("-1e308 -1e308 -1e308 10 20 30\n")
    before = snapshot(migrated_url)
    args = ["register", "hand-eye", *KEYF, "--format", "pose", "--pose-format", "kuka"]
    r = calwatch("--db", migrated_url, *args, *HE, *HE_RESIDUALS, str(row))
    assert r.code == 1, (r.out, r.err)
    assert "translation length 1.73205e+308 mm = 1.73205e+305 m is over the" in r.err
    assert str(row) in r.err
    assert snapshot(migrated_url) == before


def test_a_registered_pose_row_longer_than_a_cell_is_refused(
    migrated_url: str, tmp_path: Path
) -> None:
    """Fault: ``register hand-eye --format pose`` of a KUKA row 500 m from the flange (a
    plausible robot-pose magnitude typed in the wrong unit, finite). Must hold: exit 1 naming
    the length in the row's units (mm) and in metres, and the 100 m bound; nothing registered."""
    _with_intrinsics(migrated_url)
    row = tmp_path / "x.csv"
    row.write_text("500000 0 0 10 20 30\n")
    before = snapshot(migrated_url)
    args = ["register", "hand-eye", *KEYF, "--format", "pose", "--pose-format", "kuka"]
    r = calwatch("--db", migrated_url, *args, *HE, *HE_RESIDUALS, str(row))
    assert r.code == 1, (r.out, r.err)
    assert "translation length 500000 mm = 500 m is over the 100 m allowed" in r.err, r.err
    assert snapshot(migrated_url) == before


def test_a_hand_edited_json_with_a_kilometre_long_x_is_refused(
    migrated_url: str, tmp_path: Path
) -> None:
    """Fault: a calwatch JSON hand-edited to put the camera 1 km from the flange (finite, a
    valid rigid transform). Must hold: exit 1 naming ``T_flange_cam`` and the length; nothing
    registered."""
    _with_intrinsics(migrated_url)
    doc = json.loads(dump_artefact(f.hand_eye()))
    doc["artefact"]["payload"]["transform"]["matrix"][0][3] = 1000.0
    src = tmp_path / "x.json"
    src.write_text(json.dumps(doc))
    before = snapshot(migrated_url)
    r = calwatch("--db", migrated_url, "register", "hand-eye", *KEYF, str(src))
    assert r.code == 1, (r.out, r.err)
    assert "T_flange_cam" in r.err and "translation length 1000 m is over the 100 m" in r.err
    assert snapshot(migrated_url) == before


def test_a_robot_pose_row_beyond_any_robot_names_its_line(tmp_path: Path) -> None:
    """Fault: a robot pose file (hand-eye input) whose third row is ``-1e308 mm`` (finite; the
    solver's arithmetic overflows on it). Must hold: the reader refuses it naming the file, the
    line and the length in mm and m. (A whole file in mm declared as m, a few km, still reaches
    the solver, whose units diagnostic names the factor 1000.)"""
    poses = tmp_path / "poses.csv"
    poses.write_text("500 100 800 0 0 0\n500 100 800 0 0 10\n-1e308 -1e308 -1e308 0 0 20\n")
    with pytest.raises(InvalidPoseFormat, match=r"poses.csv:3: .*1.73205e\+308 mm = .* is over"):
        read_pose_file(poses, PoseFormat.from_name("kuka"))
    poses.write_text("500 100 800 0 0 0\n")  # mm declared as m: 948 m, left to the solver
    assert len(read_pose_file(poses, PoseFormat.from_name("kuka"), "m")) == 1


def test_one_non_finite_row_does_not_take_a_json_listing_down(
    migrated_url: str, caplog: pytest.LogCaptureFixture
) -> None:
    """Fault: the pick index holds a row whose ``reprojection_rms_px`` is infinity (written by
    an older calwatch). Must hold: ``review list --json`` and ``review timeline --json`` exit 0,
    print that value as ``null`` with a warning naming where it was, and every other row as is."""
    engine = make_engine(migrated_url)
    common = {"camera": "C1", "outcome": "ok", "inliers": 5, "file": "/x.mcap"}
    with engine.begin() as conn:
        conn.execute(
            insert(picks),
            [
                {**common, "pick_id": "p1", "time_ns": 10**18, "reprojection_rms_px": float("inf")},
                {**common, "pick_id": "p2", "time_ns": 10**18 + 1, "reprojection_rms_px": 0.25},
            ],
        )
    engine.dispose()
    r = calwatch("--db", migrated_url, "review", "list", "--json")
    assert r.code == 0, r.err
    rows = json.loads(r.out)
    assert [(p["pick_id"], p["reprojection_rms_px"]) for p in rows] == [("p1", None), ("p2", 0.25)]
    assert "written as null in the JSON output: [0].reprojection_rms_px=inf" in caplog.text
    caplog.clear()
    r = calwatch("--db", migrated_url, "review", "timeline", "--json")
    assert r.code == 0, r.err
    assert "written as null" in caplog.text and "reprojection_rms_px=inf" in caplog.text
