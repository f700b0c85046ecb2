"""Load a seccomp filter, then exec a command under it (run by Debian's /usr/bin/python3).

Usage: ``python3 seccomp_launch.py SPEC.json COMMAND [ARG...]``. SPEC: ``{"allow": [names],
"errno": null | N, "socket_families": null | [numbers]}``: an allow-list filter whose default
action is to kill the process (systemd's default) or to fail the call with errno N
(``SystemCallErrorNumber=``); with ``socket_families`` (``RestrictAddressFamilies=``),
``socket()`` of any other family fails with EAFNOSUPPORT, as under systemd. The filter is
loaded with NoNewPrivileges set, as systemd does, and survives execve. Names this libseccomp does
not know are skipped, as systemd skips them. Only the standard library and Debian's
``python3-seccomp`` are used: the venv is not on this interpreter's path.
"""

import errno
import json
import os
import sys

import seccomp

AF_MAX = 46  # Linux address families 0..45 (AF_MCTP is 45); larger ones get the default action


def main() -> None:
    with open(sys.argv[1], encoding="utf-8") as f:
        spec = json.load(f)
    code = spec["errno"]
    action = seccomp.KILL_PROCESS if code is None else seccomp.ERRNO(int(code))
    flt = seccomp.SyscallFilter(defaction=action)
    flt.set_attr(seccomp.Attr.CTL_NNP, 1)
    families = spec.get("socket_families")  # RestrictAddressFamilies=, as address family numbers
    for name in spec["allow"]:
        if name == "socket" and families is not None:
            continue
        try:
            flt.add_rule(seccomp.ALLOW, name)
        except (RuntimeError, ValueError):  # unknown to this libseccomp / this architecture
            continue
    if families is not None and "socket" in spec["allow"]:
        refuse = seccomp.ERRNO(errno.EAFNOSUPPORT)  # what systemd answers for other families
        for family in range(AF_MAX):
            action = seccomp.ALLOW if family in families else refuse
            flt.add_rule(action, "socket", seccomp.Arg(0, seccomp.EQ, family))
    flt.load()
    os.execv(sys.argv[2], sys.argv[2:])


if __name__ == "__main__":
    main()
