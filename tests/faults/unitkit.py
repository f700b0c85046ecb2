"""Run the daemon the way deploy/systemd/calwatch.service runs it, without systemd.

- :func:`syscall_filter`: the unit's ``SystemCallFilter=`` lines read with systemd's semantics
  (the first line decides allow- or deny-list, ``@default`` is implied in an allow-list, a later
  ``~`` line removes from it, an empty assignment resets), groups expanded by the local
  ``systemd-analyze syscall-filter``, and the action from ``SystemCallErrorNumber=`` (none: kill
  the process, systemd's default); ``RestrictAddressFamilies=`` (an allow-list) as a rule on
  ``socket()``'s family, the other families failing with EAFNOSUPPORT as systemd makes them.
- :func:`seccomp_argv`: the command under that filter, through ``seccomp_launch.py`` run by
  Debian's ``/usr/bin/python3`` (which has ``python3-seccomp``); the filter survives ``execve``.
- :func:`unprivileged_argv`: the command as an unprivileged uid with the unit's supplementary
  groups (``setpriv``), in a private mount namespace that makes the venv's interpreter reachable
  when it lives under a directory only root can enter (``/root/.pyenv`` on these machines); on a
  cell PC ``/opt/calwatch/venv`` is world-readable and nothing else changes.
"""

from __future__ import annotations

import errno
import json
import os
import shlex
import shutil
import socket
import stat
import subprocess
import sys
from dataclasses import dataclass
from functools import cache
from pathlib import Path

from tests.conftest import REPO, require_service

UNIT = REPO / "deploy" / "systemd" / "calwatch.service"
LAUNCHER = Path(__file__).with_name("seccomp_launch.py")
SYSTEM_PYTHON = "/usr/bin/python3"
CALWATCH = Path(sys.executable).parent / "calwatch"


@dataclass(frozen=True)
class SyscallFilter:
    """An allow-list of system call names and the action for every other call."""

    allow: frozenset[str]
    errno: int | None  # None: kill the process (SIGSYS)
    socket_families: frozenset[int] | None = None  # RestrictAddressFamilies=; None: any

    def write(self, path: Path) -> Path:
        families = None if self.socket_families is None else sorted(self.socket_families)
        spec = {"allow": sorted(self.allow), "errno": self.errno, "socket_families": families}
        path.write_text(json.dumps(spec))
        return path


def unit_lines(text: str, key: str) -> list[str]:
    """The values of every ``key=`` line of a unit file, in order."""
    out = []
    for line in text.splitlines():
        s = line.strip()
        if s.startswith(("#", ";")) or "=" not in s:
            continue
        k, _, v = s.partition("=")
        if k.strip() == key:
            out.append(v.strip())
    return out


@cache
def expand(name: str) -> frozenset[str]:
    """The system calls of ``name``: a group (``@resources``, nested groups expanded) or a call."""
    if not name.startswith("@"):
        return frozenset({name})
    tool = shutil.which("systemd-analyze")
    require_service(tool is not None, "systemd-analyze (Debian package systemd) not installed")
    assert tool is not None
    out = subprocess.run(
        [tool, "syscall-filter", name], capture_output=True, text=True, check=True
    ).stdout
    calls: set[str] = set()
    for line in out.splitlines()[1:]:  # the first line repeats the group's name
        s = line.strip()
        if s and not s.startswith("#"):
            calls |= expand(s)
    if not calls:
        raise AssertionError(f"systemd-analyze knows no syscall group {name}")
    return frozenset(calls)


def syscall_filter(text: str) -> SyscallFilter:
    """The filter a unit's text asks for (see the module docstring for the semantics)."""
    allow: set[str] | None = None
    for value in unit_lines(text, "SystemCallFilter"):
        if not value:
            allow = None
            continue
        deny = value.startswith("~")
        names = set().union(*(expand(n) for n in value.lstrip("~").split()))
        if allow is None:
            if deny:
                raise AssertionError("a deny-list-first SystemCallFilter is not modelled here")
            allow = set(expand("@default"))
        allow = allow - names if deny else allow | names
    if allow is None:
        raise AssertionError("the unit has no SystemCallFilter=")
    codes = unit_lines(text, "SystemCallErrorNumber")
    number: int | None = None
    if codes and codes[-1] and codes[-1] != "kill":
        code = codes[-1]
        number = int(code) if code.isdigit() else int(getattr(errno, code))
    families: frozenset[int] | None = None
    restrict = unit_lines(text, "RestrictAddressFamilies")
    if restrict and restrict[-1] and not restrict[-1].startswith("~"):
        families = frozenset(int(getattr(socket, name)) for name in restrict[-1].split())
    return SyscallFilter(frozenset(allow), number, families)


def require_seccomp() -> None:
    ok = (
        Path(SYSTEM_PYTHON).is_file()
        and subprocess.run(
            [SYSTEM_PYTHON, "-c", "import seccomp"], capture_output=True, check=False
        ).returncode
        == 0
    )
    require_service(ok, "Debian's python3-seccomp is not installed for /usr/bin/python3")


def seccomp_argv(spec: Path, argv: list[str]) -> list[str]:
    """``argv`` (an absolute executable first) under the filter written to ``spec``."""
    return [SYSTEM_PYTHON, str(LAUNCHER), str(spec), *argv]


def _hidden_ancestor(path: Path) -> Path | None:
    """The deepest-first directory above ``path`` that other users cannot enter, if any."""
    for parent in reversed(path.parents):
        if parent != Path("/") and not os.stat(parent).st_mode & stat.S_IXOTH:
            return parent
    return None


def unprivileged_argv(uid: int, gid: int, groups: list[int], argv: list[str], stage: Path) -> str:
    """A shell script running ``argv`` as ``uid``/``gid`` with supplementary ``groups``.

    ``stage``: an empty directory root owns, used to expose the interpreter when it lives
    below a directory only root can enter (a private mount namespace: nothing outside changes).
    """
    require_service(shutil.which("setpriv") is not None, "setpriv (util-linux) not installed")
    base = Path(os.path.realpath(sys.base_prefix))
    lines = ["set -e"]
    hidden = _hidden_ancestor(base)
    if hidden is not None:
        inner = base.relative_to(hidden).parts[0]
        keep = hidden / inner
        lines += [
            f"mount --bind {shlex.quote(str(keep))} {shlex.quote(str(stage))}",
            f"mount -t tmpfs -o mode=0755,size=1m calwatch-test {shlex.quote(str(hidden))}",
            f"mkdir {shlex.quote(str(keep))}",
            f"mount --move {shlex.quote(str(stage))} {shlex.quote(str(keep))}",
        ]
    ids = ",".join(str(g) for g in groups) if groups else ""
    who = [f"--reuid={uid}", f"--regid={gid}"]
    who.append(f"--groups={ids}" if ids else "--clear-groups")
    lines.append(shlex.join(["exec", "setpriv", *who, "--inh-caps=-all", "--", *argv]))
    return "\n".join(lines)


def in_namespace(script: str) -> list[str]:
    """``script`` run by sh in a private mount namespace."""
    require_service(shutil.which("unshare") is not None, "unshare (util-linux) not installed")
    return ["unshare", "--mount", "--propagation", "private", "/bin/sh", "-c", script]
