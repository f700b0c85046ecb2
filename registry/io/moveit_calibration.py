"""MoveIt Calibration's hand-eye export: a ROS launch file with one static_transform_publisher.

``moveit_calibration_gui/handeye_calibration_rviz_plugin/src/handeye_control_widget.cpp``
(``ControlTabWidget::saveCameraPoseBtnClicked``) writes::

    <launch>
      <!-- The rpy in the comment uses the extrinsic XYZ convention, ... -->
      <!-- xyz="x y z" rpy="r p y" -->
      <node pkg="tf2_ros" type="static_transform_publisher" name="camera_link_broadcaster"
          args="x y z   qx qy qz qw from_frame to_frame" />
    </launch>

where ``from_frame`` is the robot base frame (eye-to-hand) or the end-effector frame
(eye-in-hand) and ``to_frame`` the sensor frame, and the pose is ``camera_robot_pose_`` =
``T_from_sensor``: calwatch's X with the sensor frame as ``cam``. The file does not say which
setup it is, so the caller must. C++ streams write 6 significant digits, so a MoveIt file's
quaternion is unit only to ~1e-6; it is normalised (``registry.core.rotations``). calwatch
writes the same layout with shortest round-trip floats.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.core.rotations import R_from_q_xyzw, euler_from_R, q_xyzw_from_R
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.ros_frames import RosHandEye, TfNames, parent_frame

__all__ = ["read_moveit_launch", "write_moveit_launch"]


def _static_node(text: str, source: str) -> ET.Element:
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise InvalidArtefactFile(source, "a launch file with a DOCTYPE/ENTITY is not read")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidArtefactFile(source, f"malformed launch XML: {exc}") from exc
    if root.tag != "launch":
        raise InvalidArtefactFile(source, f"expected a <launch> file, got <{root.tag}>")
    nodes = [n for n in root.iter("node") if n.get("type") == "static_transform_publisher"]
    if len(nodes) != 1:
        raise InvalidArtefactFile(
            source, f"expected one static_transform_publisher <node>, found {len(nodes)}"
        )
    return nodes[0]


def read_moveit_launch(text: str, source: str, setup: Setup) -> RosHandEye:
    """X from MoveIt Calibration's launch ``text``; ``setup`` says what ``from_frame`` is."""
    args = (_static_node(text, source).get("args") or "").split()
    if len(args) != 9:
        raise InvalidArtefactFile(
            source,
            f"static_transform_publisher args must be 'x y z qx qy qz qw from_frame to_frame' "
            f"(9 fields, as MoveIt Calibration writes them), got {len(args)}",
        )
    try:
        values = [float(v) for v in args[:7]]
    except ValueError as exc:
        raise InvalidArtefactFile(source, f"not a number in args {args[:7]}") from exc
    try:
        T = FramedTransform.from_R_t(
            parent_frame(setup), "cam", R_from_q_xyzw(values[3:]), values[:3]
        )
    except InvalidInput as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc
    return RosHandEye(setup, T, args[7].strip("/"), args[8].strip("/"))


def write_moveit_launch(setup: Setup, T: FramedTransform, names: TfNames) -> str:
    """MoveIt Calibration's launch layout for X = ``T``, frames named by ``names``."""
    if (T.parent, T.child) != (parent_frame(setup), "cam"):
        raise InvalidInput(f"{setup} X is T_{parent_frame(setup)}_cam, got {T.name}")
    t = " ".join(repr(float(v)) for v in T.t)
    q = " ".join(repr(float(v)) for v in q_xyzw_from_R(np.asarray(T.R)))
    rpy = " ".join(repr(float(v)) for v in euler_from_R(T.R, "XYZ", intrinsic=False))
    return (
        "<launch>\n"
        "  <!-- The rpy in the comment uses the extrinsic XYZ convention, which is the same as"
        " is used in a URDF. -->\n"
        f'  <!-- xyz="{t}" rpy="{rpy}" -->\n'
        '  <node pkg="tf2_ros" type="static_transform_publisher" name="camera_link_broadcaster"\n'
        f'      args="{t}   {q} {names.of(T.parent)} {names.of(T.child)}" />\n'
        "</launch>\n"
    )
