"""The monitor fiducial in the virtual cell: any fiducial kind as a printed plate to render.

A cell's fiducial is the spec of its configured fiducial (:mod:`registry.core.fiducial_kinds`):
a single marker, a ChArUco or grid board, or a marker plate. It is placed by the pose of its
*face*: ``T_cam_face`` has the single marker's convention (origin at the centre of the printed
pattern, x right, y up, z out of the print towards the viewer), whatever the kind's own ``fid``
frame is, so one cell geometry shows every kind from the same place.
"""

from __future__ import annotations

import numpy as np

from monitor.sim.textures import (
    MarkerPlateTexture,
    TargetTexture,
    make_marker_plate_texture,
    make_texture,
)
from registry.core.fiducial import MarkerFiducial
from registry.core.fiducial_kinds import PlateFiducial, parse_fiducial_spec
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.marker_plate import MarkerPlateSpec
from registry.core.targets import ArucoGridSpec, ArucoSpec, CharucoSpec

__all__ = [
    "FiducialTarget",
    "fid_from_face",
    "fiducial_extent",
    "fiducial_target",
    "fiducial_texture",
]

FiducialTarget = ArucoSpec | CharucoSpec | ArucoGridSpec | MarkerPlateSpec
"""What the virtual cell prints as its fiducial."""


def fiducial_target(spec: str) -> FiducialTarget:
    """The printable target of a fiducial spec string (raises InvalidInput as the config does)."""
    fid = parse_fiducial_spec(spec)
    if isinstance(fid, MarkerFiducial):
        return ArucoSpec(fid.dictionary, fid.marker_id, fid.side_m)
    if isinstance(fid, PlateFiducial):
        return fid.spec
    return fid.spec


def fiducial_texture(target: FiducialTarget) -> TargetTexture | MarkerPlateTexture:
    """The analytic texture of the fiducial (in its own ``fid`` frame)."""
    if isinstance(target, MarkerPlateSpec):
        return make_marker_plate_texture(target)
    return make_texture(target)


def fiducial_extent(target: FiducialTarget) -> tuple[float, float, float, float]:
    """``(x0, x1, y0, y1)`` m of the printed pattern in the fiducial's ``fid`` frame."""
    if isinstance(target, MarkerPlateSpec):
        return target.extent()
    if isinstance(target, ArucoSpec):
        h = target.side_m / 2
        return (-h, h, -h, h)
    if isinstance(target, CharucoSpec):
        return (0.0, target.squares_x * target.square_m, 0.0, target.squares_y * target.square_m)
    P = target.object_points()
    return (float(P[:, 0].min()), float(P[:, 0].max()), float(P[:, 1].min()), float(P[:, 1].max()))


def fid_from_face(target: FiducialTarget) -> FramedTransform:
    """``T_face_fid``: the fiducial's own frame in its face frame (module docstring)."""
    x0, x1, y0, y1 = fiducial_extent(target)
    c = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
    if isinstance(target, ArucoSpec | MarkerPlateSpec):  # y up, z out: the face frame itself
        return FramedTransform("face", "fid", T_from_R_t(np.eye(3), -c))
    # Boards: y down, z into the board = the face turned by pi about x, origin off-centre.
    flip = np.diag([1.0, -1.0, -1.0])
    return FramedTransform("face", "fid", T_from_R_t(flip, -(flip @ c)))
