"""The monitor fiducial in one frame: detection with sub-pixel corners and the pose ``T_cam_fid``.

A single ArUco marker is detected by id with ``cv2.aruco.ArucoDetector`` and
``CORNER_REFINE_SUBPIX`` (not ``APRILTAG``: a constant ~0.47 px offset and 6-16x slower), and its
pose is solved with ``SOLVEPNP_IPPE_SQUARE`` then ``solvePnPRefineLM``. IPPE returns both
solutions of the planar two-fold ambiguity; for a small marker seen nearly head-on they reproject
almost equally well and the wrong one is a flipped tilt, so when a ``prior`` pose is given (the
reference mapped into the camera) the solution closer to it is taken among those that fit.
A board fiducial (ArUco grid, ChArUco) enters as matched object/image points
(:func:`estimate_board_pose`), so the target module can feed its own detections.

Frames: ``fid`` is the marker frame of OpenCV's IPPE-square convention: origin at the marker
centre, +x to the right of the marker image, +y up, +z out of the marker face (towards a camera
that sees it). Corners in OpenCV order: top-left, top-right, bottom-right, bottom-left, i.e.
``(-s/2, s/2, 0), (s/2, s/2, 0), (s/2, -s/2, 0), (-s/2, -s/2, 0)`` for side ``s`` (m).
Pixels: ``uv`` (N, 2), OpenCV convention (pixel centres at integer coordinates).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform, T_from_R_t, rotation_angle
from registry.errors import CalibrationError, CalwatchError, InvalidInput

__all__ = [
    "CorruptFrame",
    "DuplicateFiducial",
    "FiducialNotFound",
    "FramePose",
    "FrameSizeMismatch",
    "MarkerFiducial",
    "PoseNotFound",
    "check_grey_frame",
    "detect_marker",
    "estimate_board_pose",
    "estimate_marker_pose",
    "make_marker_detector",
    "marker_object_points",
    "reproject",
    "roi_around",
]

Array = NDArray[np.float64]

AMBIGUITY_RMS_FACTOR = 3.0
"""With a prior, an IPPE solution is eligible when its RMS is within this factor of the best one
(plus :data:`AMBIGUITY_RMS_SLACK_PX`): the two solutions of a head-on marker both fit to noise."""
AMBIGUITY_RMS_SLACK_PX = 0.05
DISTINCT_RAD = 1e-3
"""Refined IPPE solutions closer than this (rad) are one solution."""


class FiducialNotFound(CalwatchError, LookupError):
    """The fiducial (marker id) is not in the frame: occluded, absent, or out of view."""

    def __init__(self, marker_id: int, dictionary: str, seen: list[int]) -> None:
        self.marker_id = marker_id
        self.dictionary = dictionary
        self.seen = seen
        others = f"markers seen: {sorted(seen)}" if seen else "no marker of that dictionary seen"
        super().__init__(f"fiducial {dictionary} id {marker_id} not found in the frame ({others})")


class DuplicateFiducial(FiducialNotFound):
    """The fiducial's id is seen more than once: it cannot be identified."""

    def __init__(self, marker_id: int, dictionary: str, count: int) -> None:
        CalwatchError.__init__(
            self,
            f"fiducial {dictionary} id {marker_id} seen {count} times in the frame: expected "
            "exactly one (another marker with the same id in view?)",
        )
        self.marker_id = marker_id
        self.dictionary = dictionary
        self.seen = [marker_id] * count


class CorruptFrame(InvalidInput):
    """A frame that is not a non-empty 2-D uint8 grey image."""

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(f"corrupted frame: {problem}; expected a 2-D uint8 grey image")


class FrameSizeMismatch(InvalidInput):
    """A frame whose size does not match the image size of the intrinsics."""

    def __init__(self, got_wh: tuple[int, int], expected_wh: tuple[int, int]) -> None:
        self.got_wh = got_wh
        self.expected_wh = expected_wh
        super().__init__(
            f"frame is {got_wh[0]}x{got_wh[1]} px but the intrinsics are for "
            f"{expected_wh[0]}x{expected_wh[1]} px (wrong camera, binning or lens?)"
        )


class PoseNotFound(CalibrationError):
    """PnP did not return a usable pose for the detected points."""

    def __init__(self, problem: str) -> None:
        self.problem = problem
        super().__init__(f"fiducial pose not found: {problem}")


@dataclass(frozen=True)
class MarkerFiducial:
    """A single ArUco marker: ``dictionary`` (OpenCV name, e.g. ``DICT_5X5_250``), ``marker_id``,
    ``side_m`` (outer side of the black border, metres)."""

    dictionary: str
    marker_id: int
    side_m: float

    def __post_init__(self) -> None:
        if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
            raise InvalidInput(
                f"unknown ArUco dictionary {self.dictionary!r}: expected an OpenCV name such as "
                "'DICT_5X5_250'"
            )
        size = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary)).bytesList
        if not 0 <= self.marker_id < size.shape[0]:
            raise InvalidInput(
                f"marker id {self.marker_id} is not in {self.dictionary}: expected "
                f"0 <= id < {size.shape[0]}"
            )
        if not (np.isfinite(self.side_m) and 0.0 < self.side_m < 10.0):
            raise InvalidInput(f"marker side {self.side_m!r} m: expected 0 < side < 10 m")


def marker_object_points(side_m: float) -> Array:
    """Corners (4, 3), metres, in the ``fid`` frame, in OpenCV's IPPE-square order."""
    h = side_m / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def make_marker_detector(dictionary: str) -> cv2.aruco.ArucoDetector:
    """An ``ArucoDetector`` for ``dictionary`` with sub-pixel corner refinement."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    # Half-window up to half a module (it must not reach the marker's inner pattern), at most
    # 10 px: larger windows average more edge pixels (~25 % less corner noise and half the
    # inward bias of the default 0.3-module window, measured on the synthetic renders).
    params.cornerRefinementWinSize = 10
    params.relativeCornerRefinmentWinSize = 0.5
    params.cornerRefinementMaxIterations = 50
    params.cornerRefinementMinAccuracy = 0.001
    return cv2.aruco.ArucoDetector(
        cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, dictionary)), params
    )


def check_grey_frame(
    image: object, image_size_wh: tuple[int, int] | None = None
) -> NDArray[np.uint8]:
    """Return ``image`` if it is a non-empty 2-D uint8 array of size ``image_size_wh`` (w, h) px.

    Raises :class:`CorruptFrame` or :class:`FrameSizeMismatch`.
    """
    if not isinstance(image, np.ndarray):
        raise CorruptFrame(f"got {type(image).__name__}, not an array")
    if image.ndim != 2:
        raise CorruptFrame(f"shape is {image.shape}")
    if image.dtype != np.uint8:
        raise CorruptFrame(f"dtype is {image.dtype}")
    if image.size == 0:
        raise CorruptFrame("empty image")
    got = (int(image.shape[1]), int(image.shape[0]))
    if image_size_wh is not None and got != tuple(image_size_wh):
        raise FrameSizeMismatch(got, (int(image_size_wh[0]), int(image_size_wh[1])))
    return image


def roi_around(
    uv: Array, image_size_wh: tuple[int, int], margin_px: float
) -> tuple[int, int, int, int]:
    """Window ``(x0, y0, x1, y1)`` px (half-open) around ``uv`` (M, 2), clipped to the image."""
    w, h = image_size_wh
    x0 = max(int(np.floor(uv[:, 0].min() - margin_px)), 0)
    y0 = max(int(np.floor(uv[:, 1].min() - margin_px)), 0)
    x1 = min(int(np.ceil(uv[:, 0].max() + margin_px)) + 1, w)
    y1 = min(int(np.ceil(uv[:, 1].max() + margin_px)) + 1, h)
    return x0, y0, x1, y1


def detect_marker(
    image: NDArray[np.uint8],
    fiducial: MarkerFiducial,
    detector: cv2.aruco.ArucoDetector | None = None,
    roi: tuple[int, int, int, int] | None = None,
) -> Array:
    """Sub-pixel corners ``uv`` (4, 2), px, of ``fiducial`` in a grey ``image`` (H, W) uint8.

    ``roi`` ``(x0, y0, x1, y1)``: search only that window (where the fiducial is expected; ~10x
    faster on a 5 MP frame) and fall back to the whole frame when it is not found there; corners
    are in full-frame pixels either way. Raises :class:`FiducialNotFound` when the id is absent
    and :class:`DuplicateFiducial` when it is seen more than once.
    """
    check_grey_frame(image)
    det = detector if detector is not None else make_marker_detector(fiducial.dictionary)
    if roi is not None:
        x0, y0, x1, y1 = roi
        if x1 - x0 >= 16 and y1 - y0 >= 16:
            try:
                uv = _detect(image[y0:y1, x0:x1], fiducial, det)
            except FiducialNotFound:
                pass
            else:
                return uv + np.array([x0, y0], dtype=np.float64)
    return _detect(image, fiducial, det)


def _detect(
    image: NDArray[np.uint8], fiducial: MarkerFiducial, det: cv2.aruco.ArucoDetector
) -> Array:
    corners, ids, _ = det.detectMarkers(image)
    seen = [] if ids is None else [int(i) for i in ids.reshape(-1)]
    hits = [k for k, i in enumerate(seen) if i == fiducial.marker_id]
    if not hits:
        raise FiducialNotFound(fiducial.marker_id, fiducial.dictionary, seen)
    if len(hits) > 1:
        raise DuplicateFiducial(fiducial.marker_id, fiducial.dictionary, len(hits))
    return np.asarray(corners[hits[0]], dtype=np.float64).reshape(4, 2)


@dataclass(frozen=True)
class FramePose:
    """The fiducial pose solved from one frame.

    ``T_cam_fid``: the fiducial in the camera optical frame. ``P_fid`` (M, 3), m: object points;
    ``uv`` (M, 2), px: their detections; ``residuals_px`` (M, 2): detection minus reprojection.
    ``ambiguity``: RMS of the other IPPE solution over the chosen one's (``inf`` for board PnP);
    near 1 means the tilt is ambiguous (head-on small marker). ``ids`` (M,): the fiducial's
    corner ids of the rows (``None``: rows 0..M-1, every corner, as for a single marker); frames
    of a partly occluded board see different subsets.
    """

    T_cam_fid: FramedTransform
    P_fid: Array = field(repr=False)
    uv: Array = field(repr=False)
    residuals_px: Array = field(repr=False)
    ambiguity: float
    ids: NDArray[np.int64] | None = field(default=None, repr=False)

    @property
    def point_ids(self) -> NDArray[np.int64]:
        """Corner ids (M,) of the rows (``ids``, or 0..M-1)."""
        if self.ids is None:
            return np.arange(self.P_fid.shape[0], dtype=np.int64)
        return self.ids

    @property
    def rms_px(self) -> float:
        """RMS reprojection error per point (px)."""
        return float(np.sqrt(np.mean(np.sum(self.residuals_px**2, axis=1))))


def reproject(T_cam_fid: FramedTransform, P_fid: Array, camera: CameraModel) -> Array:
    """Pixels (M, 2) of ``P_fid`` (M, 3), m, seen through ``T_cam_fid`` and ``camera``."""
    return camera.project_pose(P_fid, T_cam_fid)


def _framed(rvec: NDArray[np.float64], tvec: NDArray[np.float64]) -> FramedTransform:
    R, _ = cv2.Rodrigues(rvec)
    return FramedTransform("cam", "fid", T_from_R_t(R, tvec.reshape(3)))


def _refine(
    P: Array, uv: Array, camera: CameraModel, rvec: Array, tvec: Array
) -> tuple[FramedTransform, Array]:
    r, t = camera.refine_pose(P, uv, rvec, tvec)
    T = _framed(r, t)
    return T, uv - reproject(T, P, camera)


def _check_points(P_fid: Array, uv: Array, minimum: int) -> tuple[Array, Array]:
    P = np.ascontiguousarray(P_fid, dtype=np.float64)
    q = np.ascontiguousarray(uv, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or q.shape != (P.shape[0], 2):
        raise InvalidInput(
            f"object points {P.shape} and image points {q.shape}: expected (M, 3) and (M, 2)"
        )
    if P.shape[0] < minimum:
        raise InvalidInput(f"{P.shape[0]} points: at least {minimum} are needed for a pose")
    if not (np.all(np.isfinite(P)) and np.all(np.isfinite(q))):
        raise InvalidInput("object or image points contain NaN or infinity")
    return P, q


def estimate_marker_pose(
    uv: Array,
    side_m: float,
    camera: CameraModel,
    prior: FramedTransform | None = None,
) -> FramePose:
    """``T_cam_fid`` of a square marker from its corners ``uv`` (4, 2) px (OpenCV order).

    IPPE-square gives both planar solutions; each is refined with Levenberg-Marquardt in the
    image. Without a ``prior`` (``T_cam_fid``) the better-fitting one wins; with one, the
    solution closest in rotation to the prior among those that fit (see
    :data:`AMBIGUITY_RMS_FACTOR`).
    """
    P, q = _check_points(marker_object_points(side_m), uv, 4)
    if prior is not None and (prior.parent, prior.child) != ("cam", "fid"):
        raise InvalidInput(f"prior must be T_cam_fid, got {prior.name}")
    q0, K0, d0 = camera.pnp_inputs(q)
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(P, q0, K0, d0, flags=cv2.SOLVEPNP_IPPE_SQUARE)
    if n == 0:
        raise PoseNotFound("IPPE-square returned no solution for the marker corners")
    sols = [
        _refine(P, q, camera, np.asarray(r, np.float64), np.asarray(t, np.float64))
        for r, t in zip(rvecs, tvecs, strict=True)
    ]
    sols = [s for s in sols if s[0].t[2] > 0]  # the marker must be in front of the camera
    if not sols:
        raise PoseNotFound("every IPPE solution puts the marker behind the camera")
    # LM often pulls both IPPE starts into the same minimum: keep distinct solutions only.
    distinct: list[tuple[FramedTransform, Array]] = []
    for s in sols:
        if all(rotation_angle(s[0].R.T @ o[0].R) > DISTINCT_RAD for o in distinct):
            distinct.append(s)
    sols = distinct
    rms = [float(np.sqrt(np.mean(np.sum(r**2, axis=1)))) for _, r in sols]
    order = sorted(range(len(sols)), key=rms.__getitem__)
    best = order[0]
    if prior is not None:
        fit = [
            k for k in order if rms[k] <= AMBIGUITY_RMS_FACTOR * rms[best] + AMBIGUITY_RMS_SLACK_PX
        ]
        best = min(fit, key=lambda k: rotation_angle(sols[k][0].R.T @ prior.R))
    others = [rms[k] for k in order if k != best]
    ambiguity = (min(others) / max(rms[best], 1e-12)) if others else float("inf")
    T, res = sols[best]
    return FramePose(T, P, q, res, ambiguity)


def estimate_board_pose(
    P_fid: Array,
    uv: Array,
    camera: CameraModel,
    prior: FramedTransform | None = None,
) -> FramePose:
    """``T_cam_fid`` of a board fiducial from matched points: ``P_fid`` (M, 3) m, ``uv`` (M, 2) px.

    SQPnP (global, no initial guess) or the ``prior`` as the start, then LM refinement; M >= 4
    (ArUco grid corners, ChArUco corners as given by ``board.matchImagePoints``).
    """
    P, q = _check_points(P_fid, uv, 4)
    if prior is not None:
        r0 = np.asarray(cv2.Rodrigues(prior.R)[0], np.float64)
        t0 = prior.t.reshape(3, 1).copy()
    else:
        q0, K0, d0 = camera.pnp_inputs(q)
        ok, r_sq, t_sq = cv2.solvePnP(P, q0, K0, d0, flags=cv2.SOLVEPNP_SQPNP)
        if not ok:
            raise PoseNotFound("SQPnP found no pose for the board points")
        r0, t0 = np.asarray(r_sq, np.float64), np.asarray(t_sq, np.float64)
    T, res = _refine(P, q, camera, r0, t0)
    if T.t[2] <= 0:
        raise PoseNotFound("the board pose puts the fiducial behind the camera")
    return FramePose(T, P, q, res, float("inf"))
