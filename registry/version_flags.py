"""Read-side flags of a stored version (stale, unmeasured, provisional) and the stream status
lines that carry them.

A flag is never stored: it is derived on read from the events and versions, so it changes when
another stream changes (a new intrinsics makes the hand-eye solved through the old one stale; a
fiducial reference commissioned through an imported hand-eye makes it measured; a confirm event
ends a re-anchored hand-eye's provisional state). Each ``*_reason`` returns the one-line reason,
or ``None`` when the flag is off.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import TYPE_CHECKING

from sqlalchemy.engine import Connection

from registry.artefacts import ArtefactKind, ArtefactVersion, HandEyePayload, StreamKey
from registry.db import queries as q
from registry.db.engine import unavailable
from registry.history import Action, Event, StreamStatus

if TYPE_CHECKING:
    from registry.store import Registry

__all__ = [
    "is_confirmed",
    "is_provisional",
    "provisional_reason",
    "stale_reason",
    "stale_versions",
    "stream_status",
    "unmeasured_reason",
]


def stale_reason(
    registry: Registry, version: ArtefactVersion, t_ns: int | None = None
) -> str | None:
    """Why an active hand-eye or fiducial reference no longer fits the active calibration
    of its camera+lens at ``t_ns`` (``None`` when it fits)."""
    key, lineage = version.key, version.artefact.lineage
    if key.kind not in (ArtefactKind.HAND_EYE, ArtefactKind.FIDUCIAL_REFERENCE):
        return None
    reasons = []
    for kind, wanted in (
        (ArtefactKind.INTRINSICS, lineage.intrinsics_version),
        (ArtefactKind.HAND_EYE, lineage.hand_eye_version),
    ):
        if wanted is None:
            continue
        other = StreamKey(kind=kind, camera=key.camera, lens=key.lens)
        with _read(registry) as conn:
            sid = q.find_stream_id(conn, other)
            now = None if sid is None else q.active_version(conn, sid, t_ns)
        if now != wanted:
            active = "none" if now is None else f"v{now}"
            reasons.append(f"solved with {kind} v{wanted}, active is {active}")
    return "; ".join(reasons) or None


def unmeasured_reason(registry: Registry, version: ArtefactVersion) -> str | None:
    """Why ``version`` is flagged unmeasured: imported without residuals and no fiducial
    reference commissioned through it since (``None`` when measured)."""
    record = version.artefact.unmeasured
    if record is None:
        return None
    key = version.key
    ref = StreamKey(kind=ArtefactKind.FIDUCIAL_REFERENCE, camera=key.camera, lens=key.lens)
    if key.kind in (ArtefactKind.INTRINSICS, ArtefactKind.HAND_EYE) and ref in registry.streams(
        camera=key.camera, kind=ArtefactKind.FIDUCIAL_REFERENCE
    ):
        for r in registry.versions(ref):
            lin = r.artefact.lineage
            used = (
                lin.hand_eye_version
                if key.kind is ArtefactKind.HAND_EYE
                else lin.intrinsics_version
            )
            if used == version.version:
                return None
    return record.describe()


def provisional_reason(registry: Registry, version: ArtefactVersion) -> str | None:
    """Why ``version`` is provisional: a hand-eye re-anchored from the fiducial that no verify
    (``confirm``) or explicit activation has confirmed since (``None`` otherwise; a full
    recalibration replaces it with a measured version, which is not provisional)."""
    if not is_provisional(version):
        return None
    with _read(registry) as conn:
        sid = q.stream_id(conn, version.key)
        past = q.event_rows(conn, sid, version.key)
    if is_confirmed(past, version.version):
        return None
    lin = version.artefact.lineage
    check = "" if lin.check_id is None else f" after check #{lin.check_id}"
    return (
        f"re-anchored from fiducial reference v{lin.fiducial_reference_version}{check} "
        f"(corrects hand-eye v{lin.previous_hand_eye_version}): confirm by `calwatch "
        "monitor verify`, `activate --reason` or a full recalibration"
    )


def stale_versions(
    registry: Registry, t_ns: int | None = None
) -> list[tuple[ArtefactVersion, str]]:
    """Every active hand-eye / fiducial reference that is stale at ``t_ns``, with the reason."""
    out = []
    for kind in (ArtefactKind.HAND_EYE, ArtefactKind.FIDUCIAL_REFERENCE):
        for key in registry.streams(kind=kind):
            v = registry.active_at(key, t_ns)
            reason = None if v is None else stale_reason(registry, v, t_ns)
            if v is not None and reason:
                out.append((v, reason))
    return out


def stream_status(registry: Registry) -> list[StreamStatus]:
    """One line per stream: versions, active, latest, rejected count and the active version's
    flags."""
    out = []
    for key in registry.streams():
        # Only the active version's body is parsed: status stays cheap with 10,000 versions.
        with _read(registry) as conn:
            sid = q.stream_id(conn, key)
            latest = q.latest_version(conn, sid)
            rejected = q.rejected_versions(conn, sid)
            number = q.active_version(conn, sid, None)
            active = (
                None
                if number is None
                else q.version_from_row(q.version_row(conn, sid, key, number), number, key)
            )
        out.append(
            StreamStatus(
                key=key,
                versions=latest,  # numbered 1..latest without gaps (never deleted)
                latest=latest,
                active=number,
                rejected=[v for v in rejected if v != number],
                stale=None if active is None else stale_reason(registry, active),
                unmeasured=None if active is None else unmeasured_reason(registry, active),
                provisional=None if active is None else provisional_reason(registry, active),
            )
        )
    return out


def is_provisional(version: ArtefactVersion) -> bool:
    """Whether ``version`` is a hand-eye stored as provisional (re-anchored from the fiducial)."""
    payload = version.artefact.payload
    return isinstance(payload, HandEyePayload) and payload.provisional is True


def is_confirmed(past: Sequence[Event], version: int) -> bool:
    """Whether ``version`` was confirmed: a ``confirm`` event, or an explicit ``activate``."""
    return any(e.version == version and e.action in (Action.CONFIRM, Action.ACTIVATE) for e in past)


@contextmanager
def _read(registry: Registry) -> Iterator[Connection]:
    engine = registry.engine
    with unavailable(engine), engine.connect() as conn, conn.begin():
        yield conn
