"""What changes between two versions of a stream, in the units a user acts on.

Intrinsics: ΔK (fx, fy, cx, cy in px), Δdistortion, and the pixel displacement the change causes
over the image: each pixel of a grid is undistorted with A (to a ray) and projected with B; the
displacement is where the same ray lands under B minus where it landed under A (max and RMS, px).
Transforms (hand-eye, grasp, fiducial reference): Δt (mm), Δrotation (deg), and for hand-eye the
displacement of a point on the optical axis at the working distance (mm).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from registry.artefacts import ArtefactVersion, HandEyePayload, IntrinsicsPayload
from registry.core.frames import FramedTransform
from registry.errors import InvalidInput
from registry.io.intrinsics_file import camera_model_from_payload

__all__ = [
    "WORKING_DISTANCE_M",
    "IntrinsicsDiff",
    "TransformDiff",
    "diff_intrinsics",
    "diff_transforms",
    "diff_versions",
    "pixel_displacement",
]

WORKING_DISTANCE_M = 0.5
"""Default working distance along the camera's optical axis for the hand-eye displacement."""

GRID = (33, 25)
"""Grid points across x and y (includes the image border) for the pixel displacement."""


class IntrinsicsDiff(BaseModel):
    model_config = ConfigDict(frozen=True)
    a: int
    b: int
    d_fx_px: float
    d_fy_px: float
    d_cx_px: float
    d_cy_px: float
    distortion_a: tuple[float, ...]
    distortion_b: tuple[float, ...]
    d_distortion: tuple[float, ...] | None
    """B - A per coefficient; ``None`` when the models differ."""
    displacement_max_px: float
    displacement_rms_px: float


class TransformDiff(BaseModel):
    model_config = ConfigDict(frozen=True)
    a: int
    b: int
    frames: str
    d_translation_mm: tuple[float, float, float]
    translation_mm: float
    rotation_deg: float
    working_distance_m: float | None
    displacement_at_working_distance_mm: float | None


def _grid(width: int, height: int) -> NDArray[np.float64]:
    xs = np.linspace(0.0, width - 1.0, GRID[0])
    ys = np.linspace(0.0, height - 1.0, GRID[1])
    return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)


def pixel_displacement(a: IntrinsicsPayload, b: IntrinsicsPayload) -> NDArray[np.float64]:
    """Per grid point displacement (N,) in px of the pixel a ray lands on, A -> B."""
    if (a.image_width_px, a.image_height_px) != (b.image_width_px, b.image_height_px):
        raise InvalidInput(
            f"cannot diff intrinsics of different image sizes "
            f"({a.image_width_px}x{a.image_height_px} vs {b.image_width_px}x{b.image_height_px})"
        )
    uv = _grid(a.image_width_px, a.image_height_px)
    moved = camera_model_from_payload(b).distort_normalized(
        camera_model_from_payload(a).undistort_points(uv)
    )
    return np.asarray(np.linalg.norm(moved - uv, axis=1), dtype=np.float64)


def diff_intrinsics(a: ArtefactVersion, b: ArtefactVersion) -> IntrinsicsDiff:
    pa, pb = a.artefact.payload, b.artefact.payload
    if not isinstance(pa, IntrinsicsPayload) or not isinstance(pb, IntrinsicsPayload):
        raise InvalidInput("diff_intrinsics needs two intrinsics versions")
    Ka, Kb = pa.K_array, pb.K_array
    d = pixel_displacement(pa, pb)
    same = pa.distortion_model is pb.distortion_model
    return IntrinsicsDiff(
        a=a.version,
        b=b.version,
        d_fx_px=float(Kb[0, 0] - Ka[0, 0]),
        d_fy_px=float(Kb[1, 1] - Ka[1, 1]),
        d_cx_px=float(Kb[0, 2] - Ka[0, 2]),
        d_cy_px=float(Kb[1, 2] - Ka[1, 2]),
        distortion_a=pa.distortion,
        distortion_b=pb.distortion,
        d_distortion=(
            tuple(float(y - x) for x, y in zip(pa.distortion, pb.distortion, strict=True))
            if same
            else None
        ),
        displacement_max_px=float(d.max()),
        displacement_rms_px=float(np.sqrt(np.mean(d**2))),
    )


def diff_transforms(
    a: ArtefactVersion, b: ArtefactVersion, working_distance_m: float = WORKING_DISTANCE_M
) -> TransformDiff:
    """Δ between the transforms of two hand-eye / grasp / fiducial-reference versions."""
    pa, pb = a.artefact.payload, b.artefact.payload
    Ta: FramedTransform | None = getattr(pa, "transform", None)
    Tb: FramedTransform | None = getattr(pb, "transform", None)
    if Ta is None or Tb is None:
        raise InvalidInput("diff_transforms needs two versions that hold a transform")
    if isinstance(pa, HandEyePayload) and isinstance(pb, HandEyePayload) and pa.setup != pb.setup:
        raise InvalidInput(f"cannot diff a {pa.setup} hand-eye with a {pb.setup} one")
    dt_m, dr_rad = Ta.distance_to(Tb)
    wd: float | None = None
    disp: float | None = None
    if isinstance(pa, HandEyePayload):
        if not working_distance_m > 0:
            raise InvalidInput(f"working distance must be > 0 m, got {working_distance_m}")
        p_cam = np.array([0.0, 0.0, working_distance_m])
        wd = working_distance_m
        disp = float(np.linalg.norm(Ta.apply(p_cam) - Tb.apply(p_cam))) * 1000.0
    delta = (Tb.t - Ta.t) * 1000.0
    return TransformDiff(
        a=a.version,
        b=b.version,
        frames=Ta.name,
        d_translation_mm=(float(delta[0]), float(delta[1]), float(delta[2])),
        translation_mm=dt_m * 1000.0,
        rotation_deg=float(np.degrees(dr_rad)),
        working_distance_m=wd,
        displacement_at_working_distance_mm=disp,
    )


def diff_versions(
    a: ArtefactVersion, b: ArtefactVersion, working_distance_m: float = WORKING_DISTANCE_M
) -> IntrinsicsDiff | TransformDiff:
    if a.key != b.key:
        raise InvalidInput(f"cannot diff versions of different streams ({a.key} vs {b.key})")
    if isinstance(a.artefact.payload, IntrinsicsPayload):
        return diff_intrinsics(a, b)
    return diff_transforms(a, b, working_distance_m)
