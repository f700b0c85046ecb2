"""The README is the front door: its two commands run what it says, and its Layout lists every
folder of the tree."""

from __future__ import annotations

import re
from pathlib import Path

from tests.conftest import REPO
from tests.docs.markdown import README, section

SKIPPED = {"__pycache__", "node_modules"}


def _commands() -> dict[str, str]:
    text = section(README, "Two commands on a fresh machine")
    return dict(re.findall(r"^\| (the main job|the tests)\b.*\| `([^`]+)` \|$", text, flags=re.M))


def test_the_two_commands_are_make_targets_and_ci_runs_the_test_one() -> None:
    commands = _commands()
    assert commands == {"the main job": "make demo", "the tests": "make test"}, commands
    makefile = (REPO / "Makefile").read_text(encoding="utf-8")
    for command in commands.values():
        target = command.removeprefix("make ")
        assert re.search(rf"^{target}:", makefile, flags=re.M), f"Makefile has no {target}:"
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    last = next(line for line in reversed(ci) if line.strip() and not line.startswith("#"))
    assert last.strip() == commands["the tests"], f".ci/run ends with {last!r}"
    assert "`make test`" in section(README, "Two commands on a fresh machine")


def _folders() -> list[str]:
    """Every folder of the tree that holds a file, except caches, hidden and tool folders and
    test folders that mirror a package (``tests/registry/io/`` for ``registry/io/``)."""
    out = []
    for path in sorted(REPO.rglob("*")):
        rel = path.relative_to(REPO)
        if not path.is_dir() or any(p.startswith(".") or p in SKIPPED for p in rel.parts):
            continue
        if rel.suffix == ".egg-info" or not any(f.is_file() for f in path.iterdir()):
            continue
        if rel.parts[0] == "tests" and len(rel.parts) > 1:
            mirrored = Path(*rel.parts[1:])
            if (REPO / mirrored).is_dir() or (rel.parts[1] == "js" and len(rel.parts) > 2):
                continue
        out.append(f"{rel.as_posix()}/")
    return out


def test_layout_lists_every_folder() -> None:
    listed = set(re.findall(r"`([\w./-]+/)`", section(README, "Layout")))
    folders = _folders()
    assert "registry/core/" in folders and "tests/faults/" in folders, folders
    missing = [f for f in folders if f not in listed]
    assert not missing, f"README's Layout lacks {missing}"
    gone = sorted(f for f in listed if not (REPO / f).is_dir())
    assert not gone, f"README's Layout lists folders that do not exist: {gone}"
