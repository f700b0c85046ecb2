"""The README documents every registry command and every [registry] setting (docs cannot drift)."""

from __future__ import annotations

from pathlib import Path

import click

from cli.main import cli
from registry.settings import RegistrySettings

README = (Path(__file__).resolve().parents[2] / "README.md").read_text()
REGISTRY_COMMANDS = ["db", "register", "list", "show", "history", "activate", "rollback", "diff",
                     "export", "active", "status"]  # fmt: skip


def test_every_registry_command_is_in_the_readme() -> None:
    for name in REGISTRY_COMMANDS:
        command = cli.commands[name]
        if isinstance(command, click.Group):
            for sub in command.commands:
                assert f"`calwatch {name} {sub}" in README, f"{name} {sub}"
        else:
            assert f"`calwatch {name}" in README, name


def test_every_registry_setting_is_in_the_readme() -> None:
    for key in RegistrySettings.model_fields:
        assert f"| `{key}` |" in README, key


def test_every_residual_option_is_in_the_readme() -> None:
    register = cli.commands["register"]
    for param in register.params:
        for opt in getattr(param, "opts", []):
            if opt.startswith("--") and param.name and param.name in _residual_names():
                assert opt in README, opt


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


def test_every_command_of_the_cli_is_in_the_readme() -> None:
    missing = [p for p in _paths(cli) if p not in README]
    assert not missing, f"README lacks: {missing}"
