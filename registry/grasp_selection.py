"""Which grasp offset applies to a pick: the one rule the pick log and ``review`` share.

A pick of ``part`` with ``gripper`` uses the grasp registered for that part and gripper, else
the one registered for the part with no gripper named; a pick that names no part uses none (the
calibration set's own ``T_obj_grasp`` applies there).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TypeVar

__all__ = ["select_grasp"]

T = TypeVar("T")


def select_grasp(
    candidates: Iterable[T],
    part: str | None,
    gripper: str | None,
    part_gripper: Callable[[T], tuple[str | None, str | None]],
) -> T | None:
    """The candidate that applies to a pick of ``part`` with ``gripper`` (module docstring);
    ``part_gripper`` says which part and gripper a candidate was registered for. Allocates
    nothing (the pick log calls it on every pick)."""
    if part is None:
        return None
    fallback = None
    for c in candidates:
        p, g = part_gripper(c)
        if p == part:
            if g == gripper:
                return c
            if g is None:
                fallback = c
    return fallback
