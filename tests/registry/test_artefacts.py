"""Artefact models: what each kind must hold, and the content hash."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from registry.artefacts import (
    VERIFY_FIDUCIAL_PART,
    Artefact,
    HandEyePayload,
    IntrinsicsPayload,
    Lineage,
    StreamKey,
    canonical_json,
)
from registry.core.frames import FramedTransform
from tests.registry import factories as f


def test_hand_eye_frames_must_fit_the_setup() -> None:
    with pytest.raises(ValidationError, match="eye-to-hand needs T_base_cam, got T_flange_cam"):
        HandEyePayload(setup="eye-to-hand", transform=f.X_flange_cam(), robot="r", cell="c")
    with pytest.raises(ValidationError, match="eye-in-hand needs T_flange_cam, got T_cam_flange"):
        HandEyePayload(
            setup="eye-in-hand", transform=f.X_flange_cam().inverse(), robot="r", cell="c"
        )
    ok = HandEyePayload(
        setup="eye-to-hand", transform=FramedTransform.identity("base", "cam"), robot="r", cell="c"
    )
    assert ok.transform.name == "T_base_cam"


def test_intrinsics_validation() -> None:
    good = f.intrinsics().payload
    with pytest.raises(ValidationError, match="fisheye has 4 coefficients, got 5"):
        good.model_copy(update={}).model_validate(
            {**good.model_dump(), "distortion_model": "fisheye"}
        )
    with pytest.raises(ValidationError, match=r"K\.0\.0\n.*finite number"):
        IntrinsicsPayload.model_validate(
            {**good.model_dump(), "K": [[float("nan"), 0, 1], [0, 1, 1], [0, 0, 1]]}
        )
    with pytest.raises(ValidationError, match="fx, fy > 0"):
        IntrinsicsPayload.model_validate(
            {**good.model_dump(), "K": [[1, 0, 1], [0, 1, 1], [0, 0, 2]]}
        )


def test_kind_payload_residuals_and_lineage_must_agree() -> None:
    he = f.hand_eye()
    with pytest.raises(ValidationError, match="lineage is the intrinsics version"):
        Artefact(key=he.key, payload=he.payload, residuals=he.residuals, lineage=Lineage())
    with pytest.raises(ValidationError, match="residuals are intrinsics but the key is hand-eye"):
        Artefact(
            key=he.key, payload=he.payload, residuals=f.intrinsics().residuals, lineage=he.lineage
        )
    with pytest.raises(ValidationError, match="needs a part"):
        StreamKey(kind="grasp", camera="c", lens="l")
    with pytest.raises(ValidationError, match="only key grasp streams"):
        StreamKey(kind="intrinsics", camera="c", lens="l", part="p")


def test_a_second_fiducials_reference_is_its_own_stream() -> None:
    main = StreamKey(kind="fiducial-reference", camera="c", lens="l")
    second = StreamKey(kind="fiducial-reference", camera="c", lens="l", part=VERIFY_FIDUCIAL_PART)
    assert main != second and "part=verify" in str(second)
    assert main.model_dump(mode="json")["part"] is None  # the old key's canonical form
    for bad in ({"part": "bracket"}, {"part": VERIFY_FIDUCIAL_PART, "gripper": "g"}):
        with pytest.raises(ValidationError, match="part 'verify' the second fiducial"):
            StreamKey(kind="fiducial-reference", camera="c", lens="l", **bad)
    with pytest.raises(ValidationError, match="only key grasp streams"):
        StreamKey(kind="hand-eye", camera="c", lens="l", part=VERIFY_FIDUCIAL_PART)


def test_content_hash_is_of_the_canonical_form() -> None:
    a = f.hand_eye()
    again = Artefact.model_validate_json(a.model_dump_json())
    assert again == a and again.content_hash() == a.content_hash()
    assert a.content_hash().startswith("sha256:") and len(a.content_hash()) == 71
    assert canonical_json({"b": 1, "a": [0.1, 1e-05]}) == '{"a":[0.1,1e-05],"b":1}'
    moved = f.hand_eye(tx=0.05 + 1e-12)
    assert moved.content_hash() != a.content_hash()


def test_transforms_cross_json_as_parent_child_row_major() -> None:
    data = f.hand_eye().model_dump(mode="json")["payload"]["transform"]
    assert data["parent"] == "flange" and data["child"] == "cam"
    assert data["matrix"][0][3] == 0.05 and data["matrix"][3] == [0.0, 0.0, 0.0, 1.0]
    assert np.isclose(data["matrix"][1][0], 1.0)  # Rz(90°): x_cam along +y_flange
