"""The one error tree of calwatch.

Every error calwatch raises on purpose derives from :class:`CalwatchError`. Leaves also derive
from the builtin that says what kind of mistake it is, so callers that do not know calwatch can
still catch ``ValueError`` or ``LookupError``. Constructors take structured fields and build the
message; the CLI maps the tree to a one-line message and an exit code in one place
(``cli/errors.py``).

::

    CalwatchError
    ├── InvalidInput (ValueError)               bad value at a public entry point
    │   ├── InvalidTransform                     shape, NaN, non-orthonormal, reflection, last row
    │   ├── FrameMismatch                        composing T_a_b @ T_c_d with b != c
    │   ├── InvalidPoseFormat                    unknown or malformed robot pose format/values
    │   ├── InvalidTargetSpec                    target spec string that does not parse
    │   ├── CorruptFrame                         frame not a 2-D uint8 grey image (core.fiducial)
    │   ├── FrameSizeMismatch                    frame size != intrinsics size (core.fiducial)
    │   ├── InvalidArtefact                      payload/residuals/lineage that do not fit the kind
    │   │   ├── MissingResiduals                 an artefact without the residuals of its kind
    │   │   └── HandEyeFrameMismatch             transform frames that do not fit the setup
    │   ├── InvalidArtefactFile                  malformed/truncated YAML/JSON (names file+problem)
    │   ├── ForceWithoutReason                   --force without a non-empty --reason
    │   ├── NoActiveParent                       lineage default with no active parent version
    │   └── OutputRefused                        an output path that cannot be written (why)
    ├── ArtefactNotFound (LookupError)           nothing stored under that name
    │   ├── StreamNotFound                       no stream (kind, camera, lens, part, gripper)
    │   └── VersionNotFound                      no such version in an existing stream
    ├── FiducialNotFound (LookupError)           fiducial id not in the frame (core.fiducial)
    │   └── DuplicateFiducial                    fiducial id seen more than once
    ├── RegistryRefused (RuntimeError)           a registry operation refused by its rules
    │   ├── NothingToRollBack                    rollback with no earlier active version
    │   ├── AlreadyActive                        activating the version that is already active
    │   └── AcceptanceGateFailed                 residuals over a gate; carries the gate(s)
    ├── SchemaMismatch (RuntimeError)            DB unmigrated or newer than the code
    ├── CorruptVersion (RuntimeError)            stored body != its content hash or its stream
    ├── DatabaseNotFound (LookupError)           SQLite registry file (or its folder) missing
    ├── DatabaseUnavailable (ConnectionError)    cannot connect / the database refused (locked)
    ├── CalibrationError (RuntimeError)          a solve that cannot give a trustworthy answer
    │   ├── CalibrationRefused                   error diagnostics: nothing registered w/o --force
    │   ├── PoseNotFound                         PnP gave no usable fiducial pose (core.fiducial)
    │   └── FiducialUnstable                     frames disagree (core.fiducial_measurement)
    ├── CameraUnavailable (ConnectionError)      monitor.sources: a frame source cannot deliver
    ├── DatabaseUnreachable (ConnectionError)    monitor.daemon: registry DB down at start-up
    ├── CannotServe (ConnectionError)            monitor.daemon: HTTP address in use
    ├── (InvalidInput) TornFrames                monitor.checks: most frames of a check torn
    ├── (InvalidInput) InsecureBind              monitor.daemon: non-loopback bind, no token
    ├── (RegistryRefused) NotCalibrated          monitor.commission: no active intrinsics/X
    └── ... (monitor and pick-log errors are added beside these in their modules)
"""

from __future__ import annotations

__all__ = [
    "AcceptanceGateFailed",
    "AlreadyActive",
    "ArtefactNotFound",
    "CalibrationError",
    "CalibrationRefused",
    "CalwatchError",
    "CorruptVersion",
    "DatabaseNotFound",
    "DatabaseUnavailable",
    "ForceWithoutReason",
    "FrameMismatch",
    "HandEyeFrameMismatch",
    "InvalidArtefact",
    "InvalidArtefactFile",
    "InvalidInput",
    "InvalidPoseFormat",
    "InvalidTargetSpec",
    "InvalidTransform",
    "MissingResiduals",
    "NoActiveParent",
    "NothingToRollBack",
    "OutputRefused",
    "RegistryRefused",
    "SchemaMismatch",
    "StreamNotFound",
    "VersionNotFound",
]


class CalwatchError(Exception):
    """Base of every error calwatch raises on purpose."""


class InvalidInput(CalwatchError, ValueError):
    """A value given to a public entry point is not what was expected."""


class InvalidTransform(InvalidInput):
    """A 4x4 homogeneous transform fails validation."""

    def __init__(self, name: str, problem: str) -> None:
        self.name = name
        self.problem = problem
        super().__init__(f"invalid transform {name!r}: {problem}")


class FrameMismatch(InvalidInput):
    """Composition ``T_a_b @ T_c_d`` where the inner frames ``b`` and ``c`` differ."""

    def __init__(self, left: str, right: str, inner_left: str, inner_right: str) -> None:
        self.left = left
        self.right = right
        self.inner_left = inner_left
        self.inner_right = inner_right
        super().__init__(
            f"cannot compose {left} @ {right}: inner frames differ "
            f"({inner_left!r} != {inner_right!r})"
        )


class InvalidPoseFormat(InvalidInput):
    """A robot pose format name or pose record that cannot be read."""


class InvalidTargetSpec(InvalidInput):
    """A calibration target spec string that does not parse."""

    def __init__(self, spec: str, problem: str) -> None:
        self.spec = spec
        self.problem = problem
        super().__init__(f"invalid target spec {spec!r}: {problem}")


class CalibrationError(CalwatchError, RuntimeError):
    """A calibration solve failed or cannot give a trustworthy answer."""


class CalibrationRefused(CalibrationError):
    """A solve finished with error diagnostics; it is shown but not trusted or registered."""

    def __init__(self, codes: list[str], consequence: str) -> None:
        self.codes = codes
        super().__init__(
            f"calibration has error diagnostics ({', '.join(codes)}): {consequence}; "
            "fix the data, or pass --force with --reason to register it anyway"
        )


class InvalidArtefact(InvalidInput):
    """An artefact whose payload, residuals or lineage do not fit its kind."""


class MissingResiduals(InvalidArtefact):
    """An artefact registered without (some of) the residuals of its kind: refused."""

    def __init__(self, kind: str, missing: list[str]) -> None:
        self.kind = kind
        self.missing = list(missing)
        super().__init__(
            f"{kind} artefact has no residuals ({', '.join(self.missing)} missing): residuals "
            "are mandatory; give them in the file or with the --rms-px/... options"
        )


class HandEyeFrameMismatch(InvalidArtefact):
    """A hand-eye transform whose frames do not fit its setup."""

    def __init__(self, setup: str, got: str, expected: str) -> None:
        self.setup = setup
        self.got = got
        self.expected = expected
        super().__init__(f"hand-eye setup {setup} needs {expected}, got {got}")


class InvalidArtefactFile(InvalidInput):
    """A calibration file that cannot be read: malformed, truncated or missing fields."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"cannot read {path}: {problem}")


class OutputRefused(InvalidInput):
    """An output file that cannot be written (empty path, missing folder, a device in the way,
    no permission, disk full); nothing was written."""

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"cannot write {path}: {problem}; nothing was written")


class ForceWithoutReason(InvalidInput):
    """``--force`` asked for without a non-empty ``--reason``: refused before anything is
    stored (a forced registration records why, verbatim, in the audit trail)."""

    def __init__(self) -> None:
        super().__init__(
            "--force needs a --reason saying why the error diagnostics or failed acceptance "
            "gates are overridden (it is recorded in the audit trail): nothing was registered"
        )


class NoActiveParent(InvalidInput):
    """A lineage default asked for where the parent stream (the intrinsics of a hand-eye, ...)
    has no active version."""

    def __init__(self, parent: str, camera: str, lens: str) -> None:
        self.parent = parent
        self.camera = camera
        self.lens = lens
        super().__init__(
            f"no active {parent} for camera {camera} lens {lens}: register it first or pass "
            f"--{parent}-version"
        )


class ArtefactNotFound(CalwatchError, LookupError):
    """Nothing stored under the name asked for."""


class StreamNotFound(ArtefactNotFound):
    """No stream with that kind and key (camera, lens, part, gripper)."""

    def __init__(self, stream: str) -> None:
        self.stream = stream
        super().__init__(f"no {stream} in the registry")


class VersionNotFound(ArtefactNotFound):
    """The stream exists but has no such version."""

    def __init__(self, stream: str, version: int, latest: int) -> None:
        self.stream = stream
        self.version = version
        self.latest = latest
        super().__init__(f"{stream} has no version {version} (versions are 1..{latest})")


class RegistryRefused(CalwatchError, RuntimeError):
    """A registry operation refused by the registry's rules (nothing was written)."""


class NothingToRollBack(RegistryRefused):
    """Rollback asked for, but there is no earlier active version to go back to."""

    def __init__(self, stream: str, active: int | None) -> None:
        self.stream = stream
        self.active = active
        now = "nothing is active" if active is None else f"version {active} is the only one"
        super().__init__(
            f"nothing to roll back in {stream}: {now} ever activated (use --to N to name one)"
        )


class AlreadyActive(RegistryRefused):
    """Activating the version that is already the active one."""

    def __init__(self, stream: str, version: int) -> None:
        self.stream = stream
        self.version = version
        super().__init__(f"{stream} version {version} is already active")


class AcceptanceGateFailed(RegistryRefused):
    """Residuals over an acceptance gate; ``gates`` names each failing gate."""

    def __init__(self, stream: str, version: int | None, gates: list[str], hint: str) -> None:
        self.stream = stream
        self.version = version
        self.gates = list(gates)
        what = stream if version is None else f"{stream} version {version}"
        super().__init__(f"{what} fails acceptance gate(s) {'; '.join(self.gates)}: {hint}")


class SchemaMismatch(CalwatchError, RuntimeError):
    """The database schema is not the one this code expects."""

    def __init__(self, url: str, current: str | None, expected: str, *, known: bool) -> None:
        self.url = url
        self.current = current
        self.expected = expected
        self.known = known
        if current is None:
            state, fix = "is not migrated (no schema revision)", "run `calwatch db upgrade`"
        elif known:
            state = f"is at schema revision {current}, older than this calwatch's {expected}"
            fix = "run `calwatch db upgrade`"
        else:
            state = f"is at schema revision {current}, newer than this calwatch ({expected})"
            fix = "upgrade calwatch; do not run `calwatch db upgrade` with this version"
        super().__init__(f"database {url} {state}: {fix}")


class DatabaseUnavailable(CalwatchError, ConnectionError):
    """The registry database cannot be reached or refused the operation (nothing was written)."""

    def __init__(self, url: str, problem: str) -> None:
        self.url = url
        self.problem = problem
        super().__init__(f"cannot use database {url}: {problem}")


class CorruptVersion(CalwatchError, RuntimeError):
    """A stored version whose body does not match its content hash, or belongs to another
    stream: the row was changed outside calwatch (or damaged). It is never served."""

    def __init__(self, stream: str, version: int, problem: str) -> None:
        self.stream = stream
        self.version = version
        self.problem = problem
        super().__init__(
            f"{stream} version {version} fails its integrity check: {problem}; it is not "
            "served (the registry was changed outside calwatch: restore it from a backup)"
        )


class DatabaseNotFound(CalwatchError, LookupError):
    """A SQLite registry file that does not exist (``folder_missing``: nor its folder)."""

    def __init__(self, url: str, path: str, folder: str, *, folder_missing: bool) -> None:
        self.url = url
        self.path = path
        self.folder = folder
        self.folder_missing = folder_missing
        create = (
            "run `calwatch db upgrade` with the same --db/--config "
            f"(`calwatch --db {url} db upgrade` creates a new registry there)"
        )
        if folder_missing:
            problem = f"the folder {folder} does not exist (nor the file {path})"
            create = f"`mkdir -p {folder}`, then {create}"
        else:
            problem = f"the file {path} does not exist"
        super().__init__(
            f"no registry database at {url}: {problem}; check --db (or [registry] db_url), "
            f"or to start a new registry: {create}"
        )
