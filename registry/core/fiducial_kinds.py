"""Every kind of monitor fiducial behind one interface: spec -> detect -> matched points -> pose.

Kinds (spec strings in the grammar of the calibration targets, :mod:`registry.core.targets`, and
of the marker plate, :mod:`registry.core.marker_plate`)::

    aruco:DICT:ID:SIDE_M                                  one marker (MarkerFiducial)
    charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M:DICT[:legacy]   a ChArUco board (BoardFiducial)
    arucogrid:DICT:COLSxROWS:MARKER_M:SEP_M[:FIRST_ID]   an ArUco grid board (BoardFiducial)
    markerplate:DICT:SIDE_M:ID@X,Y[,YAW_DEG];...         markers at known places on one plate

The ``fid`` frame is the target frame of the spec (single marker and plate: y up, z out of the
face; boards: OpenCV's board frame, y down, z into the board). A chessboard is refused: its
corner order is ambiguous and it cannot be seen in part.

**Minimum points** (a frame with fewer is a frame where the fiducial is not found; a check
still measures while a majority of its frames have it): a single marker needs its 4 corners; a
ChArUco board :data:`MIN_CHARUCO_CORNERS` corners spanning at least two rows and two columns of
the board (a single row is a line: its tilt about that line is not observable); a grid board
or a marker plate :data:`MIN_MARKERS` whole markers. Markers of the fiducial's dictionary that
are not part of it are ignored; an id seen twice is dropped (a false detection of one of them).

Poses: a single marker by IPPE-square + LM with the prior resolving the two-fold ambiguity; every
other kind by SQPnP (or the prior as the start) + LM (:func:`~registry.core.fiducial.
estimate_board_pose`). Corner noise: a single marker's corners are modelled in their radial and
tangential axes, every other kind's isotropically (:func:`~registry.core.fiducial_measurement.
combine_frame_poses`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.detect import detect_markers, detect_target
from registry.core.fiducial import (
    FiducialNotFound,
    FramePose,
    MarkerFiducial,
    check_grey_frame,
    detect_marker,
    estimate_board_pose,
    estimate_marker_pose,
    make_marker_detector,
    marker_object_points,
)
from registry.core.frames import FramedTransform
from registry.core.marker_plate import MarkerPlateSpec, parse_marker_plate
from registry.core.targets import ArucoGridSpec, ArucoSpec, CharucoSpec, parse_target_spec
from registry.errors import CalwatchError, InvalidInput, InvalidTargetSpec

__all__ = [
    "MIN_CHARUCO_CORNERS",
    "MIN_MARKERS",
    "BoardFiducial",
    "Fiducial",
    "FiducialPoints",
    "PlateFiducial",
    "TooFewPoints",
    "check_min_points",
    "dictionary_family",
    "fiducial_markers",
    "fiducial_object_points",
    "make_fiducial_detector",
    "parse_fiducial_spec",
    "solve_frame_pose",
]

Array = NDArray[np.float64]

MIN_CHARUCO_CORNERS = 6
"""Fewest ChArUco corners (over at least two board rows and two columns) that make a frame."""
MIN_MARKERS = 2
"""Fewest whole markers of a grid board or a marker plate that make a frame."""

FIDUCIAL_FORMS = (
    "aruco:DICT:ID:SIDE_M, charuco:SQUARESXxSQUARESY:SQUARE_M:MARKER_M:DICT[:legacy], "
    "arucogrid:DICT:COLSxROWS:MARKER_M:SEP_M[:FIRST_ID] or "
    "markerplate:DICT:SIDE_M:ID@X,Y[,YAW_DEG];..."
)


@dataclass(frozen=True)
class BoardFiducial:
    """A ChArUco or ArUco grid board as the monitor fiducial (``spec`` says which)."""

    spec: CharucoSpec | ArucoGridSpec

    @property
    def dictionary(self) -> str:
        return self.spec.dictionary


@dataclass(frozen=True)
class PlateFiducial:
    """Individual markers at known places on one plate (:class:`MarkerPlateSpec`)."""

    spec: MarkerPlateSpec

    @property
    def dictionary(self) -> str:
        return self.spec.dictionary


Fiducial = MarkerFiducial | BoardFiducial | PlateFiducial
"""Any monitor fiducial (see the module docstring)."""


class TooFewPoints(FiducialNotFound):
    """The fiducial is in view only in part, below its minimum-points rule."""

    def __init__(self, fiducial: str, found: int, needed: str) -> None:
        CalwatchError.__init__(
            self,
            f"fiducial {fiducial}: {found} point(s) found, expected {needed} (occluded, out of "
            "view, or too small in the image?)",
        )
        self.marker_id = -1
        self.dictionary = fiducial
        self.seen = []
        self.found = found


@dataclass(frozen=True, eq=False)
class FiducialPoints:
    """Detected points of a fiducial in one frame: ``ids`` (M,) corner ids, ``P_fid`` (M, 3) m
    in ``fid`` and ``uv`` (M, 2) px (full-frame pixels, OpenCV convention); rows correspond."""

    ids: NDArray[np.int64] = field(repr=False)
    P_fid: Array = field(repr=False)
    uv: Array = field(repr=False)

    @property
    def n(self) -> int:
        """Number of points."""
        return int(self.ids.shape[0])


def parse_fiducial_spec(spec: str) -> Fiducial:
    """The fiducial of a spec string (module docstring); raises :class:`InvalidInput` naming
    what is wrong and the accepted forms."""
    if not isinstance(spec, str):
        raise InvalidInput(f"fiducial spec {spec!r}: expected a string, one of {FIDUCIAL_FORMS}")
    kind = spec.strip().split(":", 1)[0].lower()
    if kind == "markerplate":
        return PlateFiducial(parse_marker_plate(spec))
    if kind == "chessboard":
        raise InvalidTargetSpec(
            spec,
            "a chessboard cannot be a fiducial (its corner order is ambiguous and it cannot be "
            f"seen in part); expected {FIDUCIAL_FORMS}",
        )
    if kind not in ("aruco", "charuco", "arucogrid"):
        raise InvalidTargetSpec(spec, f"unknown fiducial kind {kind!r}; expected {FIDUCIAL_FORMS}")
    target = parse_target_spec(spec)
    if isinstance(target, ArucoSpec):
        return MarkerFiducial(target.dictionary, target.marker_id, target.side_m)
    assert isinstance(target, CharucoSpec | ArucoGridSpec)
    return BoardFiducial(target)


def dictionary_family(dictionary: str) -> str:
    """The codes a dictionary draws from: OpenCV's ``DICT_NxN_50/100/250/1000`` of one size are
    prefixes of one another (id 7 of ``DICT_4X4_50`` is id 7 of ``DICT_4X4_1000``), so they are
    one family ``DICT_NxN``; any other dictionary is its own."""
    head, _, count = dictionary.rpartition("_")
    if head.startswith("DICT_") and "X" in head and count in ("50", "100", "250", "1000"):
        return head
    return dictionary


def fiducial_markers(fiducial: Fiducial) -> tuple[str, frozenset[int]]:
    """The dictionary and the marker ids the fiducial's detector looks for (a ChArUco board:
    OpenCV's ids ``0..n-1``). Two fiducials sharing an id of one :func:`dictionary_family` would
    be confused."""
    if isinstance(fiducial, MarkerFiducial):
        return fiducial.dictionary, frozenset({fiducial.marker_id})
    if isinstance(fiducial, PlateFiducial):
        return fiducial.dictionary, frozenset(fiducial.spec.marker_ids)
    spec = fiducial.spec
    if isinstance(spec, CharucoSpec):
        return spec.dictionary, frozenset(range(spec.squares_x * spec.squares_y // 2))
    return spec.dictionary, frozenset(spec.marker_ids)


def fiducial_object_points(fiducial: Fiducial) -> tuple[NDArray[np.int64], Array]:
    """Every point of the fiducial: corner ids (M,) and ``P_fid`` (M, 3) m, ordered by id."""
    if isinstance(fiducial, MarkerFiducial):
        return np.arange(4, dtype=np.int64), marker_object_points(fiducial.side_m)
    if isinstance(fiducial, PlateFiducial):
        ids = np.array(
            [4 * m + k for m in fiducial.spec.marker_ids for k in range(4)], dtype=np.int64
        )
        P = fiducial.spec.marker_corners().reshape(-1, 3)
        order = np.argsort(ids)
        return ids[order], P[order]
    spec = fiducial.spec
    if isinstance(spec, CharucoSpec):
        return np.arange(spec.n_corners, dtype=np.int64), spec.object_points()
    ids = np.array([4 * m + k for m in spec.marker_ids for k in range(4)], dtype=np.int64)
    return ids, spec.object_points()


def check_min_points(fiducial: BoardFiducial | PlateFiducial, pts: FiducialPoints) -> None:
    """Raise :class:`TooFewPoints` unless ``pts`` satisfy the minimum-points rule of a board or
    marker plate (module docstring)."""
    name = fiducial.spec.to_string()
    if isinstance(fiducial.spec, CharucoSpec):
        sq = fiducial.spec.square_m
        cols = np.unique(np.round(pts.P_fid[:, 0] / sq)).size
        rows = np.unique(np.round(pts.P_fid[:, 1] / sq)).size
        if pts.n < MIN_CHARUCO_CORNERS or cols < 2 or rows < 2:
            raise TooFewPoints(
                name,
                pts.n,
                f">= {MIN_CHARUCO_CORNERS} ChArUco corners over >= 2 rows and 2 columns "
                f"(got {rows} row(s), {cols} column(s))",
            )
        return
    markers = np.unique(pts.ids // 4).size
    if markers < MIN_MARKERS:
        raise TooFewPoints(name, pts.n, f">= {MIN_MARKERS} whole markers (got {markers})")


def _plate_points(image: NDArray[np.uint8], fiducial: PlateFiducial) -> FiducialPoints:
    """Markers of a plate by id (others and duplicates dropped), corners refined."""
    ids_m, C = detect_markers(image, fiducial.dictionary)
    ids_all, P_all = fiducial_object_points(fiducial)
    wanted = set((ids_all // 4).tolist())
    uniq, counts = np.unique(ids_m, return_counts=True)
    keep = [k for k, i in enumerate(ids_m) if int(i) in wanted and counts[uniq == i][0] == 1]
    if not keep:
        return FiducialPoints(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 2)))
    ids = np.array([4 * int(ids_m[k]) + j for k in keep for j in range(4)], dtype=np.int64)
    uv = np.concatenate([C[k] for k in keep])
    P = P_all[np.searchsorted(ids_all, ids)]
    return FiducialPoints(ids, P, uv)


def _detect_points(
    image: NDArray[np.uint8], fiducial: Fiducial, marker_det: object
) -> FiducialPoints:
    if isinstance(fiducial, MarkerFiducial):
        uv = detect_marker(image, fiducial, marker_det)  # type: ignore[arg-type]
        return FiducialPoints(
            np.arange(4, dtype=np.int64), marker_object_points(fiducial.side_m), uv
        )
    if isinstance(fiducial, PlateFiducial):
        return _plate_points(image, fiducial)
    d = detect_target(image, fiducial.spec)
    return FiducialPoints(
        np.asarray(d.ids, np.int64), np.array(d.object_points), np.array(d.image_points)
    )


def make_fiducial_detector(
    fiducial: Fiducial,
) -> Callable[[NDArray[np.uint8], tuple[int, int, int, int] | None], FiducialPoints]:
    """A detector ``(image, roi) -> FiducialPoints`` for grey frames (H, W) uint8.

    ``roi`` ``(x0, y0, x1, y1)`` px: search that window first (where the fiducial is expected)
    and the whole frame when the fiducial is not found there (enough points by the rule of the
    module docstring). Raises :class:`~registry.core.fiducial.FiducialNotFound` (a single marker
    absent or seen twice) or :class:`TooFewPoints`.
    """
    marker_det = (
        make_marker_detector(fiducial.dictionary) if isinstance(fiducial, MarkerFiducial) else None
    )

    def found(image: NDArray[np.uint8]) -> FiducialPoints:
        pts = _detect_points(image, fiducial, marker_det)
        if not isinstance(fiducial, MarkerFiducial):
            check_min_points(fiducial, pts)
        return pts

    def detect(
        image: NDArray[np.uint8], roi: tuple[int, int, int, int] | None = None
    ) -> FiducialPoints:
        check_grey_frame(image)
        if roi is not None:
            x0, y0, x1, y1 = roi
            if x1 - x0 >= 16 and y1 - y0 >= 16:
                try:
                    pts = found(np.ascontiguousarray(image[y0:y1, x0:x1]))
                except FiducialNotFound:
                    pass
                else:
                    return FiducialPoints(pts.ids, pts.P_fid, pts.uv + np.array([x0, y0], float))
        return found(image)

    return detect


def solve_frame_pose(
    fiducial: Fiducial,
    pts: FiducialPoints,
    camera: CameraModel,
    prior: FramedTransform | None = None,
) -> FramePose:
    """``T_cam_fid`` of one frame from its detected points (module docstring), with the ids."""
    if isinstance(fiducial, MarkerFiducial):
        pose = estimate_marker_pose(pts.uv, fiducial.side_m, camera, prior)
    else:
        pose = estimate_board_pose(pts.P_fid, pts.uv, camera, prior)
    return FramePose(
        pose.T_cam_fid, pose.P_fid, pose.uv, pose.residuals_px, pose.ambiguity, pts.ids
    )
