"""``calwatch review list|show|export|replay|timeline|reindex`` on SQLite and PostgreSQL, over
picks logged by a real PickLogger into a real pick index (the virtual cell's scene)."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from cli.render import format_ns
from monitor.picklog.palette import Palette, bgr
from tests.cli.helpers import calwatch
from tests.monitor.picklog import scenario
from tests.monitor.picklog.scenario import PICK_TIMES, T0, S, Scenario

pytestmark = pytest.mark.filterwarnings("error")


@pytest.fixture
def sc(migrated_url: str, tmp_path: Path) -> Scenario:
    return scenario.build(migrated_url, tmp_path / "picks")


def run(sc: Scenario, *args: str) -> tuple[int, str, str]:
    r = calwatch("--db", sc.url, "review", *args)
    return r.code, r.out, r.err


def iso(t_ns: int) -> str:
    return format_ns(t_ns).replace("Z", "+00:00")


def test_list_filters_and_json(sc: Scenario) -> None:
    code, out, err = run(sc, "list", "--json")
    assert code == 0, err
    rows = json.loads(out)
    assert [r["pick_id"] for r in rows] == [p.pick_id for p in sc.picks]
    assert all(Path(r["file"]).exists() for r in rows)
    assert rows[0]["time_utc"] == format_ns(sc.picks[0].time_ns) and rows[0]["time_utc"][-1] == "Z"
    code, out, _ = run(sc, "list", "--json", "--outcome", "miss")
    assert {r["pick_id"] for r in json.loads(out)} == {"pick-0-1", "pick-1-0", "pick-2-1"}
    code, out, _ = run(sc, "list", "--json", "--max-inliers", "3")
    assert {r["inliers"] for r in json.loads(out)} == {3}
    # a window in another offset: [21 s, 22 s) after T0 holds the two picks of t = 21 s
    since = format_ns(PICK_TIMES[1]).replace("Z", "")
    code, out, _ = run(
        sc, "list", "--json", "--since", since + "+02:00", "--until", iso(PICK_TIMES[2])
    )
    # 21 s at +02:00 is 2 h earlier in UTC: the window starts before every pick
    assert [r["pick_id"] for r in json.loads(out)] == [p.pick_id for p in sc.picks[:4]]
    code, out, _ = run(
        sc, "list", "--json", "--since", iso(PICK_TIMES[1]), "--until", iso(PICK_TIMES[2])
    )
    assert [r["pick_id"] for r in json.loads(out)] == ["pick-1-0", "pick-1-1"]
    code, out, _ = run(sc, "list", "--camera", "nope")
    assert (code, out.strip()) == (0, "no picks")
    code, out, _ = run(sc, "list")
    assert out.splitlines()[0].split()[:3] == ["time", "(UTC)", "camera"]
    assert len(out.splitlines()) == 1 + len(sc.picks)


def test_list_bad_times_are_one_line_errors(sc: Scenario) -> None:
    code, out, err = run(sc, "list", "--since", "2026-12-13T01:00:00")
    assert code == 1 and out == ""
    assert err.strip() == (
        "calwatch: error: --since '2026-12-13T01:00:00' has no UTC offset: add Z or +HH:MM "
        "(times are never guessed as local)"
    )
    code, _, err = run(sc, "list", "--until", "yesterday")
    assert code == 1 and err.startswith("calwatch: error: --until 'yesterday' is not ISO 8601")
    code, _, err = run(sc, "list", "--since", iso(T0 + S), "--until", iso(T0))
    assert code == 1 and "is not after --since" in err and len(err.splitlines()) == 1


def test_show_record_active_versions_and_last_check(sc: Scenario) -> None:
    code, out, err = run(sc, "show", "pick-1-1", "--json")
    assert code == 0, err
    data = json.loads(out)
    pick = sc.picks[3]
    rec = data["record"]
    assert rec["pick_id"] == "pick-1-1" and rec["time_ns"] == pick.time_ns
    np.testing.assert_allclose(rec["uv_px"], pick.uv_px)
    np.testing.assert_allclose(rec["T_cam_obj"]["matrix"], pick.T_cam_obj.matrix)
    assert data["complete"] is True
    active = {(a["kind"], a["version"]) for a in data["active_calibration"]}
    assert active == {("intrinsics", 2), ("hand-eye", 2), ("grasp", 1)}
    assert data["versions_differ"] == []
    # pick-1-1 is at 21 s + 1 us: the ok check at 15 s is the last before it (alarm at 21.5 s)
    assert data["last_check"]["verdict"] == "ok"
    assert data["last_check"]["finished_ns"] == scenario.CHECK_OK_NS
    code, out, _ = run(sc, "show", "pick-2-0", "--json")
    assert json.loads(out)["last_check"]["verdict"] == "alarm"
    code, out, _ = run(sc, "show", "pick-2-0")
    assert code == 0
    assert "last check before: alarm at " + format_ns(scenario.CHECK_ALARM_NS) in out
    assert "versions used: grasp v1, hand-eye v2, intrinsics v2" in out


def test_show_unknown_corrupt_and_missing(sc: Scenario) -> None:
    code, out, err = run(sc, "show", "pick-9-9")
    assert code == 1 and out == ""
    assert err.startswith("calwatch: error: pick 'pick-9-9' not found in the pick index")
    assert len(err.splitlines()) == 1
    code, _, err = run(sc, "show", "pick-0-0", "--camera", "other")
    assert code == 1 and "for camera 'other'" in err
    (f,) = sc.directory.glob("*.mcap")
    data = f.read_bytes()
    f.write_bytes(data[: len(data) // 2])  # truncated: no summary, torn in the middle
    code, _, err = run(sc, "show", "pick-2-1")
    assert code == 1 and len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("calwatch: error: pick 'pick-2-1' not found in ")
    f.write_bytes(b"garbage" * 100)
    code, _, err = run(sc, "show", "pick-0-0")
    assert code == 1 and len(err.splitlines()) == 1 and "Traceback" not in err
    f.unlink()
    code, _, err = run(sc, "export", "pick-0-0", "--out", str(sc.directory.parent / "x"))
    assert code == 1 and "does not exist" in err and len(err.splitlines()) == 1


def test_export_frame_overlay_record(sc: Scenario, tmp_path: Path) -> None:
    out = tmp_path / "exp"
    code, stdout, err = run(sc, "export", "pick-0-0", "--out", str(out), "--json")
    assert code == 0, err
    assert json.loads(stdout)["files"] == ["frame.png", "overlay.png", "record.json"]
    assert sorted(p.name for p in out.iterdir()) == ["frame.png", "overlay.png", "record.json"]
    frame = cv2.imread(str(out / "frame.png"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(frame, sc.frame)  # PNG is lossless
    overlay = cv2.imread(str(out / "overlay.png"), cv2.IMREAD_COLOR)
    pick = sc.picks[0]
    for u, v in pick.uv_px:  # the keypoints: dots in the annotations' keypoint colour
        assert tuple(overlay[round(v), round(u)]) == bgr(Palette.KEYPOINT)
    # the object's x axis (red) runs from the projected origin towards +x of the object:
    # project independently with the recorded (v2) intrinsics and check the line's midpoint
    rvec, _ = cv2.Rodrigues(pick.T_cam_obj.R)
    L = 0.5 * float(np.max(np.ptp(pick.P_obj, axis=0)))
    ends, _ = cv2.projectPoints(
        np.array([[0, 0, 0], [L, 0, 0], [0, L, 0]], float), rvec, pick.T_cam_obj.t, sc.K2, sc.dist
    )
    ends = ends.reshape(-1, 2)
    for axis, colour in ((1, bgr(Palette.AXIS_X)), (2, bgr(Palette.AXIS_Y))):
        mid = 0.6 * ends[0] + 0.4 * ends[axis]
        patch = overlay[
            round(mid[1]) - 1 : round(mid[1]) + 2, round(mid[0]) - 1 : round(mid[0]) + 2
        ]
        assert (np.abs(patch.reshape(-1, 3).astype(int) - colour).sum(axis=1) < 60).any()
    assert (
        np.count_nonzero(
            np.any(
                overlay[: sc.frame.shape[0]] != cv2.cvtColor(sc.frame, cv2.COLOR_GRAY2BGR), axis=2
            )
        )
        > 50
    )
    rec = json.loads((out / "record.json").read_text())
    assert rec["pick_id"] == "pick-0-0" and rec["calibration_versions"]["hand-eye"] == 2
    # an existing, non-empty --out is refused and left alone
    code, _, err = run(sc, "export", "pick-0-1", "--out", str(out))
    assert code == 1 and "is not an empty directory" in err
    assert json.loads((out / "record.json").read_text())["pick_id"] == "pick-0-0"


def test_export_failure_leaves_nothing(
    sc: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import monitor.review.export as ex

    def boom(*_: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(ex, "draw_overlay", boom)
    where = tmp_path / "exports"
    where.mkdir()
    code, _, err = run(sc, "export", "pick-0-0", "--out", str(where / "exp"))
    assert code == 1 and "No space left on device" in err
    assert list(where.iterdir()) == []  # neither out nor a temporary directory


def test_replay_against_matrix_products_and_ground_truth(sc: Scenario) -> None:
    pick = sc.picks[2]  # pick-1-0
    # nothing changed: zero shift
    code, out, err = run(sc, "replay", pick.pick_id, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["obj_shift_mm"] == pytest.approx(0, abs=1e-9)
    # the old X: T_base_obj' = X1 @ T_cam_obj (written out) and T_base_grasp' = T_base_obj' @ G
    code, out, err = run(sc, "replay", pick.pick_id, "--hand-eye-version", "1", "--json")
    assert code == 0, err
    d = json.loads(out)
    A = sc.X1.matrix @ pick.T_cam_obj.matrix
    np.testing.assert_allclose(d["T_base_obj"]["matrix"], A, atol=1e-12)
    G = A @ scenario.T_OBJ_GRASP.matrix
    np.testing.assert_allclose(d["T_base_grasp"]["matrix"], G, atol=1e-12)
    rec_grasp = sc.X2.matrix @ pick.T_cam_obj.matrix @ scenario.T_OBJ_GRASP.matrix
    assert d["grasp_shift_mm"] == pytest.approx(np.linalg.norm(G[:3, 3] - rec_grasp[:3, 3]) * 1e3)
    cos = (np.trace(G[:3, :3].T @ rec_grasp[:3, :3]) - 1) / 2
    assert d["grasp_rotation_deg"] == pytest.approx(np.degrees(np.arccos(cos)), abs=1e-6)
    assert d["obj_rotation_deg"] == pytest.approx(0.5, abs=0.01)  # DELTA is 0.0087 rad
    assert d["replay_versions"]["hand-eye"] == 1 and d["recorded_versions"]["hand-eye"] == 2
    # the old X and the old intrinsics: the virtual cell's truth (keypoints are exact)
    code, out, err = run(
        sc, "replay", pick.pick_id, "--hand-eye-version", "1", "--intrinsics-version", "1", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    truth = sc.truth[pick.pick_id]
    np.testing.assert_allclose(np.array(d["T_base_obj"]["matrix"])[:3, 3], truth.t, atol=1e-6)
    np.testing.assert_allclose(np.array(d["T_base_obj"]["matrix"])[:3, :3], truth.R, atol=1e-5)
    assert d["pnp_rms_px"] < 1e-4
    # with the wrong (recorded) X and the true intrinsics the object is still off by ~X's error
    code, out, _ = run(sc, "replay", pick.pick_id, "--intrinsics-version", "1", "--json")
    assert json.loads(out)["pnp_rms_px"] < 1e-4
    code, out, _ = run(sc, "replay", pick.pick_id, "--hand-eye-version", "1")
    assert code == 0 and "object shift: " in out and "hand-eye v1" in out


def test_replay_unknown_version_is_a_one_line_error(sc: Scenario) -> None:
    code, _, err = run(sc, "replay", "pick-0-0", "--hand-eye-version", "7")
    assert code == 1 and len(err.splitlines()) == 1 and "7" in err


def test_timeline_merges_in_time_order(sc: Scenario) -> None:
    code, out, err = run(sc, "timeline", "--json")
    assert code == 0, err
    events = json.loads(out)
    times = [e["time_ns"] for e in events]
    assert times == sorted(times)
    kinds = [e["kind"] for e in events]
    assert kinds == ["calibration"] * 5 + ["check"] + ["pick"] * 4 + ["alarm"] + ["pick"] * 2
    assert events[6]["detail"]["pick_id"] == "pick-0-0"
    code, out, _ = run(
        sc, "timeline", "--json", "--since", iso(T0 + 12 * S), "--until", iso(PICK_TIMES[1])
    )
    assert [e["kind"] for e in json.loads(out)] == ["check", "pick", "pick"]
    code, out, _ = run(sc, "timeline")
    assert "fiducial check alarm" in out and "register hand-eye v2 (active v1 -> v2)" in out


def test_reindex_rebuilds_a_lost_index(sc: Scenario, tmp_path: Path) -> None:
    from registry.db.engine import make_engine
    from registry.db.monitor_tables import picks

    code, before, _ = run(sc, "list", "--json")
    engine = make_engine(sc.url)
    with engine.begin() as conn:
        conn.execute(picks.delete())
    engine.dispose()
    code, out, _ = run(sc, "list", "--json")
    assert json.loads(out) == []
    code, out, err = run(sc, "reindex", str(sc.directory), "--json")
    assert code == 0, err
    rep = json.loads(out)
    assert (rep["picks"], rep["inserted"], rep["already_indexed"]) == (6, 6, 0)
    code, after, _ = run(sc, "list", "--json")
    assert json.loads(after) == json.loads(before)
    code, out, _ = run(sc, "reindex", str(sc.directory))
    assert out.strip().endswith("0 added, 6 already indexed, 0 duplicates")


def test_every_review_command_is_in_the_cli_reference() -> None:
    import click

    from cli.main import cli
    from tests.conftest import REPO

    reference = (REPO / "docs" / "cli.md").read_text()
    group = cli.commands["review"]
    assert isinstance(group, click.Group)
    for name in group.commands:
        assert f"`calwatch review {name}" in reference, name


def test_show_and_replay_of_an_unfinished_file(sc: Scenario) -> None:
    """A crash before rotation leaves ``*.mcap.active``: the indexed (finished) name falls back
    to it and the stream reader reads up to the torn tail."""
    (f,) = sc.directory.glob("*.mcap")
    active = f.with_name(f.name.removesuffix(".mcap") + ".mcap.active")
    f.rename(active)
    data = active.read_bytes()
    active.write_bytes(data[: len(data) - 200])  # summary gone
    code, out, err = run(sc, "show", "pick-0-1", "--json")
    assert code == 0, err
    assert json.loads(out)["record"]["pick_id"] == "pick-0-1"
    code, out, err = run(sc, "replay", "pick-0-1", "--hand-eye-version", "1", "--json")
    assert code == 0, err
    A = sc.X1.matrix @ sc.picks[1].T_cam_obj.matrix
    np.testing.assert_allclose(json.loads(out)["T_base_obj"]["matrix"], A, atol=1e-12)


def test_ambiguous_pick_id_needs_camera(sc: Scenario) -> None:
    from sqlalchemy import insert

    from registry.db.engine import make_engine
    from registry.db.monitor_tables import picks

    engine = make_engine(sc.url)
    with engine.begin() as conn:
        row = {"pick_id": "pick-0-0", "camera": "other-cam", "time_ns": T0, "outcome": "miss"}
        conn.execute(insert(picks), [row | {"inliers": 1, "file": "/nowhere.mcap", "sequence": 1}])
    engine.dispose()
    code, _, err = run(sc, "show", "pick-0-0")
    assert code == 1
    assert err.strip() == (
        f"calwatch: error: pick 'pick-0-0' exists for cameras {sc.serial}, other-cam: give --camera"
    )
    code, out, err = run(sc, "show", "pick-0-0", "--camera", sc.serial, "--json")
    assert code == 0, err
    code, out, _ = run(sc, "timeline", "--json", "--camera", "other-cam")
    assert [e["kind"] for e in json.loads(out)] == ["pick"]


def test_list_and_show_say_a_file_was_removed_by_retention(sc: Scenario) -> None:
    from monitor.picklog.pick_rows import FileRemoval, mark_files_removed
    from registry.db.engine import make_engine

    pick = sc.picks[0]
    code, out, _ = run(sc, "list", "--json")
    row = next(r for r in json.loads(out) if r["pick_id"] == pick.pick_id)
    assert row["file_removed"] is None
    gone = Path(row["file"])
    gone.unlink()
    engine = make_engine(sc.url)
    try:
        with engine.begin() as conn:
            when = 1_800_000_000_000_000_000  # 2027-01-15
            assert mark_files_removed(conn, [gone], when, FileRemoval.RETENTION) >= 1
    finally:
        engine.dispose()
    code, out, _ = run(sc, "list")
    line = next(ln for ln in out.splitlines() if pick.pick_id in ln)
    assert line.rstrip().endswith("removed by retention on 2027-01-15")
    code, out, err = run(sc, "show", pick.pick_id)
    assert code == 10, err  # answered from the index: done, look at it
    assert f"pick {pick.pick_id}" in out and "(from the index)" in out
    assert (
        f"NOTE: pick {pick.pick_id!r}: its file {gone} was removed by retention on 2027-01-15"
        in out
    )
    code, out, _ = run(sc, "show", pick.pick_id, "--json")
    data = json.loads(out)
    assert code == 10 and data["record"] is None
    assert data["file_removed"]["by"] == "retention" and data["index"]["outcome"] == pick.outcome
    code, _, err = run(sc, "export", pick.pick_id, "--out", str(sc.directory / "x"))
    assert code == 1 and "removed by retention on 2027-01-15" in err


def test_show_flags_a_pick_made_under_an_imported_unmeasured_hand_eye(sc: Scenario) -> None:
    from monitor.sim.cell import ManualClock
    from registry.artefacts import Artefact, ArtefactKind
    from registry.io.importer import residual_fields
    from registry.residuals import Unmeasured
    from registry.store import Registry

    # Imported between the picks at 21 s and 22 s: the picks of 22 s were made under it.
    measured = scenario._hand_eye(sc.cell, sc.X2, 2)
    imported = Artefact(
        key=measured.key,
        payload=measured.payload,
        residuals=Unmeasured(
            kind=ArtefactKind.HAND_EYE,
            origin="easy_handeye2",
            source="my_eih_calib.calib",
            unknown=tuple(residual_fields(ArtefactKind.HAND_EYE)),
        ),
        lineage=measured.lineage,
    )
    with Registry.open(sc.url, clock=ManualClock(T0 + 21 * S + 3 * S // 4), author="test") as reg:
        reg.register(imported, reason="imported from easy_handeye2")
    code, out, err = run(sc, "show", "pick-2-0")
    assert code == 0, err
    assert "WARNING: made under an imported, unmeasured calibration (imported-unmeasured): " in out
    assert "hand-eye v3" in out
    data = json.loads(run(sc, "show", "pick-2-0", "--json")[1])
    assert data["unmeasured"] == {
        "hand-eye": {"version": 3, "grade": "imported-unmeasured", "still_unmeasured": True}
    }
    code, out, _ = run(sc, "show", "pick-1-1")  # before the import: measured calibration
    assert code == 0 and "unmeasured" not in out
    assert json.loads(run(sc, "show", "pick-1-1", "--json")[1])["unmeasured"] == {}
