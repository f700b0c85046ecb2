"""Calibration versions for review: the artefact of one version from the registry.

The stream is (kind, camera, lens): the lens is the one recorded in the pick-log file; a file
without it falls back to the camera's only stream of that kind.
"""

from __future__ import annotations

from registry.artefacts import ArtefactKind, HandEyePayload, IntrinsicsPayload, StreamKey
from registry.core.camera import CameraModel
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput, StreamNotFound
from registry.io.intrinsics_file import camera_model_from_payload
from registry.store import Registry

__all__ = ["hand_eye_version", "intrinsics_version", "stream_key"]


def stream_key(registry: Registry, kind: ArtefactKind, camera: str, lens: str) -> StreamKey:
    """The registry stream of ``kind`` for ``camera`` (and ``lens`` when known)."""
    keys = [k for k in registry.streams(camera=camera, kind=kind) if not lens or k.lens == lens]
    if not keys:
        raise StreamNotFound(
            f"{kind.value} stream camera={camera}" + (f" lens={lens}" if lens else "")
        )
    if len(keys) > 1:
        lenses = ", ".join(k.lens for k in keys)
        raise InvalidInput(f"camera {camera} has {kind.value} streams for lenses {lenses}")
    return keys[0]


def hand_eye_version(registry: Registry, camera: str, lens: str, version: int) -> FramedTransform:
    """X of hand-eye ``version``: ``T_flange_cam`` or ``T_base_cam``, metres."""
    v = registry.get(stream_key(registry, ArtefactKind.HAND_EYE, camera, lens), version)
    payload = v.artefact.payload
    assert isinstance(payload, HandEyePayload)
    return payload.transform


def intrinsics_version(registry: Registry, camera: str, lens: str, version: int) -> CameraModel:
    """The camera model (K, distortion model and coefficients, size) of intrinsics ``version``."""
    v = registry.get(stream_key(registry, ArtefactKind.INTRINSICS, camera, lens), version)
    payload = v.artefact.payload
    assert isinstance(payload, IntrinsicsPayload)
    return camera_model_from_payload(payload)
