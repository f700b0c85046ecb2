"""diff against closed-form ground truth (not the code's own output)."""

from __future__ import annotations

import numpy as np
import pytest

from registry.artefacts import ArtefactVersion, DistortionModel, Provenance, Status
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec
from registry.diff import diff_versions, pixel_displacement
from registry.errors import InvalidInput
from tests.registry import factories as f


def _v(artefact: object, n: int) -> ArtefactVersion:
    return ArtefactVersion(
        artefact=artefact,  # type: ignore[arg-type]
        version=n,
        content_hash=artefact.content_hash(),  # type: ignore[attr-defined]
        provenance=Provenance(
            author="a", reason="r", created_ns=0, software_version="s", opencv_version="o"
        ),
        status=Status.INACTIVE,
    )


def _pinhole(fx: float, cx: float, dist: tuple[float, ...] = (0.0,) * 5):  # type: ignore[no-untyped-def]
    p = f.intrinsics().payload
    return p.model_copy(
        update={"K": ((fx, 0.0, cx), (0.0, fx, 480.0), (0.0, 0.0, 1.0)), "distortion": dist}
    )


def test_principal_point_shift_moves_every_pixel_by_the_shift() -> None:
    d = pixel_displacement(_pinhole(1000.0, 640.0), _pinhole(1000.0, 642.0))
    np.testing.assert_allclose(d, 2.0, atol=1e-9)


def test_focal_change_scales_about_the_principal_point() -> None:
    a, b = _pinhole(1000.0, 640.0), _pinhole(1010.0, 640.0)
    d = pixel_displacement(a, b)
    # Corner (0, 0): normalised (-0.64, -0.48) -> moves by 10 px * |(-0.64, -0.48)| = 8 px.
    assert d.max() == pytest.approx(10.0 * np.hypot(0.64, 0.48), rel=1e-3)


def test_same_distortion_round_trips_to_zero_displacement() -> None:
    p = _pinhole(1000.0, 640.0, (-0.2, 0.05, 1e-3, -1e-3, 0.0))
    assert pixel_displacement(p, p).max() < 1e-6
    fish = p.model_copy(
        update={"distortion_model": DistortionModel.FISHEYE, "distortion": (0.05, -0.01, 0.0, 0.0)}
    )
    assert pixel_displacement(fish, fish).max() < 1e-6


def test_intrinsics_diff_reports_delta_K() -> None:
    a = f.intrinsics(1200.0)
    b = f.intrinsics(1203.0)
    d = diff_versions(_v(a, 1), _v(b, 2))
    assert d.d_fx_px == pytest.approx(3.0) and d.d_fy_px == pytest.approx(3.0 * 1.001)  # type: ignore[union-attr]
    assert d.d_distortion == (0.0,) * 5  # type: ignore[union-attr]


def test_hand_eye_diff_in_mm_deg_and_at_the_working_distance() -> None:
    a = f.hand_eye()
    theta = np.radians(0.3)
    T = a.payload.transform  # type: ignore[union-attr]
    turned = FramedTransform(
        "flange",
        "cam",
        T.matrix
        @ np.block(
            [[R_from_rotvec([theta, 0, 0]), np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]
        ),
    )
    b = a.model_copy(update={"payload": a.payload.model_copy(update={"transform": turned})})
    d = diff_versions(_v(a, 1), _v(b, 2), working_distance_m=0.5)
    assert d.translation_mm == pytest.approx(0.0, abs=1e-9)  # type: ignore[union-attr]
    assert d.rotation_deg == pytest.approx(0.3, rel=1e-9)  # type: ignore[union-attr]
    # A point 0.5 m out on the optical axis moves on a chord: 2 d sin(θ/2) (DESIGN: 2.6 mm).
    expected = 2 * 500.0 * np.sin(theta / 2)
    assert d.displacement_at_working_distance_mm == pytest.approx(expected, rel=1e-9)  # type: ignore[union-attr]
    assert expected == pytest.approx(2.618, abs=1e-3)


def test_diff_refuses_other_streams_and_sizes() -> None:
    with pytest.raises(InvalidInput, match="different streams"):
        diff_versions(_v(f.intrinsics(), 1), _v(f.hand_eye(), 1))
    small = _pinhole(1000.0, 640.0).model_copy(update={"image_width_px": 640})
    with pytest.raises(InvalidInput, match="different image sizes"):
        pixel_displacement(_pinhole(1000.0, 640.0), small)
