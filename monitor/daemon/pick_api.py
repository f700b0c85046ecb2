"""``POST /v1/picks``: a pick over HTTP, through the same :class:`PickLogger` as in-process.

Multipart form: ``record`` (the JSON :class:`PickPost`) and ``frame`` (optional: the PNG or JPEG
bytes). The frame's header is read first and a frame whose declared size is not the camera's
calibrated size is refused (422) before a pixel is decoded (a decompression bomb costs nothing);
then it is decoded with ``cv2.imdecode``. 202 with the pick id once it is queued
(``frame_dropped: true`` when the log had to keep the pick without its frame); 200 with
``duplicate: true`` when this camera logged the pick id already (a retry of a pick that
arrived: nothing is written again); 422 for a record or frame that cannot be logged (nothing of
it reaches the log); 503 while the pick log is disabled or has no calibrated camera, and with
``Retry-After`` when its queue is full or it cannot write (disk full, unwritable directory: the
pick was not logged: retry it). Token (401) and
size (413) are the app's ``Guard``.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

import cv2
import numpy as np
from fastapi import FastAPI, File, Form, HTTPException, UploadFile
from fastapi.responses import JSONResponse
from numpy.typing import NDArray
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError
from starlette.concurrency import run_in_threadpool

from monitor.daemon.image_header import read_image_header
from monitor.daemon.pick_service import PickLogUnavailable
from monitor.daemon.state import DaemonState
from monitor.picklog.errors import PickLogClosed
from monitor.picklog.logger import LogOutcome
from monitor.picklog.record import (
    INT32_MAX,
    INT64_MAX,
    MAX_ID_CHARS,
    MIN_TIME_NS,
    Pick,
    PickOutcome,
    id_problem,
)
from registry.artefacts import describe_validation_error
from registry.core.frames import FramedTransform
from registry.errors import CalwatchError

__all__ = ["PickPost", "add_pick_route", "decode_frame", "pick_from_post"]

MAX_POINTS = 100_000

_Finite = Annotated[float, Field(allow_inf_nan=False)]


def _printable_id(value: str) -> str:
    problem = id_problem("id", value)
    if problem is not None:
        raise ValueError(problem.removeprefix("id "))
    return value


_Id = Annotated[str, Field(min_length=1, max_length=MAX_ID_CHARS), AfterValidator(_printable_id)]


class PickPost(BaseModel):
    """The JSON record of ``POST /v1/picks`` (lengths metres, pixels ``_px``, time int ns UTC)."""

    model_config = ConfigDict(extra="forbid")
    pick_id: _Id = Field(description="unique per camera; printable, no control characters")
    time_ns: int = Field(
        ge=MIN_TIME_NS,
        le=INT64_MAX,
        strict=True,
        description="capture time, ns since the Unix epoch, UTC (2000-01-01 .. int64)",
    )
    camera: _Id = Field(description="camera serial")
    T_cam_obj: list[_Finite] = Field(
        min_length=16, max_length=16, description="object pose in the camera, 4x4 row-major, m"
    )
    uv_px: list[tuple[_Finite, _Finite]] = Field([], max_length=MAX_POINTS)
    P_obj: list[tuple[_Finite, _Finite, _Finite]] | None = Field(
        None, max_length=MAX_POINTS, description="model points of uv_px, object frame, m"
    )
    inliers: int = Field(0, ge=0, le=INT32_MAX, strict=True)
    reprojection_rms_px: float | None = Field(None, ge=0, allow_inf_nan=False)
    outcome: PickOutcome = PickOutcome.UNKNOWN
    T_base_flange: list[_Finite] | None = Field(
        None, min_length=16, max_length=16, description="eye-in-hand robot pose, 4x4 row-major, m"
    )
    application: dict[str, Any] = Field(default_factory=dict)
    part: _Id | None = Field(None, description="the part picked: selects its grasp offset")
    gripper: _Id | None = None


def decode_frame(data: bytes, size_px: tuple[int, int] | None = None) -> NDArray[Any]:
    """PNG/JPEG bytes -> (H, W) or (H, W, 3) uint8/uint16; ValueError when not decodable.

    ``size_px``: the (width, height) the frame must have (the camera's calibrated size), checked
    on the header before decoding."""
    if not data:
        raise ValueError("frame: empty part (omit it for a pick without a frame)")
    head = read_image_header(data)
    declared = (head.width_px, head.height_px)
    if size_px is not None and declared != tuple(size_px):
        raise ValueError(
            f"frame: the {head.format.upper()} header declares {declared[0]}x{declared[1]} px, "
            f"the camera is calibrated for {size_px[0]}x{size_px[1]} px"
        )
    img = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise ValueError("frame: not a PNG or JPEG image cv2.imdecode can read")
    if img.shape[1::-1] != declared:
        raise ValueError(
            f"frame: decoded {img.shape[1]}x{img.shape[0]} px, header says "
            f"{declared[0]}x{declared[1]} px"
        )
    if img.ndim == 3 and img.shape[2] == 4:
        raise ValueError("frame: 4 channels (alpha): expected grey or BGR")
    return np.asarray(img)


def _T(name: str, parent: str, child: str, values: list[float]) -> FramedTransform:
    try:
        return FramedTransform(parent, child, np.array(values, dtype=np.float64).reshape(4, 4))
    except CalwatchError as exc:
        raise ValueError(f"{name}: {exc}") from exc


def pick_from_post(post: PickPost, frame: NDArray[Any] | None) -> Pick:
    """The :class:`Pick` of one request; ValueError (InvalidPick included) when invalid."""
    P = None if post.P_obj is None else np.array(post.P_obj, dtype=np.float64).reshape(-1, 3)
    rms = post.reprojection_rms_px
    return Pick(
        pick_id=post.pick_id,
        time_ns=post.time_ns,
        camera_serial=post.camera,
        T_cam_obj=_T("T_cam_obj", "cam", "obj", post.T_cam_obj),
        frame=frame,
        uv_px=np.array(post.uv_px, dtype=np.float64).reshape(-1, 2),
        P_obj=P,
        inliers=post.inliers,
        reprojection_rms_px=math.nan if rms is None else rms,
        outcome=post.outcome,
        T_base_flange=None
        if post.T_base_flange is None
        else _T("T_base_flange", "base", "flange", post.T_base_flange),
        application=post.application,
        part=post.part,
        gripper=post.gripper,
    )


def add_pick_route(app: FastAPI, state: DaemonState) -> None:
    """Register ``POST /v1/picks`` on ``app``."""

    @app.post("/v1/picks", status_code=202)
    async def post_pick(
        record: Annotated[str, Form(description="the JSON pick record (PickPost)")],
        frame: Annotated[UploadFile | None, File(description="PNG or JPEG frame")] = None,
    ) -> JSONResponse:
        service = state.pick_log
        if service is None:
            raise HTTPException(503, "the pick log is disabled ([picklog] enabled = false)")
        try:
            post = PickPost.model_validate_json(record)
        except ValidationError as exc:
            raise HTTPException(422, f"record: {describe_validation_error(exc)}") from exc
        data = None if frame is None else await frame.read()

        def ingest() -> LogOutcome:
            # On a worker thread: following the calibration asks the database (never on the
            # event loop), and it comes first so the frame is checked against the size of the
            # intrinsics active now.
            service.follow()
            size_px = service.image_size_px(post.camera)
            if size_px is None:  # unknown camera: refused before the frame is decoded
                return service.log(pick_from_post(post, None), follow=False)  # InvalidPick
            frame_px = None if data is None else decode_frame(data, size_px)
            return service.log(pick_from_post(post, frame_px), follow=False)

        try:
            outcome = await run_in_threadpool(ingest)
            retry_after = str(service.retry_after_s)
        except (PickLogUnavailable, PickLogClosed) as exc:
            raise HTTPException(503, str(exc)) from exc
        except ValueError as exc:  # InvalidPick, a bad transform or frame
            raise HTTPException(422, str(exc)) from exc
        finally:
            data = None  # the request's bytes: not kept past the request
        if outcome is LogOutcome.DROPPED:
            raise HTTPException(
                503,
                f"pick {post.pick_id} not logged: the pick log's queue is full; retry it",
                headers={"Retry-After": retry_after},
            )
        if outcome is LogOutcome.NOT_WRITABLE:
            raise HTTPException(
                503,
                f"pick {post.pick_id} not logged: the pick log cannot write "
                f"({service.health().get('problem') or 'write error'}); retry it",
                headers={"Retry-After": retry_after},
            )
        if outcome is LogOutcome.DUPLICATE:
            return JSONResponse(
                {"pick_id": post.pick_id, "queued": False, "duplicate": True}, status_code=200
            )
        body = {"pick_id": post.pick_id, "queued": True}
        if outcome is LogOutcome.FRAME_DROPPED:
            body["frame_dropped"] = True
        return JSONResponse(body, status_code=202)
