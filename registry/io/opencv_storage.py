"""OpenCV FileStorage YAML and JSON (``camera_matrix``, ``distortion_coefficients``, image size).

Read with ``cv2.FileStorage`` itself, so files written by OpenCV's own calibration samples parse
exactly as OpenCV reads them; ``avg_reprojection_error``, ``per_view_reprojection_errors`` and
``nframes`` are taken as residuals where present. OpenCV writes doubles with 17 significant
digits, so export then import is exact. The distortion model is inferred from the coefficient
count (4 = fisheye) unless the file names it (``distortion_model``, written by calwatch).

OpenCV 5.1 raises ``SystemError`` (with the ``cv2.error`` as its cause) when parsing from memory
fails; both are caught and turned into :class:`~registry.errors.InvalidArtefactFile`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from pydantic import ValidationError

from registry.artefacts import (
    DISTORTION_COUNTS,
    DistortionModel,
    IntrinsicsPayload,
    describe_validation_error,
)
from registry.errors import InvalidArtefactFile

__all__ = ["OpenCVCalibration", "read_opencv_storage", "write_opencv_storage"]

_BY_COUNT = {n: model for model, n in DISTORTION_COUNTS.items()}


@dataclass(frozen=True)
class OpenCVCalibration:
    """The intrinsics and whatever residuals the file holds (``None`` where it has none)."""

    payload: IntrinsicsPayload
    rms_px: float | None
    per_view_px: tuple[float, ...] | None
    views_used: int | None


def _parse_problem(exc: BaseException) -> str:
    text = str(exc.__cause__ or exc)
    found = re.search(r"\(-\d+:[^)]*\) \w+ in function '.*?\((\d+)\): (.*)'", text, re.S)
    if found:
        return f"line {found.group(1)}: {found.group(2).strip()}"
    assertion = re.search(r"\(-215:Assertion failed\) (.*?) in function '(.*?)'", text)
    if assertion:
        return f"OpenCV's check {assertion.group(1)} failed (truncated or not FileStorage?)"
    lines = text.strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def _open(text: str, source: str) -> Any:
    if not text.strip():
        raise InvalidArtefactFile(source, "the file is empty")
    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as exc:
        raise InvalidArtefactFile(
            source, f"malformed OpenCV FileStorage: {_parse_problem(exc)}"
        ) from exc
    if not fs.isOpened():
        raise InvalidArtefactFile(source, "OpenCV FileStorage could not open it")
    return fs


def _mat(fs: Any, name: str, source: str, required: bool = True) -> np.ndarray | None:
    node = fs.getNode(name)
    if node.empty() or node.isNone():
        if required:
            raise InvalidArtefactFile(source, f"missing {name} (an opencv-matrix)")
        return None
    mat = node.mat()
    if mat is None:
        raise InvalidArtefactFile(source, f"{name} is not an opencv-matrix")
    return np.asarray(mat, dtype=np.float64)


def _number(fs: Any, name: str, source: str, required: bool = True) -> float | None:
    node = fs.getNode(name)
    if node.empty() or node.isNone():
        if required:
            raise InvalidArtefactFile(source, f"missing {name}")
        return None
    if not (node.isInt() or node.isReal()):
        raise InvalidArtefactFile(source, f"{name} is not a number")
    return float(node.real())


def read_opencv_storage(text: str, source: str) -> OpenCVCalibration:
    """Intrinsics from OpenCV FileStorage YAML/JSON ``text``."""
    fs = _open(text, source)
    try:
        if not fs.root().isMap():
            raise InvalidArtefactFile(source, "expected a FileStorage mapping at the top level")
        return _read(fs, source)
    except (cv2.error, SystemError) as exc:
        raise InvalidArtefactFile(
            source, f"malformed OpenCV FileStorage: {_parse_problem(exc)}"
        ) from exc
    finally:
        fs.release()


def _read(fs: Any, source: str) -> OpenCVCalibration:
    K = _mat(fs, "camera_matrix", source)
    D = _mat(fs, "distortion_coefficients", source)
    assert K is not None and D is not None  # required=True
    if K.shape != (3, 3):
        raise InvalidArtefactFile(source, f"camera_matrix is {K.shape}, expected (3, 3)")
    width = _number(fs, "image_width", source)
    height = _number(fs, "image_height", source)
    named = fs.getNode("distortion_model")
    coeffs = D.reshape(-1)
    if not named.empty() and named.isString():
        model_name = named.string()
        try:
            model = DistortionModel(model_name)
        except ValueError as exc:
            raise InvalidArtefactFile(
                source,
                f"distortion_model {model_name!r} is not one of "
                f"{', '.join(m.value for m in DistortionModel)}",
            ) from exc
    elif coeffs.size in _BY_COUNT:
        model = _BY_COUNT[coeffs.size]
    else:
        raise InvalidArtefactFile(
            source, f"distortion_coefficients has {coeffs.size} values, expected 4/5/8/12/14"
        )
    rms = _number(fs, "avg_reprojection_error", source, required=False)
    per_view = _mat(fs, "per_view_reprojection_errors", source, required=False)
    nframes = _number(fs, "nframes", source, required=False)
    spec_node = fs.getNode("target_spec")
    spec = spec_node.string() if spec_node.isString() else None
    try:
        payload = IntrinsicsPayload(
            K=tuple(tuple(float(v) for v in row) for row in K),
            distortion_model=model,
            distortion=tuple(float(v) for v in coeffs),
            image_width_px=int(width or 0),
            image_height_px=int(height or 0),
            target_spec=spec or None,
        )
    except ValidationError as exc:
        raise InvalidArtefactFile(source, describe_validation_error(exc)) from exc
    views = tuple(float(v) for v in per_view.reshape(-1)) if per_view is not None else None
    used = int(nframes) if nframes is not None else (len(views) if views else None)
    return OpenCVCalibration(payload=payload, rms_px=rms, per_view_px=views, views_used=used)


def write_opencv_storage(
    payload: IntrinsicsPayload,
    *,
    rms_px: float | None = None,
    per_view_px: tuple[float, ...] = (),
    views_used: int | None = None,
    json: bool = False,
    comment: dict[str, str] | None = None,
) -> str:
    """OpenCV FileStorage text (YAML, or JSON with ``json=True``) for ``payload``."""
    fmt = cv2.FILE_STORAGE_FORMAT_JSON if json else cv2.FILE_STORAGE_FORMAT_YAML
    fs = cv2.FileStorage("calibration", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | fmt)
    for name, value in (comment or {}).items():
        fs.write(name, value)
    if views_used is not None:
        fs.write("nframes", views_used)
    fs.write("image_width", payload.image_width_px)
    fs.write("image_height", payload.image_height_px)
    fs.write("camera_matrix", payload.K_array)
    fs.write("distortion_model", payload.distortion_model.value)
    fs.write(
        "distortion_coefficients", np.array(payload.distortion, dtype=np.float64).reshape(-1, 1)
    )
    if payload.target_spec:
        fs.write("target_spec", payload.target_spec)
    if rms_px is not None:
        fs.write("avg_reprojection_error", rms_px)
    if per_view_px:
        fs.write("per_view_reprojection_errors", np.array(per_view_px).reshape(-1, 1))
    return str(fs.releaseAndGetString())
