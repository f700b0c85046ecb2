"""The imported-unmeasured exception to "no residuals, no registration": it must name every
residual field as unknown, it grades imported-unmeasured (passes, never good), and it survives
the registry and calwatch JSON unchanged while measured artefacts keep their hashes."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from registry.artefacts import Artefact, ArtefactKind, Unmeasured
from registry.gates import GateThresholds, Grade, evaluate_gates
from registry.io.calwatch_json import dump_artefact, load_calwatch_json
from registry.store import Registry
from registry.version_flags import unmeasured_reason
from tests.registry import factories as f


def _imported() -> Artefact:
    measured = f.hand_eye()
    record = Unmeasured.of(
        ArtefactKind.HAND_EYE, "easy_handeye2", "x.calib", (("flange", "tool0"), ("cam", "c"))
    )
    return measured.model_copy(update={"residuals": record})


def test_unmeasured_must_name_every_residual_field() -> None:
    with pytest.raises(ValidationError, match="must list its residual fields"):
        Unmeasured(kind=ArtefactKind.INTRINSICS, origin="camera_info", source="c.yaml",
                   unknown=("rms_px",))  # fmt: skip
    with pytest.raises(ValidationError, match=r"not \['focal_px'\]"):
        Unmeasured(kind=ArtefactKind.INTRINSICS, origin="camera_info", source="c.yaml",
                   unknown=("rms_px", "views_used", "coverage", "focal_px"))  # fmt: skip
    # Optional fields may be absent (a record stored before they were added still reads).
    Unmeasured(kind=ArtefactKind.INTRINSICS, origin="camera_info", source="c.yaml",
               unknown=("rms_px", "views_used", "coverage"))  # fmt: skip
    with pytest.raises(ValidationError, match="residuals are intrinsics but the key is hand-eye"):
        Artefact.model_validate(
            {
                **_imported().model_dump(mode="json"),
                "residuals": Unmeasured.of(ArtefactKind.INTRINSICS, "x", "y").model_dump(),
            }
        )


def test_unmeasured_grades_imported_unmeasured_and_passes() -> None:
    report = evaluate_gates(_imported(), GateThresholds())
    assert report.grade is Grade.IMPORTED_UNMEASURED and report.passed
    assert evaluate_gates(f.hand_eye(), GateThresholds()).grade is Grade.GOOD


def test_unmeasured_survives_json_and_the_registry(migrated_url: str) -> None:
    art = _imported()
    back = load_calwatch_json(dump_artefact(art), "x.json").artefact
    assert back == art and back.content_hash() == art.content_hash()
    assert back.unmeasured is not None and back.measured is None
    with Registry.open(migrated_url) as reg:
        reg.register(f.intrinsics())
        result = reg.register(art)
        assert result.activated and result.report.grade is Grade.IMPORTED_UNMEASURED
        stored = reg.get(art.key)
        assert stored.artefact == art
        assert "imported from easy_handeye2 (x.calib)" in (unmeasured_reason(reg, stored) or "")
        assert unmeasured_reason(reg, reg.get(f.key("intrinsics"))) is None


def test_a_measured_artefact_dumps_as_before() -> None:
    """Adding the unmeasured form must not change a measured artefact's canonical form."""
    dumped = f.hand_eye().model_dump(mode="json")["residuals"]
    assert "unmeasured" not in dumped and dumped["kind"] == "hand-eye"
