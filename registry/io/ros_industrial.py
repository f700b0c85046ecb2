"""The dataset layout of ROS-Industrial's ``industrial_calibration``, which real cells produce.

``cal_data.yaml`` lists ``data: [{image: images/N.png, pose: poses/N.yaml}, ...]`` with the
target finder, the camera intrinsics and ``static_camera`` (true: eye-to-hand). Each
``poses/N.yaml`` holds ``T_base_tool0`` as ``x y z`` (metres) and ``qx qy qz qw``; ROS-I's
``tool0`` is calwatch's ``flange``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import NDArray

from registry.core.frames import FramedTransform
from registry.core.poses import PoseFormat, T_from_pose
from registry.errors import InvalidInput
from registry.io.files import DATASET_YAML_LIMIT, read_text_bounded

__all__ = ["RosIndustrialDataset", "read_ros_industrial_dataset"]


@dataclass(frozen=True)
class RosIndustrialDataset:
    """One ``industrial_calibration`` hand-eye dataset, in calwatch's terms.

    ``K`` (3, 3) px; ``distortion`` (5,) radtan (zeros where the file gives none);
    ``poses`` are ``T_base_flange``; ``images[i]`` was taken at ``poses[i]``.
    """

    root: Path
    images: tuple[Path, ...]
    poses: tuple[FramedTransform, ...]
    target_spec: str
    K: NDArray[np.float64]
    distortion: NDArray[np.float64]
    eye_to_hand: bool


def _load_yaml(path: Path) -> Any:
    if not path.exists():
        raise InvalidInput(f"{path}: file not found")
    text = read_text_bounded(path, DATASET_YAML_LIMIT, "ROS-Industrial dataset YAML file")
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InvalidInput(f"{path}: malformed YAML ({exc})") from exc


def _dictionary_name(value: object) -> str:
    if isinstance(value, str) and value.startswith("DICT_"):
        return value
    names = [n for n in dir(cv2.aruco) if n.startswith("DICT_") and getattr(cv2.aruco, n) == value]
    if not names:
        raise InvalidInput(f"unknown ArUco dictionary {value!r} in target_finder")
    return names[0]


def _target_spec(finder: dict[str, Any], path: Path) -> str:
    kind = finder.get("type")
    try:
        if kind == "CharucoGridTargetFinder":
            return (
                f"charuco:{int(finder['cols'])}x{int(finder['rows'])}:"
                f"{float(finder['chessboard_dim'])}:{float(finder['aruco_marker_dim'])}:"
                f"{_dictionary_name(finder['dictionary'])}"
            )
        if kind == "ModifiedCircleGridTargetFinder":
            raise InvalidInput(f"{path}: circle-grid targets are not supported by calwatch yet")
    except KeyError as exc:
        raise InvalidInput(f"{path}: target_finder is missing {exc.args[0]!r}") from exc
    raise InvalidInput(f"{path}: unsupported target_finder type {kind!r}")


def _pose(path: Path) -> FramedTransform:
    data = _load_yaml(path)
    keys = ("x", "y", "z", "qx", "qy", "qz", "qw")
    if not isinstance(data, dict) or any(k not in data for k in keys):
        raise InvalidInput(f"{path}: expected keys {', '.join(keys)} (metres, quaternion)")
    row = [float(data[k]) for k in keys]
    T = T_from_pose(row, PoseFormat.from_name("xyz-quat-xyzw"), "m")
    return FramedTransform("base", "flange", T)


def read_ros_industrial_dataset(root: str | Path) -> RosIndustrialDataset:
    """Read ``root/cal_data.yaml`` and the files it names; errors name the file and the key."""
    base = Path(root)
    cal_path = base / "cal_data.yaml"
    cal = _load_yaml(cal_path)
    if not isinstance(cal, dict) or not isinstance(cal.get("data"), list) or not cal["data"]:
        raise InvalidInput(f"{cal_path}: expected a non-empty 'data' list of image/pose entries")
    images, poses = [], []
    for i, entry in enumerate(cal["data"]):
        if not isinstance(entry, dict) or "image" not in entry or "pose" not in entry:
            raise InvalidInput(f"{cal_path}: data[{i}] needs both 'image' and 'pose'")
        image = base / str(entry["image"])
        if not image.is_file():
            raise InvalidInput(f"{cal_path}: data[{i}] image {image} does not exist")
        images.append(image)
        poses.append(_pose(base / str(entry["pose"])))
    intr = cal.get("intrinsics")
    if not isinstance(intr, dict) or any(k not in intr for k in ("fx", "fy", "cx", "cy")):
        raise InvalidInput(f"{cal_path}: 'intrinsics' needs fx, fy, cx, cy")
    K = np.array(
        [[intr["fx"], 0.0, intr["cx"]], [0.0, intr["fy"], intr["cy"]], [0.0, 0.0, 1.0]],
        dtype=np.float64,
    )
    finder = cal.get("target_finder")
    if not isinstance(finder, dict):
        raise InvalidInput(f"{cal_path}: missing 'target_finder'")
    return RosIndustrialDataset(
        root=base,
        images=tuple(images),
        poses=tuple(poses),
        target_spec=_target_spec(finder, cal_path),
        K=K,
        distortion=np.zeros(5),
        eye_to_hand=bool(cal.get("static_camera", False)),
    )
