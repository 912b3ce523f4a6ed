"""A synthetic competing load for the benchmarks: busy processes that this script starts and stops.

``competing_load(2)`` starts two ``python -c "while True: pass"`` processes (the
"two other busy processes on the 2 cores" of issue 17) and stops exactly those
when the block ends, also on an error or Ctrl-C.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from collections.abc import Iterator

BUSY = "while True: pass"


@contextlib.contextmanager
def competing_load(n_processes: int = 2, *, warmup: float = 0.5) -> Iterator[list[int]]:
    """Run the block with `n_processes` busy processes; yields their process ids."""
    procs = [subprocess.Popen([sys.executable, "-c", BUSY], stdin=subprocess.DEVNULL,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
             for _ in range(n_processes)]
    try:
        time.sleep(warmup)
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def load_average() -> str:
    """The 1-minute load average as text (the machine is shared: say how busy it was)."""
    try:
        return f"{os.getloadavg()[0]:.2f}"
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"
