"""What the daemon survives of its own service hardening (deploy/systemd/calwatch.service).

Each test runs the real daemon (virtual cell, loopback) the way systemd would: under a seccomp
filter built from the unit's own ``SystemCallFilter=`` lines and action, and as an unprivileged
uid reading a config installed the way docs/deployment.md says. See tests/faults/unitkit.py.
"""

from __future__ import annotations

import grp
import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import httpx
import pytest

from monitor.capture import open_camera
from monitor.picklog.reader import read_picks
from tests.conftest import REPO
from tests.docs.markdown import section
from tests.faults.unitkit import (
    CALWATCH,
    UNIT,
    in_namespace,
    require_seccomp,
    seccomp_argv,
    syscall_filter,
    unit_lines,
    unprivileged_argv,
)
from tests.monitor.cellkit import FIDUCIAL
from tests.monitor.daemonkit import CONFIG, TOKEN, Daemon, commissioned_db, free_port

pytestmark = pytest.mark.slow

DEPLOYMENT = REPO / "docs" / "deployment.md"
UID = 61999  # in systemd's DynamicUser range (61184-65519), not in /etc/passwd here
CALWATCH_GID = 61998  # stands in for the `calwatch` group the install steps create


def _size(value: str) -> int:
    units = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}
    return int(value[:-1]) * units[value[-1]] if value[-1] in units else int(value)


@dataclass
class Cell:
    """A commissioned registry, the daemon's config and state, in a directory others can enter."""

    root: Path
    state: Path  # StateDirectory=calwatch (/var/lib/calwatch)
    cache: Path  # CacheDirectory=calwatch (/var/cache/calwatch)
    config_text: str
    port: int


@pytest.fixture
def cell() -> Iterator[Cell]:
    root = Path(tempfile.mkdtemp(prefix="calwatch-unit-", dir="/tmp"))
    root.chmod(0o755)  # pytest's tmp_path is 0700: an unprivileged uid could not enter it
    state = root / "var" / "lib" / "calwatch"
    state.mkdir(parents=True)
    url, cfg = commissioned_db(state)
    port = free_port()
    text = CONFIG.format(
        url=url,
        serial=cfg.serial,
        lens=cfg.lens,
        fiducial=cfg.fiducial,
        port=port,
        token=TOKEN,
        picks=state / "picks",
    )
    text = text.replace("max_request_bytes = 65536", "max_request_bytes = 4194304")  # a frame
    cache = root / "var" / "cache" / "calwatch"
    cache.mkdir(parents=True)
    yield Cell(root, state, cache, text, port)
    shutil.rmtree(root, ignore_errors=True)


def start(argv: list[str], cell: Cell, env_extra: dict[str, str]) -> Daemon:
    log = cell.root / "daemon.log"
    env = {"PATH": "/usr/sbin:/usr/bin:/sbin:/bin", "HOME": "/"}  # DynamicUser: no home
    for assignment in unit_lines(UNIT.read_text(encoding="utf-8"), "Environment"):
        key, _, value = assignment.partition("=")
        env[key] = value.replace("/var/lib/calwatch", str(cell.state)).replace(
            "/var/cache/calwatch", str(cell.cache)
        )
    env.update(env_extra)
    with log.open("wb") as out:
        proc = subprocess.Popen(argv, cwd="/", env=env, stdout=out, stderr=subprocess.STDOUT)
    return Daemon(proc, f"http://127.0.0.1:{cell.port}", log, port=cell.port)


def wait_serving(d: Daemon, token: str = TOKEN, wait_s: float = 90.0) -> None:
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        if d.proc.poll() is not None:
            raise AssertionError(f"daemon exited {d.proc.returncode}:\n{d.output()}")
        try:
            with d.client(token) as c:
                if c.get("/healthz").status_code in (200, 503):
                    return
        except httpx.TransportError:
            time.sleep(0.2)
    d.stop()
    raise AssertionError(f"daemon not serving after {wait_s} s:\n{d.output()}")


def daemon_pid(d: Daemon) -> int:
    """The daemon's pid: the launcher exec's it in place, setpriv too; unshare forks once."""
    pid = d.proc.pid
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return int(children[0]) if children else pid


def check_and_pick(d: Daemon, token: str = TOKEN) -> None:
    """A fiducial check and one pick with its frame, both answered; the pick ends up on disk."""
    with d.client(token) as c:
        r = c.post("/v1/checks", json={"camera": "SIM-DEMO", "frames": 3})
        assert r.status_code == 200, r.text + d.output()
        assert r.json()["verdict"] == "ok", r.json()
        cam = open_camera("sim:demo", time.time_ns, serial="SIM-DEMO", fiducial=FIDUCIAL)
        assert cam.cell is not None
        ok, png = cv2.imencode(".png", cam.cell.render(time.time_ns()))
        assert ok
        rec = {
            "pick_id": "hardened-1",
            "time_ns": time.time_ns(),
            "camera": "SIM-DEMO",
            "T_cam_obj": [1.0, 0, 0, 0.01, 0, 1.0, 0, 0.02, 0, 0, 1.0, 0.5, 0, 0, 0, 1.0],
            "uv_px": [[100.0, 200.0]],
            "P_obj": [[0.0, 0.0, 0.0]],
            "inliers": 1,
            "reprojection_rms_px": 0.3,
            "outcome": "success",
        }
        files = {
            "record": (None, json.dumps(rec), "application/json"),
            "frame": ("f.png", png.tobytes(), "image/png"),
        }
        r = c.post("/v1/picks", files=files)
        assert r.status_code == 202, r.text


def stop_cleanly(d: Daemon, picks: Path) -> None:
    code = d.stop(60)
    log = d.output()
    assert code == 0, log
    assert "Traceback" not in log and "not a writable directory" not in log, log
    ids = [p.record.pick_id for f in sorted(picks.glob("*.mcap")) for p in read_picks(f)]
    assert "hardened-1" in ids and not list(picks.glob("*.active")), ids


def filter_spec(tmp: Path, *, kill: bool = False) -> Path:
    require_seccomp()
    flt = syscall_filter(UNIT.read_text(encoding="utf-8"))
    if kill:
        flt = type(flt)(flt.allow, None)
    return flt.write(tmp / "filter.json")


def test_the_units_call_list_under_the_kill_action_kills_numpy(tmp_path: Path) -> None:
    """Fault: the unit denies @resources, whose mbind OpenBLAS calls when numpy is imported.

    Must hold: the harness sees it (systemd's default kill action: SIGSYS, what the daemon died
    of at start-up, exit 159), and the unit does not leave the kill action in force (it sets
    SystemCallErrorNumber=, so the denied call fails instead of killing the process)."""
    spec = filter_spec(tmp_path, kill=True)
    argv = seccomp_argv(spec, [sys.executable, "-c", "import numpy"])
    r = subprocess.run(argv, capture_output=True, timeout=60, check=False)
    assert r.returncode == -signal.SIGSYS, r
    assert "mbind" not in syscall_filter(UNIT.read_text(encoding="utf-8")).allow
    assert unit_lines(UNIT.read_text(encoding="utf-8"), "SystemCallErrorNumber") == ["EPERM"]


def test_the_daemon_runs_under_the_units_syscall_filter(cell: Cell, tmp_path: Path) -> None:
    """Fault: seccomp filter of the unit (SystemCallFilter= lines, the unit's action, its
    RestrictAddressFamilies= on socket()).

    Must hold: the daemon starts, serves, runs a fiducial check (ok) and logs a pick, stays
    within the unit's MemoryMax= (half of it) and LimitNOFILE= (a quarter), and on SIGTERM
    exits 0 with the pick in a finished MCAP file."""
    config = cell.root / "calwatch.toml"
    config.write_text(cell.config_text, encoding="utf-8")
    spec = filter_spec(tmp_path)
    argv = seccomp_argv(spec, [str(CALWATCH), "--config", str(config), "daemon"])
    d = start(argv, cell, {})
    try:
        wait_serving(d)
        check_and_pick(d)
        pid = daemon_pid(d)
        status = Path(f"/proc/{pid}/status").read_text()
        hwm_kb = int(re.search(r"VmHWM:\s+(\d+) kB", status).group(1))  # type: ignore[union-attr]
        fds = len(os.listdir(f"/proc/{pid}/fd"))
    finally:
        d.stop(60)
    unit = UNIT.read_text(encoding="utf-8")
    assert hwm_kb * 1024 < _size(unit_lines(unit, "MemoryMax")[0]) / 2, hwm_kb
    assert fds < int(unit_lines(unit, "LimitNOFILE")[0]) / 4, fds
    stop_cleanly(d, cell.state / "picks")


def documented_install(config_src: Path, etc: Path, gid: int) -> list[str]:
    """The install steps' commands that write /etc/calwatch (config, token), on this test's
    paths."""
    block = re.findall(r"```sh\n(.*?)```", section(DEPLOYMENT, "Install"), flags=re.S)
    assert block, "docs/deployment.md: Install has no ```sh block of install steps"
    commands = []
    for line in block[0].splitlines():
        if "/etc/calwatch/" not in line or line.startswith(("CALWATCH_", "/opt/")):
            continue
        cmd = line.replace("deploy/calwatch.example.toml", shlex.quote(str(config_src)))
        cmd = cmd.replace("/etc/calwatch/", f"{etc}/").replace("-g calwatch", f"-g {gid}")
        commands.append(cmd)
    assert any("calwatch.toml" in c for c in commands), block[0]
    assert any(c.rstrip().endswith("/token") for c in commands), block[0]
    return commands


def run_as_service_user(cell: Cell, etc: Path, groups: list[int]) -> Daemon:
    """The daemon as the unit runs it: its dynamic uid and groups, its state directory (owned
    by that uid, as StateDirectory= makes it), its credential, its syscall filter."""
    for d in (cell.state, cell.cache):
        for p in [d, *d.rglob("*")]:
            os.chown(p, UID, UID)
    creds = cell.root / "credentials"
    creds.mkdir(mode=0o500)
    shutil.copyfile(etc / "token", creds / "token")
    (creds / "token").chmod(0o400)
    os.chown(creds, UID, UID)
    os.chown(creds / "token", UID, UID)
    spec = filter_spec(cell.root)  # in the cell's directory: pytest's tmp_path is 0700
    spec.chmod(0o644)
    (cell.root / "stage").mkdir()
    argv = seccomp_argv(spec, [str(CALWATCH), "--config", str(etc / "calwatch.toml"), "daemon"])
    script = unprivileged_argv(UID, UID, groups, argv, cell.root / "stage")
    return start(in_namespace(script), cell, {"CREDENTIALS_DIRECTORY": str(creds)})


def install_config(cell: Cell, tmp_path: Path) -> tuple[Path, Path]:
    etc = cell.root / "etc" / "calwatch"
    src = tmp_path / "calwatch.example.toml"
    src.write_text(
        cell.config_text.replace(f'token = "{TOKEN}"', 'token_credential = "token"'),
        encoding="utf-8",
    )
    for line in documented_install(src, etc, CALWATCH_GID):
        subprocess.run(["/bin/sh", "-ec", line], check=True, capture_output=True)
    return etc, src


def unit_groups() -> list[int]:
    """The unit's SupplementaryGroups= as gids here (calwatch: this test's stand-in group)."""
    gids = []
    for value in unit_lines(UNIT.read_text(encoding="utf-8"), "SupplementaryGroups"):
        for name in value.split():
            if name == "calwatch":
                gids.append(CALWATCH_GID)
            else:
                try:
                    gids.append(grp.getgrnam(name).gr_gid)
                except KeyError:
                    continue  # e.g. no video group on this machine
    return gids


def require_root() -> None:
    if os.geteuid() != 0:
        pytest.skip("switching to an unprivileged uid needs root")


def test_the_daemon_runs_as_its_dynamic_user_with_the_documented_install(
    cell: Cell, tmp_path: Path
) -> None:
    """Fault: DynamicUser= (a fresh uid, not root) reading a config installed the documented way.

    Must hold: with the install commands of docs/deployment.md (config root:calwatch 0640, token
    root-only) and the unit's SupplementaryGroups= (calwatch), the daemon as that uid, under the
    unit's filter, reads its config and its token credential (the API refuses no token, accepts the
    credential's), checks, logs a pick, and exits 0 on SIGTERM."""
    require_root()
    etc, _ = install_config(cell, tmp_path)
    mode = (etc / "calwatch.toml").stat()
    assert (mode.st_uid, mode.st_gid, mode.st_mode & 0o777) == (0, CALWATCH_GID, 0o640)
    token = etc / "token"
    assert token.stat().st_mode & 0o077 == 0, "the token file is readable beyond root"
    secret = token.read_text(encoding="utf-8").strip()
    d = run_as_service_user(cell, etc, unit_groups())
    try:
        wait_serving(d, secret)
        assert os.stat(f"/proc/{daemon_pid(d)}").st_uid == UID
        with d.client(token=None) as c:
            assert c.get("/healthz").status_code == 401
        check_and_pick(d, secret)
    finally:
        d.stop(60)
    stop_cleanly(d, cell.state / "picks")


def test_a_config_the_service_user_cannot_read_is_a_one_line_error(
    cell: Cell, tmp_path: Path
) -> None:
    """Fault: the config root:root 0640 (the old install step), the service user not in its group.

    Must hold: a non-zero exit (2: click's usage error) with a message naming the file and
    that it is not readable, no traceback, nothing served."""
    require_root()
    etc, _ = install_config(cell, tmp_path)
    os.chown(etc / "calwatch.toml", 0, 0)
    d = run_as_service_user(cell, etc, [])
    code = d.proc.wait(90)
    out = d.output()
    assert code == 2, out
    assert f"File '{etc / 'calwatch.toml'}' is not readable" in out, out
    assert "Traceback" not in out, out
