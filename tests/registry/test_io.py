"""Interchange formats: real OpenCV files, bit-for-bit round trips, and every malformed file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from registry.artefacts import ArtefactVersion, DistortionModel, Provenance, Status
from registry.core.frames import FramedTransform
from registry.core.rotations import R_from_rotvec
from registry.errors import InvalidArtefactFile, InvalidInput
from registry.io import (
    dump_artefact_version,
    format_static_transform,
    load_calwatch_json,
    parse_static_transform,
    read_camera_info,
    read_opencv_storage,
    write_camera_info,
    write_opencv_storage,
)
from registry.io.formats import float_text
from tests.registry import factories as f

CHESS = "opencv_samples_chessboard_9x6/left_intrinsics.yml"
CHARUCO = "opencv_contrib_charuco_calib/tutorial_camera_charuco.yml"


def test_real_opencv_chessboard_file_imports(shared_data: Path) -> None:
    calib = read_opencv_storage((shared_data / CHESS).read_text(), CHESS)
    K = calib.payload.K_array
    # Published numbers of the file (OpenCV samples, 9x6 board, fixed aspect ratio).
    assert K[0, 0] == K[1, 1] == pytest.approx(535.91573396163199, abs=0)
    assert (K[0, 2], K[1, 2]) == (342.28315473308373, 235.57082909788173)
    assert calib.payload.distortion[0] == -2.6637260909660682e-01
    assert calib.payload.distortion_model is DistortionModel.RADTAN5
    assert (calib.payload.image_width_px, calib.payload.image_height_px) == (640, 480)
    assert calib.rms_px == 3.9259098975581364e-01
    assert calib.views_used == 13 and calib.per_view_px is not None
    assert len(calib.per_view_px) == 13


def test_real_opencv_charuco_file_imports(shared_data: Path) -> None:
    calib = read_opencv_storage((shared_data / CHARUCO).read_text(), CHARUCO)
    assert calib.payload.K[0][0] == 4.5251072219637672e02
    assert calib.payload.K[1][1] == 4.5676707935146891e02
    assert calib.payload.distortion[4] == 2.9542589406810080e00  # 1x5 row vector, flattened
    assert calib.rms_px == 1.8234905535936044e-01 and calib.views_used is None


@pytest.mark.parametrize("as_json", [False, True])
def test_opencv_storage_round_trip_is_exact(as_json: bool) -> None:
    p = f.intrinsics(fx=1234.5678901234567).payload
    text = write_opencv_storage(
        p, rms_px=0.1 + 0.2, per_view_px=(0.1, 0.3), views_used=2, json=as_json
    )
    back = read_opencv_storage(text, "x")
    assert back.payload == p and back.rms_px == 0.1 + 0.2 and back.per_view_px == (0.1, 0.3)


def test_camera_info_round_trip_is_bit_for_bit() -> None:
    p = f.intrinsics(fx=1234.5678901234567).payload.model_copy(update={"target_spec": None})
    p = p.model_copy(update={"distortion": (-0.12345678901234567, 1e-05, 1e-300, -2e-4, 5e20)})
    text = write_camera_info(p, "21471234")
    back = read_camera_info(text, "cam.yaml")
    assert back.payload == p and back.camera_name == "21471234"
    assert [float(x).hex() for x in back.payload.distortion] == [x.hex() for x in p.distortion]


def test_camera_info_layout_matches_camera_calibration_parsers() -> None:
    data = yaml.safe_load(write_camera_info(f.intrinsics().payload, "cam0"))
    assert list(data) == [
        "image_width", "image_height", "camera_name", "camera_matrix", "distortion_model",
        "distortion_coefficients", "rectification_matrix", "projection_matrix",
    ]  # fmt: skip
    assert data["distortion_model"] == "plumb_bob"
    assert data["projection_matrix"]["cols"] == 4 and data["camera_matrix"]["rows"] == 3


def test_camera_info_refuses_models_ros_cannot_name() -> None:
    p = f.intrinsics().payload.model_copy(
        update={"distortion_model": DistortionModel.RADTAN12, "distortion": (0.0,) * 12}
    )
    with pytest.raises(InvalidInput, match="no distortion model for radtan12"):
        write_camera_info(p, "c")


def test_yaml_floats_pyyaml_can_read() -> None:
    assert float_text(1e-05) == "1.0e-05" and float_text(5e20) == "5.0e+20"
    for x in (1e-05, 5e20, 0.1, -3.0, 1.5e-300):
        assert yaml.safe_load(float_text(x)) == x


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("image_width: 640\nimage_height: [480\n", "malformed YAML at line"),
        ("- a\n- b\n", "expected a YAML mapping"),
        ("image_width: 640\n", "missing image_height"),
        ("", "expected a YAML mapping"),
    ],
)
def test_malformed_camera_info(text: str, problem: str) -> None:
    with pytest.raises(InvalidArtefactFile, match=problem) as err:
        read_camera_info(text, "cam.yaml")
    assert str(err.value).startswith("cannot read cam.yaml: ")


def test_truncated_camera_info_names_the_missing_part() -> None:
    text = write_camera_info(f.intrinsics().payload, "c")
    cut = text[: text.index("distortion_coefficients")]
    with pytest.raises(InvalidArtefactFile, match="missing distortion_coefficients"):
        read_camera_info(cut, "cam.yaml")
    mid = text[: text.index("data: [") + 20]
    with pytest.raises(InvalidArtefactFile, match=r"cam\.yaml: malformed YAML at line 7"):
        read_camera_info(mid, "cam.yaml")


def test_camera_info_with_wrong_counts() -> None:
    data = yaml.safe_load(write_camera_info(f.intrinsics().payload, "c"))
    data["distortion_coefficients"]["data"] = data["distortion_coefficients"]["data"][:4]
    data["distortion_coefficients"]["cols"] = 4
    with pytest.raises(InvalidArtefactFile, match="radtan5 has 5 coefficients, got 4"):
        read_camera_info(yaml.safe_dump(data), "cam.yaml")
    data["camera_matrix"]["rows"] = 2
    with pytest.raises(InvalidArtefactFile, match="camera_matrix says 2x3 but has 9"):
        read_camera_info(yaml.safe_dump(data), "cam.yaml")


def test_truncated_opencv_file(shared_data: Path) -> None:
    text = (shared_data / CHESS).read_text()
    with pytest.raises(InvalidArtefactFile, match=r"left.yml: malformed OpenCV FileStorage: line"):
        read_opencv_storage(text[:700], "left.yml")
    with pytest.raises(InvalidArtefactFile, match="missing distortion_coefficients"):
        read_opencv_storage(text[: text.index("distortion_coefficients")], "left.yml")
    with pytest.raises(InvalidArtefactFile, match="empty"):
        read_opencv_storage("", "left.yml")


def _stored() -> ArtefactVersion:
    art = f.hand_eye()
    return ArtefactVersion(
        artefact=art,
        version=4,
        content_hash=art.content_hash(),
        provenance=Provenance(
            author="ana", reason="after crash", created_ns=1_767_225_600_123_456_789,
            software_version="calwatch 0.1.0", opencv_version="opencv 5.1.0",
            dataset_hash="sha256:" + "ab" * 32,
        ),
        status=Status.ACTIVE,
    )  # fmt: skip


def test_calwatch_json_round_trip_is_lossless() -> None:
    v = _stored()
    loaded = load_calwatch_json(dump_artefact_version(v), "x.json")
    assert loaded.version == v and loaded.provenance == v.provenance
    assert loaded.artefact.payload.transform == v.artefact.payload.transform  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("mutate", "problem"),
    [
        # Cut after an element, as a writer interrupted between lines leaves it (a cut inside
        # a number can still parse as far as the end and fail elsewhere).
        (
            lambda t: t[: t.rindex(",", 0, len(t) // 2) + 1],
            "malformed JSON at line .* \\(truncated\\?\\)",
        ),
        (lambda t: "{]", "malformed JSON at line 1"),
        (lambda t: "[1]", "not a calwatch artefact file"),
        (lambda t: "", "empty"),
        (
            lambda t: t.replace('"method": "park"', '"method": "tsai"'),
            "content_hash .* does not match",
        ),
        (lambda t: t.replace('"format_version": 1', '"format_version": 7'), "format_version 7"),
    ],
)
def test_malformed_calwatch_json(mutate: object, problem: str) -> None:
    text = mutate(dump_artefact_version(_stored()))  # type: ignore[operator]
    with pytest.raises(InvalidArtefactFile, match=problem):
        load_calwatch_json(text, "x.json")


def _with_matrix(matrix: object) -> str:
    doc = json.loads(dump_artefact_version(_stored()))
    doc["artefact"]["payload"]["transform"]["matrix"] = matrix
    del doc["content_hash"], doc["version"], doc["provenance"], doc["status"], doc["gate_failures"]
    return json.dumps(doc)


@pytest.mark.parametrize(
    ("matrix", "problem"),
    [
        ([[float("nan"), 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "NaN"),
        ([[1.1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "not orthonormal"),
        ([[-1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "reflection"),
        ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]], r"shape is \(3, 4\), expected \(4, 4\)"),
    ],
)
def test_bad_transforms_in_json(matrix: object, problem: str) -> None:
    with pytest.raises(InvalidArtefactFile, match=problem) as err:
        load_calwatch_json(_with_matrix(matrix), "he.json")
    assert "\n" not in str(err.value)


def test_static_transform_line_round_trip() -> None:
    T = FramedTransform.from_R_t(
        "flange", "cam", R_from_rotvec([0.1, -0.2, 2.5]), [0.01, -0.2, 0.3]
    )
    line = format_static_transform(T)
    x, _, z, _, _, _, qw, parent, child = line.split()
    assert (parent, child) == ("flange", "cam") and float(qw) >= 0
    assert float(x) == 0.01 and float(z) == 0.3
    back = parse_static_transform(line, "x.tf")
    np.testing.assert_allclose(back.matrix, T.matrix, atol=1e-15)


@pytest.mark.parametrize(
    ("line", "problem"),
    [
        ("0 0 0 0 0 0 1 flange", "9 fields"),
        ("0 0 nan 0 0 0 1 flange cam", "NaN"),
        ("0 0 0 0 0 0 2 flange cam", "unit quaternion"),
        ("0 0 x 0 0 0 1 flange cam", "not a number"),
        ("0 0 0 0 0 0 1 Flange cam", "invalid frame name"),
    ],
)
def test_bad_static_transform_lines(line: str, problem: str) -> None:
    with pytest.raises(InvalidArtefactFile, match=problem):
        parse_static_transform(line, "x.tf")
