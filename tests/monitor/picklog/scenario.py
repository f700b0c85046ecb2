"""A reviewed cell for the review tests: the virtual cell, a registry with two versions of the
intrinsics and of X (v1 true, v2 wrong and active when the picks were made), fiducial checks, and
picks logged by a real ``PickLogger`` into a real pick index.

Timeline (seconds after ``T0``): 0 register intrinsics v1, hand-eye v1, grasp v1 (all true);
10 register intrinsics v2 (fx, fy +1 %) and hand-eye v2 (X moved 3 mm, 0.5 deg), both activated;
15 a fiducial check (ok); 20, 21, 22 picks of part0 and part1; 21.5 a fiducial check (alarm).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray
from prometheus_client import CollectorRegistry
from sqlalchemy import insert

from monitor.picklog import Pick, PickCalibration, PickLogger, PickOutcome
from monitor.picklog.index import PickIndex
from monitor.sim.cell import ManualClock, VirtualCell
from monitor.sim.presets import default_cell
from registry.artefacts import (
    Artefact,
    ArtefactKind,
    GraspPayload,
    GraspResiduals,
    HandEyePayload,
    IntrinsicsPayload,
    IntrinsicsResiduals,
    Lineage,
    StreamKey,
)
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec
from registry.db.monitor_tables import checks
from registry.store import Registry
from tests.registry.factories import hand_eye_residuals

T0 = 1_765_000_000_000_000_000
S = 1_000_000_000
PICK_TIMES = [T0 + 20 * S, T0 + 21 * S, T0 + 22 * S]
CHECK_OK_NS = T0 + 15 * S
CHECK_ALARM_NS = T0 + 21 * S + S // 2
T_OBJ_GRASP = FramedTransform.from_R_t("obj", "grasp", R_from_rotvec([0, 0, 0.3]), [0, 0, 0.03])
# X v2 = X v1 @ DELTA (the camera side): a wrong hand-eye calibration.
DELTA = FramedTransform.from_R_t("cam", "cam", R_from_rotvec([0.0, 0.0087, 0.0]), [0.003, 0, 0])


@dataclass
class Scenario:
    url: str
    directory: Path
    cell: VirtualCell
    X1: FramedTransform
    X2: FramedTransform
    K1: NDArray[np.float64]
    K2: NDArray[np.float64]
    dist: NDArray[np.float64]
    frame: NDArray[np.uint8]
    picks: list[Pick]
    truth: dict[str, FramedTransform]  # pick id -> true T_base_obj

    @property
    def serial(self) -> str:
        return self.cell.camera.serial


def _key(cell: VirtualCell, kind: ArtefactKind, **kw: str) -> StreamKey:
    return StreamKey(kind=kind, camera=cell.camera.serial, lens=cell.camera.lens, **kw)


def _intrinsics(cell: VirtualCell, K: NDArray[np.float64], dist: NDArray[np.float64]) -> Artefact:
    w, h = cell.camera.intrinsics.image_size
    return Artefact(
        key=_key(cell, ArtefactKind.INTRINSICS),
        payload=IntrinsicsPayload(
            K=tuple(tuple(float(x) for x in row) for row in K),  # type: ignore[arg-type]
            distortion_model="radtan5",
            distortion=tuple(float(x) for x in dist),
            image_width_px=w,
            image_height_px=h,
        ),
        residuals=IntrinsicsResiduals(rms_px=0.2, views_used=20, coverage=0.7),
    )


def _hand_eye(cell: VirtualCell, X: FramedTransform, intrinsics_version: int) -> Artefact:
    return Artefact(
        key=_key(cell, ArtefactKind.HAND_EYE),
        payload=HandEyePayload(setup="eye-to-hand", transform=X, robot="sim", cell="sim"),
        residuals=hand_eye_residuals(),
        lineage=Lineage(intrinsics_version=intrinsics_version),
    )


def _check(camera: str, lens: str, t_ns: int, verdict: str, drift_m: float) -> dict[str, object]:
    return {
        "camera": camera,
        "lens": lens,
        "trigger": "schedule",
        "started_ns": t_ns - S // 2,
        "finished_ns": t_ns,
        "verdict": verdict,
        "translation_drift_m": drift_m,
        "rotation_drift_rad": 0.0001,
        "frames_used": 5,
        "intrinsics_version": 2,
        "hand_eye_version": 2,
    }


def _pnp(
    uv: NDArray[np.float64], P: NDArray[np.float64], K: NDArray[np.float64], D: NDArray[np.float64]
) -> FramedTransform:
    ok, rvec, tvec = cv2.solvePnP(P, uv, K, D, flags=cv2.SOLVEPNP_IPPE)
    assert ok
    ok, rvec, tvec = cv2.solvePnP(
        P, uv, K, D, rvec=rvec, tvec=tvec, useExtrinsicGuess=True, flags=cv2.SOLVEPNP_ITERATIVE
    )
    return FramedTransform.from_R_t("cam", "obj", cv2.Rodrigues(rvec)[0], tvec.ravel())


def build(url: str, directory: Path, *, index: bool = True) -> Scenario:
    clock = ManualClock(T0)
    cell = default_cell(clock, np.random.default_rng(7))
    true_cam = cell.camera.intrinsics
    K1, dist = np.array(true_cam.K), np.array(true_cam.dist)
    K2 = K1.copy()
    K2[0, 0] *= 1.01
    K2[1, 1] *= 1.01
    X1 = cell.rig.X
    X2 = FramedTransform("base", "cam", X1.matrix @ DELTA.matrix)
    with Registry.open(url, clock=clock, author="test") as reg:
        reg.register(_intrinsics(cell, K1, dist), reason="commissioning")
        reg.register(_hand_eye(cell, X1, 1), reason="commissioning")
        grasp = Artefact(
            key=_key(cell, ArtefactKind.GRASP, part="part"),
            payload=GraspPayload(transform=T_OBJ_GRASP, part="part"),
            residuals=GraspResiduals(source="pick-test", error_mm=0.5, trials=10),
        )
        reg.register(grasp, reason="commissioning")
        clock.advance(10)
        reg.register(_intrinsics(cell, K2, dist), reason="recalibrated")
        reg.register(_hand_eye(cell, X2, 2), reason="recalibrated")
        with reg.engine.begin() as conn:
            conn.execute(
                insert(checks),
                [_check(cell.camera.serial, cell.camera.lens, CHECK_OK_NS, "ok", 0.0002)],
            )
            conn.execute(
                insert(checks),
                [_check(cell.camera.serial, cell.camera.lens, CHECK_ALARM_NS, "alarm", 0.004)],
            )
    cal = PickCalibration(
        camera_serial=cell.camera.serial,
        camera=CameraModel(K2, dist, true_cam.image_size, true_cam.model),
        hand_eye=X2,
        versions={"intrinsics": 2, "hand-eye": 2, "grasp": 1},
        T_obj_grasp=T_OBJ_GRASP,
        lens=cell.camera.lens,
    )
    frame = cell.render(PICK_TIMES[0])
    picks: list[Pick] = []
    truth: dict[str, FramedTransform] = {}
    outcomes = [PickOutcome.SUCCESS, PickOutcome.MISS]
    for i, t in enumerate(PICK_TIMES):
        for j, obj in enumerate(cell.objects):
            uv = cell.keypoints_px(obj, t)
            pick = Pick(
                pick_id=f"pick-{i}-{j}",
                time_ns=t + j * 1000,
                camera_serial=cell.camera.serial,
                T_cam_obj=_pnp(uv, obj.keypoints_obj, K2, dist),
                frame=frame,
                uv_px=uv,
                P_obj=obj.keypoints_obj,
                inliers=4 - (i + j) % 2,
                reprojection_rms_px=0.05 * (i + 1),
                outcome=outcomes[(i + j) % 2],
                application={"part": obj.name},
            )
            picks.append(pick)
            truth[pick.pick_id] = obj.T_base_obj
    sink = PickIndex(url, registry=CollectorRegistry()) if index else None
    with PickLogger(
        directory,
        [cal],
        registry=CollectorRegistry(),
        max_frame_wait_s=None,
        max_queued_frames=64,
        clock=clock,
        index_sink=sink,
    ) as lg:
        for p in picks:
            lg.log(p)
    if sink is not None:
        sink.close()
    return Scenario(url, directory, cell, X1, X2, K1, K2, dist, frame, picks, truth)


def replace_id(pick: Pick, pick_id: str) -> Pick:
    return dataclasses.replace(pick, pick_id=pick_id)
