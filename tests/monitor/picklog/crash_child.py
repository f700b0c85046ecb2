"""Child process of the crash test: log picks under load until killed.

usage: python -m tests.monitor.picklog.crash_child DIR SEED FSYNC_INTERVAL_S

Prints ``ready`` once the logger is open (start-up repair done), then one line
``<pick_id> <CLOCK_MONOTONIC ns>`` after each ``log()`` returns.
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np
from prometheus_client import CollectorRegistry

from monitor.picklog import PickLogger
from tests.monitor.picklog import synth


def main() -> None:
    directory, seed, fsync_s = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    rng = np.random.default_rng(seed)
    frames = [synth.frame(rng) for _ in range(8)]
    logger = PickLogger(
        directory,
        [synth.calibration()],
        registry=CollectorRegistry(),
        fsync_interval_s=fsync_s,
        max_frame_wait_s=fsync_s / 2,
    )
    print("ready", flush=True)
    i = 0
    while True:
        p = synth.pick(seed * 1_000_000 + i, rng, with_frame=False)
        p = dataclasses.replace(p, frame=frames[i % len(frames)])
        logger.log(p)
        sys.stdout.write(f"{p.pick_id} {time.monotonic_ns()}\n")
        sys.stdout.flush()
        i += 1
        time.sleep(0.002)


if __name__ == "__main__":
    main()
