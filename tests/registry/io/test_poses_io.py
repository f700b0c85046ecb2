from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from registry.core.poses import PoseFormat
from registry.core.rotations import R_from_euler
from registry.errors import InvalidPoseFormat
from registry.io.poses import format_pose_text, parse_pose_text, read_pose_dir, read_pose_file


def poses(n: int = 4) -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    out = []
    for _ in range(n):
        T = np.eye(4)
        T[:3, :3] = R_from_euler(rng.uniform(-1, 1, 3), "ZYX", intrinsic=True)
        T[:3, 3] = rng.uniform(-1, 1, 3)
        out.append(T)
    return out


@pytest.mark.parametrize("name", ["kuka", "fanuc", "abb", "ur", "franka", "xyz-quat-xyzw"])
def test_written_files_read_back_exactly(tmp_path: Path, name: str) -> None:
    fmt = PoseFormat.from_name(name)
    units = "m" if name == "xyz-quat-xyzw" else None
    path = tmp_path / "poses.csv"
    path.write_text(format_pose_text(poses(), fmt, units))
    for got, want in zip(read_pose_file(path, fmt, units), poses(), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_header_mismatch_is_refused(tmp_path: Path) -> None:
    text = format_pose_text(poses(), PoseFormat.from_name("kuka"), "mm")
    with pytest.raises(InvalidPoseFormat, match="file says format=kuka units=mm"):
        parse_pose_text(text, PoseFormat.from_name("fanuc"))
    with pytest.raises(InvalidPoseFormat, match="read as format=kuka units=m"):
        parse_pose_text(text, PoseFormat.from_name("kuka"), "m")


def test_plain_whitespace_rows_with_comments_and_column_names() -> None:
    text = "x y z rx ry rz\n# first pose\n0.1 0.2 0.3 0 0 0\n\n0.4 0.5 0.6 0 0 1.5707963267948966\n"
    got = parse_pose_text(text, PoseFormat.from_name("ur"))
    assert len(got) == 2
    np.testing.assert_allclose(got[1][:3, 0], [0, 1, 0], atol=1e-12)


def test_json_rows() -> None:
    text = '{"format": "ur", "units": "m", "poses": [[0.1, 0.2, 0.3, 0, 0, 0]]}'
    (T,) = parse_pose_text(text, PoseFormat.from_name("ur"))
    np.testing.assert_allclose(T[:3, 3], [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("0.1 0.2 0.3 0 0 0\n0.1 0.2 oops 0 0 0\n", r"poses.csv:2: not a row of numbers"),
        ("0.1 0.2 0.3 0 0 0\n0.1 0.2 0.3 0 0\n", r"poses.csv:2: .*5 values, expected 6"),
        ("# nothing here\n", "no pose rows found"),
        ('{"poses": [[0.1, 0.2', "malformed JSON"),
        # only the first line may be column names: a second non-numeric line is an error
        ("x y z rx ry rz\nnp.float64(0.1) 0.2 0.3 0 0 0\n", r"poses.csv:2: not a row of numbers"),
    ],
)
def test_bad_files_name_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "poses.csv"
    path.write_text(text)
    with pytest.raises(InvalidPoseFormat, match=message):
        read_pose_file(path, PoseFormat.from_name("ur"))


def test_a_directory_holds_one_pose_per_file(tmp_path: Path) -> None:
    fmt = PoseFormat.from_name("matrix")
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 0.3]
    for i in (10, 2, 1):  # natural order: 1, 2, 10
        M = T.copy()
        M[0, 3] = i / 100
        (tmp_path / f"pose_{i}.txt").write_text(
            "\n".join(" ".join(str(v) for v in row) for row in M)
        )
    (tmp_path / ".hidden").write_text("ignored")
    poses, rows, files = read_pose_dir(tmp_path, fmt, "m")
    assert [f.name for f in files] == ["pose_1.txt", "pose_2.txt", "pose_10.txt"]
    assert [p[0, 3] for p in poses] == [0.01, 0.02, 0.10] and len(rows[0]) == 16
    (tmp_path / "pose_3.txt").write_text("1 0 0\n0 1 0\n0 0 1\n")  # a rotation only
    with pytest.raises(InvalidPoseFormat, match=r"pose_3.txt: .*9 values, expected 16 or 12"):
        read_pose_dir(tmp_path, fmt, "m")
