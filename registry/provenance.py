"""Defaults for a version's provenance: the OS user, calwatch's and OpenCV's versions."""

from __future__ import annotations

import getpass
import tomllib
from functools import cache
from importlib import metadata
from pathlib import Path

__all__ = ["default_author", "opencv_version", "software_version"]


def default_author() -> str:
    """The OS user registering (``unknown`` when the platform cannot say)."""
    try:
        return getpass.getuser()
    except (KeyError, OSError):
        return "unknown"


@cache
def software_version() -> str:
    try:
        return f"calwatch {metadata.version('calwatch')}"
    except metadata.PackageNotFoundError:
        # Running from a source tree (tests, a checkout on PYTHONPATH): read its pyproject.
        pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
        try:
            version = tomllib.loads(pyproject.read_text(encoding="utf-8"))["project"]["version"]
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "calwatch (unknown version)"
        return f"calwatch {version} (source)"


@cache
def opencv_version() -> str:
    import cv2  # noqa: PLC0415 -- heavy; only when a version is registered

    return f"opencv {cv2.__version__}"
