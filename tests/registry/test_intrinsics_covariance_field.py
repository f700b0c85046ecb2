"""The intrinsics' covariance in the artefact: optional, so artefacts registered before it keep
their content hash; checked against the distortion model; imported intrinsics record it as
unknown."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from registry.artefacts import Artefact, ArtefactKind, IntrinsicsResiduals, Unmeasured
from tests.registry import factories as f

# Hashes of the factory artefacts as computed before the field existed (main at b9e4c6a).
OLD_INTRINSICS_HASH = "sha256:dc0d93d3e102072bc3137ee8650dfe09d36fde2c484ee41b0cf64d2e9c211c90"
OLD_HAND_EYE_HASH = "sha256:9f374fe1af5d718da3304e2ee31b073e43d7186397478f40723311abae558ae9"


def _with_covariance(C: np.ndarray) -> Artefact:
    data = f.intrinsics().model_dump(mode="json")
    data["residuals"]["covariance"] = C.tolist()
    return Artefact.model_validate(data)


def test_artefacts_without_a_covariance_keep_their_hash() -> None:
    a = f.intrinsics()
    assert a.content_hash() == OLD_INTRINSICS_HASH
    assert f.hand_eye().content_hash() == OLD_HAND_EYE_HASH
    assert "covariance" not in a.model_dump(mode="json")["residuals"]
    again = Artefact.model_validate_json(a.model_dump_json())
    assert again.content_hash() == OLD_INTRINSICS_HASH


def test_a_covariance_round_trips_and_changes_the_hash() -> None:
    C = np.diag([0.4, 0.4, 0.25, 0.2, 1e-4, 1e-3, 1e-8, 1e-8, 1e-3]) ** 2
    C[0, 1] = C[1, 0] = 0.9 * 0.4 * 0.4
    a = _with_covariance(C)
    back = Artefact.model_validate_json(a.model_dump_json())
    assert back == a and back.content_hash() == a.content_hash() != OLD_INTRINSICS_HASH
    assert isinstance(back.residuals, IntrinsicsResiduals)
    np.testing.assert_array_equal(np.array(back.residuals.covariance), C)


def test_covariance_must_fit_the_distortion_model() -> None:
    with pytest.raises(ValidationError, match=r"covariance is 8 x 8, expected 9 .*radtan5"):
        _with_covariance(np.eye(8))
    with pytest.raises(ValidationError, match="symmetric"):
        bad = np.eye(9)
        bad[0, 1] = 1.0
        _with_covariance(bad)
    with pytest.raises(ValidationError, match="non-negative diagonal"):
        _with_covariance(-np.eye(9))


def test_imported_intrinsics_record_the_covariance_as_unknown() -> None:
    rec = Unmeasured.of(ArtefactKind.INTRINSICS, "camera_info", "c.yaml")
    assert "covariance" in rec.unknown
