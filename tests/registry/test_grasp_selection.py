"""The grasp rule the pick log and ``review show`` share."""

from __future__ import annotations

from registry.grasp_selection import select_grasp

ROWS = [("bracket", None), ("bracket", "vacuum"), ("plate", "vacuum")]


def _pick(part: str | None, gripper: str | None) -> tuple[str | None, str | None] | None:
    return select_grasp(ROWS, part, gripper, lambda r: r)


def test_the_gripper_s_own_offset_else_the_part_s_plain_one_else_none() -> None:
    assert _pick("bracket", "vacuum") == ("bracket", "vacuum")
    assert _pick("bracket", "fingers") == ("bracket", None)
    assert _pick("bracket", None) == ("bracket", None)
    assert _pick("plate", "fingers") is None  # no gripper-less offset to fall back to
    assert _pick("plate", "vacuum") == ("plate", "vacuum")
    assert _pick(None, "vacuum") is None  # no part named: the set's own T_obj_grasp applies
    assert _pick("bolt", None) is None
