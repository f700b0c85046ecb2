"""Pose files as recording tools write them: keyed by image name, index or time, paired with the
images by that key, and refused naming what does not pair."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from registry.calibrate.hand_eye import inputs_from_files
from registry.core.camera import CameraModel
from registry.core.handeye import Setup
from registry.core.poses import PoseFormat, Units, pose_from_T
from registry.core.rotations import R_from_euler
from registry.core.targets import parse_target_spec
from registry.errors import InvalidPoseFormat
from registry.io.pose_pairing import UnmatchedPoses
from registry.io.poses import read_pose_table

KUKA = PoseFormat.from_name("kuka")
SPEC = parse_target_spec("chessboard:9x6:0.025")
CAMERA = CameraModel(np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), np.zeros(5), (640, 480))


def _poses(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    out = []
    for _ in range(n):
        T = np.eye(4)
        T[:3, :3] = R_from_euler(rng.uniform(-1, 1, 3), "ZYX", intrinsic=True)
        T[:3, 3] = rng.uniform(-0.8, 0.8, 3)
        out.append(T)
    return out


def _images(folder: Path, names: list[str]) -> Path:
    """Empty image files: pairing only lists the images, it does not read them."""
    folder.mkdir(parents=True, exist_ok=True)
    for n in names:
        (folder / n).write_bytes(b"")
    return folder


def _kuka(T: np.ndarray) -> str:
    return ",".join(repr(v) for v in pose_from_T(T, KUKA, Units.MM))


def _inputs(
    images: Path, poses: Path, fmt: PoseFormat = KUKA, units: str = "mm"
) -> list[np.ndarray]:
    got = inputs_from_files(Setup.EYE_IN_HAND, images, poses, fmt, units, SPEC, CAMERA)
    return list(got.poses)


def _assert_same(got: list[np.ndarray], want: list[np.ndarray]) -> None:
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g, w, atol=1e-12)


def test_an_image_column_pairs_rows_by_name_whatever_their_order(tmp_path: Path) -> None:
    """A spreadsheet export: CRLF, a header naming the image column, rows in another order than
    the images, quoted names, names with folders (POSIX and Windows), a trailing delimiter."""
    names = ["000.png", "001.png", "002 left.png", "003.png"]
    images = _images(tmp_path / "imgs", names)
    T = _poses(4)
    written = [
        f"images/001.png,{_kuka(T[1])},",
        f'"002 left.png",{_kuka(T[2])},',
        f"C:\\cell\\run1\\003.png,{_kuka(T[3])},",
        f'"000.png",{_kuka(T[0])},',
    ]
    path = tmp_path / "poses.csv"
    path.write_bytes(("image,x,y,z,a,b,c\r\n" + "\r\n".join(written) + "\r\n").encode())
    _assert_same(_inputs(images, path), T)


def test_extra_columns_are_ignored_when_the_header_names_the_pose_columns(tmp_path: Path) -> None:
    """A logger that writes a timestamp, the joints and units in the header; ';' separated with
    decimal commas and a UTF-8 byte-order mark (a European spreadsheet)."""
    images = _images(tmp_path / "imgs", ["a.png", "b.png"])
    T = _poses(2)
    lines = ["\ufefffile;stamp;j1;X [mm];Y [mm];Z [mm];A [deg];B [deg];C [deg];status"]
    for name, pose in (("b.png", T[1]), ("a.png", T[0])):
        values = ";".join(repr(v).replace(".", ",") for v in pose_from_T(pose, KUKA, Units.MM))
        lines.append(f"{name};17000;0,5;{values};ok")  # decimal commas
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    _assert_same(_inputs(images, path), T)


def test_a_first_column_of_names_without_a_header(tmp_path: Path) -> None:
    images = _images(tmp_path / "imgs", ["p1.png", "p2.png"])
    T = _poses(2)
    path = tmp_path / "poses.txt"
    path.write_text(f"p2 {_kuka(T[1]).replace(',', ' ')}\np1 {_kuka(T[0]).replace(',', ' ')}\n")
    _assert_same(_inputs(images, path), T)  # names without an extension match by stem


def test_an_index_column_pairs_with_the_number_in_each_image_name(tmp_path: Path) -> None:
    images = _images(tmp_path / "imgs", ["view_001.png", "view_002.png", "view_010.png"])
    T = _poses(3)
    path = tmp_path / "poses.csv"
    rows = [f"10,{_kuka(T[2])}", f"1,{_kuka(T[0])}", f"2,{_kuka(T[1])}"]
    path.write_text("index,X,Y,Z,A,B,C\n" + "\n".join(rows) + "\n")
    _assert_same(_inputs(images, path), T)
    path.write_text("index,X,Y,Z,A,B,C\n" + "\n".join([*rows[:2], f"3,{_kuka(T[1])}"]) + "\n")
    with pytest.raises(UnmatchedPoses) as err:
        _inputs(images, path)
    assert "images without a pose: view_002.png" in str(err.value)
    assert "poses without an image: index 3" in str(err.value)


def test_a_timestamp_column_is_not_a_pose_value_and_must_increase(tmp_path: Path) -> None:
    """TUM's trajectory format: a commented header, space separated, metres, quaternion xyzw."""
    fmt = PoseFormat.from_name("xyz-quat-xyzw")
    images = _images(tmp_path / "imgs", ["0.png", "1.png"])
    T = _poses(2)
    rows = [" ".join(repr(v) for v in pose_from_T(t, fmt, Units.M)) for t in T]
    path = tmp_path / "trajectory.txt"
    path.write_text(f"# timestamp tx ty tz qx qy qz qw\n1.5 {rows[0]}\n2.5 {rows[1]}\n")
    _assert_same(_inputs(images, path, fmt, "m"), T)
    path.write_text(f"# timestamp tx ty tz qx qy qz qw\n2.5 {rows[0]}\n1.5 {rows[1]}\n")
    with pytest.raises(InvalidPoseFormat, match=r"trajectory.txt:3: timestamp 1.5 is earlier"):
        _inputs(images, path, fmt, "m")


def test_unmatched_names_are_named_both_ways(tmp_path: Path) -> None:
    images = _images(tmp_path / "imgs", ["000.png", "001.png", "002.png"])
    T = _poses(3)
    path = tmp_path / "poses.csv"
    path.write_text(f"image,x,y,z,a,b,c\n000.png,{_kuka(T[0])}\n007.png,{_kuka(T[1])}\n")
    with pytest.raises(UnmatchedPoses) as err:
        _inputs(images, path)
    message = str(err.value)
    assert "images without a pose: 001.png, 002.png" in message
    assert "poses without an image: 007.png" in message
    assert err.value.images_without_pose == ["001.png", "002.png"]
    # Another image type is another file, not the same picture.
    path.write_text(f"image,x,y,z,a,b,c\n000.jpg,{_kuka(T[0])}\n")
    with pytest.raises(UnmatchedPoses, match=r"poses without an image: 000\.jpg"):
        _inputs(images, path)


def test_two_poses_for_one_image_are_refused(tmp_path: Path) -> None:
    images = _images(tmp_path / "imgs", ["000.png"])
    T = _poses(1)
    path = tmp_path / "poses.csv"
    path.write_text(f"image,x,y,z,a,b,c\n000.png,{_kuka(T[0])}\n000,{_kuka(T[0])}\n")
    with pytest.raises(InvalidPoseFormat, match=r"image 000\.png has two poses"):
        _inputs(images, path)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # a leading index with no header naming it: never guessed
        ("0,1,2,3,4,5,6\n", r"7 values, expected 6.*needs a header line naming it"),
        # a header whose extra columns cannot be told from the pose columns
        ("image,p1,p2,p3,p4,p5,p6,p7\n0.png,1,2,3,4,5,6,7\n", r"7 pose columns .* has 6"),
        # the header's unit contradicts the stated one
        ("image,x_m,y_m,z_m,a,b,c\n0.png,1,2,3,4,5,6\n", r"column 'x_m' says m.*--units m"),
        ("image,x,y,z,a,b,c\n0.png,1,2,3,4,5\n", r"poses.csv:2: 6 fields but the header has 7"),
        ("image,x,y,z,a,b,c\n0.png,1,2,oops,4,5,6\n", r"poses.csv:2: not a row of numbers"),
    ],
)
def test_tables_that_do_not_say_what_they_hold_are_refused(
    tmp_path: Path, text: str, message: str
) -> None:
    images = _images(tmp_path / "imgs", ["0.png"])
    path = tmp_path / "poses.csv"
    path.write_text(text)
    with pytest.raises(InvalidPoseFormat, match=message):
        _inputs(images, path)


def test_a_pose_directory_named_after_the_images_pairs_by_name(tmp_path: Path) -> None:
    images = _images(tmp_path / "imgs", ["000.png", "001.png", "002.png"])
    T = _poses(3)
    poses = tmp_path / "poses"
    poses.mkdir()
    for i, name in enumerate(["000.txt", "001.png.txt", "002.txt"]):
        (poses / name).write_text(_kuka(T[i]) + "\r\n")
    _assert_same(_inputs(images, poses), T)
    (poses / "001.png.txt").unlink()
    (poses / "009.txt").write_text(_kuka(T[1]))
    with pytest.raises(UnmatchedPoses) as err:
        _inputs(images, poses)
    assert "images without a pose: 001.png" in str(err.value)
    assert "poses without an image: 009" in str(err.value)


def test_the_key_column_is_kept_with_each_row() -> None:
    table = read_pose_table('"a b.png" 1 2 3 4 5 6\n', KUKA, "mm", source="t")
    assert table.key_kind.value == "name" and table.rows[0].key == "a b.png"
    assert table.rows[0].values == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)


def test_rows_in_order_that_do_not_count_up_say_how_to_pair_by_name(tmp_path: Path) -> None:
    images = _images(tmp_path / "imgs", ["0.png", "1.png", "2.png"])
    T = _poses(2)
    path = tmp_path / "poses.csv"
    path.write_text("X,Y,Z,A,B,C\n" + "\n".join(_kuka(t) for t in T) + "\n")
    with pytest.raises(InvalidPoseFormat, match=r"3 images but 2 poses in .*naming each row's"):
        _inputs(images, path)
