"""Intrinsics as a :class:`~registry.core.camera.CameraModel`, from a stored payload or a file,
with the covariance calwatch stored with them where the source carries one."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from registry.artefacts import Artefact, IntrinsicsPayload, IntrinsicsResiduals
from registry.core.camera import CameraModel
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io.calwatch_json import load_calwatch_json
from registry.io.camera_info import read_camera_info
from registry.io.files import INTRINSICS_FILE_LIMIT, read_text_bounded
from registry.io.opencv_storage import read_opencv_storage

__all__ = [
    "LoadedIntrinsics",
    "camera_model_from_payload",
    "load_intrinsics",
    "load_intrinsics_file",
    "stored_covariance",
]


@dataclass(frozen=True)
class LoadedIntrinsics:
    """A camera model and the full (4+n)^2 covariance of ``(fx, fy, cx, cy, dist...)`` stored
    with it (``None``: the source has none, e.g. a ROS camera_info or OpenCV file)."""

    camera: CameraModel
    covariance: NDArray[np.float64] | None


def stored_covariance(artefact: Artefact) -> NDArray[np.float64] | None:
    """The intrinsics covariance an artefact's measured residuals carry, if any."""
    res = artefact.measured
    if isinstance(res, IntrinsicsResiduals) and res.covariance is not None:
        return np.array(res.covariance, dtype=np.float64)
    return None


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
    """The camera model of an intrinsics file (:func:`load_intrinsics` without its covariance)."""
    return load_intrinsics(path).camera


def load_intrinsics(path: Path) -> LoadedIntrinsics:
    """Intrinsics from a calwatch JSON (with the covariance stored in its residuals, as a
    registered version gives it), a ROS camera_info YAML, an OpenCV FileStorage YAML/XML/JSON,
    or a small JSON ``{"K": [[...]], "dist": [...], "image_size": [w, h], "model": ...}`` (no
    covariance)."""
    text = read_text_bounded(path, INTRINSICS_FILE_LIMIT, "intrinsics file")
    payload: Any
    covariance = None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidArtefactFile(str(path), f"malformed JSON ({exc})") from exc
        if isinstance(data, dict) and "K" in data:
            return LoadedIntrinsics(CameraModel.from_dict(data), None)
        if isinstance(data, dict) and "camera_matrix" not in data:
            artefact = load_calwatch_json(text, str(path)).artefact
            payload, covariance = artefact.payload, stored_covariance(artefact)
        else:
            payload = read_opencv_storage(text, str(path)).payload
    elif "image_width:" in text and "camera_matrix:" in text and "%YAML" not in text:
        payload = read_camera_info(text, str(path)).payload
    else:
        payload = read_opencv_storage(text, str(path)).payload
    if not isinstance(payload, IntrinsicsPayload):
        raise InvalidInput(f"{path}: not an intrinsics calibration")
    return LoadedIntrinsics(camera_model_from_payload(payload), covariance)
