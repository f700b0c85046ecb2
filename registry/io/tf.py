"""The ROS static-transform line: ``x y z qx qy qz qw parent child`` (metres, q_xyzw).

This is the argument order of ``tf2_ros static_transform_publisher`` (with ``--frame-id``/
``--child-frame-id`` in ROS 2 spelled out by the caller); the transform is ``T_parent_child``.
"""

from __future__ import annotations

import numpy as np

from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_q_xyzw, q_xyzw_from_R
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.ros_frames import TfNames

__all__ = ["format_static_transform", "parse_static_transform"]


def format_static_transform(T: FramedTransform, names: TfNames | None = None) -> str:
    """One line, shortest round-trip floats; quaternion with ``w >= 0``; frames named by
    ``names`` (the cell's TF names; default calwatch's)."""
    q = q_xyzw_from_R(T.R)
    numbers = " ".join(repr(float(v)) for v in (*T.t, *q))
    names = names or TfNames()
    return f"{numbers} {names.of(T.parent)} {names.of(T.child)}\n"


def parse_static_transform(text: str, source: str) -> FramedTransform:
    """Read the first non-comment line of ``text`` as a static transform."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.startswith("#")]
    if len(lines) != 1:
        raise InvalidArtefactFile(source, f"expected one transform line, found {len(lines)}")
    fields = lines[0].split()
    if len(fields) != 9:
        raise InvalidArtefactFile(
            source, f"expected 'x y z qx qy qz qw parent child' (9 fields), got {len(fields)}"
        )
    try:
        values = np.array([float(v) for v in fields[:7]])
    except ValueError as exc:
        raise InvalidArtefactFile(source, f"not a number in {fields[:7]}") from exc
    try:
        return FramedTransform.from_R_t(fields[7], fields[8], R_from_q_xyzw(values[3:]), values[:3])
    except InvalidInput as exc:
        raise InvalidArtefactFile(source, str(exc)) from exc
