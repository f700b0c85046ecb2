"""calibrate hand-eye as a user runs it: on the virtual cell (ground truth) and on ROS-I data."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

from registry.artefacts import ArtefactKind, HandEyeResiduals, StreamKey
from registry.core.frames import FramedTransform
from registry.core.poses import PoseFormat, Units, pose_from_T
from registry.store import Registry
from tests.cli.helpers import calwatch
from tests.registry.dbs import snapshot

CHARUCO = "charuco:5x7:0.04:0.02:DICT_6X6_250"


@pytest.fixture(autouse=True)
def _own_data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The detection cache lives in the data directory: never the user's, never shared."""
    monkeypatch.setenv("CALWATCH_DATA_DIR", str(tmp_path / "data"))


@pytest.fixture(scope="module")
def sim_sets(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sim")
    r = calwatch(
        "sim",
        "dataset",
        "intrinsics",
        "--target",
        CHARUCO,
        "--views",
        "12",
        "--out",
        str(root / "intr"),
        "--seed",
        "5",
    )
    assert r.code == 0, r.err
    r = calwatch(
        "sim",
        "dataset",
        "hand-eye",
        "--setup",
        "eye-in-hand",
        "--target",
        CHARUCO,
        "--poses",
        "12",
        "--pose-format",
        "kuka",
        "--units",
        "mm",
        "--robot-noise-mm",
        "0.05",
        "--robot-noise-deg",
        "0.01",
        "--out",
        str(root / "he"),
        "--seed",
        "6",
    )
    assert r.code == 0, r.err
    return root


def test_virtual_cell_end_to_end_recovers_x_and_records_lineage(
    sim_sets: Path, migrated_url: str, tmp_path: Path
) -> None:
    intr = calwatch(
        "--db",
        migrated_url,
        "calibrate",
        "intrinsics",
        "--camera",
        "SIM",
        "--lens",
        "L",
        "--target",
        CHARUCO,
        "--images",
        str(sim_sets / "intr"),
        "--register",
        "--report",
        str(tmp_path / "intr.html"),
        "--json",
        "--workers",
        "2",
    )
    assert intr.code == 0, intr.err
    he = sim_sets / "he"
    r = calwatch(
        "--db",
        migrated_url,
        "calibrate",
        "hand-eye",
        "--camera",
        "SIM",
        "--lens",
        "L",
        "--setup",
        "eye-in-hand",
        "--target",
        CHARUCO,
        "--images",
        str(he),
        "--poses",
        str(he / "poses.csv"),
        "--pose-format",
        "kuka",
        "--units",
        "mm",
        "--robot-noise-mm",
        "0.05",
        "--robot-noise-deg",
        "0.01",
        "--register",
        "--report",
        str(tmp_path / "he.html"),
        "--json",
        "--workers",
        "2",
    )
    assert r.code == 0, r.err
    out = json.loads(r.out)
    # Both reports carry their provenance: date, versions of calwatch and OpenCV, target,
    # dataset hash, the registered version and (hand-eye) the intrinsics version used.
    for name, data, extra in (
        ("intr.html", json.loads(intr.out), []),
        ("he.html", out, ["intrinsics version 1 of SIM/L (registry)", "Verdict: good — "]),
    ):
        text = (tmp_path / name).read_text()
        short = data["registered"]["content_hash"].removeprefix("sha256:")[:12]
        for needle in [
            "report date (UTC)",
            "calwatch ",
            f"opencv {cv2.__version__}",
            CHARUCO,
            data["dataset_hash"],
            f"version 1 {short} (active, activated)",
            *extra,
        ]:
            assert needle in text, (name, needle)
    assert {m["method"] for m in out["methods"]} >= {
        "tsai",
        "park",
        "horaud",
        "andreff",
        "daniilidis",
        "shah",
        "li",
    }
    assert out["registered"]["activated"]
    truth = FramedTransform.from_dict(json.loads((he / "ground_truth.json").read_text())["X"])
    X = FramedTransform.from_dict(out["transform"])
    dt, dr = X.distance_to(truth)
    assert dt < 1.5e-3 and np.degrees(dr) < 0.1
    with Registry.open(migrated_url) as reg:
        v = reg.active(StreamKey(kind=ArtefactKind.HAND_EYE, camera="SIM", lens="L"))
        assert v is not None and v.artefact.lineage.intrinsics_version == 1
        assert v.provenance.dataset_hash == out["dataset_hash"]
        # The refined X's predicted uncertainty is recorded with it (largest axis).
        res = v.artefact.residuals
        assert out["selected"]["method"] == "refined"
        assert res.x_sigma_mm == max(out["refinement"]["x_sigma_mm"]) > 0  # type: ignore[union-attr]
        assert res.x_sigma_deg == max(out["refinement"]["x_sigma_deg"]) > 0  # type: ignore[union-attr]
        # calwatch calibrated the intrinsics: their stored covariance is in X's sigma, and the
        # split (bound without intrinsics, intrinsics share) is recorded with the artefact.
        assert isinstance(res, HandEyeResiduals)
        assert out["refinement"]["intrinsics_source"] == res.intrinsics_covariance == "stored"
        assert res.x_sigma_bound_mm == max(out["refinement"]["x_sigma_data_mm"])
        assert res.x_sigma_intrinsics_mm == max(out["refinement"]["x_sigma_intrinsics_mm"]) > 0
        assert res.x_sigma_bound_mm is not None and res.x_sigma_bound_mm <= res.x_sigma_mm  # type: ignore[operator]
    intr_cov = json.loads(intr.out)["covariance"]
    assert len(intr_cov) == 9 and intr_cov[0][0] > 0
    # The same intrinsics as a calwatch JSON file carry their covariance: --intrinsics FILE
    # gives the same sigma as the registered version (not a K with no share in X's sigma).
    exported = tmp_path / "intrinsics.json"
    e = calwatch(
        "--db",
        migrated_url,
        "export",
        "intrinsics",
        "--camera",
        "SIM",
        "--lens",
        "L",
        "--format",
        "calwatch-json",
        "-o",
        str(exported),
    )
    assert e.code == 0, e.err
    f = _solve_cli(he, he / "poses.csv", "kuka", "mm", intrinsics=exported)
    assert f.code == 0, f.err
    from_file = json.loads(f.out)["refinement"]
    assert from_file["intrinsics_source"] == "stored"
    np.testing.assert_allclose(from_file["x_sigma_mm"], out["refinement"]["x_sigma_mm"], rtol=1e-9)
    html = (tmp_path / "he.html").read_text()
    assert "bound without intrinsics" in html and "intrinsics covariance stored" in html
    b = calwatch(
        "--db",
        migrated_url,
        "budget",
        "--camera",
        "SIM",
        "--lens",
        "L",
        "--distance-m",
        "0.5",
        "--robot-repeatability-mm",
        "0.05",
        "--json",
    )
    assert b.code == 0, b.err
    budget = json.loads(b.out)
    assert budget["hand_eye_version"] == 1 and budget["intrinsics_version"] == 1
    assert budget["quote"].startswith("±") and "at 500 mm" in budget["quote"]
    assert 0 < budget["tolerance_3sigma_mm"] < 5.0


def test_millimetres_declared_as_metres_are_refused(sim_sets: Path, tmp_path: Path) -> None:
    he = sim_sets / "he"
    # The file's header says mm; strip it so the wrong declaration is not caught by the header.
    rows = tmp_path / "poses.csv"
    rows.write_text("\n".join((he / "poses.csv").read_text().splitlines()[1:]) + "\n")
    r = _solve_cli(he, rows, "kuka", "m")
    assert r.code == 11  # alarm: error diagnostics, a verdict against (cli/exit_codes.py)
    codes = {d["code"]: d for d in json.loads(r.out)["diagnostics"]}
    assert codes["units-mismatch"]["severity"] == "error"
    assert "1000" in codes["units-mismatch"]["message"]
    r = _solve_cli(he, rows, "fanuc", "mm")
    assert r.code == 11
    codes = {d["code"]: d for d in json.loads(r.out)["diagnostics"]}
    assert "rotation-convention-mismatch" in codes
    assert "kuka" in codes["rotation-convention-mismatch"]["message"]


def test_ros_industrial_dataset_meets_the_published_acceptance(
    shared_data: Path, tmp_path: Path
) -> None:
    report = tmp_path / "he.html"
    r = calwatch(
        "calibrate",
        "hand-eye",
        "--dataset",
        str(shared_data / "industrial_calibration_test_set_charuco"),
        "--report",
        str(report),
        "--json",
        "--workers",
        "2",
    )
    assert r.code == 0, r.err
    out = json.loads(r.out)
    res = out["residuals"]
    # examples/extrinsic_hand_eye.cpp: RMS per point / 2 < 1.5 px; camera->target vs PnP
    # < 6 mm and < 1.5 deg; views 2 and 15 (6-9 corners) rejected as weak.
    assert res["reprojection_rms_px"] / 2 < 1.5
    assert res["cam_target_vs_pnp_mean_mm"] < 6.0
    assert res["cam_target_vs_pnp_mean_deg"] < 1.5
    assert {s["index"] for s in out["rejected_samples"]} == {2, 15}
    assert out["transform"]["parent"] == "base" and out["transform"]["child"] == "cam"
    html = report.read_text()
    assert html.count("data:image/png;base64,") == 4
    # What the noise estimate found, stated vs estimated vs used, and the held-out figures of
    # the selected X beside the best method's: in the JSON and the report.
    ref = out["refinement"]
    for key, stated in (("robot_noise_mm", 0.1), ("robot_noise_deg", 0.02)):
        assert ref[key]["stated"] == stated and ref[key]["estimated"] > 0, ref[key]
        assert not ref[key]["pinned"]
    assert ref["corner_noise_px"]["used"] > 0
    assert "derived from the 14 hand-eye views" in ref["intrinsics_covariance"]
    assert max(ref["x_sigma_mm"]) >= max(ref["x_sigma_data_mm"])
    hold = out["holdout"]
    assert hold["selected"]["name"] == out["selected"]["method"]
    assert hold["selected"]["rms_px"] <= hold["best_method"]["rms_px"] or (
        "within the noise" in out["selected"]["reason"]
    )
    assert "held-out RMS px" in html and "estimated" in html


def test_pinned_robot_noise_is_used_as_stated_and_shown(shared_data: Path) -> None:
    r = calwatch(
        "calibrate",
        "hand-eye",
        "--dataset",
        str(shared_data / "industrial_calibration_test_set_charuco"),
        "--robot-noise-mm",
        "0.2",
        "--robot-noise-deg",
        "0.05",
        "--pin-robot-noise",
        "--workers",
        "2",
    )
    assert r.code == 0, r.err
    rows = {
        name: next(line.split() for line in r.out.splitlines() if line.startswith(name))
        for name in ("robot translation [mm]", "robot rotation [deg]")
    }
    # columns: name (3 words), stated, estimated, used, redundancy / rows (3), note
    assert rows["robot translation [mm]"][3:6] == ["0.2", "0.2", "0.2"]
    assert rows["robot rotation [deg]"][3:6] == ["0.05", "0.05", "0.05"]
    assert all(row[-1] == "pinned" for row in rows.values())
    assert "held-out RMS px" in r.out and "intrinsics share" in r.out


def test_register_without_registered_intrinsics_writes_nothing(
    shared_data: Path, migrated_url: str
) -> None:
    before = snapshot(migrated_url)
    r = calwatch(
        "--db",
        migrated_url,
        "calibrate",
        "hand-eye",
        "--dataset",
        str(shared_data / "industrial_calibration_test_set_charuco"),
        "--camera",
        "C",
        "--lens",
        "L",
        "--register",
    )
    assert r.code == 1 and "--register needs registered intrinsics (lineage)" in r.err
    assert snapshot(migrated_url) == before


def test_hand_eye_force_needs_a_reason_and_error_diagnostics_block(
    sim_sets: Path, migrated_url: str, tmp_path: Path
) -> None:
    db = ["--db", migrated_url]
    intr = calwatch(*db, "calibrate", "intrinsics", "--camera", "SIM", "--lens", "L",
                    "--target", CHARUCO, "--images", str(sim_sets / "intr"), "--register",
                    "--workers", "2")  # fmt: skip
    assert intr.code == 0, intr.err
    he = sim_sets / "he"
    rows = tmp_path / "poses.csv"  # mm declared as m: units-mismatch, an error diagnostic
    rows.write_text("\n".join((he / "poses.csv").read_text().splitlines()[1:]) + "\n")
    base = [*db, "calibrate", "hand-eye", "--camera", "SIM", "--lens", "L", "--setup",
            "eye-in-hand", "--target", CHARUCO, "--images", str(he), "--poses", str(rows),
            "--pose-format", "kuka", "--units", "m", "--register", "--workers", "2"]  # fmt: skip
    before = snapshot(migrated_url)
    r = calwatch(*base, "--force")
    assert r.code == 1 and "--force needs a --reason" in r.err
    r = calwatch(*base)
    assert r.code == 11 and "error diagnostics (" in r.err and "nothing registered" in r.err
    assert snapshot(migrated_url) == before
    why = "units checked against the controller by hand"
    r = calwatch(*base, "--force", "--reason", why)
    assert r.code == 0, r.err
    key = StreamKey(kind=ArtefactKind.HAND_EYE, camera="SIM", lens="L")
    with Registry.open(migrated_url) as reg:
        (event,) = reg.history(key)
        assert event.reason == why
        v = reg.get(key, 1)
        assert v.provenance.reason == why and v.artefact.lineage.intrinsics_version == 1


def _solve_cli(
    he: Path, poses: Path, fmt: str, units: str, *extra: str, intrinsics: Path | None = None
) -> Any:
    """calibrate hand-eye on the generated set ``he`` with its true intrinsics.json (or the
    ``intrinsics`` file)."""
    return calwatch(
        "calibrate",
        "hand-eye",
        "--setup",
        "eye-in-hand",
        "--target",
        CHARUCO,
        "--images",
        str(he),
        "--poses",
        str(poses),
        "--pose-format",
        fmt,
        "--units",
        units,
        "--intrinsics",
        str(intrinsics or he / "intrinsics.json"),
        "--robot-noise-mm",
        "0.05",
        "--robot-noise-deg",
        "0.01",
        "--json",
        "--workers",
        "2",
        *extra,
    )


def _solve(he: Path, poses: Path, fmt: str, units: str, *extra: str) -> dict[str, Any]:
    r = _solve_cli(he, poses, fmt, units, *extra)
    assert r.code == 0, r.err
    out: dict[str, Any] = json.loads(r.out)
    return out


def test_a_directory_of_one_pose_per_file_solves_like_the_pose_file(
    sim_sets: Path, tmp_path: Path
) -> None:
    """Recording tools often write one file per pose: a 4x4 matrix as four lines of four, or a
    JSON object. Files pair with the images in natural order (pose_2 before pose_10)."""
    he = sim_sets / "he"
    truth = json.loads((he / "ground_truth.json").read_text())
    reported = [np.array(v["T_base_flange_reported"]["matrix"]) for v in truth["views"]]
    matrices, quats = tmp_path / "matrices", tmp_path / "quats"
    matrices.mkdir()
    quats.mkdir()
    for i, T in enumerate(reported):
        rows = [" ".join(repr(float(v)) for v in row) for row in T]
        (matrices / f"pose_{i}.txt").write_text("# T_base_flange, metres\n" + "\n".join(rows))
        q = pose_from_T(T, PoseFormat.from_name("xyz-quat-wxyz"), Units.MM)
        (quats / f"pose_{i}.json").write_text(json.dumps({"pose": list(q)}))
    reference = _solve(he, he / "poses.csv", "kuka", "mm")
    for directory, fmt, units in ((matrices, "matrix", "m"), (quats, "xyz-quat-wxyz", "mm")):
        out = _solve(he, directory, fmt, units)
        X = FramedTransform.from_dict(out["transform"])
        dt, dr = X.distance_to(FramedTransform.from_dict(reference["transform"]))
        assert dt < 1e-6 and dr < 1e-6, (directory, dt, dr)
    # One pose file fewer than images: refused, naming both counts.
    (matrices / "pose_11.txt").unlink()
    r = _solve_cli(he, matrices, "matrix", "m")
    assert r.code != 0 and "12 images but 11 pose files in" in r.err, r.err


def test_corner_space_undistorted_solves_and_has_its_own_cached_detections(
    sim_sets: Path,
) -> None:
    """``--corner-space undistorted`` refines the corners in patches undistorted with the
    intrinsics: another X (near the truth), another dataset hash, and detections cached apart
    from the image-space ones (a rerun reuses its own, never the other space's)."""
    he = sim_sets / "he"
    truth = FramedTransform.from_dict(json.loads((he / "ground_truth.json").read_text())["X"])
    image = _solve(he, he / "poses.csv", "kuka", "mm", "--corner-space", "image")
    undist = _solve(he, he / "poses.csv", "kuka", "mm", "--corner-space", "undistorted")
    assert undist["detection_cache"]["reused"] == 0  # image-space entries are not reused
    again = _solve(he, he / "poses.csv", "kuka", "mm", "--corner-space", "undistorted")
    assert again["detection_cache"]["reused"] == 12
    assert again["transform"] == undist["transform"]
    assert undist["dataset_hash"] != image["dataset_hash"]
    X_img = FramedTransform.from_dict(image["transform"])
    X_und = FramedTransform.from_dict(undist["transform"])
    dt, _ = X_und.distance_to(X_img)
    assert dt > 1e-7  # the corners, hence X, changed
    for X in (X_img, X_und):
        dt, dr = X.distance_to(truth)
        assert dt < 2e-3 and np.degrees(dr) < 0.1, (dt, np.degrees(dr))
    r = _solve_cli(he, he / "poses.csv", "kuka", "mm", "--corner-space", "rectified")
    assert r.code == 2 and "'rectified' is not one of 'image', 'undistorted'" in r.err, r.err
