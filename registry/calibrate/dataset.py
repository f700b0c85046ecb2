"""The dataset hash recorded with every solved artefact: what exactly it was solved from."""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path

__all__ = ["dataset_hash"]


def dataset_hash(files: Iterable[Path], *, settings: str) -> str:
    """``sha256:<hex>`` over each file's name and content (in the given order) and ``settings``
    (the target spec, pose format and units, solver options: anything that changes the result)."""
    h = hashlib.sha256()
    h.update(settings.encode())
    for f in files:
        h.update(b"\0" + f.name.encode() + b"\0")
        with f.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return f"sha256:{h.hexdigest()}"
