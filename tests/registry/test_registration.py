"""The registration policy (registry.registration) on its own: what every caller relies on."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import Engine

from registry.artefacts import ArtefactKind, Lineage, Status
from registry.errors import (
    AcceptanceGateFailed,
    CalibrationRefused,
    ForceWithoutReason,
    InvalidInput,
    NoActiveParent,
    StreamNotFound,
)
from registry.registration import default_lineage, register_solution, screen_solution
from registry.store import Registry
from tests.registry import factories as f
from tests.registry.dbs import snapshot

ERROR = [{"code": "reprojection-high", "severity": "error", "message": "RMS 4.1 px"}]
WARNING = [{"code": "coverage-low", "severity": "warning", "message": "corners missing"}]


@pytest.fixture
def reg(engine: Engine) -> Iterator[Registry]:
    yield Registry(engine, author="tester")


def test_error_diagnostics_block_registration_and_store_nothing(
    reg: Registry, engine: Engine
) -> None:
    done = register_solution(reg, f.intrinsics(), [*WARNING, *ERROR], reason="looks fine")
    assert done.stored is None
    assert isinstance(done.refusal, CalibrationRefused)
    assert done.refusal.codes == ["reprojection-high"]
    assert "--force with --reason" in str(done.refusal)
    with pytest.raises(CalibrationRefused, match="reprojection-high"):
        done.accepted()
    with pytest.raises(CalibrationRefused):
        done.stored_or_raise()
    assert snapshot(engine) == (0, 0, 0)


@pytest.mark.parametrize("reason", [None, "", "   "])
def test_force_without_a_reason_is_refused_before_anything_is_stored(
    reg: Registry, engine: Engine, reason: str | None
) -> None:
    with pytest.raises(ForceWithoutReason, match="--force needs a --reason"):
        register_solution(
            reg, f.intrinsics(), ERROR, force=True, reason=reason, default_reason="calibrated"
        )
    with pytest.raises(ForceWithoutReason):
        screen_solution([], force=True, reason=reason)
    assert snapshot(engine) == (0, 0, 0)


def test_force_with_a_reason_registers_and_records_it_verbatim(reg: Registry) -> None:
    why = "  bench camera, known-bad corner; replaced next week "
    done = register_solution(
        reg, f.intrinsics(), ERROR, force=True, reason=why, default_reason="calibrated from 8"
    )
    stored = done.accepted()
    assert stored.activated and stored.version.provenance.reason == why
    (event,) = reg.history(f.key("intrinsics"))
    assert event.reason == why


def test_default_reason_only_when_not_forced(reg: Registry) -> None:
    done = register_solution(reg, f.intrinsics(), WARNING, default_reason="calibrated from 8")
    assert done.accepted().version.provenance.reason == "calibrated from 8"
    given = register_solution(reg, f.intrinsics(1201.0), reason="new lens", default_reason="x")
    assert given.accepted().event.reason == "new lens"


def test_a_failed_gate_stores_rejected_and_is_refused_unless_forced(reg: Registry) -> None:
    done = register_solution(reg, f.intrinsics(rms_px=0.9))
    assert done.stored is not None and not done.stored.activated
    assert done.stored.version.status is Status.REJECTED
    assert isinstance(done.refusal, AcceptanceGateFailed) and "version 1" in str(done.refusal)
    assert done.stored_or_raise() is done.stored
    with pytest.raises(AcceptanceGateFailed, match="activate --force --reason"):
        done.accepted()
    # Not asked to activate: stored as rejected, nothing refused.
    quiet = register_solution(reg, f.intrinsics(1201.0, rms_px=0.9), activate=False)
    assert quiet.refusal is None and not quiet.accepted().activated
    forced = register_solution(reg, f.intrinsics(1202.0, rms_px=0.9), force=True, reason="only one")
    assert forced.accepted().activated and forced.accepted().event.forced


def test_lineage_defaults_to_the_active_parents(reg: Registry) -> None:
    he_key, ref_key = f.key("hand-eye"), f.key("fiducial-reference")
    with pytest.raises(NoActiveParent, match=r"no active intrinsics .* --intrinsics-version"):
        default_lineage(reg, he_key)
    register_solution(reg, f.intrinsics()).accepted()
    register_solution(reg, f.intrinsics(1201.0)).accepted()
    assert default_lineage(reg, he_key) == Lineage(intrinsics_version=2)
    assert default_lineage(reg, he_key, intrinsics_version=1) == Lineage(intrinsics_version=1)
    with pytest.raises(NoActiveParent, match="no active hand-eye"):
        default_lineage(reg, ref_key)
    register_solution(reg, f.hand_eye(intrinsics_version=2)).accepted()
    assert default_lineage(reg, ref_key) == Lineage(intrinsics_version=2, hand_eye_version=1)
    assert default_lineage(reg, f.key("intrinsics")) == Lineage()
    with pytest.raises(InvalidInput, match="intrinsics artefacts have no lineage options"):
        default_lineage(reg, f.key("intrinsics"), intrinsics_version=1)
    with pytest.raises(InvalidInput, match="lineage is its intrinsics version only"):
        default_lineage(reg, he_key, hand_eye_version=1)


def test_active_of_an_unknown_stream_raises_or_gives_none(reg: Registry) -> None:
    key = f.key(ArtefactKind.INTRINSICS)
    with pytest.raises(StreamNotFound):
        reg.active(key)
    assert reg.active(key, missing_ok=True) is None
    assert reg.active_at(key, 0, missing_ok=True) is None
    assert reg.active_set_at("nobody", missing_ok=True) == []
    with pytest.raises(StreamNotFound):
        reg.active_set_at("nobody")
