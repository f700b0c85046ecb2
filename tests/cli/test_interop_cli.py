"""``calwatch import`` / ``export`` of ROS-ecosystem files as a user runs them (SQLite and
PostgreSQL): imported versions are graded imported-unmeasured and flagged until measured;
exports name frames by the cell's TF names; ``--format pose`` writes a pose row or refuses.

Fixture layouts and their sources are in ``tests/registry/io/test_ros_interop.py``; the
camera_info below is camera_calibration_parsers' layout (``parse_yml.cpp``: image_width,
image_height, camera_name, camera_matrix, distortion_model, distortion_coefficients,
rectification_matrix, projection_matrix).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from registry.artefacts import Artefact, HandEyePayload
from registry.core.rotations import R_from_q_xyzw
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.registry import factories as f
from tests.registry.dbs import snapshot
from tests.registry.io.test_ros_interop import EASY_HANDEYE2_EIH, MOVEIT_LAUNCH

KEY = ["--camera", f.CAMERA, "--lens", f.LENS]
CAMERA_INFO = """\
image_width: 1280
image_height: 960
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [1200.5, 0, 640.25, 0, 1201.75, 480.5, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.12, 0.03, 0.0001, -0.0002, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [1200.5, 0, 640.25, 0, 0, 1201.75, 480.5, 0, 0, 0, 1, 0]
"""
HE = ["--robot", "ur10e", "--cell", "cell-3"]


def ok(*args: str) -> str:
    r = calwatch(*args)
    assert r.code == 0, (args, r.err)
    return r.out


def _imported(db: list[str], tmp_path: Path) -> None:
    (tmp_path / "camera.yaml").write_text(CAMERA_INFO)
    (tmp_path / "my_eih_calib.calib").write_text(EASY_HANDEYE2_EIH)
    out = ok(
        *db, "import", "intrinsics", *KEY, "--format", "camera-info", str(tmp_path / "camera.yaml")
    )
    assert "gates imported-unmeasured; active" in out
    out = ok(*db, "import", "hand-eye", *KEY, *HE, "--format", "easy-handeye",
             str(tmp_path / "my_eih_calib.calib"))  # fmt: skip
    assert "gates imported-unmeasured; active" in out
    assert "flange=tool0, cam=camera_color_optical_frame" in out


def test_imported_versions_are_unmeasured_until_commissioned(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    _imported(db, tmp_path)
    status = json.loads(ok(*db, "status", "--json"))
    flags = {s["key"]["kind"]: s["unmeasured"] for s in status}
    assert "imported from camera_info" in flags["intrinsics"]
    assert "imported from easy_handeye2" in flags["hand-eye"]
    assert "UNMEASURED: imported from easy_handeye2" in ok(*db, "status")
    assert "UNMEASURED: imported from camera_info" in ok(*db, "active", "--camera", f.CAMERA)
    shown = json.loads(ok(*db, "show", "hand-eye", *KEY, "--json"))
    res = shown["version"]["artefact"]["residuals"]
    assert res["unmeasured"] is True and "consistency_mean_mm" in res["unknown"]
    T = np.array(shown["version"]["artefact"]["payload"]["transform"]["matrix"])
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.02, 0.3])
    # A fiducial commissioned through both measures them: the flags go.
    with Registry.open(migrated_url) as reg:
        reg.register(f.fiducial_reference(1, 1), reason="commissioning")
    status = json.loads(ok(*db, "status", "--json"))
    assert all(s["unmeasured"] is None for s in status), status


def test_unmeasured_flag_stays_after_a_commissioning_through_another_version(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    with Registry.open(migrated_url) as reg:
        reg.register(f.intrinsics())
        reg.register(f.hand_eye())
        reg.register(f.fiducial_reference(1, 1))
    (tmp_path / "x.calib").write_text(EASY_HANDEYE2_EIH)
    ok(*db, "import", "hand-eye", *KEY, *HE, "--format", "easy-handeye", str(tmp_path / "x.calib"))
    r = calwatch(*db, "status", "--json")
    # The fiducial reference was measured through hand-eye v1: stale now, so status warns (10).
    assert r.code == 10, r.err
    status = {s["key"]["kind"]: s for s in json.loads(r.out)}
    assert status["fiducial-reference"]["stale"]
    assert status["hand-eye"]["active"] == 2
    assert "easy_handeye2" in status["hand-eye"]["unmeasured"]
    assert status["intrinsics"]["unmeasured"] is None


def test_import_registers_through_the_policy_lineage_and_reason(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    calib = tmp_path / "my_eih_calib.calib"
    calib.write_text(EASY_HANDEYE2_EIH)
    he = [*db, "import", "hand-eye", *KEY, *HE, "--format", "easy-handeye", str(calib)]
    r = calwatch(*he)  # a hand-eye descends from the active intrinsics: there are none
    assert r.code == 1 and "no active intrinsics for camera" in r.err
    assert "--intrinsics-version" in r.err
    assert snapshot(migrated_url) == (0, 0, 0)
    (tmp_path / "camera.yaml").write_text(CAMERA_INFO)
    ok(*db, "import", "intrinsics", *KEY, "--format", "camera-info", str(tmp_path / "camera.yaml"))
    ok(*he)
    ok(*he, "--reason", "from the integrator's laptop")
    with Registry.open(migrated_url) as reg:
        first, second = reg.versions(f.key("hand-eye"))
    assert first.provenance.reason == "imported from my_eih_calib.calib (easy-handeye)"
    assert second.provenance.reason == "from the integrator's laptop"
    assert first.artefact.lineage.intrinsics_version == 1


def test_register_still_refuses_a_camera_info_without_residuals(
    migrated_url: str, tmp_path: Path
) -> None:
    (tmp_path / "c.yaml").write_text(CAMERA_INFO)
    r = calwatch("--db", migrated_url, "register", "intrinsics", *KEY, "--format", "camera-info",
                 str(tmp_path / "c.yaml"))  # fmt: skip
    assert r.code == 1 and "has no residuals" in r.err
    r = calwatch("--db", migrated_url, "register", "hand-eye", *KEY, "--format", "easy-handeye",
                 str(tmp_path / "c.yaml"))  # fmt: skip
    assert r.code == 2 and "easy-handeye" in r.err
    r = calwatch("--db", migrated_url, "import", "hand-eye", *KEY, "--format", "camera-info",
                 str(tmp_path / "c.yaml"))  # fmt: skip
    assert r.code == 1 and "import reads hand-eye from easy-handeye, moveit" in r.err
    assert "not hand-eye from camera-info" in r.err
    assert snapshot(migrated_url) == (0, 0, 0)


def test_moveit_import_needs_the_setup_and_writes_nothing_without_it(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    with Registry.open(migrated_url) as reg:
        reg.register(f.intrinsics())
    (tmp_path / "camera.launch").write_text(MOVEIT_LAUNCH)
    before = snapshot(migrated_url)
    r = calwatch(
        *db, "import", "hand-eye", *KEY, *HE, "--format", "moveit", str(tmp_path / "camera.launch")
    )
    assert r.code == 1 and "pass --setup eye-in-hand|eye-to-hand" in r.err
    assert snapshot(migrated_url) == before
    out = ok(*db, "import", "hand-eye", *KEY, *HE, "--format", "moveit", "--setup", "eye-to-hand",
             str(tmp_path / "camera.launch"))  # fmt: skip
    assert "base=base_link" in out
    (tmp_path / "body.launch").write_text(
        MOVEIT_LAUNCH.replace("camera_color_optical_frame", "camera_link")
    )
    r = calwatch(*db, "import", "hand-eye", *KEY, *HE, "--format", "moveit", "--setup",
                 "eye-to-hand", str(tmp_path / "body.launch"))  # fmt: skip
    assert r.code == 0 and "camera frame 'camera_link' is not named *optical*" in r.err


def _round_trip(db: list[str], tmp_path: Path, fmt: str, *extra: str) -> None:
    """export -> import -> export gives the same X to 1e-12."""
    first = json.loads(ok(*db, "show", "hand-eye", *KEY, "--json"))["version"]
    out = tmp_path / f"x.{fmt}"
    ok(*db, "export", "hand-eye", *KEY, "--format", fmt, "-o", str(out))
    ok(*db, "import", "hand-eye", *KEY, *HE, "--format", fmt, *extra, str(out))
    again = json.loads(ok(*db, "show", "hand-eye", *KEY, "--json"))["version"]
    assert again["version"] == first["version"] + 1
    a = np.array(first["artefact"]["payload"]["transform"]["matrix"])
    b = np.array(again["artefact"]["payload"]["transform"]["matrix"])
    np.testing.assert_allclose(b, a, atol=1e-12, rtol=0)


def test_every_ros_format_round_trips_through_the_cli(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    _imported(db, tmp_path)
    _round_trip(db, tmp_path, "easy-handeye")
    _round_trip(db, tmp_path, "moveit", "--setup", "eye-in-hand")
    _round_trip(db, tmp_path, "ros2-launch", "--setup", "eye-in-hand")
    config = tmp_path / "names.toml"
    config.write_text('[registry]\ntf_flange_frame = "tool0"\ntf_cam_frame = "cam_optical"\n')
    _round_trip([*db, "--config", str(config)], tmp_path, "tf", "--setup", "eye-in-hand")
    shown = json.loads(ok(*db, "show", "hand-eye", *KEY, "--json"))["version"]
    frames = shown["artefact"]["residuals"]["frames"]
    assert frames == [["flange", "tool0"], ["cam", "cam_optical"]]


def test_exports_name_frames_by_config_and_options(migrated_url: str, tmp_path: Path) -> None:
    db = ["--db", migrated_url]
    _imported(db, tmp_path)
    config = tmp_path / "calwatch.toml"
    config.write_text(
        '[registry]\ntf_flange_frame = "tool0"\ntf_cam_frame = "camera_color_optical_frame"\n'
    )
    line = ok(*db, "export", "hand-eye", *KEY, "--format", "tf")
    assert line.split()[7:] == ["flange", "cam"]
    line = ok(*db, "--config", str(config), "export", "hand-eye", *KEY, "--format", "tf")
    assert line.split()[7:] == ["tool0", "camera_color_optical_frame"]
    line = ok(*db, "--config", str(config), "export", "hand-eye", *KEY, "--format", "tf",
              "--parent-frame", "ur_tool0", "--child-frame", "cam_left")  # fmt: skip
    assert line.split()[7:] == ["ur_tool0", "cam_left"]
    x, y, z, qx, qy, qz, qw = (float(v) for v in line.split()[:7])
    np.testing.assert_allclose([x, y, z], [0.1, 0.02, 0.3], atol=1e-15)
    np.testing.assert_allclose(R_from_q_xyzw([qx, qy, qz, qw]) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    launch = ok(*db, "--config", str(config), "export", "hand-eye", *KEY, "--format", "moveit")
    assert "base_link" not in launch and "tool0 camera_color_optical_frame" in launch
    per_camera = tmp_path / "cameras.toml"
    per_camera.write_text(
        f'[registry]\ntf_cam_frame = "cam_default"\n'
        f'[registry.tf_cam_frames]\n"{f.CAMERA}" = "left_optical"\nother = "right_optical"\n'
    )
    line = ok(*db, "--config", str(per_camera), "export", "hand-eye", *KEY, "--format", "tf")
    assert line.split()[7:] == ["flange", "left_optical"]
    twice = tmp_path / "twice.toml"
    twice.write_text(f'[registry.tf_cam_frames]\n"{f.CAMERA}" = "cam"\nother = "cam"\n')
    r = calwatch(*db, "--config", str(twice), "export", "hand-eye", *KEY, "--format", "tf")
    assert r.code == 1 and "named for several cameras" in r.err
    bad = tmp_path / "bad.toml"
    bad.write_text('[registry]\ntf_cam_frame = "camera optical"\n')
    r = calwatch(*db, "--config", str(bad), "export", "hand-eye", *KEY, "--format", "tf")
    assert r.code == 1 and "tf_cam_frame" in r.err


def test_export_pose_writes_the_row_and_refuses_intrinsics(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    with Registry.open(migrated_url) as reg:
        reg.register(f.intrinsics())
        reg.register(f.hand_eye())
    r = calwatch(*db, "export", "intrinsics", *KEY, "--format", "pose", "--pose-format", "ur")
    assert r.code == 1 and "--format pose exports hand-eye and grasp, not intrinsics" in r.err
    assert "camera_matrix" not in r.out
    r = calwatch(*db, "export", "hand-eye", *KEY, "--format", "pose")
    assert r.code == 1 and "--format pose needs --pose-format" in r.err
    text = ok(
        *db,
        "export",
        "hand-eye",
        *KEY,
        "--format",
        "pose",
        "--pose-format",
        "xyz-quat-wxyz",
        "--units",
        "m",
    )
    row = [float(v) for v in text.strip().splitlines()[-1].split(",")]
    np.testing.assert_allclose(row, [0.05, 0.0, 0.1, S2, 0.0, 0.0, S2], atol=1e-15)
    out = tmp_path / "x.csv"
    ok(*db, "export", "hand-eye", *KEY, "--format", "pose", "--pose-format", "kuka", "-o", str(out))
    args = ["register", "hand-eye", *KEY, "--format", "pose", "--pose-format", "kuka",
            "--setup", "eye-in-hand", *HE, str(out)]  # fmt: skip
    ok(*db, *args, *HE_RESIDUALS)
    with Registry.open(migrated_url) as reg:
        a, b = (v.artefact for v in reg.versions(f.key("hand-eye")))
    _same_X(a, b)


S2 = 0.7071067811865476
HE_RESIDUALS = [
    f"--{name.replace('_', '-')}={value}"
    for name, value in f.hand_eye_residuals().model_dump(exclude={"kind"}).items()
    if value is not None
]


def _same_X(a: Artefact, b: Artefact) -> None:
    assert isinstance(a.payload, HandEyePayload) and isinstance(b.payload, HandEyePayload)
    np.testing.assert_allclose(b.payload.transform.matrix, a.payload.transform.matrix, atol=1e-12)


def test_a_measured_version_clears_the_flag_and_budget_refuses_unmeasured(
    migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    with Registry.open(migrated_url) as reg:
        reg.register(f.intrinsics())
    (tmp_path / "x.calib").write_text(EASY_HANDEYE2_EIH)
    ok(*db, "import", "hand-eye", *KEY, *HE, "--format", "easy-handeye", str(tmp_path / "x.calib"))
    shown = json.loads(ok(*db, "show", "hand-eye", *KEY, "--json"))
    assert "easy_handeye2" in shown["unmeasured"]
    r = calwatch(*db, "budget", *KEY, "--distance-m", "0.5")
    assert r.code == 1 and "imported from easy_handeye2" in r.err and "measure it" in r.err
    with Registry.open(migrated_url) as reg:
        reg.register(f.hand_eye(), reason="calibrate hand-eye")
    shown = json.loads(ok(*db, "show", "hand-eye", *KEY, "--json"))
    assert shown["unmeasured"] is None and shown["version"]["version"] == 2
    assert "UNMEASURED" not in ok(*db, "status")
