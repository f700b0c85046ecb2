"""The pydantic field of a :class:`~registry.core.frames.FramedTransform`: one definition.

In a model it reads ``{"parent", "child", "matrix"}`` (or a ``FramedTransform``), serialises
back to that dict and has a JSON schema (the pick log writes it into every MCAP file).
:data:`Transform` takes any valid rigid transform (the pick log's records: what the vision app
measured, as it measured it); :data:`PlausibleTransform` adds the one difference the registry's
artefacts need, a translation no longer than a cell
(:data:`~registry.core.plausible.MAX_TRANSLATION_M`).
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import AfterValidator, PlainSerializer, PlainValidator, WithJsonSchema

from registry.core.frames import FramedTransform
from registry.core.plausible import translation_problem
from registry.errors import InvalidInput, InvalidTransform

__all__ = ["PlausibleTransform", "Transform"]

TRANSFORM_JSON_SCHEMA: dict[str, Any] = {
    "type": "object",
    "description": "T_parent_child: pose of frame child in frame parent (m)",
    "properties": {
        "parent": {"type": "string"},
        "child": {"type": "string"},
        "matrix": {
            "type": "array",
            "description": "4x4 homogeneous, row-major, metres",
            "items": {"type": "array", "items": {"type": "number"}},
        },
    },
    "required": ["parent", "child", "matrix"],
}


def _from_json(value: Any) -> FramedTransform:
    if isinstance(value, FramedTransform):
        return value
    if isinstance(value, dict):
        return FramedTransform.from_dict(value)
    raise InvalidInput(
        f"expected a framed transform {{parent, child, matrix}}, got {type(value).__name__}"
    )


def _plausible(T: FramedTransform) -> FramedTransform:
    problem = translation_problem(T.t)
    if problem is not None:
        raise InvalidTransform(T.name, problem)
    return T


Transform = Annotated[
    FramedTransform,
    PlainValidator(_from_json),
    PlainSerializer(lambda T: T.to_dict(), return_type=dict),
    WithJsonSchema(TRANSFORM_JSON_SCHEMA),
]
"""A :class:`FramedTransform` field: finite and rigid (checked by the transform), any length."""

PlausibleTransform = Annotated[Transform, AfterValidator(_plausible)]
"""A :data:`Transform` no longer than a cell
(:func:`~registry.core.plausible.translation_problem`)."""
