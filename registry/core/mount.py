"""Where the camera is mounted: on the robot's hand or fixed in the cell.

One enum for the whole code base (solver, artefacts, virtual cell, pick log); its values are
what files, the database and the command line carry.
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["Setup"]


class Setup(StrEnum):
    """``eye-in-hand``: X is ``T_flange_cam``; ``eye-to-hand``: X is ``T_base_cam``."""

    EYE_IN_HAND = "eye-in-hand"
    EYE_TO_HAND = "eye-to-hand"

    def frames(self, hand: str = "flange") -> tuple[tuple[str, str], tuple[str, str]]:
        """``((X parent, X child), (Y parent, Y child))`` for robot poses ``T_base_<hand>``,
        Y being the fixed target's pose (``T_base_target`` / ``T_<hand>_target``)."""
        if self is Setup.EYE_IN_HAND:
            return (hand, "cam"), ("base", "target")
        return ("base", "cam"), (hand, "target")
