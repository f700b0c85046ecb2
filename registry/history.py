"""Events of the active pointer and the summaries the Registry returns.

The rollback rule lives here as a pure function over a stream's events: the active versions
form a stack (register-with-activation and activate push; rollback pops back to its target, or
pushes a target that was never on the stack), so repeated rollbacks walk back through what was
active (3 → 2 → 1), never ping-pong between the last two.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

from pydantic import BaseModel, ConfigDict

from registry.artefacts import ArtefactVersion, StreamKey
from registry.gates import GateReport

__all__ = ["Action", "Event", "RegisterResult", "StreamStatus", "active_stack", "rollback_target"]


class Action(StrEnum):
    REGISTER = "register"
    ACTIVATE = "activate"
    ROLLBACK = "rollback"
    CONFIRM = "confirm"
    """A provisional version confirmed while active (the active pointer does not move)."""


class Event(BaseModel):
    """One append-only event: who did what to which version, the active version before/after."""

    model_config = ConfigDict(frozen=True)
    key: StreamKey
    action: Action
    version: int
    from_version: int | None
    to_version: int | None
    forced: bool
    author: str
    reason: str
    at_ns: int


class RegisterResult(BaseModel):
    model_config = ConfigDict(frozen=True)
    version: ArtefactVersion
    event: Event
    report: GateReport
    activated: bool


class StreamStatus(BaseModel):
    model_config = ConfigDict(frozen=True)
    key: StreamKey
    versions: int
    latest: int
    active: int | None
    rejected: list[int]
    stale: str | None
    unmeasured: str | None = None
    """Why the active version is flagged unmeasured (imported, nothing measured through it)."""
    provisional: str | None = None
    """Why the active version is provisional (re-anchored from the fiducial, not confirmed)."""


def active_stack(past: Sequence[Event]) -> list[int]:
    """Replay ``past`` (oldest first) into the stack of active versions (top = active)."""
    stack: list[int] = []
    for e in past:
        if e.to_version is None or e.to_version == e.from_version:
            continue
        if e.action is Action.ROLLBACK and e.to_version in stack:
            while stack[-1] != e.to_version:
                stack.pop()
        else:
            stack.append(e.to_version)
    return stack


def rollback_target(past: Sequence[Event]) -> int | None:
    """The version a plain rollback goes to, or ``None`` when there is none."""
    stack = active_stack(past)
    return stack[-2] if len(stack) >= 2 else None
