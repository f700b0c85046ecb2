"""Which picks keep their frame, and how a kept success is stored.

A pick's metadata (record, poses, annotations) is always written; the frame — 5 MP of it is
megabytes — is kept by a rule chosen by the pick's application kind first, then by its outcome:

- ``keep``: every frame;
- ``every-n``: the first frame and then every ``every_n``-th (counted per camera and rule);
- ``skip``: none (the record says ``frame.skipped``).

A preset fills the outcome rules (:class:`FramePreset`); per-outcome and per-kind entries
override it. The fiducial checks' frames (kind :data:`CHECK_KIND`) are the monitor's evidence and
are always kept: a policy that says otherwise is refused. Outcome ``unknown`` (the app logged the
pick before it knew) counts as not succeeded: it keeps its frame like a failure unless said
otherwise.

Kept successes may be stored smaller (``success_scale``, area-averaged) and/or in another format
(``success_format``, e.g. JPEG); failures and check frames are stored at full size in the log's
format, never degraded.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum

from monitor.picklog.encoder import FrameFormat
from monitor.picklog.record import JsonValue, PickOutcome
from registry.errors import InvalidInput

__all__ = [
    "CHECK_KIND",
    "FrameChoice",
    "FramePolicy",
    "FramePreset",
    "FrameRule",
    "FrameSampler",
]

CHECK_KIND = "fiducial-check"
"""``application["kind"]`` of the picks that carry a fiducial check's frames."""


class FrameRule(StrEnum):
    KEEP = "keep"
    EVERY_N = "every-n"
    SKIP = "skip"


class FramePreset(StrEnum):
    """Outcome rules in one word: every frame, failed picks' only, failed plus every N-th
    success, or none."""

    ALL = "all"
    FAILED = "failed"
    FAILED_EVERY_N = "failed+every-n"
    NONE = "none"


def _preset_rules(preset: FramePreset) -> dict[PickOutcome, FrameRule]:
    success = {
        FramePreset.ALL: FrameRule.KEEP,
        FramePreset.FAILED: FrameRule.SKIP,
        FramePreset.FAILED_EVERY_N: FrameRule.EVERY_N,
        FramePreset.NONE: FrameRule.SKIP,
    }[preset]
    failed = FrameRule.SKIP if preset is FramePreset.NONE else FrameRule.KEEP
    return {o: (success if o is PickOutcome.SUCCESS else failed) for o in PickOutcome}


@dataclass(frozen=True)
class FrameChoice:
    """What to do with one pick's frame: keep it (in ``fmt``, scaled by ``scale``) or not."""

    keep: bool
    fmt: FrameFormat | None = None  # None: the log's frame format
    scale: float = 1.0


_SKIP = FrameChoice(False)
_KEEP = FrameChoice(True)


@dataclass(frozen=True)
class FramePolicy:
    """The frame rules of a pick log (module docstring). ``outcomes`` / ``kinds`` override the
    ``preset``'s rules; ``every_n`` >= 1; ``success_scale`` in (0, 1]."""

    preset: FramePreset = FramePreset.ALL
    every_n: int = 100
    outcomes: Mapping[PickOutcome, FrameRule] = field(default_factory=dict)
    kinds: Mapping[str, FrameRule] = field(default_factory=dict)
    success_format: FrameFormat | None = None
    success_scale: float = 1.0
    _rules: dict[PickOutcome, FrameRule] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.every_n, bool) or not isinstance(self.every_n, int) or self.every_n < 1:
            raise InvalidInput(
                f"frame every_n must be an int >= 1 (keep every N-th frame), got {self.every_n!r}"
            )
        if not 0 < self.success_scale <= 1:
            raise InvalidInput(
                f"success frame scale must be in (0, 1] (1: full size), got {self.success_scale!r}"
            )
        kept = self.kinds.get(CHECK_KIND, FrameRule.KEEP)
        if kept is not FrameRule.KEEP:
            raise InvalidInput(
                f"frame rule {kept.value!r} for kind {CHECK_KIND!r}: the fiducial checks' frames "
                "are the monitor's evidence and are always kept (remove that entry)"
            )
        rules = _preset_rules(self.preset) | dict(self.outcomes)
        object.__setattr__(self, "outcomes", dict(self.outcomes))
        object.__setattr__(self, "kinds", dict(self.kinds))
        object.__setattr__(self, "_rules", rules)

    def rule(self, outcome: PickOutcome, kind: str | None) -> FrameRule:
        """The rule of a pick of ``outcome`` and application ``kind``."""
        if kind == CHECK_KIND:
            return FrameRule.KEEP
        if kind is not None and kind in self.kinds:
            return self.kinds[kind]
        return self._rules[outcome]

    def success_choice(self) -> FrameChoice:
        """How a kept success is stored."""
        return FrameChoice(True, self.success_format, self.success_scale)


def application_kind(application: Mapping[str, JsonValue]) -> str | None:
    """The pick's ``application["kind"]`` when it is a string."""
    kind = application.get("kind")
    return kind if isinstance(kind, str) else None


class FrameSampler:
    """Applies a :class:`FramePolicy` pick by pick; counts ``every-n`` per (camera, rule key).
    Thread-safe."""

    def __init__(self, policy: FramePolicy) -> None:
        self.policy = policy
        self._seen: dict[tuple[str, str], int] = {}
        self._lock = threading.Lock()

    def choose(
        self, camera: str, outcome: PickOutcome, application: Mapping[str, JsonValue]
    ) -> FrameChoice:
        """Keep this pick's frame or not, and how (a kept success may be degraded)."""
        kind = application_kind(application)
        p = self.policy
        rule = p.rule(outcome, kind)
        if rule is FrameRule.SKIP:
            return _SKIP
        if rule is FrameRule.EVERY_N:
            key = (camera, f"kind:{kind}" if kind in p.kinds else f"outcome:{outcome.value}")
            with self._lock:
                n = self._seen.get(key, 0)
                self._seen[key] = n + 1
            if n % p.every_n:
                return _SKIP
        if outcome is PickOutcome.SUCCESS and kind != CHECK_KIND:
            return p.success_choice()
        return _KEEP
