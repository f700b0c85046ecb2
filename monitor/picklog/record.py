"""One pick: the vision app's input (:class:`Pick`) and the stored record (:class:`PickRecord`).

:class:`Pick` is what a vision process hands to :class:`~monitor.picklog.logger.PickLogger`: the
frame (numpy, not copied: do not write into it after ``log()``), the detected keypoints, the object
pose in the camera frame and the quality numbers. :class:`PickRecord` is the JSON record written to
the ``/pick/record`` channel: the pick without its frame, plus what the logger adds through the
calibration in use (``T_base_cam``, ``T_base_obj``, ``T_base_grasp``, every artefact version).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    PlainValidator,
    WithJsonSchema,
)

from monitor.picklog.errors import InvalidPick
from registry.core.frames import FramedTransform

__all__ = [
    "INT32_MAX",
    "INT64_MAX",
    "MAX_ID_CHARS",
    "MIN_TIME_NS",
    "FrameInfo",
    "JsonValue",
    "Pick",
    "PickOutcome",
    "PickRecord",
    "Transform",
    "id_problem",
    "time_problem",
]

JsonValue = str | int | float | bool | None | list[Any] | dict[str, Any]

INT64_MAX = 2**63 - 1  # MCAP log times are uint64, the index's time column int64
INT32_MAX = 2**31 - 1  # the index's count columns (PostgreSQL ``integer``)
MIN_TIME_NS = 946_684_800_000_000_000  # 2000-01-01T00:00:00Z: earlier is a clock that was never set
MAX_ID_CHARS = 128  # the index's id columns are VARCHAR(128)


def id_problem(name: str, value: object) -> str | None:
    """Why ``value`` is not a usable id (pick id, camera serial, part), or ``None``.

    Ids are printed in tables and stored in the index: 1 to 128 printable characters, no NUL,
    newline, tab or other control character."""
    if not isinstance(value, str) or not value:
        return f"{name} must be a non-empty string, got {value!r}"
    if len(value) > MAX_ID_CHARS:
        return f"{name} has {len(value)} characters, at most {MAX_ID_CHARS} allowed"
    if not value.isprintable():
        bad = next(c for c in value if not c.isprintable())
        return (
            f"{name} {value!r} holds the control character {bad!r}: expected printable "
            "characters (no NUL, newline, tab or other control characters)"
        )
    return None


def time_problem(name: str, value: object) -> str | None:
    """Why ``value`` is not a plausible capture time (int ns since the Unix epoch), or ``None``."""
    if not isinstance(value, int) or isinstance(value, bool):
        return f"{name} must be an int (ns since the Unix epoch, UTC), got {value!r}"
    if not MIN_TIME_NS <= value <= INT64_MAX:
        return (
            f"{name} {value} is out of range: expected ns since the Unix epoch between "
            f"{MIN_TIME_NS} (2000-01-01) and {INT64_MAX} (int64)"
        )
    return None


class PickOutcome(StrEnum):
    """What happened to the pick, as the cell reports it."""

    SUCCESS = "success"
    MISS = "miss"
    DROPPED = "dropped"
    COLLISION = "collision"
    NO_DETECTION = "no-detection"
    ABORTED = "aborted"
    UNKNOWN = "unknown"


def _transform_from_json(value: Any) -> FramedTransform:
    if isinstance(value, FramedTransform):
        return value
    if isinstance(value, dict):
        return FramedTransform.from_dict(value)
    raise ValueError(f"expected a framed transform {{parent, child, matrix}}, got {type(value)}")


Transform = Annotated[
    FramedTransform,
    PlainValidator(_transform_from_json),
    PlainSerializer(lambda T: T.to_dict(), return_type=dict),
    WithJsonSchema(
        {
            "type": "object",
            "description": "T_parent_child: pose of frame child in frame parent (m)",
            "properties": {
                "parent": {"type": "string"},
                "child": {"type": "string"},
                "matrix": {
                    "type": "array",
                    "description": "4x4 homogeneous, row-major, metres",
                    "items": {"type": "array", "items": {"type": "number"}},
                },
            },
            "required": ["parent", "child", "matrix"],
        }
    ),
]
"""A :class:`FramedTransform` in a pydantic model: JSON ``{"parent", "child", "matrix"}``."""


@dataclass(frozen=True)
class Pick:
    """One pick as the vision app saw it.

    - ``frame``: (H, W) grey or (H, W, 3) BGR, uint8 or uint16, or ``None`` (no frame). Kept by
      reference until encoded: hand a fresh array per pick (``VideoCapture.read`` does).
    - ``uv_px``: (N, 2) detected keypoints, pixels. ``P_obj``: (N, 3) their model points in the
      object frame, metres, where known.
    - ``T_cam_obj``: the estimated object pose in the camera frame.
    - ``T_base_flange``: the robot pose at image capture; required for an eye-in-hand camera.
    - ``time_ns``: capture time, integer ns since the Unix epoch (UTC).
    - ``part`` / ``gripper``: what is picked, with what: selects the registered grasp offset
      (:meth:`CalibrationSet.grasp_for`); ``None``: the calibration set's default offset.
    """

    pick_id: str
    time_ns: int
    camera_serial: str
    T_cam_obj: FramedTransform
    frame: NDArray[Any] | None = field(default=None, repr=False)
    uv_px: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)), repr=False)
    P_obj: NDArray[np.float64] | None = field(default=None, repr=False)
    inliers: int = 0
    reprojection_rms_px: float = math.nan
    outcome: PickOutcome = PickOutcome.UNKNOWN
    T_base_flange: FramedTransform | None = None
    application: dict[str, JsonValue] = field(default_factory=dict)
    part: str | None = None
    gripper: str | None = None

    def __post_init__(self) -> None:
        problem = id_problem("pick_id", self.pick_id)
        if problem is not None:
            raise InvalidPick(str(self.pick_id), problem)
        for name, value in (
            ("camera_serial", self.camera_serial),
            ("part", self.part),
            ("gripper", self.gripper),
        ):
            if value is not None or name == "camera_serial":
                problem = id_problem(name, value)
                if problem is not None:
                    raise InvalidPick(self.pick_id, problem)
        for name in ("time_ns", "inliers"):  # numpy integers are ints here (no bool, no float)
            value = getattr(self, name)
            if isinstance(value, np.integer):
                object.__setattr__(self, name, int(value))
        problem = time_problem("time_ns", self.time_ns)
        if problem is not None:
            raise InvalidPick(self.pick_id, problem)
        if (self.T_cam_obj.parent, self.T_cam_obj.child) != ("cam", "obj"):
            raise InvalidPick(self.pick_id, f"expected T_cam_obj, got {self.T_cam_obj.name}")
        if self.T_base_flange is not None and (
            (self.T_base_flange.parent, self.T_base_flange.child) != ("base", "flange")
        ):
            raise InvalidPick(
                self.pick_id, f"expected T_base_flange, got {self.T_base_flange.name}"
            )
        uv = np.asarray(self.uv_px, dtype=np.float64)
        if uv.ndim != 2 or uv.shape[1] != 2:
            raise InvalidPick(self.pick_id, f"uv_px has shape {uv.shape}, expected (N, 2) pixels")
        object.__setattr__(self, "uv_px", uv)
        if self.P_obj is not None:
            P = np.asarray(self.P_obj, dtype=np.float64)
            if P.shape != (uv.shape[0], 3):
                raise InvalidPick(
                    self.pick_id, f"P_obj has shape {P.shape}, expected ({uv.shape[0]}, 3) metres"
                )
            object.__setattr__(self, "P_obj", P)
        if self.frame is not None:
            f = self.frame
            if not isinstance(f, np.ndarray) or f.dtype not in (np.uint8, np.uint16):
                raise InvalidPick(self.pick_id, "frame must be a uint8 or uint16 numpy array")
            if not (f.ndim == 2 or (f.ndim == 3 and f.shape[2] in (1, 3))) or f.size == 0:
                raise InvalidPick(
                    self.pick_id, f"frame has shape {f.shape}, expected (H, W) or (H, W, 3)"
                )
        if (
            not isinstance(self.inliers, int)
            or isinstance(self.inliers, bool)
            or not 0 <= self.inliers <= INT32_MAX
        ):
            raise InvalidPick(
                self.pick_id, f"inliers must be an int in [0, {INT32_MAX}], got {self.inliers!r}"
            )
        rms = self.reprojection_rms_px
        if not math.isnan(rms) and not (math.isfinite(rms) and rms >= 0):
            raise InvalidPick(
                self.pick_id,
                f"reprojection_rms_px must be finite and >= 0 (NaN: not given), got {rms!r}",
            )


class FrameInfo(BaseModel):
    """How the pick's frame was stored (or why not)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    encoding: str | None = Field(description="'png', 'jpeg' or null when there is no frame")
    width_px: int = 0
    height_px: int = 0
    dropped: bool = Field(False, description="true when the frame was dropped under overload")
    skipped: bool = Field(
        False, description="true when the frame policy did not keep the frame (not a drop)"
    )


class PickRecord(BaseModel):
    """The JSON record of one pick on ``/pick/record`` (what the logger stores, frame aside)."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)

    pick_id: str
    time_ns: int = Field(description="capture time, ns since the Unix epoch, UTC")
    camera_serial: str
    outcome: PickOutcome
    uv_px: list[tuple[float, float]] = Field(description="(N, 2) keypoints, pixels")
    P_obj: list[tuple[float, float, float]] | None = Field(
        None, description="(N, 3) model points of the keypoints, object frame, metres"
    )
    inliers: int
    reprojection_rms_px: float | None
    T_cam_obj: Transform
    T_base_flange: Transform | None = None
    T_base_cam: Transform
    T_base_obj: Transform
    T_base_grasp: Transform | None = None
    part: str | None = Field(None, description="the part picked (selects the grasp offset)")
    gripper: str | None = None
    calibration_versions: dict[str, int] = Field(
        description="artefact kind -> version in use (grasp: the offset of this pick's part)"
    )
    frame: FrameInfo
    topics: list[str] = Field(description="every topic this pick wrote, the record included")
    application: dict[str, Any] = Field(default_factory=dict)
