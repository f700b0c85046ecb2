from __future__ import annotations

import numpy as np
import pytest

from registry.core.budget import CHI3_MEAN, error_budget
from registry.errors import InvalidInput


def test_design_example_0p3_deg_at_500_mm_is_2p6_mm() -> None:
    b = error_budget(
        distance_m=0.5,
        focal_px=2400,
        reprojection_rms_px=0.0,
        hand_eye_rotation_deg=0.3,
        hand_eye_translation_mm=0.0,
    )
    rot = next(t for t in b.terms if t.name == "hand-eye rotation")
    assert rot.sigma_m * CHI3_MEAN == pytest.approx(2.618e-3, rel=1e-3)


def test_terms_add_in_quadrature_and_quote_3_sigma() -> None:
    b = error_budget(
        distance_m=0.5,
        focal_px=2000,
        reprojection_rms_px=0.2,
        hand_eye_rotation_deg=0.05,
        hand_eye_translation_mm=0.5,
        robot_repeatability_mm=0.03,
        pose_error_mm=0.2,
    )
    s = [t.sigma_m for t in b.terms]
    assert b.sigma_m == pytest.approx(np.sqrt(np.sum(np.square(s))))
    assert b.tolerance_m == pytest.approx(3 * b.sigma_m)
    # intrinsics: 0.2 px RMS -> 0.141 px per axis -> 0.141 * 0.5 / 2000 m
    assert s[0] == pytest.approx(0.2 / np.sqrt(2) * 0.5 / 2000)
    assert b.quote().startswith("±") and "3σ, at 500 mm" in b.quote()


@pytest.mark.parametrize("field", ["distance_m", "focal_px"])
def test_non_positive_geometry_is_refused(field: str) -> None:
    args = dict(
        distance_m=0.5,
        focal_px=2000.0,
        reprojection_rms_px=0.2,
        hand_eye_rotation_deg=0.1,
        hand_eye_translation_mm=1.0,
    )
    args[field] = 0.0
    with pytest.raises(InvalidInput, match=field):
        error_budget(**args)  # type: ignore[arg-type]
