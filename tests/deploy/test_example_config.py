"""deploy/calwatch.example.toml parses and documents every settings field of every section;
the systemd unit is hardened and passes systemd-analyze verify."""

from __future__ import annotations

import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import pytest
from pydantic import BaseModel

from monitor.config import (
    CameraConfig,
    DaemonSettings,
    MonitorSettings,
    PickLogSettings,
    ShiftConfig,
    load_section,
)
from registry.errors import InvalidInput
from registry.settings import RegistrySettings, load_registry_settings
from tests.conftest import REPO, require_service

EXAMPLE = REPO / "deploy" / "calwatch.example.toml"
UNIT = REPO / "deploy" / "systemd" / "calwatch.service"

SECTIONS: dict[str, type[BaseModel]] = {
    "registry": RegistrySettings,
    "monitor": MonitorSettings,
    "daemon": DaemonSettings,
    "picklog": PickLogSettings,
}


def test_example_parses_with_every_section() -> None:
    reg = load_registry_settings(EXAMPLE)
    mon = load_section(MonitorSettings, EXAMPLE)
    dae = load_section(DaemonSettings, EXAMPLE)
    assert reg.db_url and mon.cameras[0].T_base_flange() is not None
    assert [s.name for s in mon.shifts] == ["early", "late"]
    assert dae.token is None and dae.token_credential == "token" and dae.port == 9468
    assert "token" in commented_keys("daemon")
    pl = load_section(PickLogSettings, EXAMPLE)
    assert pl.enabled and pl.directory is not None and pl.max_frame_wait_s == 0.4


def commented_keys(section: str) -> set[str]:
    """Keys documented as a commented assignment (``# key = value``) in ``[section]``: the
    alternatives the example cannot set at once (token vs token_credential)."""
    text = EXAMPLE.read_text(encoding="utf-8").split(f"\n[{section}]\n", 1)[1].split("\n[", 1)[0]
    return set(re.findall(r"^# ([a-z_]+) = ", text, flags=re.M))


def test_example_covers_every_setting() -> None:
    data = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    for name, cls in SECTIONS.items():
        missing = set(cls.model_fields) - set(data[name]) - commented_keys(name)
        assert not missing, f"[{name}] keys not in the example: {sorted(missing)}"
    for table, cls2 in (("cameras", CameraConfig), ("shifts", ShiftConfig)):
        keys = set().union(*(set(t) for t in data["monitor"][table]))
        missing = set(cls2.model_fields) - keys
        assert not missing, f"[[monitor.{table}]] keys not in the example: {sorted(missing)}"


def unit_keys() -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for line in UNIT.read_text(encoding="utf-8").splitlines():
        if "=" in line and not line.startswith("#"):
            k, _, v = line.partition("=")
            out.setdefault(k.strip(), []).append(v.strip())
    return out


def test_unit_is_hardened() -> None:
    k = unit_keys()
    for key, value in [
        ("Type", "notify"),
        ("DynamicUser", "yes"),
        ("ProtectSystem", "strict"),
        ("StateDirectory", "calwatch"),
        ("Restart", "on-failure"),
        ("NoNewPrivileges", "yes"),
        ("KillSignal", "SIGTERM"),
    ]:
        assert k.get(key) == [value], key
    assert k["WatchdogSec"] and k["ExecStart"][0].endswith("daemon")


def test_unit_runs_what_it_ships() -> None:
    """The keys the hardening tests (tests/faults/test_hardening.py) rely on, each explained."""
    k = unit_keys()
    assert k["SystemCallFilter"] == ["@system-service", "~@privileged @resources"]
    assert k["SystemCallErrorNumber"] == ["EPERM"]  # kill: numpy's OpenBLAS dies at mbind
    assert "calwatch" in k["SupplementaryGroups"][0].split()  # reads root:calwatch 0640
    assert k["LoadCredential"] == ["token:/etc/calwatch/token"]
    assert not any("TOKEN" in e for e in k.get("Environment", []))
    assert k["MemoryMax"] == ["1G"] and k["LimitNOFILE"] == ["1024"]
    text = UNIT.read_text(encoding="utf-8").splitlines()
    for key in ("SystemCallErrorNumber", "MemoryMax", "LimitNOFILE", "LoadCredential"):
        i = next(n for n, line in enumerate(text) if line.startswith(f"{key}="))
        assert text[i - 1].startswith("#"), f"{key}= has no comment saying why"


def test_unit_verifies(tmp_path: Path) -> None:
    tool = shutil.which("systemd-analyze")
    require_service(tool is not None, "systemd-analyze not installed")
    assert tool is not None
    # ExecStart must exist for verify; point it at a real executable, keep everything else.
    text = UNIT.read_text(encoding="utf-8").replace(
        "/opt/calwatch/venv/bin/calwatch", shutil.which("true") or "/bin/true"
    )
    unit = tmp_path / "calwatch.service"
    unit.write_text(text, encoding="utf-8")
    r = subprocess.run([tool, "verify", str(unit)], capture_output=True, text=True, check=False)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr


@pytest.mark.parametrize("section", sorted(SECTIONS))
def test_sections_refuse_unknown_keys(tmp_path: Path, section: str) -> None:
    path = tmp_path / "c.toml"
    path.write_text(f"[{section}]\nno_such_key = 1\n", encoding="utf-8")
    with pytest.raises(InvalidInput, match="no_such_key"):
        if section == "registry":
            load_registry_settings(path)
        else:
            load_section(SECTIONS[section], path)  # type: ignore[type-var]
