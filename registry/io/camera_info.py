"""ROS ``camera_info`` YAML in the layout of ``camera_calibration_parsers``.

Distortion models (named by :mod:`registry.io.ros_distortion`): ``plumb_bob`` = radtan5,
``rational_polynomial`` = radtan8, ``equidistant`` = fisheye (4). radtan12/14 have no ROS name
and are refused on export. Floats are written in
shortest round-trip form, so export then import gives back the identical K and D (bit for bit).
The projection matrix written is ``[K | 0]`` (monocular, unrectified); on import R and P are
checked for shape and otherwise ignored.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from typing import Any

import yaml
from pydantic import ValidationError

from registry.artefacts import IntrinsicsPayload, describe_validation_error
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.formats import float_text
from registry.io.ros_distortion import RosNaming, distortion_from_ros, ros_distortion_name

__all__ = ["CameraInfo", "read_camera_info", "write_camera_info"]


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads YAML 1.2 floats (``1e-05``, ``.5``) as floats."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?|\.[0-9_]+(?:[eE][-+]?[0-9]+)?"
        r"|[0-9][0-9_]*[eE][-+]?[0-9]+|\.inf|\.Inf|\.INF|\.nan|\.NaN|\.NAN)$"
    ),
    list("-+0123456789."),
)


def load_yaml(text: str, source: str) -> dict[str, Any]:
    """Parse YAML to a mapping or raise :class:`InvalidArtefactFile` with the line."""
    try:
        data = yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise InvalidArtefactFile(source, f"malformed YAML{where}: {problem}") from exc
    if not isinstance(data, dict):
        raise InvalidArtefactFile(source, f"expected a YAML mapping, got {type(data).__name__}")
    return data


@dataclass(frozen=True)
class CameraInfo:
    payload: IntrinsicsPayload
    camera_name: str


def _matrix(
    data: dict[str, Any], name: str, shape: tuple[int, int] | None, source: str
) -> list[Any]:
    node = data.get(name)
    if not isinstance(node, dict) or "data" not in node:
        raise InvalidArtefactFile(source, f"missing {name} (a mapping with rows, cols, data)")
    values = node["data"]
    rows, cols = node.get("rows"), node.get("cols")
    if not isinstance(values, list) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        raise InvalidArtefactFile(source, f"{name}.data must be a list of numbers")
    if not isinstance(rows, int) or not isinstance(cols, int) or rows * cols != len(values):
        raise InvalidArtefactFile(source, f"{name} says {rows}x{cols} but has {len(values)} values")
    if shape is not None and (rows, cols) != shape:
        raise InvalidArtefactFile(
            source, f"{name} is {rows}x{cols}, expected {shape[0]}x{shape[1]}"
        )
    return [float(v) for v in values]


def read_camera_info(text: str, source: str) -> CameraInfo:
    """Intrinsics from camera_info YAML ``text`` (``source`` names the file in errors)."""
    data = load_yaml(text, source)
    for field in ("image_width", "image_height", "distortion_model"):
        if field not in data:
            raise InvalidArtefactFile(source, f"missing {field}")
    try:  # the name first (then the matrices): one name per model in camera_info
        model = distortion_from_ros(str(data["distortion_model"]), RosNaming.CAMERA_INFO, 0)
    except InvalidInput as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc
    K = _matrix(data, "camera_matrix", (3, 3), source)
    D = _matrix(data, "distortion_coefficients", None, source)
    _matrix(data, "rectification_matrix", (3, 3), source)
    _matrix(data, "projection_matrix", (3, 4), source)
    try:
        payload = IntrinsicsPayload(
            K=(tuple(K[0:3]), tuple(K[3:6]), tuple(K[6:9])),
            distortion_model=model,
            distortion=tuple(D),
            image_width_px=data["image_width"],
            image_height_px=data["image_height"],
        )
    except ValidationError as exc:
        raise InvalidArtefactFile(source, describe_validation_error(exc)) from exc
    return CameraInfo(payload=payload, camera_name=str(data.get("camera_name") or ""))


def _block(name: str, rows: int, cols: int, values: list[float]) -> str:
    data = ", ".join(float_text(v) for v in values)
    return f"{name}:\n  rows: {rows}\n  cols: {cols}\n  data: [{data}]\n"


def _yaml_str(text: str) -> str:
    # Quote only what YAML would read as something else (a serial like 1e5 or 0123).
    plain = yaml.load(text, Loader=_Loader) if text else None
    return text if plain == text else json.dumps(text)


def write_camera_info(payload: IntrinsicsPayload, camera_name: str) -> str:
    """camera_info YAML text for ``payload``."""
    model = payload.distortion_model
    try:
        ros_name = ros_distortion_name(model, RosNaming.CAMERA_INFO)
    except InvalidInput as exc:
        raise InvalidInput(f"{exc}: export as opencv or calwatch-json") from exc
    K = [v for row in payload.K for v in row]
    P = [*payload.K[0], 0.0, *payload.K[1], 0.0, *payload.K[2], 0.0]
    return (
        f"image_width: {payload.image_width_px}\n"
        f"image_height: {payload.image_height_px}\n"
        f"camera_name: {_yaml_str(camera_name)}\n"
        + _block("camera_matrix", 3, 3, K)
        + f"distortion_model: {ros_name}\n"
        + _block("distortion_coefficients", 1, len(payload.distortion), list(payload.distortion))
        + _block("rectification_matrix", 3, 3, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
        + _block("projection_matrix", 3, 4, P)
    )
