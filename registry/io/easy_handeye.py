"""easy_handeye2 ``.calib`` files (and the older ROS 1 easy_handeye YAML), in and out.

easy_handeye2 (``easy_handeye2/handeye_calibration.py``, ``save_calibration``) writes its
``HandeyeCalibration`` message with ``rosidl_runtime_py.message_to_yaml``::

    parameters:
      name: my_eih_calib
      calibration_type: eye_in_hand          # or eye_on_base
      robot_base_frame: base_link
      robot_effector_frame: tool0
      tracking_base_frame: camera_color_optical_frame
      tracking_marker_frame: aruco_marker
      freehand_robot_movement: false
      move_group_namespace: /
      move_group: manipulator
    transform:                               # geometry_msgs/Transform, metres, q_xyzw
      translation: {x: ..., y: ..., z: ...}
      rotation: {x: ..., y: ..., z: ..., w: ...}

and ``handeye_publisher.py`` publishes it with ``frame_id`` = ``robot_effector_frame``
(eye_in_hand) or ``robot_base_frame`` (eye_on_base) and ``child_frame_id`` =
``tracking_base_frame``: the transform is ``T_effector_tracking`` / ``T_base_tracking``, which
is calwatch's X (``T_flange_cam`` / ``T_base_cam``) with tracking_base_frame as ``cam``.
ROS 1 easy_handeye (``handeye_calibration.py``, ``to_dict``) writes ``parameters.eye_on_hand``
(bool) and ``transformation: {x, y, z, qx, qy, qz, qw}``; both are read, easy_handeye2 is
written.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.core.rotations import R_from_q_xyzw, q_xyzw_from_R
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.camera_info import load_yaml
from registry.io.formats import float_text
from registry.io.ros_frames import RosHandEye, TfNames, parent_frame

__all__ = ["read_easy_handeye", "write_easy_handeye"]

_TYPES = {"eye_in_hand": Setup.EYE_IN_HAND, "eye_on_base": Setup.EYE_TO_HAND}


def _number(node: Any, name: str, source: str) -> float:
    if not isinstance(node, (int, float)) or isinstance(node, bool) or not math.isfinite(node):
        raise InvalidArtefactFile(source, f"{name} must be a finite number, got {node!r}")
    return float(node)


def _mapping(data: Any, name: str, source: str) -> dict[str, Any]:
    if not isinstance(data, dict):
        raise InvalidArtefactFile(source, f"missing {name} (a mapping)")
    return data


def _frame(params: dict[str, Any], name: str, source: str) -> str:
    value = params.get(name)
    if not isinstance(value, str) or not value.strip("/"):
        raise InvalidArtefactFile(source, f"parameters.{name} must name a TF frame, got {value!r}")
    return value.strip("/")


def _setup(params: dict[str, Any], source: str) -> Setup:
    if "calibration_type" in params:
        kind = params["calibration_type"]
        if kind not in _TYPES:
            raise InvalidArtefactFile(
                source, f"parameters.calibration_type {kind!r}, expected eye_in_hand|eye_on_base"
            )
        return _TYPES[kind]
    flag = params.get("eye_on_hand")
    if not isinstance(flag, bool):
        raise InvalidArtefactFile(
            source, "parameters need calibration_type (easy_handeye2) or eye_on_hand (easy_handeye)"
        )
    return Setup.EYE_IN_HAND if flag else Setup.EYE_TO_HAND


def _xyz_q(doc: dict[str, Any], source: str) -> tuple[list[float], list[float]]:
    """Translation (m) and q_xyzw from either layout."""
    if "transform" in doc:
        tf = _mapping(doc["transform"], "transform", source)
        tr = _mapping(tf.get("translation"), "transform.translation", source)
        rot = _mapping(tf.get("rotation"), "transform.rotation", source)
        t = [_number(tr.get(a), f"transform.translation.{a}", source) for a in "xyz"]
        q = [_number(rot.get(a), f"transform.rotation.{a}", source) for a in "xyzw"]
        return t, q
    tf = _mapping(doc.get("transformation"), "transform (or transformation)", source)
    t = [_number(tf.get(a), f"transformation.{a}", source) for a in "xyz"]
    q = [_number(tf.get(a), f"transformation.{a}", source) for a in ("qx", "qy", "qz", "qw")]
    return t, q


def read_easy_handeye(text: str, source: str) -> RosHandEye:
    """X from an easy_handeye2 ``.calib`` (or easy_handeye ROS 1 YAML) ``text``."""
    doc = load_yaml(text, source)
    params = _mapping(doc.get("parameters"), "parameters", source)
    setup = _setup(params, source)
    robot = "robot_effector_frame" if setup is Setup.EYE_IN_HAND else "robot_base_frame"
    ros_parent = _frame(params, robot, source)
    ros_child = _frame(params, "tracking_base_frame", source)
    # The frames X does not involve are still the cell's names for ours: keep them on record.
    other = (
        ("base", "robot_base_frame")
        if setup is Setup.EYE_IN_HAND
        else (
            "flange",
            "robot_effector_frame",
        )
    )
    extra = [
        (ours, str(params[theirs]).strip("/"))
        for ours, theirs in (other, ("target", "tracking_marker_frame"))
        if isinstance(params.get(theirs), str) and str(params[theirs]).strip("/")
    ]
    t, q = _xyz_q(doc, source)
    try:
        T = FramedTransform.from_R_t(parent_frame(setup), "cam", R_from_q_xyzw(q), t)
    except InvalidInput as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc
    return RosHandEye(setup, T, ros_parent, ros_child, tuple(extra))


def write_easy_handeye(
    setup: Setup, T: FramedTransform, names: TfNames, name: str, marker: str = "target"
) -> str:
    """easy_handeye2 ``.calib`` text for X = ``T`` (``T_flange_cam`` or ``T_base_cam``)."""
    if (T.parent, T.child) != (parent_frame(setup), "cam"):
        raise InvalidInput(f"{setup} X is T_{parent_frame(setup)}_cam, got {T.name}")
    kind = next(k for k, s in _TYPES.items() if s is setup)
    t = [float_text(v) for v in T.t]
    q = [float_text(v) for v in q_xyzw_from_R(np.asarray(T.R))]
    return (
        "parameters:\n"
        f"  name: {name}\n"
        f"  calibration_type: {kind}\n"
        f"  robot_base_frame: {names.of('base')}\n"
        f"  robot_effector_frame: {names.of('flange')}\n"
        f"  tracking_base_frame: {names.of('cam')}\n"
        f"  tracking_marker_frame: {marker}\n"
        "  freehand_robot_movement: false\n"
        "  move_group_namespace: /\n"
        "  move_group: manipulator\n"
        "transform:\n"
        "  translation:\n"
        f"    x: {t[0]}\n    y: {t[1]}\n    z: {t[2]}\n"
        "  rotation:\n"
        f"    x: {q[0]}\n    y: {q[1]}\n    z: {q[2]}\n    w: {q[3]}\n"
    )
