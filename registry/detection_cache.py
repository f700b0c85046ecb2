"""Target detections cached by image content and target, so an image is detected once.

``calibrate hand-eye`` after ``calibrate intrinsics`` on the same images would otherwise detect
every image again (the bulk of both commands' time). An entry is keyed by the SHA-256 of the
image file's bytes, the target spec (canonical string), the corner refinement, the weak-view
threshold, the corner space (``image``, or ``undistorted`` with a digest of the intrinsics the
patches were undistorted with: another K or distortion misses) and the **detector version**:
OpenCV's version and a hash of the source of the modules that decide the corners
(``registry.core.detect``, ``subpix``, ``undistorted_refine``, ``targets``,
``registry.io.images``), so any change to the detector misses every old entry.

Entries live under ``<data_dir>/detections/`` (one JSON file each, sharded by the key's first two
hex digits). They are written atomically (a temporary file in the same folder, fsync, rename),
and trusted only when they parse, their checksum matches, their key fields are the ones asked
for and their arrays make a valid :class:`~registry.core.detect.Detection`; anything else is
ignored (logged) and rewritten. A cache that cannot be written costs speed, never a result.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import logging
import os
import tempfile
import threading
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from registry.core.camera import CameraModel
from registry.core.corner_space import CornerSpace, intrinsics_digest
from registry.core.detect import CornerRefinement, Detection

__all__ = ["CachedDetection", "DetectionCache", "detector_version", "file_sha256"]

log = logging.getLogger(__name__)

FORMAT = "calwatch-detection/1"
_DETECTOR_MODULES = (
    "registry.core.detect",
    "registry.core.subpix",
    "registry.core.undistorted_refine",
    "registry.core.targets",
    "registry.io.images",
)


@cache
def detector_version() -> str:
    """``sha256:<hex>`` of OpenCV's version and the detector modules' source."""
    h = hashlib.sha256(f"opencv {cv2.__version__}".encode())
    for name in _DETECTOR_MODULES:
        module = importlib.import_module(name)
        h.update(b"\0" + name.encode() + b"\0")
        h.update(Path(str(module.__file__)).read_bytes())
    return f"sha256:{h.hexdigest()}"


def file_sha256(path: Path) -> str:
    """SHA-256 hex digest of the file's bytes (raises OSError when it cannot be read)."""
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class CachedDetection:
    """A detection read from the cache, and the image's size (w, h) px."""

    detection: Detection
    image_size: tuple[int, int]


def _checksum(body: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


class DetectionCache:
    """Detections under ``directory``; ``hits``/``misses``/``rejected`` count this object's use
    (rejected: entries found but not trusted)."""

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.hits = 0
        self.misses = 0
        self.rejected = 0
        self._lock = threading.Lock()
        self._write_failed = False

    def _fields(
        self,
        image_sha: str,
        spec: str,
        refinement: CornerRefinement,
        min_corners: int,
        camera: CameraModel | None,
    ) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "detector": detector_version(),
            "image_sha256": image_sha,
            "target": spec,
            "refinement": refinement.value,
            "min_corners": min_corners,
            "corner_space": (
                CornerSpace.IMAGE if camera is None else CornerSpace.UNDISTORTED
            ).value,
            "intrinsics": None if camera is None else intrinsics_digest(camera),
        }

    def path_for(
        self,
        image_sha: str,
        spec: str,
        refinement: CornerRefinement,
        min_corners: int,
        camera: CameraModel | None = None,
    ) -> Path:
        """The entry file for these key fields (``camera``: the intrinsics corners were refined
        with in undistorted patches; ``None``: refined in the image)."""
        key = _checksum(self._fields(image_sha, spec, refinement, min_corners, camera))
        return self.directory / key[:2] / f"{key}.json"

    def _count(self, attr: str) -> None:
        with self._lock:
            setattr(self, attr, getattr(self, attr) + 1)

    def get(
        self,
        image_sha: str,
        spec: str,
        refinement: CornerRefinement,
        min_corners: int,
        camera: CameraModel | None = None,
    ) -> CachedDetection | None:
        """The cached detection, or ``None`` (absent, or not trustworthy: then logged)."""
        path = self.path_for(image_sha, spec, refinement, min_corners, camera)
        try:
            raw = path.read_bytes()
        except (FileNotFoundError, NotADirectoryError):
            self._count("misses")
            return None
        except OSError as exc:
            log.warning("detection cache entry %s unreadable (%s): detecting again", path, exc)
            self._count("rejected")
            return None
        try:
            found = _decode(raw, self._fields(image_sha, spec, refinement, min_corners, camera))
        except (ValueError, KeyError, TypeError) as exc:
            log.warning("detection cache entry %s not trusted (%s): detecting again", path, exc)
            self._count("rejected")
            return None
        self._count("hits")
        return found

    def put(
        self,
        image_sha: str,
        spec: str,
        refinement: CornerRefinement,
        min_corners: int,
        found: CachedDetection,
        camera: CameraModel | None = None,
    ) -> None:
        """Store ``found`` atomically; a failure to write is logged, never raised."""
        path = self.path_for(image_sha, spec, refinement, min_corners, camera)
        det = found.detection
        body = {
            **self._fields(image_sha, spec, refinement, min_corners, camera),
            "image_size": list(found.image_size),
            "detection_target": det.target,
            "ids": [int(i) for i in det.ids],
            "image_points": [float(v) for v in det.image_points.ravel()],
            "object_points": [float(v) for v in det.object_points.ravel()],
        }
        text = json.dumps({**body, "checksum": _checksum(body)}, sort_keys=True)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
            try:
                with os.fdopen(fd, "w", encoding="utf-8") as fh:
                    fh.write(text)
                    fh.flush()
                    os.fsync(fh.fileno())
                os.replace(tmp, path)
            except OSError:
                Path(tmp).unlink(missing_ok=True)
                raise
        except OSError as exc:
            with self._lock:
                first, self._write_failed = not self._write_failed, True
            if first:  # once per run: the cause is the same for every image
                log.warning("cannot write detection cache entry %s (%s): not cached", path, exc)


def _decode(raw: bytes, fields: dict[str, Any]) -> CachedDetection:
    """The entry in ``raw`` if it is whole and is the one asked for; raises ValueError
    (including UnicodeDecodeError), KeyError or TypeError otherwise."""
    data = json.loads(raw.decode("utf-8"))
    if not isinstance(data, dict):
        raise ValueError("not a JSON object")
    checksum = data.pop("checksum")
    if checksum != _checksum(data):
        raise ValueError("checksum mismatch")
    for name, value in fields.items():
        if data[name] != value:
            raise ValueError(f"{name} is {data[name]!r}, expected {value!r}")
    w, h = (int(v) for v in data["image_size"])
    ids = np.asarray(data["ids"], dtype=np.int64)
    n = len(ids)
    det = Detection(  # InvalidInput (a ValueError) when the arrays disagree
        str(data["detection_target"]),
        ids,
        np.asarray(data["image_points"], dtype=np.float64).reshape(n, 2),
        np.asarray(data["object_points"], dtype=np.float64).reshape(n, 3),
        int(data["min_corners"]),
    )
    if not (np.all(np.isfinite(det.image_points)) and np.all(np.isfinite(det.object_points))):
        raise ValueError("non-finite corners")
    return CachedDetection(det, (w, h))
