"""One time-ordered story of a cell: calibration events, fiducial checks and alarms, and picks.

Calibration events come from the registry's append-only ``events`` (register, activate,
rollback); checks from ``checks`` (a check whose verdict is ``alarm`` is an alarm); picks from the
pick index. All times are int ns UTC; the window is half-open ``[since_ns, until_ns)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from monitor.check.store import checks_between
from monitor.review.lookup import list_picks
from registry.core.drift import Verdict
from registry.store import Registry

__all__ = ["EventKind", "TimelineEvent", "timeline"]


class EventKind(StrEnum):
    CALIBRATION = "calibration"
    CHECK = "check"
    ALARM = "alarm"
    PICK = "pick"


_ORDER = {EventKind.CALIBRATION: 0, EventKind.ALARM: 1, EventKind.CHECK: 2, EventKind.PICK: 3}


@dataclass(frozen=True)
class TimelineEvent:
    time_ns: int
    kind: EventKind
    camera: str
    summary: str
    detail: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "time_ns": self.time_ns,
            "kind": self.kind.value,
            "camera": self.camera,
            "summary": self.summary,
            "detail": self.detail,
        }


def _inside(t: int, since_ns: int | None, until_ns: int | None) -> bool:
    return (since_ns is None or t >= since_ns) and (until_ns is None or t < until_ns)


def _calibration_events(
    registry: Registry, since_ns: int | None, until_ns: int | None, camera: str | None
) -> list[TimelineEvent]:
    out = []
    for key in registry.streams(camera=camera):
        for e in registry.history(key):
            if not _inside(e.at_ns, since_ns, until_ns):
                continue
            part = f" part={key.part}" if key.part else ""
            change = (
                f"active v{e.from_version or '-'} -> v{e.to_version}"
                if e.to_version is not None and e.to_version != e.from_version
                else "not activated"
            )
            out.append(
                TimelineEvent(
                    e.at_ns,
                    EventKind.CALIBRATION,
                    key.camera,
                    f"{e.action.value} {key.kind.value}{part} v{e.version} ({change})"
                    f"{' forced' if e.forced else ''} by {e.author}: {e.reason}",
                    {"lens": key.lens, **e.model_dump(mode="json", exclude={"key"})},
                )
            )
    return out


def _check_events(
    registry: Registry, since_ns: int | None, until_ns: int | None, camera: str | None
) -> list[TimelineEvent]:
    out = []
    for r in checks_between(registry.engine, since_ns, until_ns, camera):
        kind = EventKind.ALARM if r.verdict == Verdict.ALARM else EventKind.CHECK
        drift = ""
        if r.translation_drift_m is not None and r.rotation_drift_rad is not None:
            drift = (
                f": drift {r.translation_drift_m * 1e3:.2f} mm "
                f"{r.rotation_drift_rad * 57.29577951308232:.3f} deg"
            )
        reason = "" if r.reason is None else f" ({r.reason.value})"
        out.append(
            TimelineEvent(
                r.finished_ns,
                kind,
                r.camera,
                f"fiducial check {r.verdict.value}{reason}{drift} [{r.trigger.value}]",
                r.to_json(),
            )
        )
    return out


def timeline(
    registry: Registry,
    *,
    since_ns: int | None = None,
    until_ns: int | None = None,
    camera: str | None = None,
) -> list[TimelineEvent]:
    """Every calibration event, check, alarm and pick in the window, in time order."""
    events = _calibration_events(registry, since_ns, until_ns, camera)
    events += _check_events(registry, since_ns, until_ns, camera)
    for p in list_picks(registry.engine, since_ns=since_ns, until_ns=until_ns, camera=camera):
        inl = "-" if p.inliers is None else str(p.inliers)
        events.append(
            TimelineEvent(
                p.time_ns,
                EventKind.PICK,
                p.camera,
                f"pick {p.pick_id} {p.outcome} (inliers {inl})",
                p.to_dict(),
            )
        )
    events.sort(key=lambda e: (e.time_ns, _ORDER[e.kind], e.camera))
    return events
