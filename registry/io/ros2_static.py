"""A ROS 2 XML launch file that publishes one static transform with tf2_ros.

ROS 2's ``static_transform_publisher`` (tf2_ros, Humble and later) takes named arguments::

    <launch>
      <node pkg="tf2_ros" exec="static_transform_publisher" name="calwatch_hand_eye"
            args="--x X --y Y --z Z --qx QX --qy QY --qz QZ --qw QW
                  --frame-id PARENT --child-frame-id CHILD" />
    </launch>

the transform being ``T_parent_child`` (metres, q_xyzw). The reader also takes the older
positional form ``x y z qx qy qz qw parent child``, which is also what a bare tf line holds
(:func:`read_tf_line`: ``calwatch export --format tf`` with the cell's frame names).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from registry.core.frames import FramedTransform
from registry.core.mount import Setup
from registry.core.rotations import R_from_q_xyzw, q_xyzw_from_R
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.ros_frames import RosHandEye, TfNames, parent_frame

__all__ = ["read_ros2_launch", "read_tf_line", "write_ros2_launch"]

_NUMBERS = ("--x", "--y", "--z", "--qx", "--qy", "--qz", "--qw")
_FRAMES = ("--frame-id", "--child-frame-id")


def _args(text: str, source: str) -> list[str]:
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise InvalidArtefactFile(source, "a launch file with a DOCTYPE/ENTITY is not read")
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise InvalidArtefactFile(source, f"malformed launch XML: {exc}") from exc
    nodes = [
        n
        for n in root.iter("node")
        if "static_transform_publisher" in (n.get("exec"), n.get("type"))
    ]
    if root.tag != "launch" or len(nodes) != 1:
        raise InvalidArtefactFile(
            source, f"expected a <launch> with one static_transform_publisher, found {len(nodes)}"
        )
    return (nodes[0].get("args") or "").split()


def _named(args: list[str], source: str) -> tuple[list[str], str, str]:
    pairs = dict(zip(args[::2], args[1::2], strict=False))
    if len(args) % 2 or set(pairs) != {*_NUMBERS, *_FRAMES}:
        raise InvalidArtefactFile(
            source,
            "static_transform_publisher args must be "
            f"{' '.join(f'{a} V' for a in (*_NUMBERS, *_FRAMES))}, got {' '.join(args)!r}",
        )
    return [pairs[a] for a in _NUMBERS], pairs["--frame-id"], pairs["--child-frame-id"]


def read_ros2_launch(text: str, source: str, setup: Setup) -> RosHandEye:
    """X from a ROS 2 static-transform launch ``text``; ``setup`` names the parent frame."""
    args = _args(text, source)
    if len(args) == 9 and not args[0].startswith("--"):
        return _hand_eye(args[:7], args[7], args[8], source, setup)
    return _hand_eye(*_named(args, source), source, setup)


def read_tf_line(text: str, source: str, setup: Setup) -> RosHandEye:
    """X from one ``x y z qx qy qz qw parent child`` line with the cell's frame names."""
    lines = [ln.split() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if len(lines) != 1 or len(lines[0]) != 9:
        raise InvalidArtefactFile(
            source, "expected one line 'x y z qx qy qz qw parent child' (9 fields)"
        )
    args = lines[0]
    return _hand_eye(args[:7], args[7], args[8], source, setup)


def _hand_eye(numbers: list[str], parent: str, child: str, source: str, setup: Setup) -> RosHandEye:
    try:
        values = [float(v) for v in numbers]
    except ValueError as exc:
        raise InvalidArtefactFile(source, f"not a number in {numbers}") from exc
    try:
        T = FramedTransform.from_R_t(
            parent_frame(setup), "cam", R_from_q_xyzw(values[3:]), values[:3]
        )
    except InvalidInput as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc
    return RosHandEye(setup, T, parent.strip("/"), child.strip("/"))


def write_ros2_launch(T: FramedTransform, names: TfNames, node_name: str) -> str:
    """ROS 2 XML launch text publishing ``T`` with its frames renamed by ``names``."""
    values = [*T.t, *q_xyzw_from_R(np.asarray(T.R))]
    numbers = " ".join(f"{a} {float(v)!r}" for a, v in zip(_NUMBERS, values, strict=True))
    return (
        "<launch>\n"
        f'  <node pkg="tf2_ros" exec="static_transform_publisher" name="{node_name}"\n'
        f'        args="{numbers} --frame-id {names.of(T.parent)} '
        f'--child-frame-id {names.of(T.child)}" />\n'
        "</launch>\n"
    )
