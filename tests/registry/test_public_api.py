"""Every name in a module's ``__all__`` exists, and the public modules have one."""

from __future__ import annotations

import importlib

import pytest

MODULES = [
    "registry.artefacts", "registry.errors", "registry.gates", "registry.history",
    "registry.settings", "registry.store", "registry.connect", "registry.diff",
    "registry.provenance", "registry.registration", "registry.version_flags",
    "registry.db.tables", "registry.db.engine", "registry.db.migrate", "registry.db.queries",
    "registry.io",
    "registry.io.camera_info", "registry.io.opencv_storage", "registry.io.calwatch_json",
    "registry.io.tf", "registry.io.importer", "registry.io.formats", "cli.render",
    "cli.registry_opts", "cli.db_cmd", "cli.register_cmd", "cli.registry_cmds",
]  # fmt: skip


@pytest.mark.parametrize("name", MODULES)
def test_all_is_honest(name: str) -> None:
    module = importlib.import_module(name)
    assert module.__all__, f"{name} has an empty __all__"
    missing = [n for n in module.__all__ if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names missing attributes {missing}"
