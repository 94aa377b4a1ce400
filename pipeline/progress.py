"""Progress bars for long work: ``tqdm.auto`` (a text bar on stderr, a widget in a Jupyter
notebook), shown only when stderr is a terminal or the code runs in a notebook's kernel, and
the run is not quiet (``rbcshear --quiet`` or RBCSHEAR_QUIET=1), so ``--json`` output and
logs stay clean."""
from __future__ import annotations

import os
import sys


#: set (to anything but "" or "0") to silence every progress bar; ``rbcshear --quiet`` sets it
QUIET_ENV = "RBCSHEAR_QUIET"


def in_notebook() -> bool:
    """Whether this runs in a Jupyter kernel (IPython already imported by the kernel; it is
    never imported here)."""
    ipython = sys.modules.get("IPython")
    if ipython is None or "ipykernel" not in sys.modules:
        return False
    try:
        shell = ipython.get_ipython()
    except Exception:       # an IPython too old or half torn down: no notebook to draw in
        return False
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def quiet() -> bool:
    """Whether the run is quiet (``rbcshear --quiet`` or RBCSHEAR_QUIET=1): no progress bars
    and no progress lines (:func:`progress_line`)."""
    return os.environ.get(QUIET_ENV, "") not in ("", "0")


def progress_line(text: str) -> None:
    """One progress line on stderr ("scene 2 of 9: main", "stage 3 of 5: sweep"), unless the
    run is quiet; shown in logs too (stderr need not be a terminal), never on stdout."""
    if not quiet():
        sys.stderr.write(text + "\n")
        sys.stderr.flush()


def progress_enabled() -> bool:
    """Whether progress bars are shown: stderr is a terminal or the code runs in a notebook,
    and the run is not quiet."""
    shown = sys.stderr.isatty() or in_notebook()
    return shown and not quiet()


class _HiddenBar:
    """What a progress bar that is not shown does: count, and nothing else (without
    importing tqdm, 0.03–0.1 s of a short command's start-up)."""

    disable = True

    def __init__(self, total: int | None, desc: str):
        self.total, self.desc, self.n = total, desc, 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def refresh(self) -> None:
        pass

    def close(self) -> None:
        pass

    def set_postfix(self, *args, **kwargs) -> None:
        pass

    def set_postfix_str(self, *args, **kwargs) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def progress_bar(total: int | None, desc: str, enabled: bool = True):
    """tqdm on stderr, shown only when :func:`progress_enabled` (and ``enabled``); else a
    bar that only counts. total None: a count without an end (the work is not known
    ahead)."""
    if not (enabled and progress_enabled()):
        return _HiddenBar(total, desc)
    from tqdm.auto import tqdm  # lazy: only a shown bar needs it

    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False)


__all__ = ["progress_bar", "progress_enabled", "progress_line", "quiet", "in_notebook", "QUIET_ENV"]
