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
    │   └── FrameSizeMismatch                    frame size != intrinsics size (core.fiducial)
    ├── CalibrationError (RuntimeError)          a solve that cannot give a trustworthy answer
    │   ├── PoseNotFound                         PnP gave no usable fiducial pose (core.fiducial)
    │   └── FiducialUnstable                     frames disagree (core.fiducial_measurement)
    ├── FiducialNotFound (LookupError)           fiducial id not in the frame (core.fiducial)
    │   └── DuplicateFiducial                    fiducial id seen more than once
    └── ... (registry, monitor and pick-log errors are added beside these in their modules)
"""

from __future__ import annotations

__all__ = [
    "CalibrationError",
    "CalwatchError",
    "FrameMismatch",
    "InvalidInput",
    "InvalidPoseFormat",
    "InvalidTargetSpec",
    "InvalidTransform",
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
