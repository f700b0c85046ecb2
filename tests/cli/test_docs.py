"""docs/cli.md documents every command and docs/configuration.md every setting (docs cannot
drift)."""

from __future__ import annotations

import re
from pathlib import Path

import click
from pydantic import BaseModel

from cli.main import cli
from monitor.config import (
    CameraConfig,
    DaemonSettings,
    MonitorSettings,
    PickLogSettings,
    ShiftConfig,
)
from registry.settings import RegistrySettings

DOCS = Path(__file__).resolve().parents[2] / "docs"
CLI_DOC = (DOCS / "cli.md").read_text(encoding="utf-8")
CONFIG_DOC = (DOCS / "configuration.md").read_text(encoding="utf-8")
REGISTRY_COMMANDS = ["db", "register", "list", "show", "history", "activate", "rollback", "diff",
                     "export", "active", "status"]  # fmt: skip


def test_every_registry_command_is_in_the_cli_reference() -> None:
    for name in REGISTRY_COMMANDS:
        command = cli.commands[name]
        if isinstance(command, click.Group):
            for sub in command.commands:
                assert f"`calwatch {name} {sub}" in CLI_DOC, f"{name} {sub}"
        else:
            assert f"`calwatch {name}" in CLI_DOC, name


def test_every_registry_setting_is_in_the_configuration_reference() -> None:
    for key in RegistrySettings.model_fields:
        assert f"| `{key}` |" in CONFIG_DOC, key


SECTIONS: dict[str, type[BaseModel]] = {
    "[monitor]": MonitorSettings,
    "[[monitor.cameras]]": CameraConfig,
    "[[monitor.shifts]]": ShiftConfig,
    "[daemon]": DaemonSettings,
    "[picklog]": PickLogSettings,
}


def test_every_setting_of_every_section_is_in_the_configuration_reference() -> None:
    rows = dict(re.findall(r"^\| `(\[[^`]+\])` \| (.*) \|$", CONFIG_DOC, flags=re.M))
    assert set(SECTIONS) <= set(rows), set(SECTIONS) - set(rows)
    for section, model in SECTIONS.items():
        for key in model.model_fields:
            assert f"`{key}`" in rows[section] or f"`[[monitor.{key}]]`" in rows[section], (
                f"docs/configuration.md: {section} lacks `{key}`"
            )


def test_every_residual_option_is_in_the_cli_reference() -> None:
    register = cli.commands["register"]
    for param in register.params:
        for opt in getattr(param, "opts", []):
            if opt.startswith("--") and param.name and param.name in _residual_names():
                assert opt in CLI_DOC, opt


def _residual_names() -> set[str]:
    from registry.artefacts import ArtefactKind
    from registry.io.importer import residual_fields

    return {n for k in ArtefactKind for n in residual_fields(k)}


def _paths(group: click.Group, prefix: str = "calwatch") -> list[str]:
    out = []
    for name, cmd in group.commands.items():
        path = f"{prefix} {name}"
        out += _paths(cmd, path) if isinstance(cmd, click.Group) else [path]
    return out


def test_every_command_of_the_cli_is_in_the_cli_reference() -> None:
    missing = [p for p in _paths(cli) if p not in CLI_DOC]
    assert not missing, f"docs/cli.md lacks: {missing}"
