"""Load a seccomp filter, then exec a command under it (run by Debian's /usr/bin/python3).

Usage: ``python3 seccomp_launch.py SPEC.json COMMAND [ARG...]``. SPEC: ``{"allow": [names],
"errno": null | N}``: an allow-list filter whose default action is to kill the process
(systemd's default) or to fail the call with errno N (``SystemCallErrorNumber=``). The filter is
loaded with NoNewPrivileges set, as systemd does, and survives execve. Names this libseccomp does
not know are skipped, as systemd skips them. Only the standard library and Debian's
``python3-seccomp`` are used: the venv is not on this interpreter's path.
"""

import json
import os
import sys

import seccomp


def main() -> None:
    with open(sys.argv[1], encoding="utf-8") as f:
        spec = json.load(f)
    errno = spec["errno"]
    action = seccomp.KILL_PROCESS if errno is None else seccomp.ERRNO(int(errno))
    flt = seccomp.SyscallFilter(defaction=action)
    flt.set_attr(seccomp.Attr.CTL_NNP, 1)
    for name in spec["allow"]:
        try:
            flt.add_rule(seccomp.ALLOW, name)
        except (RuntimeError, ValueError):  # unknown to this libseccomp / this architecture
            continue
    flt.load()
    os.execv(sys.argv[2], sys.argv[2:])


if __name__ == "__main__":
    main()
