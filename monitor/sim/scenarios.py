"""Named virtual-cell scenarios for the ``sim:<scenario>[:<seed>]`` frame source.

A scenario is a :func:`~monitor.sim.presets.default_cell` with a fixed camera preset, mount and
seed, so a configured ``sim:demo`` camera renders the same cell in every run. The fiducial drawn
is the camera's configured fiducial spec. :func:`register_truth` stores the cell's true
intrinsics and hand-eye in a registry (what a perfect calibration would have produced) for tests
and for trying the monitor before any calibration exists; the demo calibrates instead.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from monitor.check.sources import Clock
from monitor.sim.cell import VirtualCell
from monitor.sim.presets import default_cell
from registry.artefacts import (
    Artefact,
    ArtefactKind,
    HandEyePayload,
    HandEyeResiduals,
    IntrinsicsPayload,
    IntrinsicsResiduals,
    Lineage,
    StreamKey,
)
from registry.core.mount import Setup
from registry.errors import InvalidInput
from registry.registration import register_solution
from registry.store import Registry

__all__ = ["SCENARIOS", "Scenario", "make_scenario", "parse_sim_uri", "register_truth"]


@dataclass(frozen=True)
class Scenario:
    """A camera preset, a mount and a default seed."""

    preset: str
    setup: Setup
    seed: int
    description: str


SCENARIOS: dict[str, Scenario] = {
    "demo": Scenario(
        "webcam-640", Setup.EYE_TO_HAND, 7, "eye-to-hand 640x480 camera, fiducial at ~0.6 m"
    ),
    "demo-5mp": Scenario(
        "industrial-5mp", Setup.EYE_TO_HAND, 7, "eye-to-hand 5 MP camera, fiducial at ~0.6 m"
    ),
    "demo-1280": Scenario(
        "industrial-1280",
        Setup.EYE_TO_HAND,
        7,
        "eye-to-hand 1280x960 camera, fiducial at ~0.6 m (resolves a 1 % focal change)",
    ),
    "demo-eye-in-hand": Scenario(
        "webcam-640", Setup.EYE_IN_HAND, 7, "eye-in-hand 640x480 camera over a table fiducial"
    ),
}


def parse_sim_uri(rest: str) -> tuple[str, int]:
    """``<scenario>[:<seed>]`` (the part after ``sim:``) -> (name, seed)."""
    name, _, seed_text = rest.partition(":")
    if name not in SCENARIOS:
        raise InvalidInput(f"unknown sim scenario {name!r}: expected one of {', '.join(SCENARIOS)}")
    if not seed_text:
        return name, SCENARIOS[name].seed
    try:
        return name, int(seed_text)
    except ValueError:
        raise InvalidInput(f"sim seed {seed_text!r}: expected an integer") from None


def make_scenario(
    uri_rest: str,
    *,
    serial: str,
    fiducial: str,
    clock: Clock,
    verify_fiducial: str | None = None,
) -> VirtualCell:
    """The virtual cell of ``sim:<uri_rest>`` with camera ``serial`` drawing ``fiducial`` (and
    ``verify_fiducial`` beside it)."""
    name, seed = parse_sim_uri(uri_rest)
    sc = SCENARIOS[name]
    cell = default_cell(
        clock,
        np.random.default_rng(seed),
        setup=sc.setup,
        preset=sc.preset,
        fiducial=fiducial,
        verify_fiducial=verify_fiducial,
    )
    cell.camera = replace(cell.camera, serial=serial)
    return cell


def register_truth(
    registry: Registry, cell: VirtualCell, lens: str, *, author: str = "virtual-cell"
) -> tuple[int, int]:
    """Register the cell's true intrinsics and hand-eye for (serial, ``lens``); returns their
    versions. Residuals are those of a good calibration, stated as the simulation's."""
    serial = cell.camera.serial
    cam = cell.camera.intrinsics
    intr = Artefact(
        key=StreamKey(kind=ArtefactKind.INTRINSICS, camera=serial, lens=lens),
        payload=IntrinsicsPayload(
            K=tuple(tuple(float(x) for x in row) for row in cam.K),
            distortion_model=cam.model,
            distortion=tuple(float(x) for x in cam.dist),
            image_width_px=cam.image_size[0],
            image_height_px=cam.image_size[1],
        ),
        residuals=IntrinsicsResiduals(rms_px=0.1, views_used=20, coverage=0.8),
    )
    v_i = register_solution(
        registry, intr, reason="virtual cell ground truth", author=author
    ).accepted()
    setup = Setup.EYE_IN_HAND if cell.rig.setup is Setup.EYE_IN_HAND else Setup.EYE_TO_HAND
    he = Artefact(
        key=StreamKey(kind=ArtefactKind.HAND_EYE, camera=serial, lens=lens),
        payload=HandEyePayload(setup=setup, transform=cell.rig.X, robot="sim-robot", cell="sim"),
        residuals=HandEyeResiduals(
            consistency_mean_mm=0.2,
            consistency_max_mm=0.5,
            consistency_mean_deg=0.02,
            consistency_max_deg=0.05,
            reprojection_rms_px=0.15,
            method_spread_mm=0.1,
            method_spread_deg=0.01,
            rotation_diversity=0.5,
            poses_used=15,
            method="ground-truth",
            method_reason="virtual cell: the true X",
        ),
        lineage=Lineage(intrinsics_version=v_i.version.version),
    )
    v_h = register_solution(
        registry, he, reason="virtual cell ground truth", author=author
    ).accepted()
    return v_i.version.version, v_h.version.version
