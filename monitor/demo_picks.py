"""The demo's simulated picks: the virtual cell's parts seen by the camera, located by PnP on
their keypoints, and logged to MCAP through :class:`~monitor.picklog.logger.PickLogger`."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from prometheus_client import CollectorRegistry

from monitor.picklog.calibration import CalibrationSet
from monitor.picklog.logger import PickLogger
from monitor.picklog.pick_rows import PickIndexEntry
from monitor.picklog.record import Pick, PickOutcome
from monitor.sim.cell import VirtualCell
from registry.core.frames import FramedTransform, T_from_R_t

__all__ = ["log_demo_picks"]

PICKS = 6


def log_demo_picks(
    directory: Path,
    cell: VirtualCell,
    cal: CalibrationSet,
    n: int = PICKS,
    index_sink: Callable[[PickIndexEntry], None] | None = None,
) -> int:
    """Log ``n`` picks of the cell's parts (alternating), located through the calibration set
    ``cal`` (the registry's active versions); returns how many were logged. The files are
    finished when this returns; ``index_sink`` (a :class:`~monitor.picklog.PickIndex`) gets
    each written pick."""
    serial = cal.camera_serial
    K, dist = np.asarray(cal.K), np.asarray(cal.distortion)
    rng = np.random.default_rng(3)
    logged = 0
    with PickLogger(
        directory,
        [cal],
        registry=CollectorRegistry(),
        cell="demo-cell",
        max_frame_wait_s=None,
        index_sink=index_sink,
    ) as logger:
        for i in range(n):
            obj = cell.objects[i % len(cell.objects)]
            t = time.time_ns()
            uv = cell.keypoints_px(obj, t) + rng.normal(0, 0.2, (len(obj.keypoints_obj), 2))
            # The vision app's view: the true image, located through the registered calibration.
            ok, rvec, tvec = cv2.solvePnP(obj.keypoints_obj, uv, K, dist, flags=cv2.SOLVEPNP_IPPE)
            if not ok:
                continue
            T_cam_obj = FramedTransform(
                "cam", "obj", T_from_R_t(cv2.Rodrigues(rvec)[0], np.asarray(tvec).reshape(3))
            )
            proj, _ = cv2.projectPoints(obj.keypoints_obj, rvec, tvec, K, dist)
            rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - uv) ** 2, axis=1))))
            logger.log(
                Pick(
                    pick_id=f"demo-{i:04d}",
                    time_ns=t,
                    camera_serial=serial,
                    T_cam_obj=T_cam_obj,
                    frame=cell.render(t),
                    uv_px=uv,
                    P_obj=obj.keypoints_obj,
                    inliers=len(uv),
                    reprojection_rms_px=rms,
                    outcome=PickOutcome.SUCCESS if i % 5 else PickOutcome.MISS,
                    application=_app(obj.name),
                )
            )
            logged += 1
    return logged


def _app(part: str) -> dict[str, Any]:
    return {"part": part, "station": "demo"}
