"""What every benchmark prints about the machine it ran on."""
from __future__ import annotations

import os
import platform
import statistics
import time


def cpu_name() -> str:
    """The processor's model name (from /proc/cpuinfo where there is one)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def describe() -> str:
    """CPU, core count, library versions and the load average now."""
    import numba
    import numpy as np

    load = os.getloadavg()
    return (f"{cpu_name()}; {os.cpu_count()} cores; numba {numba.__version__}, "
            f"numpy {np.__version__}; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")


def median_time(fn, repeats: int) -> float:
    """Median wall time (s) of ``repeats`` calls of ``fn()``."""
    out = []
    for _ in range(int(repeats)):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return statistics.median(out)
