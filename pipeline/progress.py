"""Progress bars for long work: tqdm on stderr, shown only when stderr is a terminal (so
``--json`` output and logs stay clean)."""
from __future__ import annotations

import sys

from tqdm import tqdm


# --- small helpers --------------------------------------------------------------------
def progress_bar(total: int, desc: str, enabled: bool = True):
    """tqdm on stderr, shown only when stderr is a terminal."""
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False,
                disable=not (enabled and sys.stderr.isatty()))


__all__ = ["progress_bar"]
