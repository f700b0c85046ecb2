"""The registry CLI as a user runs it, on SQLite and PostgreSQL; every bad input of issue 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli.render import format_ns
from registry.db.migrate import head_revision
from registry.io.calwatch_json import dump_artefact
from tests.cli.helpers import calwatch
from tests.registry import factories as f
from tests.registry.dbs import snapshot

REPO = Path(__file__).resolve().parents[2]
CHESS = "opencv_samples_chessboard_9x6/left_intrinsics.yml"
CHARUCO = "opencv_contrib_charuco_calib/tutorial_camera_charuco.yml"
KEY = ["--camera", "S1", "--lens", "L1"]
HE_RESIDUALS = [
    "--consistency-mean-mm",
    "0.6",
    "--consistency-max-mm",
    "1.2",
    "--consistency-mean-deg",
    "0.1",
    "--consistency-max-deg",
    "0.2",
    "--reprojection-rms-px",
    "0.3",
    "--method-spread-mm",
    "0.4",
    "--method-spread-deg",
    "0.05",
    "--rotation-diversity",
    "0.4",
    "--poses-used",
    "15",
    "--method",
    "park",
    "--method-reason",
    "smallest spread",
]


def ok(*args: str) -> str:
    r = calwatch(*args)
    assert r.code == 0, (args, r.err)
    return r.out


def test_the_done_when_walk(migrated_url: str, shared_data: Path, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    ok(
        *db,
        "register",
        "intrinsics",
        *KEY,
        "--format",
        "opencv",
        str(shared_data / CHESS),
        "--coverage",
        "0.6",
        "--reason",
        "commissioning",
    )
    ok(
        *db,
        "register",
        "intrinsics",
        *KEY,
        "--format",
        "opencv",
        str(shared_data / CHARUCO),
        "--coverage",
        "0.5",
        "--views-used",
        "4",
    )
    t_between = time.time_ns()
    time.sleep(0.01)
    ok(
        *db,
        "export",
        "intrinsics",
        *KEY,
        "--version",
        "1",
        "--format",
        "camera-info",
        "-o",
        str(tmp_path / "v1.yaml"),
    )
    out = ok(
        *db,
        "register",
        "intrinsics",
        *KEY,
        "--format",
        "camera-info",
        str(tmp_path / "v1.yaml"),
        "--rms-px",
        "0.39",
        "--views-used",
        "13",
        "--coverage",
        "0.6",
        "--reason",
        "re-import",
    )
    assert "version 3" in out and "active" in out
    (tmp_path / "he.tf").write_text(
        "0.01 0.02 0.1 0 0 0.7071067811865476 0.7071067811865476 flange cam\n"
    )
    ok(
        *db,
        "register",
        "hand-eye",
        *KEY,
        "--format",
        "tf",
        str(tmp_path / "he.tf"),
        "--setup",
        "eye-in-hand",
        "--robot",
        "ur10e",
        "--cell",
        "c1",
        *HE_RESIDUALS,
    )

    # Re-imported camera_info is bit-for-bit the exported version's intrinsics.
    v1 = json.loads(ok(*db, "show", "intrinsics", *KEY, "--version", "1", "--json"))
    v3 = json.loads(ok(*db, "show", "intrinsics", *KEY, "--version", "3", "--json"))
    assert v1["version"]["artefact"]["payload"] == v3["version"]["artefact"]["payload"]
    assert v3["version"]["artefact"]["payload"]["K"][0][0] == 5.3591573396163199e02

    out = ok(*db, "rollback", "intrinsics", *KEY, "--reason", "re-import was a mistake")
    assert "rolled back 3 -> 2" in out
    r = calwatch(*db, "status")
    assert r.code == 10, r.err  # warn: an active calibration is stale
    assert "STALE: solved with intrinsics v3, active is v2" in r.out
    then = json.loads(ok(*db, "active", "--camera", "S1", "--at", format_ns(t_between), "--json"))
    assert [
        (a["version"]["artefact"]["key"]["kind"], a["version"]["version"]) for a in then["active"]
    ] == [("intrinsics", 2)]
    now = json.loads(ok(*db, "active", "--camera", "S1", "--json"))
    assert {
        a["version"]["artefact"]["key"]["kind"]: a["version"]["version"] for a in now["active"]
    } == {
        "intrinsics": 2,
        "hand-eye": 1,
    }
    d = json.loads(ok(*db, "diff", "intrinsics", *KEY, "1", "3", "--json"))
    assert d["displacement_max_px"] < 1e-9 and d["d_fx_px"] == 0.0
    d = json.loads(ok(*db, "diff", "intrinsics", *KEY, "1", "2", "--json"))
    assert d["d_fx_px"] == pytest.approx(452.51072219637672 - 535.91573396163199)
    assert d["displacement_max_px"] > 1.0
    hist = json.loads(ok(*db, "history", "intrinsics", *KEY, "--json"))
    assert [e["action"] for e in hist] == ["register"] * 3 + ["rollback"]
    assert ok(*db, "export", "hand-eye", *KEY, "--format", "tf").split()[-2:] == ["flange", "cam"]
    listed = json.loads(ok(*db, "list", "--camera", "S1", "--json"))
    assert len(listed) == 4
    assert "hand-eye" not in ok(*db, "list", "--kind", "intrinsics")
    he_json = ok(*db, "export", "hand-eye", *KEY, "--format", "calwatch-json")
    assert json.loads(he_json)["provenance"]["opencv_version"].startswith("opencv 5")


def test_calwatch_json_export_reimports_losslessly(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    src = tmp_path / "i.json"
    src.write_text(dump_artefact(f.intrinsics()))
    key = ["--camera", f.CAMERA, "--lens", f.LENS]
    ok(*db, "register", "intrinsics", *key, str(src))
    ok(
        *db,
        "export",
        "intrinsics",
        *key,
        "--format",
        "calwatch-json",
        "-o",
        str(tmp_path / "o.json"),
    )
    ok(*db, "register", "intrinsics", *key, str(tmp_path / "o.json"), "--reason", "again")
    versions = json.loads(ok(*db, "list", "--json"))
    assert (
        versions[0]["content_hash"] == versions[1]["content_hash"] == f.intrinsics().content_hash()
    )


def test_gate_failure_is_stored_rejected_and_exits_11(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    key = ["--camera", f.CAMERA, "--lens", f.LENS]
    src = tmp_path / "bad.json"
    src.write_text(dump_artefact(f.intrinsics(rms_px=0.9)))
    r = calwatch(*db, "register", "intrinsics", *key, str(src))
    assert r.code == 11  # alarm: a verdict against (cli/exit_codes.py)
    assert "fails acceptance gate(s) rms_px 0.9 px > 0.5 px" in r.err
    assert "stored as rejected" in r.err and "version 1" in r.out
    assert json.loads(ok(*db, "list", "--json"))[0]["status"] == "rejected"
    r = calwatch(*db, "activate", "intrinsics", *key, "--version", "1", "--reason", "x")
    assert r.code == 11 and "pass --force" in r.err  # the same gate verdict
    ok(*db, "activate", "intrinsics", *key, "--version", "1", "--reason", "no other", "--force")
    assert json.loads(ok(*db, "list", "--json"))[0]["status"] == "active"


def test_register_force_activates_past_a_gate_with_the_reason_verbatim(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    key = ["--camera", f.CAMERA, "--lens", f.LENS]
    src = tmp_path / "bad.json"
    src.write_text(dump_artefact(f.intrinsics(rms_px=0.9)))
    r = calwatch(*db, "register", "intrinsics", *key, str(src), "--force", "--reason", "")
    assert r.code == 1 and "--force needs a --reason" in r.err
    assert snapshot(migrated_url) == (0, 0, 0)
    why = " the only board we had; recalibrate on Monday "
    ok(*db, "register", "intrinsics", *key, str(src), "--force", "--reason", why)
    (event,) = json.loads(ok(*db, "history", "intrinsics", *key, "--json"))
    assert event["reason"] == why and event["forced"] and event["to_version"] == 1


def _transform_json(tmp_path: Path, matrix: object) -> str:
    doc = json.loads(dump_artefact(f.hand_eye()))
    doc["artefact"]["payload"]["transform"]["matrix"] = matrix
    path = tmp_path / "he.json"
    path.write_text(json.dumps(doc))
    return str(path)


def _file(tmp_path: Path, name: str, text: str) -> str:
    (tmp_path / name).write_text(text)
    return str(tmp_path / name)


I4 = [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]]
NAN = [[float("nan"), 0, 0, 0], *I4[1:]]
SCALED = [[1.1, 0, 0, 0], *I4[1:]]
REFLECTED = [[-1.0, 0, 0, 0], *I4[1:]]
KEYF = ["--camera", f.CAMERA, "--lens", f.LENS]
BAD_INPUTS = {
    "nan transform": (
        lambda p: ["register", "hand-eye", *KEYF, _transform_json(p, NAN)],
        "invalid transform 'T_flange_cam': contains NaN or infinity",
    ),
    "non-orthonormal": (
        lambda p: ["register", "hand-eye", *KEYF, _transform_json(p, SCALED)],
        "rotation block is not orthonormal",
    ),
    "reflection": (
        lambda p: ["register", "hand-eye", *KEYF, _transform_json(p, REFLECTED)],
        "rotation block is a reflection (det = -1.000)",
    ),
    "wrong shape": (
        lambda p: ["register", "hand-eye", *KEYF, _transform_json(p, I4[:3])],
        "shape is (3, 4), expected (4, 4)",
    ),
    "frames do not fit setup": (
        lambda p: [
            "register",
            "hand-eye",
            *KEYF,
            "--format",
            "tf",
            _file(p, "x.tf", "0 0 0.1 0 0 0 1 base cam\n"),
            "--setup",
            "eye-in-hand",
            "--robot",
            "r",
            "--cell",
            "c",
            *HE_RESIDUALS,
        ],
        "hand-eye setup eye-in-hand needs T_flange_cam, got T_base_cam",
    ),
    "missing residuals": (
        lambda p: [
            "register",
            "intrinsics",
            *KEYF,
            "--format",
            "camera-info",
            _file(p, "c.yaml", _camera_info()),
        ],
        "intrinsics artefact has no residuals (rms_px, views_used, coverage missing)",
    ),
    "missing residuals in json": (
        lambda p: [
            "register",
            "intrinsics",
            *KEYF,
            _file(
                p, "n.json", dump_artefact(f.intrinsics().model_copy(update={"residuals": None}))
            ),
        ],
        "intrinsics artefact has no residuals",
    ),
    "unknown kind": (lambda p: ["show", "lens-cap", *KEYF], "unknown kind 'lens-cap'"),
    "unknown camera": (
        lambda p: ["show", "intrinsics", "--camera", "nope", "--lens", f.LENS],
        f"no intrinsics stream camera=nope lens={f.LENS} in the registry",
    ),
    "unknown lens": (
        lambda p: [
            "activate",
            "intrinsics",
            "--camera",
            f.CAMERA,
            "--lens",
            "nope",
            "--version",
            "1",
            "--reason",
            "x",
        ],
        f"no intrinsics stream camera={f.CAMERA} lens=nope",
    ),
    "unknown version": (
        lambda p: ["activate", "intrinsics", *KEYF, "--version", "9", "--reason", "x"],
        "has no version 9 (versions are 1..1)",
    ),
    "unknown camera for active": (lambda p: ["active", "--camera", "nope"], "no camera nope"),
    "rollback with no earlier version": (
        lambda p: ["rollback", "intrinsics", *KEYF, "--reason", "x"],
        "nothing to roll back",
    ),
    "malformed yaml": (
        lambda p: [
            "register",
            "intrinsics",
            *KEYF,
            "--format",
            "camera-info",
            _file(p, "m.yaml", "image_width: [640\n"),
            "--rms-px",
            "0.2",
        ],
        "m.yaml: malformed YAML at line 2",
    ),
    "truncated yaml": (
        lambda p: [
            "register",
            "intrinsics",
            *KEYF,
            "--format",
            "camera-info",
            _file(p, "t.yaml", _camera_info()[:300]),
            "--rms-px",
            "0.2",
        ],
        "t.yaml: malformed YAML",
    ),
    "truncated opencv yaml": (
        lambda p: [
            "register",
            "intrinsics",
            *KEYF,
            "--format",
            "opencv",
            _file(
                p,
                "t.yml",
                (
                    Path(os.environ.get("CALWATCH_SHARED_DATA", REPO.parent / "shared" / "data"))
                    / CHESS
                ).read_text()[:700]
                if False
                else _opencv_text()[:250],
            ),
        ],
        "t.yml: malformed OpenCV FileStorage: OpenCV's check isMap() failed (truncated",
    ),
    "malformed json": (
        lambda p: ["register", "intrinsics", *KEYF, _file(p, "m.json", '{"calwatch": ')],
        "m.json: malformed JSON at line 1 column 14: Expecting value (truncated?)",
    ),
    "truncated json": (
        lambda p: [
            "register",
            "intrinsics",
            *KEYF,
            _file(p, "t.json", dump_artefact(f.intrinsics())[:200]),
        ],
        "t.json: malformed JSON",
    ),
    "naive --at": (
        lambda p: ["active", "--camera", f.CAMERA, "--at", "2026-12-13T01:00:00"],
        "has no UTC offset",
    ),
}


def _camera_info() -> str:
    from registry.io.camera_info import write_camera_info

    return write_camera_info(f.intrinsics().payload, "c")


def _opencv_text() -> str:
    from registry.io.opencv_storage import write_opencv_storage

    return write_opencv_storage(f.intrinsics().payload, rms_px=0.2)


@pytest.mark.parametrize("case", list(BAD_INPUTS))
def test_bad_input_is_one_line_exit_1_nothing_written(
    case: str, migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    seed = tmp_path / "seed.json"
    seed.write_text(dump_artefact(f.intrinsics()))
    ok(*db, "register", "intrinsics", *KEYF, str(seed))
    before = snapshot(migrated_url)
    build, message = BAD_INPUTS[case]
    r = calwatch(*db, *build(tmp_path))
    assert r.code == 1, r
    assert r.err.startswith("calwatch: error: ") and r.err.count("\n") == 1, r.err
    assert message in r.err
    assert snapshot(migrated_url) == before


def test_unmigrated_and_newer_databases_are_refused(db_url: str, tmp_path: Path) -> None:
    from sqlalchemy import text

    from registry.db.engine import make_engine

    engine = make_engine(db_url)
    with engine.begin() as conn:  # an existing database that was never migrated
        conn.execute(text("CREATE TABLE unrelated (id INTEGER)"))
    src = tmp_path / "i.json"
    src.write_text(dump_artefact(f.intrinsics()))
    for args in (["status"], ["register", "intrinsics", *KEYF, str(src)], ["list"]):
        r = calwatch("--db", db_url, *args)
        assert r.code == 1 and "is not migrated" in r.err and "calwatch db upgrade" in r.err
    assert "needs `calwatch db upgrade`" in ok("--db", db_url, "db", "current")
    head = head_revision()
    assert f"upgraded empty -> {head}" in ok("--db", db_url, "db", "upgrade")
    assert f"already at {head}" in ok("--db", db_url, "db", "upgrade")
    with engine.begin() as conn:
        conn.execute(text("UPDATE alembic_version SET version_num = '0042'"))
    before = snapshot(engine)
    r = calwatch("--db", db_url, "register", "intrinsics", *KEYF, str(src))
    assert r.code == 1 and "revision 0042, newer than this calwatch" in r.err
    assert "newer than this calwatch" in ok("--db", db_url, "db", "current")
    r = calwatch("--db", db_url, "db", "upgrade")
    assert r.code == 1 and "do not run `calwatch db upgrade` with this version" in r.err
    assert snapshot(engine) == before
    engine.dispose()


def test_embedded_default_is_created_by_register_only(tmp_path: Path) -> None:
    env = {"CALWATCH_DATA_DIR": str(tmp_path / "data"), "CALWATCH_DB": None}
    r = calwatch("status", env=env)
    assert r.code == 1 and "does not exist" in r.err and "db upgrade` creates" in r.err, r.err
    assert not (tmp_path / "data").exists()  # a read never creates a file
    src = tmp_path / "i.json"
    src.write_text(dump_artefact(f.intrinsics()))
    r = calwatch("register", "intrinsics", *KEYF, str(src), env=env)
    assert r.code == 0, r.err
    assert (tmp_path / "data" / "calwatch.db").is_file()
    assert f.CAMERA in calwatch("status", env=env).out


def test_missing_config_file_is_an_error(tmp_path: Path) -> None:
    r = calwatch("--config", str(tmp_path / "nope.toml"), "status")
    assert r.code == 1 and "does not exist" in r.err


def test_python_m_cli_subprocess(tmp_path: Path) -> None:
    env = {**os.environ, "CALWATCH_DATA_DIR": str(tmp_path), "PYTHONPATH": str(REPO)}
    env.pop("CALWATCH_DB", None)
    src = tmp_path / "i.json"
    src.write_text(dump_artefact(f.intrinsics()))
    run = [sys.executable, "-m", "cli"]
    reg = subprocess.run(
        [*run, "register", "intrinsics", *KEYF, str(src)],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert reg.returncode == 0, reg.stderr
    assert "version 1" in reg.stdout
    bad = subprocess.run(
        [*run, "rollback", "intrinsics", *KEYF, "--reason", "x"],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 1
    assert bad.stderr.startswith("calwatch: error: nothing to roll back")


def test_grasp_and_fiducial_reference_streams(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    key = ["--camera", f.CAMERA, "--lens", f.LENS]
    ok(
        *db,
        "register",
        "intrinsics",
        *key,
        _file(tmp_path, "i.json", dump_artefact(f.intrinsics())),
    )
    ok(*db, "register", "hand-eye", *key, _file(tmp_path, "h.json", dump_artefact(f.hand_eye())))
    ref = _file(tmp_path, "r.json", dump_artefact(f.fiducial_reference(1, 1)))
    ok(*db, "register", "fiducial-reference", *key, ref)
    line = _file(tmp_path, "g.tf", "0 0 0.02 0 0 0 1 obj grasp\n")
    grasp = [*key, "--part", "bracket-a"]
    r = calwatch(*db, "register", "grasp", *grasp, "--format", "tf", line, "--coverage", "0.5")
    assert r.code == 1 and "--coverage is a intrinsics residual, not grasp" in r.err
    ok(*db, "register", "grasp", *grasp, "--format", "tf", line, "--source", "pick-test",
       "--error-mm", "0.8", "--trials", "20")  # fmt: skip
    assert (
        ok(*db, "export", "grasp", *grasp, "--format", "tf")
        == "0.0 0.0 0.02 0.0 0.0 0.0 1.0 obj grasp\n"
    )
    r = calwatch(*db, "show", "grasp", *key)
    assert r.code == 1 and "a grasp stream needs a part" in r.err
    status = {s["key"]["kind"]: s for s in json.loads(ok(*db, "status", "--json"))}
    assert set(status) == {"intrinsics", "hand-eye", "fiducial-reference", "grasp"}
    assert all(s["stale"] is None for s in status.values())
    ok(
        *db,
        "register",
        "intrinsics",
        *key,
        _file(tmp_path, "i2.json", dump_artefact(f.intrinsics(1201.0))),
    )
    r = calwatch(*db, "status", "--json")
    assert r.code == 10, r.err  # warn: an active calibration is stale
    status = {s["key"]["kind"]: s for s in json.loads(r.out)}
    assert status["fiducial-reference"]["stale"] == "solved with intrinsics v1, active is v2"
    d = json.loads(ok(*db, "diff", "intrinsics", *key, "1", "2", "--json"))
    assert d["d_fx_px"] == pytest.approx(1.0)


def test_opencv_json_export_reimports(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    key = ["--camera", f.CAMERA, "--lens", f.LENS]
    ok(
        *db,
        "register",
        "intrinsics",
        *key,
        _file(tmp_path, "i.json", dump_artefact(f.intrinsics())),
    )
    ok(*db, "export", "intrinsics", *key, "--format", "opencv-json", "-o", str(tmp_path / "o.json"))
    assert (
        json.loads((tmp_path / "o.json").read_text())["camera_matrix"]["type_id"] == "opencv-matrix"
    )
    ok(*db, "register", "intrinsics", *key, "--format", "opencv", str(tmp_path / "o.json"),
       "--coverage", "0.7")  # fmt: skip
    a, b = json.loads(ok(*db, "list", "--json"))
    assert a["artefact"]["payload"] == b["artefact"]["payload"]
    assert (
        a["artefact"]["residuals"] == b["artefact"]["residuals"]
    )  # rms, per-view, views from file


def test_force_needs_a_reason_and_per_view_lists_parse(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    ci = _file(tmp_path, "c.yaml", _camera_info())
    base = ["register", "intrinsics", *KEYF, "--format", "camera-info", ci, "--views-used", "3",
            "--coverage", "0.5"]  # fmt: skip
    r = calwatch(*db, *base, "--rms-px", "0.9", "--force")
    assert r.code == 1 and "--force needs a --reason" in r.err
    assert snapshot(migrated_url) == (0, 0, 0)
    ok(*db, *base, "--rms-px", "0.2", "--per-view-px", "0.1, 0.2,0.3")
    shown = json.loads(ok(*db, "show", "intrinsics", *KEYF, "--json"))
    assert shown["version"]["artefact"]["residuals"]["per_view_px"] == [0.1, 0.2, 0.3]
    r = calwatch(*db, *base, "--rms-px", "-1")
    assert r.code == 1 and "rms_px: Input should be greater than or equal to 0" in r.err


def test_hand_eye_from_a_vendor_pose_row(migrated_url: str, tmp_path: Path) -> None:
    """KUKA preset: mm + A, B, C deg about Z, Y', X''. A = 90 deg turns x_cam onto +y_flange."""
    db = ["--db", migrated_url]
    ok(
        *db,
        "register",
        "intrinsics",
        *KEYF,
        _file(tmp_path, "i.json", dump_artefact(f.intrinsics())),
    )
    row = _file(tmp_path, "x.txt", "# calwatch poses: format=kuka units=mm\n12.5 -40 100 90 0 0\n")
    opts = ["--format", "pose", "--setup", "eye-in-hand", "--robot", "kr10", "--cell", "c",
            *HE_RESIDUALS]  # fmt: skip
    he = ["register", "hand-eye", *KEYF, row, *opts]
    r = calwatch(*db, *he)
    assert r.code == 1 and "needs --pose-format" in r.err
    ok(*db, *he, "--pose-format", "kuka")
    T = json.loads(ok(*db, "show", "hand-eye", *KEYF, "--json"))["version"]["artefact"]
    M = T["payload"]["transform"]["matrix"]
    assert (
        T["payload"]["transform"]["parent"] == "flange" and T["lineage"]["intrinsics_version"] == 1
    )
    assert [M[0][3], M[1][3], M[2][3]] == pytest.approx([0.0125, -0.040, 0.100])
    assert [M[0][0], M[1][0], M[2][0]] == pytest.approx([0.0, 1.0, 0.0], abs=1e-12)
    bad = _file(tmp_path, "y.txt", "1 2 3 4 5 6\n7 8 9 10 11 12\n")
    before = snapshot(migrated_url)
    r = calwatch(*db, "register", "hand-eye", *KEYF, bad, *opts, "--pose-format", "kuka")
    assert r.code == 1 and "expected one pose row, found 2" in r.err
    assert snapshot(migrated_url) == before


def test_diff_hand_eye_in_mm_and_deg(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    ok(
        *db,
        "register",
        "intrinsics",
        *KEYF,
        _file(tmp_path, "i.json", dump_artefact(f.intrinsics())),
    )
    for n, tx in ((1, 0.05), (2, 0.0515)):
        ok(*db, "register", "hand-eye", *KEYF,
           _file(tmp_path, f"h{n}.json", dump_artefact(f.hand_eye(tx=tx))))  # fmt: skip
    d = json.loads(ok(*db, "diff", "hand-eye", *KEYF, "1", "2", "--json"))
    assert d["frames"] == "T_flange_cam"
    assert d["translation_mm"] == pytest.approx(1.5) and d["rotation_deg"] == pytest.approx(0.0)
    assert d["d_translation_mm"] == pytest.approx([1.5, 0.0, 0.0])
    assert d["displacement_at_working_distance_mm"] == pytest.approx(1.5)  # pure translation
    text = ok(*db, "diff", "hand-eye", *KEYF, "1", "2")
    assert "Δt        1.500 mm" in text and "at 0.5 m on the optical axis: 1.500 mm" in text
    r = calwatch(*db, "diff", "hand-eye", *KEYF, "1", "5")
    assert r.code == 1 and "has no version 5" in r.err


def test_unreachable_database_is_one_line_with_the_password_hidden() -> None:
    import socket

    with socket.socket() as sock:  # a port nobody listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    url = f"postgresql+psycopg://calwatch:s3cret@127.0.0.1:{port}/registry"
    for args in (["status"], ["db", "upgrade"], ["db", "current"]):
        r = calwatch("--db", url, *args)
        assert r.code == 1, r
        assert r.err.startswith("calwatch: error: cannot use database ")
        assert "s3cret" not in r.err and "***" in r.err and r.err.count("\n") == 1
