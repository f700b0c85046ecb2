"""Frozen frames: a camera that delivers the same frame more than once within one check.

A check estimates its noise from the scatter between its frames, so a source that repeats a
frame (a ``files:<glob>`` with fewer files than frames per check, a driver that hands back its
last buffer, a vendor tool that stopped writing while its last image is re-read) shrinks that
scatter: one image repeated five times read as ``ok`` with a 0.39 mm noise floor where the real
one is about 0.8 mm. The rule: a frame that equals an earlier frame of the same check pixel for
pixel (zero difference everywhere) is a repeat, and any repeat fails the check. A real sensor
never gives that: read and shot noise of even 1 DN make two exposures of a still scene differ in
thousands of pixels (the virtual cell renders fresh noise per frame, ``monitor.sim.render``; a
capture tool that writes a new image per grab writes a new exposure). Near-identical frames that
differ in some pixels are distinct exposures and pass: their scatter is the real noise.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from registry.errors import InvalidInput

__all__ = ["FrozenFrames", "refuse_frozen", "repeated_frames"]


class FrozenFrames(InvalidInput):
    """Frames of one check repeat an earlier frame exactly: the camera is frozen."""

    def __init__(self, repeated: int, frames: int) -> None:
        self.repeated = repeated
        self.frames = frames
        super().__init__(
            f"{repeated} of {frames} frames are exact repeats of an earlier frame of the same "
            "check (zero pixel difference): expected a new exposure per grab, whose sensor noise "
            "makes every frame differ (a frozen driver buffer, or a files: source with fewer "
            "images than frames per check?)"
        )


def repeated_frames(images: Sequence[NDArray[np.uint8]]) -> int:
    """How many of ``images`` equal an earlier one of them exactly (shape and every pixel)."""
    seen: dict[bytes, list[NDArray[np.uint8]]] = {}
    repeats = 0
    for image in images:
        earlier = seen.setdefault(_fingerprint(image), [])
        if any(np.array_equal(image, e) for e in earlier):  # the fingerprint only narrows it down
            repeats += 1
        else:
            earlier.append(image)
    return repeats


FINGERPRINT_STRIDE = 61
"""Every 61st pixel (in memory order) keys a frame: two exposures differ there long before a
full comparison (the full one runs only on a match), at ~1/60 of the cost of hashing it all."""


def _fingerprint(image: NDArray[np.uint8]) -> bytes:
    h = hashlib.blake2b(repr((image.shape, image.dtype.str)).encode(), digest_size=16)
    h.update(np.ascontiguousarray(image).reshape(-1)[::FINGERPRINT_STRIDE].tobytes())
    return h.digest()


def refuse_frozen(images: Sequence[NDArray[np.uint8]]) -> None:
    """Raise :class:`FrozenFrames` if any of ``images`` repeats an earlier one exactly."""
    repeats = repeated_frames(images)
    if repeats:
        raise FrozenFrames(repeats, len(images))
