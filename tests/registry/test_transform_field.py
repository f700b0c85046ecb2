"""One pydantic field for a framed transform: the pick log's :data:`Transform` takes any rigid
transform (as the pick records always did), the registry's :data:`PlausibleTransform` also
refuses one longer than a cell; both serialise to the same ``{parent, child, matrix}``."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

from monitor.picklog.record import PickRecord
from registry.artefacts import FiducialReferencePayload
from registry.core.frames import FramedTransform
from registry.model_base import FROZEN
from registry.transform_field import TRANSFORM_JSON_SCHEMA, PlausibleTransform, Transform

FAR_M = 150.0  # over registry.core.plausible.MAX_TRANSLATION_M (100 m)


def T(parent: str, child: str, t: list[float]) -> dict[str, Any]:
    return FramedTransform.from_R_t(parent, child, np.eye(3), t).to_dict()


def record(**poses: dict[str, Any]) -> dict[str, Any]:
    return {
        "pick_id": "p1",
        "time_ns": 1_800_000_000_000_000_000,
        "camera_serial": "CAM1",
        "outcome": "success",
        "uv_px": [[1.0, 2.0]],
        "inliers": 1,
        "reprojection_rms_px": None,
        "T_cam_obj": T("cam", "obj", [0.0, 0.0, 0.6]),
        "T_base_cam": T("base", "cam", [0.5, 0.0, 1.0]),
        "T_base_obj": T("base", "obj", [0.5, 0.0, 0.4]),
        "calibration_versions": {"intrinsics": 1, "hand-eye": 1},
        "frame": {"encoding": None},
        "topics": ["/pick/record"],
        **poses,
    }


class Plausible(BaseModel):
    model_config = FROZEN
    transform: PlausibleTransform


class Any_(BaseModel):
    model_config = FROZEN
    transform: Transform


def test_a_pick_record_still_takes_a_transform_longer_than_a_cell() -> None:
    far = T("base", "obj", [FAR_M, 0.0, 0.0])
    rec = PickRecord.model_validate(record(T_base_obj=far))
    assert rec.T_base_obj.t[0] == FAR_M
    assert PickRecord.model_validate_json(rec.model_dump_json()) == rec  # and reads it back
    assert rec.model_dump(mode="json")["T_base_obj"] == far


def test_an_artefact_transform_refuses_one_longer_than_a_cell() -> None:
    with pytest.raises(ValidationError, match="over the 100 m allowed here"):
        Plausible.model_validate({"transform": T("base", "fid", [FAR_M, 0.0, 0.0])})
    with pytest.raises(ValidationError, match="over the 100 m allowed here"):
        FiducialReferencePayload.model_validate({"transform": T("base", "fid", [0, FAR_M, 0])})
    near = T("base", "fid", [1.0, 2.0, 0.5])
    assert Plausible.model_validate({"transform": near}).model_dump(mode="json") == {
        "transform": near
    }


@pytest.mark.parametrize("model", [Plausible, Any_])
def test_both_refuse_what_is_not_a_framed_transform(model: type[BaseModel]) -> None:
    with pytest.raises(ValidationError, match=r"expected a framed transform .*got list"):
        model.model_validate({"transform": [[1.0, 0.0], [0.0, 1.0]]})
    sheared = T("base", "fid", [0.1, 0.0, 0.0])
    sheared["matrix"][0][1] = 0.5
    with pytest.raises(ValidationError):
        model.model_validate({"transform": sheared})
    obj = FramedTransform.from_dict(T("base", "fid", [0.1, 0.0, 0.0]))
    assert model.model_validate({"transform": obj}).transform is obj  # type: ignore[attr-defined]


def test_the_pick_record_schema_describes_the_transform_as_before() -> None:
    props = PickRecord.model_json_schema()["properties"]
    assert {k: v for k, v in props["T_cam_obj"].items() if k != "title"} == TRANSFORM_JSON_SCHEMA
    assert props["T_base_flange"]["anyOf"][0] == TRANSFORM_JSON_SCHEMA
