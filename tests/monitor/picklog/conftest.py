"""Fixtures of the pick-log tests: the node reader, and helpers to run it."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from tests.conftest import REPO, require_service
from tests.registry.dbs import db_url, migrated_url  # noqa: F401 (the pick-index tests)

JS = REPO / "tests" / "js"


def node_available() -> bool:
    return shutil.which("node") is not None and (JS / "node_modules" / "@mcap" / "core").is_dir()


@pytest.fixture
def node_reader() -> Any:
    """``read(mode, path) -> dict``: the independent @mcap/core reader's JSON output."""
    require_service(node_available(), "node or tests/js/node_modules missing (npm ci in tests/js)")

    def read(mode: str, path: Path) -> dict[str, Any]:
        out = subprocess.run(
            ["node", str(JS / "read_mcap.js"), mode, str(path)],
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
        result: dict[str, Any] = json.loads(out.stdout)
        result["returncode"] = out.returncode
        return result

    return read
