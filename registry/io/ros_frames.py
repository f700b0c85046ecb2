"""A hand-eye transform as another tool names it: its frames, our frames, and the mapping.

ROS tools name frames after the cell's TF tree (``base_link``, ``tool0``,
``camera_color_optical_frame``); calwatch names them ``base``, ``flange``, ``cam``
(DESIGN §1). :class:`RosHandEye` carries both, so an importer records the mapping and an
exporter writes the cell's names.
"""

from __future__ import annotations

from dataclasses import dataclass

from registry.core.frames import FramedTransform
from registry.core.mount import Setup

__all__ = ["RosHandEye", "TfNames", "parent_frame"]


def parent_frame(setup: Setup) -> str:
    """calwatch's parent frame of X: ``flange`` (eye-in-hand) or ``base`` (eye-to-hand)."""
    return "flange" if setup is Setup.EYE_IN_HAND else "base"


@dataclass(frozen=True)
class TfNames:
    """The cell's TF names for calwatch's frames (``None``: use calwatch's own name);
    ``extra``: ``(calwatch frame, TF name)`` pairs that take precedence (``--parent-frame``)."""

    base: str | None = None
    flange: str | None = None
    cam: str | None = None
    extra: tuple[tuple[str, str], ...] = ()

    def of(self, frame: str) -> str:
        """The TF name of calwatch frame ``frame`` (itself where none is mapped)."""
        for ours, theirs in self.extra:
            if ours == frame:
                return theirs
        mapped = {"base": self.base, "flange": self.flange, "cam": self.cam}.get(frame)
        return mapped or frame

    def robot_frames(self) -> dict[str, str]:
        """The mapped robot frames (``base``, ``flange``), for the pick log's frame ids."""
        return {k: v for k, v in (("base", self.base), ("flange", self.flange)) if v}


@dataclass(frozen=True)
class RosHandEye:
    """``transform`` in calwatch's frames (``T_flange_cam`` / ``T_base_cam``, metres) and the
    file's frame names: ``ros_parent`` (the robot frame) and ``ros_child`` (the camera frame),
    plus any other frame the file names (``extra``: e.g. easy_handeye's marker frame)."""

    setup: Setup
    transform: FramedTransform
    ros_parent: str
    ros_child: str
    extra: tuple[tuple[str, str], ...] = ()

    @property
    def frames(self) -> tuple[tuple[str, str], ...]:
        """``(calwatch frame, file frame)`` pairs for the import record."""
        return (
            (self.transform.parent, self.ros_parent),
            (self.transform.child, self.ros_child),
            *self.extra,
        )
