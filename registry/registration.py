"""The registration policy: the one way a solved, imported or measured calibration enters the
registry.

Every command and service that registers goes through :func:`register_solution` (``calibrate
intrinsics|hand-eye``, ``register``, ``import``, commissioning, the demo, the virtual cell), so
the rules hold the same everywhere:

- A solve with **error diagnostics** is not registered (:class:`~registry.errors.
  CalibrationRefused`, nothing stored) unless forced.
- **Force** needs a non-empty reason (:class:`~registry.errors.ForceWithoutReason`, nothing
  stored); that reason is recorded verbatim. A default reason is written only when not forced.
- A version that fails an **acceptance gate** is stored as rejected and not activated
  (:class:`~registry.errors.AcceptanceGateFailed`) unless forced, or asked not to activate.
- **Lineage** defaults (:func:`default_lineage`): a hand-eye descends from the intrinsics active
  now for its camera + lens; a fiducial reference from the active intrinsics and hand-eye.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from registry.artefacts import Artefact, ArtefactKind, Lineage, StreamKey
from registry.errors import (
    AcceptanceGateFailed,
    CalibrationRefused,
    ForceWithoutReason,
    InvalidInput,
    NoActiveParent,
)
from registry.history import RegisterResult
from registry.store import Registry

__all__ = [
    "Registration",
    "check_force_reason",
    "default_lineage",
    "error_codes",
    "register_solution",
    "screen_solution",
]

Diagnostic = Mapping[str, str]
"""A solve's finding as its ``--json`` form: ``code``, ``severity`` (info/warning/error) and
``message``."""

_REJECTED_HINT = "stored as rejected, not activated (activate --force --reason TEXT to use it)"


@dataclass(frozen=True)
class Registration:
    """What :func:`register_solution` did: the stored version (``None`` when error diagnostics
    refused it) and the refusal to report after the output (``None`` when accepted)."""

    stored: RegisterResult | None
    refusal: CalibrationRefused | AcceptanceGateFailed | None

    def stored_or_raise(self) -> RegisterResult:
        """The stored version, even one stored as rejected by a gate (its refusal is for the
        caller to raise after showing it); raises the refusal when nothing was stored."""
        if self.stored is None:
            assert self.refusal is not None
            raise self.refusal
        return self.stored

    def accepted(self) -> RegisterResult:
        """The stored version, registered as asked; raises the refusal otherwise (for callers
        with no output to show first: services, the demo)."""
        if self.refusal is not None:
            raise self.refusal
        assert self.stored is not None
        return self.stored


def error_codes(diagnostics: Sequence[Diagnostic]) -> list[str]:
    """The codes of the ``error`` diagnostics, in order."""
    return [d["code"] for d in diagnostics if d["severity"] == "error"]


def check_force_reason(force: bool, reason: str | None) -> None:
    """Refuse ``force`` without a non-empty ``reason`` (:class:`ForceWithoutReason`). Commands
    call it before solving, so that a solve of minutes is not wasted on a refusal."""
    if force and not (reason and reason.strip()):
        raise ForceWithoutReason


def screen_solution(
    diagnostics: Sequence[Diagnostic], *, force: bool, reason: str | None
) -> CalibrationRefused | None:
    """The refusal of a solution before anything is stored: :class:`ForceWithoutReason` is
    raised; error diagnostics without ``force`` are returned (``None``: it may be stored).
    :func:`register_solution` applies it; a command may call it first so that a refused
    solution does not even open (or create) the registry."""
    check_force_reason(force, reason)
    codes = error_codes(diagnostics)
    if codes and not force:
        return CalibrationRefused(codes, "nothing registered")
    return None


def register_solution(
    registry: Registry,
    artefact: Artefact,
    diagnostics: Sequence[Diagnostic] = (),
    *,
    reason: str | None = None,
    force: bool = False,
    default_reason: str = "registered",
    activate: bool = True,
    author: str | None = None,
    dataset_hash: str | None = None,
    software: str | None = None,
    opencv: str | None = None,
) -> Registration:
    """Register ``artefact`` under the policy (module docstring).

    ``diagnostics`` are the solve's findings (none for a file); ``force`` registers despite
    error diagnostics and activates despite failed gates, and needs ``reason``, recorded as
    given; otherwise ``reason`` or ``default_reason`` is recorded. Raises
    :class:`ForceWithoutReason` (nothing stored); returns a refused :class:`Registration` for
    error diagnostics (nothing stored) or a failed gate (stored as rejected, not activated).
    """
    if (refused := screen_solution(diagnostics, force=force, reason=reason)) is not None:
        return Registration(stored=None, refusal=refused)
    stored = registry.register(
        artefact,
        reason=reason if force else (reason or default_reason),
        author=author,
        activate=activate,
        force=force,
        dataset_hash=dataset_hash,
        software=software,
        opencv=opencv,
    )
    refusal = None
    if activate and not stored.activated:
        refusal = AcceptanceGateFailed(
            str(artefact.key),
            stored.version.version,
            list(stored.report.failures),
            _REJECTED_HINT,
        )
    return Registration(stored=stored, refusal=refusal)


def default_lineage(
    registry: Registry,
    key: StreamKey,
    *,
    intrinsics_version: int | None = None,
    hand_eye_version: int | None = None,
) -> Lineage:
    """The lineage of a new version of ``key``: the versions given, else those active now for
    the same camera + lens (a hand-eye: intrinsics; a fiducial reference: intrinsics and
    hand-eye). Other kinds have no lineage; giving one is refused."""
    if key.kind not in (ArtefactKind.HAND_EYE, ArtefactKind.FIDUCIAL_REFERENCE):
        if intrinsics_version or hand_eye_version:
            raise InvalidInput(f"{key.kind} artefacts have no lineage options")
        return Lineage()
    needed = [("intrinsics", ArtefactKind.INTRINSICS, intrinsics_version)]
    if key.kind is ArtefactKind.FIDUCIAL_REFERENCE:
        needed.append(("hand-eye", ArtefactKind.HAND_EYE, hand_eye_version))
    elif hand_eye_version:
        raise InvalidInput("a hand-eye's lineage is its intrinsics version only")
    found: dict[str, int] = {}
    for label, kind, given in needed:
        if given is not None:
            found[label] = given
            continue
        other = StreamKey(kind=kind, camera=key.camera, lens=key.lens)
        active = registry.active(other, missing_ok=True)
        if active is None:
            raise NoActiveParent(label, key.camera, key.lens)
        found[label] = active.version
    return Lineage(intrinsics_version=found["intrinsics"], hand_eye_version=found.get("hand-eye"))
