"""The daemon's HTTP pick ingest in-process (the real FastAPI app over a real SQLite registry and
the virtual cell's calibration), for the pick-log fault tests."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np
from prometheus_client import CollectorRegistry

from monitor.api import make_app
from monitor.checks import CheckRunner
from monitor.config import MonitorSettings, PickLogSettings
from monitor.daemon_state import DaemonState
from monitor.metrics import MonitorMetrics
from monitor.pick_service import PickLogService
from monitor.scheduler import MonitorScheduler
from registry.core.frames import FramedTransform, T_from_R_t
from tests.monitor.cellkit import T0_NS, Kit, make_kit

TOKEN = "faults-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


@dataclass
class Ingest:
    """The app, its state and the kit under it; ``post(record, frame)`` sends one pick."""

    app: Any
    state: DaemonState
    service: PickLogService
    kit: Kit
    metrics: CollectorRegistry
    directory: Path

    @property
    def size_px(self) -> tuple[int, int]:
        size = self.service.image_size_px(self.kit.cfg.serial)
        assert size is not None
        return size

    def request(self, method: str, path: str, **kw: Any) -> httpx.Response:
        async def go() -> httpx.Response:
            transport = httpx.ASGITransport(app=self.app, raise_app_exceptions=False)
            async with httpx.AsyncClient(transport=transport, base_url="http://t") as c:
                return await c.request(method, path, headers=AUTH, **kw)

        return asyncio.run(go())

    def post(self, rec: dict[str, Any], frame: bytes | None = None) -> httpx.Response:
        files: dict[str, Any] = {"record": (None, json.dumps(rec), "application/json")}
        if frame is not None:
            files["frame"] = ("frame.png", frame, "image/png")
        return self.request("POST", "/v1/picks", files=files)

    def frame_png(self, value: int = 128) -> bytes:
        w, h = self.size_px
        ok, png = cv2.imencode(".png", np.full((h, w), value, np.uint8))
        assert ok
        return png.tobytes()

    def metric(self, name: str, **labels: str) -> float:
        value = self.metrics.get_sample_value(name, labels)
        return 0.0 if value is None else value


def record(i: int, serial: str = "SIM-DEMO", **over: Any) -> dict[str, Any]:
    T = FramedTransform("cam", "obj", T_from_R_t(np.eye(3), np.array([0.0, 0.01 * i, 0.5])))
    rec: dict[str, Any] = {
        "pick_id": f"f-{i:04d}",
        "time_ns": T0_NS + i * 1_000_000,
        "camera": serial,
        "T_cam_obj": T.matrix.reshape(-1).tolist(),
        "inliers": 4,
        "outcome": "success",
    }
    rec.update(over)
    return rec


@contextmanager
def ingest(tmp: Path, directory: Path | None = None, **settings: Any) -> Iterator[Ingest]:
    """A running ingest writing to ``directory`` (default ``tmp/picks``); closed on exit."""
    kit = make_kit(tmp, commissioned=False)
    reg = CollectorRegistry()
    metrics = MonitorMetrics(reg, version="t", opencv="5", python="3")
    runner = CheckRunner(kit.cfg, kit.camera, kit.registry, kit.clock, metrics)
    sched = MonitorScheduler(MonitorSettings(cameras=(kit.cfg,)), [runner], clock=kit.clock)
    d = directory or tmp / "picks"
    service = PickLogService(
        PickLogSettings(**({"max_frame_wait_s": None, "frame_policy": "all"} | settings)),
        d,
        [kit.cfg],
        kit.registry,
        reg,
    )
    state = DaemonState(
        kit.registry, [runner], sched, metrics, reg, TOKEN, 64 << 20, "t", kit.clock, service
    )
    state.refresh_calibrations()
    service.refresh()
    try:
        yield Ingest(make_app(state), state, service, kit, reg, d)
    finally:
        service.close()
        kit.registry.close()
