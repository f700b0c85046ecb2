"""The virtual cell: geometrically exact rendering, a simulated robot, scheduled faults.

- :mod:`monitor.sim.render` / :mod:`monitor.sim.textures`: planar targets through a distorted
  camera, exact to ~0.015 px;
- :mod:`monitor.sim.robot`: rigs with a known X, pose sampling, noise, stale poses;
- :mod:`monitor.sim.cell`: the cell over time with faults, as frame and robot-pose sources;
- :mod:`monitor.sim.presets`: camera presets and a default cell;
- :mod:`monitor.sim.dataset`: dataset directories with ``ground_truth.json``.
"""

from __future__ import annotations

from monitor.sim.cell import (
    CameraInfo,
    Fault,
    FaultKind,
    ManualClock,
    PickObject,
    VirtualCamera,
    VirtualCell,
    VirtualRobot,
)
from monitor.sim.presets import CAMERA_PRESETS, camera_preset, default_cell
from monitor.sim.render import Placement, RayMap, RenderSettings, make_background, render_scene
from monitor.sim.robot import Degenerate, Rig, RobotSample, make_rig, sample_poses
from monitor.sim.textures import make_plate_texture, make_texture
from registry.core.mount import Setup

__all__ = [
    "CAMERA_PRESETS",
    "CameraInfo",
    "Degenerate",
    "Fault",
    "FaultKind",
    "ManualClock",
    "PickObject",
    "Placement",
    "RayMap",
    "RenderSettings",
    "Rig",
    "RobotSample",
    "Setup",
    "VirtualCamera",
    "VirtualCell",
    "VirtualRobot",
    "camera_preset",
    "default_cell",
    "make_background",
    "make_plate_texture",
    "make_rig",
    "make_texture",
    "render_scene",
    "sample_poses",
]
