"""The Registry API on SQLite and on the real PostgreSQL."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sqlalchemy import Engine

from registry.artefacts import ArtefactKind, Status
from registry.errors import (
    AcceptanceGateFailed,
    AlreadyActive,
    InvalidInput,
    MissingResiduals,
    NothingToRollBack,
    StreamNotFound,
    VersionNotFound,
)
from registry.gates import GateThresholds, Grade
from registry.history import Action
from registry.store import Registry
from registry.version_flags import stale_versions, stream_status
from tests.registry import factories as f
from tests.registry.dbs import snapshot


class Clock:
    """Deterministic int-ns clock: 1 s per call from 2026-01-01T00:00:00Z."""

    def __init__(self) -> None:
        self.t = 1_767_225_600 * 10**9

    def __call__(self) -> int:
        self.t += 10**9
        return self.t


@pytest.fixture
def clock() -> Clock:
    return Clock()


@pytest.fixture
def reg(engine: Engine, clock: Clock) -> Iterator[Registry]:
    yield Registry(engine, clock=clock, author="tester")


def test_versions_are_numbered_per_stream_and_hash_their_content(reg: Registry) -> None:
    a = reg.register(f.intrinsics(1200.0))
    b = reg.register(f.intrinsics(1201.0))
    g = reg.register(f.grasp())
    assert (a.version.version, b.version.version, g.version.version) == (1, 2, 1)
    assert a.version.content_hash == f.intrinsics(1200.0).content_hash()
    assert a.version.content_hash != b.version.content_hash
    assert reg.get(f.key("intrinsics"), 1).artefact == f.intrinsics(1200.0)
    assert reg.get(f.key("intrinsics")).version == 2
    prov = reg.get(f.key("intrinsics"), 1).provenance
    assert prov.author == "tester" and prov.opencv_version.startswith("opencv 5")


def test_register_activates_and_records_events(reg: Registry) -> None:
    reg.register(f.intrinsics(1200.0))
    reg.register(f.intrinsics(1201.0), reason="refocused")
    reg.register(f.intrinsics(1202.0), activate=False)
    k = f.key("intrinsics")
    assert [v.status for v in reg.versions(k)] == [Status.INACTIVE, Status.ACTIVE, Status.INACTIVE]
    hist = reg.history(k)
    assert [(e.action, e.from_version, e.to_version) for e in hist] == [
        (Action.REGISTER, None, 1),
        (Action.REGISTER, 1, 2),
        (Action.REGISTER, 2, 2),
    ]
    assert hist[1].reason == "refocused" and hist[1].author == "tester"
    assert [e.at_ns for e in hist] == sorted(e.at_ns for e in hist)


def test_failing_gate_is_stored_rejected_not_activated_unless_forced(reg: Registry) -> None:
    reg.register(f.intrinsics(1200.0))
    bad = reg.register(f.intrinsics(1300.0, rms_px=0.8))
    assert not bad.activated and bad.report.grade is Grade.REJECTED
    assert bad.version.status is Status.REJECTED
    assert "rms_px 0.8 px > 0.5 px" in bad.report.failures[0]
    assert reg.active(f.key("intrinsics")).version == 1  # type: ignore[union-attr]
    with pytest.raises(AcceptanceGateFailed, match="rms_px") as err:
        reg.activate(f.key("intrinsics"), 2, reason="try")
    assert err.value.gates == ["rms_px 0.8 px > 0.5 px"]
    event = reg.activate(f.key("intrinsics"), 2, reason="only calibration we have", force=True)
    assert event.forced and reg.active(f.key("intrinsics")).version == 2  # type: ignore[union-attr]
    with pytest.raises(InvalidInput, match="--reason"):
        reg.register(f.intrinsics(1400.0, rms_px=0.9), force=True)


def test_gate_grades_follow_the_thresholds(engine: Engine) -> None:
    strict = Registry(engine, gates=GateThresholds(hand_eye_consistency_max_mm=0.5))
    strict.register(f.intrinsics())
    assert strict.register(f.intrinsics(rms_px=0.4)).report.grade is Grade.ACCEPTABLE
    assert strict.register(f.intrinsics(rms_px=0.29)).report.grade is Grade.GOOD
    he = strict.register(f.hand_eye(intrinsics_version=1, consistency_mm=0.6))
    assert he.report.failures == ("consistency_mean_mm 0.6 mm > 0.5 mm",)


def test_missing_residuals_are_refused_and_nothing_is_written(
    reg: Registry, engine: Engine
) -> None:
    before = snapshot(engine)
    art = f.intrinsics().model_copy(update={"residuals": None})
    with pytest.raises(MissingResiduals, match="residuals are mandatory"):
        reg.register(art)
    assert snapshot(engine) == before


def test_rollback_walks_back_through_what_was_active(reg: Registry) -> None:
    k = f.key("intrinsics")
    for fx in (1200.0, 1201.0, 1202.0):
        reg.register(f.intrinsics(fx))
    assert reg.rollback(k, reason="bad").to_version == 2
    assert reg.rollback(k, reason="worse").to_version == 1
    with pytest.raises(NothingToRollBack, match="nothing to roll back"):
        reg.rollback(k, reason="again")
    assert reg.rollback(k, to=3, reason="it was fine").to_version == 3
    assert reg.rollback(k, reason="undo").to_version == 1
    assert [e.action for e in reg.history(k)][-1] is Action.ROLLBACK


def test_rollback_refusals_write_nothing(reg: Registry, engine: Engine) -> None:
    k = f.key("intrinsics")
    reg.register(f.intrinsics())
    before = snapshot(engine)
    with pytest.raises(NothingToRollBack):
        reg.rollback(k, reason="x")
    with pytest.raises(AlreadyActive):
        reg.rollback(k, to=1, reason="x")
    with pytest.raises(VersionNotFound, match="has no version 7"):
        reg.rollback(k, to=7, reason="x")
    with pytest.raises(InvalidInput, match="reason"):
        reg.rollback(k, reason=" ")
    with pytest.raises(StreamNotFound):
        reg.rollback(f.key("intrinsics", lens="other"), reason="x")
    assert snapshot(engine) == before


def test_active_at_answers_from_the_events(reg: Registry, clock: Clock) -> None:
    k = f.key("intrinsics")
    t0 = clock.t
    reg.register(f.intrinsics(1200.0))
    t1 = clock.t
    reg.register(f.intrinsics(1201.0))
    t2 = clock.t
    reg.rollback(k, reason="bad")
    assert reg.active_at(k, t0) is None
    v1 = reg.active_at(k, t1)
    assert v1 is not None and v1.version == 1 and v1.status is Status.ACTIVE
    v2 = reg.active_at(k, t2)
    assert v2 is not None and v2.version == 2 and v2.status is Status.INACTIVE  # status: now
    assert reg.active(k).version == 1  # type: ignore[union-attr]


def test_active_set_at_lists_every_stream_of_the_camera(reg: Registry, clock: Clock) -> None:
    reg.register(f.intrinsics())
    reg.register(f.hand_eye(intrinsics_version=1))
    reg.register(f.grasp())
    reg.register(f.intrinsics(camera="other"))
    got = {v.key.kind: v.version for v in reg.active_set_at(f.CAMERA, clock.t)}
    assert got == {ArtefactKind.INTRINSICS: 1, ArtefactKind.HAND_EYE: 1, ArtefactKind.GRASP: 1}
    with pytest.raises(StreamNotFound, match="camera nope"):
        reg.active_set_at("nope")


def test_hand_eye_is_stale_when_the_active_intrinsics_change(reg: Registry) -> None:
    reg.register(f.intrinsics(1200.0))
    reg.register(f.hand_eye(intrinsics_version=1))
    reg.register(f.fiducial_reference(1, 1))
    assert stale_versions(reg) == []
    reg.register(f.intrinsics(1201.0))
    stale = {v.key.kind: why for v, why in stale_versions(reg)}
    assert stale[ArtefactKind.HAND_EYE] == "solved with intrinsics v1, active is v2"
    assert "intrinsics v1, active is v2" in stale[ArtefactKind.FIDUCIAL_REFERENCE]
    status = {s.key.kind: s for s in stream_status(reg)}
    assert status[ArtefactKind.HAND_EYE].stale and not status[ArtefactKind.INTRINSICS].stale
    reg.rollback(f.key("intrinsics"), reason="back")
    assert stale_versions(reg) == []


def test_lineage_must_exist(reg: Registry, engine: Engine) -> None:
    with pytest.raises(StreamNotFound, match="intrinsics stream"):
        reg.register(f.hand_eye(intrinsics_version=1))
    reg.register(f.intrinsics())
    before = snapshot(engine)
    with pytest.raises(VersionNotFound, match="no version 4"):
        reg.register(f.hand_eye(intrinsics_version=4))
    assert snapshot(engine) == before


def test_activate_rules(reg: Registry, engine: Engine) -> None:
    k = f.key("intrinsics")
    reg.register(f.intrinsics(1200.0))
    reg.register(f.intrinsics(1201.0))
    before = snapshot(engine)
    with pytest.raises(AlreadyActive):
        reg.activate(k, 2, reason="x")
    with pytest.raises(VersionNotFound):
        reg.activate(k, 3, reason="x")
    assert snapshot(engine) == before
    assert reg.activate(k, 1, reason="x").to_version == 1


def test_event_times_stay_ordered_when_the_clock_steps_back(engine: Engine) -> None:
    times = iter(range(10**6, 0, -1000))  # every call earlier than the last
    reg = Registry(engine, clock=lambda: next(times))
    reg.register(f.intrinsics(1200.0))
    reg.register(f.intrinsics(1201.0))
    hist = reg.history(f.key("intrinsics"))
    assert hist[1].at_ns > hist[0].at_ns
    assert reg.active_at(f.key("intrinsics"), hist[1].at_ns).version == 2  # type: ignore[union-attr]


def test_open_refuses_an_unmigrated_database(db_url: str) -> None:
    from registry.errors import SchemaMismatch

    with pytest.raises(SchemaMismatch, match="db upgrade"):
        Registry.open(db_url)


def test_the_change_mark_moves_with_every_event_of_any_stream(reg: Registry) -> None:
    """``last_event_id``: the pick log's per-pick question "did the active set change?"."""
    assert reg.last_event_id() is None
    reg.register(f.intrinsics(1200.0))
    marks = [reg.last_event_id()]
    reg.register(f.intrinsics(1201.0), activate=False)  # an event, the pointer unchanged
    marks.append(reg.last_event_id())
    reg.activate(f.key("intrinsics"), 2, reason="better")
    marks.append(reg.last_event_id())
    reg.register(f.grasp())  # another stream
    marks.append(reg.last_event_id())
    reg.rollback(f.key("intrinsics"), reason="worse")
    marks.append(reg.last_event_id())
    assert all(m is not None for m in marks) and marks == sorted(set(marks)), marks
    assert reg.last_event_id() == marks[-1]  # reading does not move it
