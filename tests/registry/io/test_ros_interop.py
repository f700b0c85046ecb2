"""easy_handeye2, MoveIt Calibration, ROS 2 launch and tf lines: read the files as those tools
write them, round-trip every format to 1e-12, and pin quaternion order and frame direction.

Sources of the fixtures (read from the tools' repositories):
- easy_handeye2 (github.com/marcoesposito1988/easy_handeye2, b42cae6):
  ``easy_handeye2/easy_handeye2/handeye_calibration.py`` ``save_calibration`` writes the
  ``HandeyeCalibration`` message (``easy_handeye2_msgs/msg/HandeyeCalibration.msg``:
  ``parameters`` + ``geometry_msgs/Transform transform``) with ``message_to_yaml``;
  ``handeye_publisher.py`` publishes it from ``robot_effector_frame`` (eye_in_hand) or
  ``robot_base_frame`` to ``tracking_base_frame``.
- easy_handeye, ROS 1 (github.com/IFL-CAMP/easy_handeye):
  ``easy_handeye/src/easy_handeye/handeye_calibration.py`` ``to_dict``/``to_yaml``
  (``yaml.dump``, sorted keys): ``parameters.eye_on_hand`` and
  ``transformation: {x, y, z, qx, qy, qz, qw}``.
- MoveIt Calibration (github.com/ros-planning/moveit_calibration, d226508):
  ``moveit_calibration_gui/handeye_calibration_rviz_plugin/src/handeye_control_widget.cpp``
  ``saveCameraPoseBtnClicked``: a launch file whose static_transform_publisher args are
  ``x y z   qx qy qz qw from_frame to_frame`` in C++ stream precision (6 digits).
"""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.easy_handeye import read_easy_handeye, write_easy_handeye
from registry.io.moveit_calibration import read_moveit_launch, write_moveit_launch
from registry.io.ros2_static import read_ros2_launch, write_ros2_launch
from registry.io.ros_frames import TfNames
from registry.io.tf import format_static_transform, parse_static_transform

S = 0.7071067811865476  # sin(45 deg): q_xyzw (0, 0, S, S) turns 90 deg about z

# As message_to_yaml writes it (block style, message field order, PyYAML floats).
EASY_HANDEYE2_EIH = """\
parameters:
  name: my_eih_calib
  calibration_type: eye_in_hand
  robot_base_frame: base_link
  robot_effector_frame: tool0
  tracking_base_frame: camera_color_optical_frame
  tracking_marker_frame: aruco_marker
  freehand_robot_movement: false
  move_group_namespace: /
  move_group: manipulator
transform:
  translation:
    x: 0.1
    y: 0.02
    z: 0.3
  rotation:
    x: 0.0
    y: 0.0
    z: 0.7071067811865476
    w: 0.7071067811865476
"""

# As ROS 1 easy_handeye's to_yaml writes it (yaml.dump of to_dict: sorted keys).
EASY_HANDEYE_ROS1_EOB = yaml.dump(
    {
        "parameters": {
            "namespace": "/my_eob_calib/",
            "move_group_namespace": "/",
            "move_group": "manipulator",
            "eye_on_hand": False,
            "robot_base_frame": "base_link",
            "robot_effector_frame": "tool0",
            "tracking_base_frame": "camera_link",
            "tracking_marker_frame": "aruco_marker",
            "freehand_robot_movement": False,
        },
        "transformation": {"x": 0.1, "y": 0.02, "z": 0.3, "qx": 0.0, "qy": 0.0, "qz": S, "qw": S},
    },
    default_flow_style=False,
)

# As saveCameraPoseBtnClicked writes it: 6 significant digits.
MOVEIT_LAUNCH = """\
<launch>
  <!-- The rpy in the comment uses the extrinsic XYZ convention, which is the same as is used \
in a URDF. See
       http://wiki.ros.org/geometry2/RotationMethods and https://en.wikipedia.org/wiki/\
Euler_angles for more info. -->
  <!-- xyz="0.1 0.02 0.3" rpy="0 -0 1.5708" -->
  <node pkg="tf2_ros" type="static_transform_publisher" name="camera_link_broadcaster"
      args="0.1 0.02 0.3   0 0 0.707107 0.707107 base_link camera_color_optical_frame" />
</launch>
"""


def _pinned(T: FramedTransform, atol: float) -> None:
    """t = (0.1, 0.02, 0.3) m of cam in the parent; x_cam along +y_parent (90 deg about z).

    Inverted, t would be R^T(-t) = (-0.02, 0.1, -0.3); read as wxyz, (0, 0, S, S) would be a
    180 deg turn about (y+z)/sqrt(2), sending x_cam to -x_parent.
    """
    np.testing.assert_allclose(T.t, [0.1, 0.02, 0.3], atol=atol)
    np.testing.assert_allclose(T.R @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=atol)
    np.testing.assert_allclose(T.R @ [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], atol=atol)


def test_easy_handeye2_file_is_T_flange_cam_with_its_frames_on_record() -> None:
    he = read_easy_handeye(EASY_HANDEYE2_EIH, "my_eih_calib.calib")
    assert he.setup is Setup.EYE_IN_HAND
    assert (he.transform.parent, he.transform.child) == ("flange", "cam")
    _pinned(he.transform, 1e-15)
    assert dict(he.frames) == {
        "flange": "tool0",
        "cam": "camera_color_optical_frame",
        "base": "base_link",
        "target": "aruco_marker",
    }


def test_ros1_easy_handeye_eye_on_base_is_T_base_cam() -> None:
    he = read_easy_handeye(EASY_HANDEYE_ROS1_EOB, "my_eob_calib.yaml")
    assert he.setup is Setup.EYE_TO_HAND
    assert (he.transform.parent, he.transform.child) == ("base", "cam")
    assert (he.ros_parent, he.ros_child) == ("base_link", "camera_link")
    _pinned(he.transform, 1e-15)


def test_moveit_launch_six_digits_is_normalised_and_pinned() -> None:
    he = read_moveit_launch(MOVEIT_LAUNCH, "camera.launch", Setup.EYE_TO_HAND)
    assert (he.transform.parent, he.transform.child) == ("base", "cam")
    assert (he.ros_parent, he.ros_child) == ("base_link", "camera_color_optical_frame")
    _pinned(he.transform, 1e-6)


def _X(setup: Setup) -> FramedTransform:
    parent = "flange" if setup is Setup.EYE_IN_HAND else "base"
    R = R_from_rotvec([0.3, -1.1, 2.4])
    return FramedTransform.from_R_t(parent, "cam", R, [0.0123456789, -0.2, 0.333])


NAMES = TfNames(base="base_link", flange="tool0", cam="camera_color_optical_frame")


@pytest.mark.parametrize("setup", list(Setup))
def test_easy_handeye_round_trip(setup: Setup) -> None:
    X = _X(setup)
    text = write_easy_handeye(setup, X, NAMES, "calwatch_x")
    back = read_easy_handeye(text, "x.calib")
    assert back.setup is setup
    np.testing.assert_allclose(back.transform.matrix, X.matrix, atol=1e-12, rtol=0)
    again = read_easy_handeye(write_easy_handeye(setup, back.transform, NAMES, "x"), "y.calib")
    np.testing.assert_allclose(again.transform.matrix, X.matrix, atol=1e-12, rtol=0)
    assert back.ros_child == "camera_color_optical_frame"


@pytest.mark.parametrize("setup", list(Setup))
def test_moveit_round_trip(setup: Setup) -> None:
    X = _X(setup)
    back = read_moveit_launch(write_moveit_launch(setup, X, NAMES), "x.launch", setup)
    np.testing.assert_allclose(back.transform.matrix, X.matrix, atol=1e-12, rtol=0)
    assert back.ros_parent == ("tool0" if setup is Setup.EYE_IN_HAND else "base_link")


@pytest.mark.parametrize("setup", list(Setup))
def test_ros2_launch_round_trip(setup: Setup) -> None:
    X = _X(setup)
    text = write_ros2_launch(X, NAMES, "calwatch_hand_eye")
    assert "--frame-id " + NAMES.of(X.parent) in text
    back = read_ros2_launch(text, "x.launch.xml", setup)
    np.testing.assert_allclose(back.transform.matrix, X.matrix, atol=1e-12, rtol=0)
    assert back.ros_child == "camera_color_optical_frame"


def test_ros2_launch_pins_order_and_direction() -> None:
    text = (
        '<launch><node pkg="tf2_ros" exec="static_transform_publisher" name="n" '
        'args="--x 0.1 --y 0.02 --z 0.3 --qx 0 --qy 0 --qz 0.7071067811865476 '
        '--qw 0.7071067811865476 --frame-id base_link --child-frame-id cam_optical"/></launch>'
    )
    _pinned(read_ros2_launch(text, "x.launch.xml", Setup.EYE_TO_HAND).transform, 1e-15)


def test_tf_line_with_cell_names_and_calwatch_names_round_trips() -> None:
    X = _X(Setup.EYE_TO_HAND)
    line = format_static_transform(X, NAMES)
    assert line.split()[7:] == ["base_link", "camera_color_optical_frame"]
    back = parse_static_transform(format_static_transform(X), "x.tf")
    np.testing.assert_allclose(back.matrix, X.matrix, atol=1e-12, rtol=0)
    _pinned(parse_static_transform(f"0.1 0.02 0.3 0 0 {S!r} {S!r} base cam\n", "p.tf"), 1e-15)


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (EASY_HANDEYE2_EIH.replace("eye_in_hand", "eye_on_wrist"), "calibration_type"),
        (EASY_HANDEYE2_EIH.replace("    w: 0.7071067811865476\n", ""), "rotation.w"),
        (EASY_HANDEYE2_EIH.replace("z: 0.7071067811865476", "z: 0.9"), "unit quaternion"),
        (EASY_HANDEYE2_EIH.replace("tracking_base_frame: c", "tracking_base: c"), "tracking_"),
        ("parameters: [1\n", "malformed YAML"),
        ("transform: {}\n", "missing parameters"),
    ],
)
def test_bad_easy_handeye_files_say_what_is_wrong(text: str, problem: str) -> None:
    with pytest.raises(InvalidArtefactFile, match=problem):
        read_easy_handeye(text, "bad.calib")


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        (MOVEIT_LAUNCH.replace("base_link camera_color_optical_frame", "base_link"), "9 fields"),
        (MOVEIT_LAUNCH.replace("</launch>", ""), "malformed launch XML"),
        (MOVEIT_LAUNCH.replace("0.707107 0.707107", "0.707107 x"), "not a number"),
        ("<launch/>", "found 0"),
    ],
)
def test_bad_moveit_files_say_what_is_wrong(text: str, problem: str) -> None:
    with pytest.raises(InvalidArtefactFile, match=problem):
        read_moveit_launch(text, "bad.launch", Setup.EYE_IN_HAND)


def test_writers_refuse_a_transform_that_is_not_x() -> None:
    with pytest.raises(InvalidInput, match="eye-in-hand X is T_flange_cam, got T_base_cam"):
        write_easy_handeye(Setup.EYE_IN_HAND, _X(Setup.EYE_TO_HAND), NAMES, "x")
