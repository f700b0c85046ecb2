"""``calwatch doctor``: what this machine's calwatch can do, checked rather than assumed.

Versions (calwatch, Python, OpenCV), the OpenCV build's video I/O (what a frame source can be),
the config file and each section of it, every camera's source, the registry database, and
whether the data and pick-log directories are writable. Nothing is created or changed: a
missing SQLite file is reported (``calwatch db upgrade`` creates it), not made.
"""

from __future__ import annotations

import os
import platform
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from sqlalchemy.engine import make_url

from monitor.check_store import DB_ERRORS
from monitor.config import CameraConfig, DaemonSettings, MonitorSettings, PickLogSettings
from monitor.opencv_build import video_support
from monitor.pick_service import pick_directory
from registry.db.engine import redact_url
from registry.errors import CalwatchError
from registry.provenance import software_version
from registry.settings import (
    RegistrySettings,
    load_registry_settings,
    load_section,
    resolve_data_dir,
    resolve_db,
)
from registry.store import Registry

__all__ = ["Finding", "diagnose"]


@dataclass(frozen=True)
class Finding:
    """One line of the diagnosis: what was looked at, whether it is usable, the detail."""

    topic: str
    ok: bool
    detail: str


def _versions() -> list[Finding]:
    v = video_support()
    return [
        Finding("calwatch", True, f"{software_version()}, Python {platform.python_version()}"),
        Finding("opencv", True, v.summary()),
        Finding("opencv build video I/O", True, "; ".join(v.build_lines) or "(no section)"),
    ]


def _camera(cam: CameraConfig) -> Finding:
    kind, _, rest = cam.source.partition(":")
    topic = f"camera {cam.serial}"
    if kind == "files" and rest.endswith("/"):
        ok = Path(rest).is_dir()
        what = "capture-tool directory" + ("" if ok else " does not exist")
        return Finding(topic, ok, f"{cam.source}: {what}")
    if kind == "opencv" and rest.startswith("/dev/"):
        ok = Path(rest).exists()
        what = "V4L2 device" + ("" if ok else " not present")
        return Finding(topic, ok, f"{cam.source}: {what}")
    return Finding(topic, True, f"{cam.source}: opened by the daemon at start-up")


def _config(config_path: str | None) -> tuple[list[Finding], RegistrySettings | None]:
    out = []
    if config_path is None:
        out.append(Finding("config", True, "none given (--config/CALWATCH_CONFIG): defaults"))
    elif not os.access(config_path, os.R_OK):
        why = "does not exist" if not Path(config_path).exists() else "is not readable by this uid"
        return [Finding("config", False, f"{config_path} {why}")], None
    else:
        out.append(Finding("config", True, str(config_path)))
    reg = None
    try:
        reg = load_registry_settings(config_path)
        out.append(Finding("config [registry]", True, "valid"))
    except CalwatchError as exc:
        out.append(Finding("config [registry]", False, str(exc)))
    for name, cls in (("daemon", DaemonSettings), ("picklog", PickLogSettings)):
        try:
            load_section(cls, config_path)
            out.append(Finding(f"config [{name}]", True, "valid"))
        except CalwatchError as exc:
            out.append(Finding(f"config [{name}]", False, str(exc)))
    try:
        mon = load_section(MonitorSettings, config_path)
        out.append(Finding("config [monitor]", True, f"{len(mon.cameras)} camera(s)"))
        out += [_camera(c) for c in mon.cameras]
    except CalwatchError as exc:
        out.append(Finding("config [monitor]", False, str(exc)))
    return out, reg


def _database(db_url: str | None, reg: RegistrySettings, env: Mapping[str, str]) -> Finding:
    try:
        target = resolve_db(db_url, reg, env)
        url = make_url(target.url)
        shown = redact_url(target.url)
        file = url.database if url.get_backend_name() == "sqlite" else None
        if file and file != ":memory:" and not Path(file).is_file():
            return Finding("database", False, f"{shown}: no such file (calwatch db upgrade)")
        with Registry.open(target.url):
            return Finding("database", True, f"{shown}: reachable, schema current")
    except CalwatchError as exc:
        return Finding("database", False, str(exc))
    except DB_ERRORS as exc:
        return Finding("database", False, str(exc).splitlines()[0][:200])


def _writable(topic: str, directory: Path) -> Finding:
    probe = directory
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent  # the daemon creates missing directories below an existing one
    try:
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        return Finding(topic, False, f"{directory}: cannot write in {probe}: {exc.strerror}")
    where = "writable" if probe == directory else f"missing, creatable in {probe}"
    return Finding(topic, True, f"{directory}: {where}")


def diagnose(
    db_url: str | None, config_path: str | None, env: Mapping[str, str] | None = None
) -> list[Finding]:
    """Every finding, in the order ``calwatch doctor`` prints them."""
    env = os.environ if env is None else env
    found = _versions()
    cfg, reg = _config(config_path)
    found += cfg
    if reg is None:
        return found
    found.append(_database(db_url, reg, env))
    found.append(_writable("data directory", resolve_data_dir(reg, env)))
    try:
        picklog = load_section(PickLogSettings, config_path)
    except CalwatchError:
        return found
    if picklog.enabled:
        found.append(_writable("pick log", pick_directory(picklog, reg, env)))
    return found
