"""Intrinsics as a :class:`~registry.core.camera.CameraModel`, from a stored payload or a file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from registry.artefacts import IntrinsicsPayload
from registry.core.camera import CameraModel
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.calwatch_json import load_calwatch_json
from registry.io.camera_info import read_camera_info
from registry.io.files import INTRINSICS_FILE_LIMIT, read_text_bounded
from registry.io.opencv_storage import read_opencv_storage

__all__ = ["camera_model_from_payload", "load_intrinsics_file"]


def camera_model_from_payload(payload: IntrinsicsPayload) -> CameraModel:
    """The camera model of a registered (or imported) intrinsics payload: the one constructor
    from the stored form (the payload schema is unchanged)."""
    return CameraModel(
        np.asarray(payload.K, np.float64),
        np.asarray(payload.distortion, np.float64),
        (payload.image_width_px, payload.image_height_px),
        payload.distortion_model,
    )


def load_intrinsics_file(path: Path) -> CameraModel:
    """Intrinsics from a calwatch JSON, a ROS camera_info YAML, an OpenCV FileStorage YAML/XML/
    JSON, or a small JSON ``{"K": [[...]], "dist": [...], "image_size": [w, h], "model": ...}``."""
    text = read_text_bounded(path, INTRINSICS_FILE_LIMIT, "intrinsics file")
    payload: Any
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidArtefactFile(str(path), f"malformed JSON ({exc})") from exc
        if isinstance(data, dict) and "K" in data:
            return CameraModel.from_dict(data)
        if isinstance(data, dict) and "camera_matrix" not in data:
            payload = load_calwatch_json(text, str(path)).artefact.payload
        else:
            payload = read_opencv_storage(text, str(path)).payload
    elif "image_width:" in text and "camera_matrix:" in text and "%YAML" not in text:
        payload = read_camera_info(text, str(path)).payload
    else:
        payload = read_opencv_storage(text, str(path)).payload
    if not isinstance(payload, IntrinsicsPayload):
        raise InvalidInput(f"{path}: not an intrinsics calibration")
    return camera_model_from_payload(payload)
