"""Property tests: every finite float survives camera_info and OpenCV FileStorage bit for bit,
and the content hash survives the JSON round trip."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from registry.artefacts import Artefact
from registry.io import (
    read_camera_info,
    read_opencv_storage,
    write_camera_info,
    write_opencv_storage,
)
from tests.registry import factories as f

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
positive = st.floats(min_value=1e-3, max_value=1e6, allow_nan=False)


def _payload(fx: float, cx: float, dist: list[float]):  # type: ignore[no-untyped-def]
    return f.intrinsics().payload.model_copy(
        update={
            "K": ((fx, 0.0, cx), (0.0, fx, cx), (0.0, 0.0, 1.0)),
            "distortion": tuple(dist),
            "target_spec": None,
        }
    )


@settings(max_examples=60, deadline=None)
@given(positive, finite, st.lists(finite, min_size=5, max_size=5))
def test_camera_info_round_trip_any_float(fx: float, cx: float, dist: list[float]) -> None:
    p = _payload(fx, cx, dist)
    back = read_camera_info(write_camera_info(p, "cam"), "x").payload
    assert [x.hex() for x in back.distortion] == [x.hex() for x in p.distortion]
    assert back == p


@settings(max_examples=40, deadline=None)
@given(positive, finite, st.lists(finite, min_size=5, max_size=5), st.booleans())
def test_opencv_round_trip_any_float(fx: float, cx: float, dist: list[float], js: bool) -> None:
    p = _payload(fx, cx, dist)
    assert read_opencv_storage(write_opencv_storage(p, json=js), "x").payload == p


@settings(max_examples=40, deadline=None)
@given(st.floats(min_value=-1.0, max_value=1.0), positive)
def test_hash_survives_json(tx: float, fx: float) -> None:
    for art in (f.hand_eye(tx=tx), f.intrinsics(fx=fx)):
        again = Artefact.model_validate_json(art.model_dump_json())
        assert again.content_hash() == art.content_hash()
