"""Progress bars for long work: tqdm on stderr, shown only when stderr is a terminal and
the run is not quiet (``rbcshear --quiet`` or RBCSHEAR_QUIET=1), so ``--json`` output and
logs stay clean."""
from __future__ import annotations

import os
import sys

from tqdm import tqdm

#: set (to anything but "" or "0") to silence every progress bar; ``rbcshear --quiet`` sets it
QUIET_ENV = "RBCSHEAR_QUIET"


def progress_enabled() -> bool:
    """Whether progress bars are shown: stderr is a terminal and the run is not quiet."""
    return sys.stderr.isatty() and os.environ.get(QUIET_ENV, "") in ("", "0")


def progress_bar(total: int, desc: str, enabled: bool = True):
    """tqdm on stderr, shown only when :func:`progress_enabled` (and ``enabled``)."""
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False,
                disable=not (enabled and progress_enabled()))


__all__ = ["progress_bar", "progress_enabled", "QUIET_ENV"]
