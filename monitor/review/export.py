"""Export one pick: its frame as PNG, an overlay PNG, and its record as JSON, all or nothing.

The overlay draws, on the frame (a black canvas of the recorded image size when the frame was
dropped), in the colours of the MCAP file's annotations (:mod:`monitor.picklog.palette`): the
object axes (x red, y green, z blue lines) projected under the recorded intrinsics and
``T_cam_obj``; the model points projected the same way (magenta rings); and the detected
keypoints (green filled dots, drawn last so the pixel at each keypoint is the keypoint colour).
A legend strip below the frame names each colour, so no pixel of the frame is hidden: the
overlay is (H + strip, W, 3) and its top H rows are the frame's pixel grid.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from google.protobuf.message import DecodeError
from numpy.typing import NDArray

from monitor.picklog.calibration import PickCalibration
from monitor.picklog.errors import CorruptMcapFile
from monitor.picklog.palette import LEGEND, Palette, bgr
from monitor.picklog.reader import StoredPick
from monitor.picklog.record import PickRecord
from monitor.picklog.schemas import Topics
from registry.errors import InvalidInput
from registry.io.images import to_uint8

__all__ = [
    "ExportResult",
    "decode_frame",
    "draw_overlay",
    "export_pick",
    "project",
]

_AXES = (Palette.AXIS_X, Palette.AXIS_Y, Palette.AXIS_Z)
LEGEND_ROW_PX = 20


@dataclass(frozen=True)
class ExportResult:
    out: Path
    files: list[str]
    frame_stored: bool

    def to_dict(self) -> dict[str, Any]:
        return {"out": str(self.out), "files": self.files, "frame_stored": self.frame_stored}


def decode_frame(stored: StoredPick) -> NDArray[np.uint8] | None:
    """The pick's frame (H, W) or (H, W, 3) BGR, or ``None`` when it was not stored."""
    raw = stored.raw.get(Topics.image(stored.record.camera_serial))
    if not raw:
        return None
    try:
        msg = CompressedImage.FromString(raw[0])
    except DecodeError as exc:
        raise CorruptMcapFile(str(stored.path), f"frame message does not decode ({exc})") from exc
    img = cv2.imdecode(np.frombuffer(msg.data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise CorruptMcapFile(str(stored.path), f"frame ({msg.format}) does not decode")
    return np.asarray(img)


def project(P_obj: NDArray[np.float64], record: PickRecord, cal: PickCalibration) -> NDArray[Any]:
    """Points ``P_obj`` (N, 3) m in the object frame to pixels (N, 2) under the recorded pose
    and intrinsics."""
    return cal.camera.project_pose(np.asarray(P_obj, np.float64).reshape(-1, 3), record.T_cam_obj)


def _pt(uv: NDArray[Any]) -> tuple[int, int]:
    return round(float(uv[0])), round(float(uv[1]))


def draw_overlay(
    frame: NDArray[Any] | None, record: PickRecord, cal: PickCalibration
) -> NDArray[np.uint8]:
    """The overlay image (H + legend, W, 3) BGR uint8 (see the module docstring)."""
    if frame is None:
        w, h = cal.image_size_px
        img: NDArray[np.uint8] = np.zeros((h, w, 3), np.uint8)
    else:
        f = to_uint8(frame)
        gray = f.ndim == 2 or f.shape[2] == 1
        img = np.asarray(cv2.cvtColor(f, cv2.COLOR_GRAY2BGR) if gray else f.copy(), np.uint8)
    P = np.array(record.P_obj, dtype=np.float64).reshape(-1, 3) if record.P_obj else None
    length = 0.05
    if P is not None and len(P):
        extent = float(np.max(np.ptp(P, axis=0)))
        length = 0.5 * extent if extent > 0 else length
    axes = project(
        np.array([[0, 0, 0], [length, 0, 0], [0, length, 0], [0, 0, length]]), record, cal
    )
    for i, axis in enumerate(_AXES):
        cv2.line(img, _pt(axes[0]), _pt(axes[i + 1]), bgr(axis), 2, cv2.LINE_AA)
    if P is not None and len(P):
        for uv in project(P, record, cal):
            cv2.circle(img, _pt(uv), 7, bgr(Palette.MODEL_POINT), 1, cv2.LINE_AA)
    for u, v in record.uv_px:
        cv2.circle(img, _pt(np.array([u, v])), 3, bgr(Palette.KEYPOINT), -1)
    return np.vstack([img, legend_strip(img.shape[1])])


def legend_strip(width_px: int) -> NDArray[np.uint8]:
    """The legend (LEGEND_ROW_PX rows per colour, dark grey) for an overlay ``width_px`` wide:
    a swatch drawn as it is drawn on the frame, and its label."""
    rows = len(LEGEND) * LEGEND_ROW_PX + LEGEND_ROW_PX // 2
    strip = np.full((rows, width_px, 3), 40, np.uint8)
    for k, p in enumerate(LEGEND):
        y = LEGEND_ROW_PX * k + LEGEND_ROW_PX // 2 + 4
        c = bgr(p)
        if p is Palette.KEYPOINT:
            cv2.circle(strip, (16, y), 3, c, -1)
        elif p is Palette.MODEL_POINT:
            cv2.circle(strip, (16, y), 7, c, 1, cv2.LINE_AA)
        else:
            cv2.line(strip, (6, y), (26, y), c, 2, cv2.LINE_AA)
        cv2.putText(
            strip,
            p.value.label,
            (36, y + 5),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (235, 235, 235),
            1,
            cv2.LINE_AA,
        )
    return strip


def _png(path: Path, img: NDArray[Any]) -> None:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise InvalidInput(f"cannot encode {path.name} as PNG")
    with open(path, "wb") as f:
        f.write(buf.tobytes())
        f.flush()
        os.fsync(f.fileno())


def export_pick(stored: StoredPick, cal: PickCalibration, out: str | Path) -> ExportResult:
    """Write ``frame.png`` (when stored), ``overlay.png`` and ``record.json`` into the new
    directory ``out``: built in a sibling temporary directory and renamed into place, so ``out``
    is either complete or absent. ``out`` must not exist (or be an empty directory)."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InvalidInput(f"--out {out} exists and is not an empty directory")
    if not out.parent.is_dir():
        raise InvalidInput(f"--out {out}: folder {out.parent} does not exist")
    tmp = out.parent / f".{out.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        frame = decode_frame(stored)
        files = []
        if frame is not None:
            _png(tmp / "frame.png", frame)
            files.append("frame.png")
        _png(tmp / "overlay.png", draw_overlay(frame, stored.record, cal))
        files.append("overlay.png")
        record = stored.record.model_dump(mode="json")
        text = json.dumps(record, indent=2, sort_keys=True, allow_nan=False) + "\n"
        (tmp / "record.json").write_text(text)
        files.append("record.json")
        if out.exists():
            out.rmdir()
        os.rename(tmp, out)
    except BaseException:
        with contextlib.suppress(OSError):
            shutil.rmtree(tmp)
        raise
    return ExportResult(out, files, frame is not None)
