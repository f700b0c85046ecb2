"""What every artefact model shares: the artefact kinds and the pydantic settings and field
types of the frozen models (:mod:`registry.artefacts`, :mod:`registry.residuals`)."""

from __future__ import annotations

from collections.abc import Iterable
from enum import StrEnum
from typing import Annotated, Any

from pydantic import ConfigDict, Field

__all__ = ["FROZEN", "TOKEN", "ArtefactKind", "Count", "GraspSource", "NonNeg", "omit_none"]


class ArtefactKind(StrEnum):
    INTRINSICS = "intrinsics"
    HAND_EYE = "hand-eye"
    GRASP = "grasp"
    FIDUCIAL_REFERENCE = "fiducial-reference"


class GraspSource(StrEnum):
    """Where a grasp residual comes from: measured by picking or touching, or CAD's tolerance."""

    PICK_TEST = "pick-test"
    TOUCH_TEST = "touch-test"
    CAD_TOLERANCE = "cad-tolerance"


# allow_inf_nan=False: no float field of any artefact model takes NaN or infinity, from Python,
# JSON (``Infinity``, ``NaN``) or strings ("inf"); a residual of infinity is not a residual.
FROZEN = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True, allow_inf_nan=False)
TOKEN = r"^[A-Za-z0-9][A-Za-z0-9._:+\-]{0,127}$"
NonNeg = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Count = Annotated[int, Field(ge=0)]
"""``FROZEN``: the config of every artefact model; ``TOKEN``: the pattern of names (camera
serials, lenses, parts, tools); ``NonNeg``/``Count``: finite non-negative floats, counts."""


def omit_none(data: dict[str, Any], names: Iterable[str]) -> dict[str, Any]:
    """``data`` without the fields ``names`` that are None: an optional field added to a model
    after artefacts were registered is left out of their JSON (and so of their content hash)
    when it is absent, so an old artefact read back hashes as it did."""
    return {k: v for k, v in data.items() if not (k in names and v is None)}
