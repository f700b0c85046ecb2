"""The daemon's HTTP API (FastAPI): health, metrics, trigger a check, picks, active calibrations.

Every route needs ``Authorization: Bearer <token>`` when a token is configured (401 otherwise;
the scheme in any case, the token compared in constant time); request bodies over
``max_request_bytes`` get 413 before they are read into memory, picks already over the largest
frame a calibrated camera can send (:mod:`monitor.daemon.api_guard`); malformed bodies get 422.
The virtual cell's fault injection (``POST /v1/sim/faults``) exists only for ``sim:`` cameras
(404 for any other).
"""

from __future__ import annotations

import logging
from typing import Annotated, Any

import numpy as np
from fastapi import FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest
from pydantic import BaseModel, ConfigDict, Field, StrictFloat, StrictInt

from monitor.check.store import Trigger
from monitor.daemon.api_guard import BodyLimit, Guard, pick_body_limit
from monitor.daemon.pick_api import add_pick_route
from monitor.daemon.state import DaemonState
from monitor.sim.cell import Fault, FaultKind
from registry.core.drift import MAX_FRAMES_PER_CHECK, MIN_FRAMES_PER_CHECK
from registry.core.frames import FramedTransform, T_from_R_t
from registry.core.rotations import R_from_rotvec
from registry.errors import CalwatchError

__all__ = ["CheckRequest", "FaultRequest", "make_app"]

log = logging.getLogger(__name__)


class CheckRequest(BaseModel):
    """``POST /v1/checks``: run a check of ``camera`` now.

    ``frames`` is a JSON integer in 2..100 (``true`` or ``2.0`` are 422, not coerced): one frame
    cannot estimate its own noise (:data:`~registry.core.drift.MIN_FRAMES_PER_CHECK`).
    """

    model_config = ConfigDict(extra="forbid")
    camera: str = Field(min_length=1, max_length=128)
    frames: StrictInt | None = Field(None, ge=MIN_FRAMES_PER_CHECK, le=MAX_FRAMES_PER_CHECK)
    T_base_flange: list[StrictFloat] | None = Field(
        None, min_length=16, max_length=16, description="eye-in-hand check pose, 4x4 row-major, m"
    )


_Mm = Annotated[float, Field(ge=-1000.0, le=1000.0)]
_Deg = Annotated[float, Field(ge=-180.0, le=180.0)]


class FaultRequest(BaseModel):
    """``POST /v1/sim/faults``: inject a fault into a ``sim:`` camera's virtual cell now."""

    model_config = ConfigDict(extra="forbid")
    camera: str = Field(min_length=1, max_length=128)
    kind: FaultKind
    duration_s: float | None = Field(None, gt=0, le=1e7)
    translation_mm: tuple[_Mm, _Mm, _Mm] = (0.0, 0.0, 0.0)
    rotation_deg: tuple[_Deg, _Deg, _Deg] = (0.0, 0.0, 0.0)


def make_app(state: DaemonState) -> Any:
    """The ASGI app over ``state`` (wrapped in :class:`Guard`)."""
    app = FastAPI(title="calwatch daemon", version=state.version)

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError) -> JSONResponse:
        # Without the offending input: it may not be JSON-encodable (Infinity) and it is the
        # client's own data.
        errors = [
            {"loc": [str(p) for p in e["loc"]], "msg": str(e["msg"]), "type": str(e["type"])}
            for e in exc.errors()
        ]
        return JSONResponse({"detail": errors}, status_code=422)

    @app.get("/healthz")
    def healthz() -> JSONResponse:
        report = state.health()
        return JSONResponse(report, status_code=200 if report["status"] == "ok" else 503)

    @app.get("/metrics")
    def metrics() -> Response:
        return Response(generate_latest(state.metrics_registry), media_type=CONTENT_TYPE_LATEST)

    @app.post("/v1/checks")
    def trigger_check(req: CheckRequest) -> dict[str, Any]:
        runner = state.runner(req.camera)
        if runner is None:
            raise HTTPException(404, f"camera {req.camera!r} is not configured")
        pose = None
        if req.T_base_flange is not None:
            try:
                pose = FramedTransform(
                    "base", "flange", np.array(req.T_base_flange, dtype=np.float64).reshape(4, 4)
                )
            except CalwatchError as exc:
                raise HTTPException(422, f"T_base_flange: {exc}") from exc
        result = runner.run(Trigger.API, frames=req.frames, T_base_flange=pose)
        return result.record.to_json()

    add_pick_route(app, state)

    @app.get("/v1/calibrations/active")
    def active() -> dict[str, Any]:
        return state.active_calibrations()

    @app.post("/v1/sim/faults")
    def inject(req: FaultRequest) -> dict[str, Any]:
        runner = state.runner(req.camera)
        if runner is None or runner.camera.cell is None:
            raise HTTPException(404, f"camera {req.camera!r} is not a configured sim: camera")
        now = int(state.clock())
        end = None if req.duration_s is None else now + int(req.duration_s * 1e9)
        delta = None
        try:
            if req.kind is FaultKind.NUDGE:
                R = R_from_rotvec(np.radians(np.array(req.rotation_deg)))
                delta = FramedTransform(
                    "cam", "camnew", T_from_R_t(R, np.array(req.translation_mm) / 1000.0)
                )
            fault = Fault(req.kind, now, end, delta)
        except CalwatchError as exc:
            raise HTTPException(422, str(exc)) from exc
        runner.camera.cell.faults.append(fault)
        log.warning("sim camera %s: fault %s injected", req.camera, req.kind.value)
        return {"camera": req.camera, "kind": req.kind.value, "start_ns": now, "end_ns": end}

    def limit(path: str) -> BodyLimit:
        if path == "/v1/picks":
            sizes = [
                r.snapshot.intrinsics.image_size
                for r in state.runners
                if r.snapshot is not None and r.snapshot.intrinsics is not None
            ]
            return pick_body_limit(sizes, state.max_request_bytes)
        return BodyLimit(state.max_request_bytes, "[daemon] max_request_bytes")

    return Guard(app, state.token, limit)
