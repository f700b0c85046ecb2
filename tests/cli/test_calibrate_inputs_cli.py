"""calibrate as a new user meets it: pose files from recording tools, detections reused between
the two commands, and messages that say what to do next."""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import pytest

from registry.core.frames import FramedTransform
from tests.cli.helpers import Result, calwatch

CHARUCO = "charuco:5x7:0.04:0.02:DICT_6X6_250"
VIEWS = 8


@pytest.fixture(autouse=True)
def data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Each test its own data directory (and so its own detection cache)."""
    d = tmp_path / "data"
    monkeypatch.setenv("CALWATCH_DATA_DIR", str(d))
    monkeypatch.delenv("CALWATCH_DB", raising=False)
    return d


@pytest.fixture(scope="module")
def he(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sim") / "he"
    r = calwatch(
        *("sim", "dataset", "hand-eye", "--setup", "eye-in-hand", "--target", CHARUCO),
        *("--poses", str(VIEWS), "--pose-format", "kuka", "--units", "mm"),
        *("--robot-noise-mm", "0.05", "--robot-noise-deg", "0.01", "--out", str(out)),
        *("--seed", "21"),
    )
    assert r.code == 0, r.err
    return out


def _hand_eye(he: Path, *extra: str, poses: Path | None = None, target: str = CHARUCO) -> Result:
    return calwatch(
        *("calibrate", "hand-eye", "--setup", "eye-in-hand", "--target", target),
        *("--images", str(he), "--poses", str(poses or he / "poses.csv")),
        *("--pose-format", "kuka", "--units", "mm", "--intrinsics", str(he / "intrinsics.json")),
        *("--workers", "2", "--json", *extra),
    )


def _x(r: Result) -> FramedTransform:
    assert r.code == 0, r.err
    out: dict[str, Any] = json.loads(r.out)
    return FramedTransform.from_dict(out["transform"])


def test_hand_eye_after_intrinsics_reuses_every_detection(he: Path, data_dir: Path) -> None:
    intr = calwatch(
        *("calibrate", "intrinsics", "--camera", "S", "--lens", "L", "--target", CHARUCO),
        *("--images", str(he), "--workers", "2", "--json"),
    )
    assert intr.code == 0, intr.err
    assert json.loads(intr.out)["detection_cache"]["detected"] == VIEWS
    warm = _hand_eye(he)
    cache = json.loads(warm.out)["detection_cache"]
    assert cache["reused"] == VIEWS and cache["detected"] == 0
    assert cache["directory"] == str(data_dir / "detections")
    cold = _hand_eye(he, "--no-detection-cache")
    assert "detection_cache" not in json.loads(cold.out)
    assert _x(warm).matrix.tolist() == _x(cold).matrix.tolist()  # the same corners, exactly
    text = calwatch(
        *("calibrate", "hand-eye", "--setup", "eye-in-hand", "--target", CHARUCO),
        *("--images", str(he), "--poses", str(he / "poses.csv"), "--pose-format", "kuka"),
        *("--intrinsics", str(he / "intrinsics.json"), "--workers", "2"),
    )
    assert f"detections: {VIEWS} of {VIEWS} images reused from" in text.err


def test_a_pose_table_keyed_by_image_name_solves_like_the_plain_file(
    he: Path, tmp_path: Path
) -> None:
    """A recording tool's CSV: a header, the image name first (with its folder), CRLF, rows in
    the order the tool wrote them rather than the images' order."""
    rows = (he / "poses.csv").read_text().splitlines()[2:]  # after the header comment and names
    assert len(rows) == VIEWS
    images = sorted(p.name for p in he.glob("*.png"))
    named = [f'"captures/{name}",{row}' for name, row in zip(images, rows, strict=True)]
    random.Random(4).shuffle(named)
    table = tmp_path / "robot_log.csv"
    table.write_bytes(("image,X,Y,Z,A,B,C\r\n" + "\r\n".join(named) + "\r\n").encode())
    plain, by_name = _hand_eye(he), _hand_eye(he, poses=table)
    assert json.loads(plain.out)["poses_paired"] == "in order"
    assert json.loads(by_name.out)["poses_paired"] == "by name"
    reference, keyed = _x(plain), _x(by_name)
    dt, dr = keyed.distance_to(reference)
    assert dt < 1e-9 and dr < 1e-9
    # One image's row renamed: refused, naming the image left over and the stray pose.
    table.write_text(table.read_text().replace(images[3], "extra_999.png"))
    r = _hand_eye(he, poses=table)
    assert r.code == 1
    assert f"images without a pose: {images[3]}" in r.err
    assert "poses without an image: captures/extra_999.png" in r.err


def test_hand_eye_before_intrinsics_says_what_to_run(he: Path, migrated_url: str) -> None:
    args = (
        *("calibrate", "hand-eye", "--camera", "S1", "--lens", "L1", "--setup", "eye-in-hand"),
        *("--target", CHARUCO, "--images", str(he), "--poses", str(he / "poses.csv")),
        *("--pose-format", "kuka"),
    )
    want = (
        "no intrinsics for camera S1 lens L1: run `calwatch calibrate intrinsics --camera S1 "
        "--lens L1 --target SPEC --images DIR --register`, or pass `--intrinsics FILE`"
    )
    fresh = calwatch(*args)  # a fresh machine: no registry yet
    assert fresh.code == 1 and want in fresh.err, fresh.err
    empty = calwatch("--db", migrated_url, *args)  # a registry without this camera
    assert empty.code == 1 and want in empty.err, empty.err
    stored = calwatch(
        *("--db", migrated_url, "calibrate", "intrinsics", "--camera", "S1", "--lens", "L1"),
        *("--target", CHARUCO, "--images", str(he), "--register", "--no-activate", "--json"),
    )
    assert stored.code == 0, stored.err
    inactive = calwatch("--db", migrated_url, *args)  # registered, but none active
    assert inactive.code == 1
    assert "run `calwatch activate intrinsics --camera S1 --lens L1 --version N" in inactive.err


def test_missing_options_are_listed_in_plain_words(he: Path) -> None:
    one = calwatch(
        *("calibrate", "hand-eye", "--setup", "eye-in-hand", "--target", CHARUCO),
        *("--images", str(he), "--poses", str(he / "poses.csv")),
    )
    assert one.code == 2 and "missing option --pose-format: without --dataset" in one.err
    two = calwatch("calibrate", "hand-eye", "--images", str(he), "--target", CHARUCO)
    assert two.code == 2
    assert "missing options --setup, --poses and --pose-format:" in two.err
    assert "are required" not in one.err + two.err


def test_a_wrong_board_says_no_target_was_found_and_what_was(he: Path, tmp_path: Path) -> None:
    """Issue 12: a wrong spec on the right images said "only 0 usable views of 0"."""
    wrong_dict = "charuco:5x7:0.04:0.02:DICT_5X5_250"
    r = _hand_eye(he, target=wrong_dict)
    assert r.code == 1
    assert f"no target {wrong_dict} found in any of the {VIEWS} images" in r.err, r.err
    assert "ArUco markers from DICT_6X6_50 or larger (ids" in r.err
    assert "the spec names DICT_5X5_250" in r.err and "check the spec" in r.err
    assert "usable views" not in r.err
    few = tmp_path / "few"  # a chessboard search that fails is slow: three views suffice
    few.mkdir()
    for p in sorted(he.glob("*.png"))[:3]:
        (few / p.name).write_bytes(p.read_bytes())
    chess = "chessboard:9x6:0.025"
    intr = calwatch(
        *("calibrate", "intrinsics", "--camera", "S", "--lens", "L", "--target", chess),
        *("--images", str(few), "--workers", "2"),
    )
    assert intr.code == 1 and f"no target {chess} found in any of the 3 images" in intr.err
    assert "ArUco markers from DICT_6X6" in intr.err and "but no chessboard corners" in intr.err
    assert "usable views" not in intr.err


def test_help_says_the_matrix_layout_and_which_refinement_to_choose() -> None:
    he_help = calwatch("calibrate", "hand-eye", "--help").out
    flat = " ".join(he_help.split())
    assert "matrix = 16 numbers, the 4x4 T_base_flange row-major" in flat
    assert "choose it for hand-eye" in flat and "choose it for ChArUco intrinsics" in flat
    intr_help = " ".join(calwatch("calibrate", "intrinsics", "--help").out.split())
    assert "choose it for hand-eye" in intr_help and "--no-detection-cache" in intr_help
