"""One line on stderr before the compiled kernels are compiled (issue 24 item 6): the first
command on a fresh install waits while numba compiles the kernels of reduced_model and
mesh_sim, and says so instead of staying silent.

:func:`watch_compilation` registers a listener for numba's ``numba:compile`` event, which
numba triggers only for a real compilation: a kernel loaded from numba's on-disk cache
triggers none (numba.core.dispatcher: the cache is tried first, the event wraps the
compiler). So the line is printed exactly when the cache is cold or stale (a new install,
an edited kernel, a new ``NUMBA_CACHE_DIR``), once per process, and never for kernels that
are compiled in every process by design (``cache=False``: they are part of a run's time).
Like the progress bars it is shown only when stderr is a terminal or the code runs in a
notebook, and not with ``rbcshear --quiet`` / ``RBCSHEAR_QUIET=1``
(:func:`pipeline.progress.progress_enabled`): ``--json`` output, logs and captured stderr
stay clean.

The estimate is the measured cold-cache time of the work a command compiles
(:data:`COLD_COMPILE_SECONDS`).
"""
from __future__ import annotations

import os
import sys
import threading

from pipeline.progress import progress_enabled

#: seconds of compilation of a cold numba cache, by command: measured on the development
#: machine (2 cores shared with other jobs: measured under load, load average 2-5),
#: 2026-12-22, with a fresh ``NUMBA_CACHE_DIR=$(mktemp -d)`` and stage cache, as the CPU
#: time of the cold command minus that of the same command with numba's cache warm (the
#: compilation is single-threaded: on a free core it takes its CPU time; under load the
#: wall time was 1.3-2.5x more). classify (`rbcshear classify --model deformable
#: --potential F0 --shear-rate 1 --eta-in 0.5`): CPU 16.7 s cold, 1.0 s warm (wall 20.6 s,
#: 1.0 s); run (`rbcshear run scenes/main.toml`): CPU 35.6 s cold, 11.1 s warm (wall
#: 63.0 s, 18.4 s); calibrate (`rbcshear calibrate --preset fast`): CPU 49.8 s cold, 16.2 s
#: warm (wall 111 s, 25.5 s).
COLD_COMPILE_SECONDS = {"classify": 16, "run": 25, "calibrate": 34}
#: the commands whose estimate is another's (not measured themselves): the mesh commands
#: compile the mesh kernels as calibrate does; the others the reduced model's, as classify
SAME_AS = {"mesh": "calibrate", "stretch": "calibrate", "barrier": "calibrate", "family": "calibrate",
           "flow": "calibrate"}
#: the estimate for any other command: classify's (the reduced model's kernels)
DEFAULT_COLD_COMPILE_SECONDS = COLD_COMPILE_SECONDS["classify"]

_lock = threading.Lock()
_state = {"registered": False, "announced": False, "seconds": DEFAULT_COLD_COMPILE_SECONDS}


def _cache_place(dispatcher) -> str:
    """Where numba keeps the compiled kernels: NUMBA_CACHE_DIR, else the ``__pycache__``
    beside each kernel's source (or numba's user-wide cache when that is not writable)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return os.environ["NUMBA_CACHE_DIR"]
    path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
    if path is None:
        return "numba's cache"
    if os.path.basename(str(path)) == "__pycache__":
        return f"the __pycache__ folders beside the kernels, e.g. {path}"
    return str(path)


def compile_line(seconds: float, place: str) -> str:
    """The line printed before a cold compilation."""
    return (f"compiling kernels once: ~{seconds:.0f} s on a free core, more on a busy machine (numba caches "
            f"them afterwards in {place}; later runs load them in about a second)")


def _announce(dispatcher, stream) -> None:
    if type(getattr(dispatcher, "_cache", None)).__name__ == "NullCache":
        return          # compiled in every process by design (cache=False): part of the run
    with _lock:
        if _state["announced"]:
            return
        _state["announced"] = True
    if stream is None and not progress_enabled():
        return          # as the bars: a terminal or a notebook, not quiet (captured stderr stays clean)
    stream = stream or sys.stderr
    stream.write(compile_line(_state["seconds"], _cache_place(dispatcher)) + "\n")
    stream.flush()


def watch_compilation(what: str | None = None, stream=None) -> None:
    """Print :func:`compile_line` once, before the first compilation numba does in this
    process (not for kernels loaded from its cache), on stderr when progress is shown
    (or on ``stream`` if given). ``what``: the command or work whose measured compile time
    is quoted (:data:`COLD_COMPILE_SECONDS`, :data:`SAME_AS`). Imports numba."""
    from numba.core import event  # lazy: numba costs ≈ 0.4 s to import, only computing commands need it

    with _lock:
        _state["seconds"] = COLD_COMPILE_SECONDS.get(SAME_AS.get(what, what), DEFAULT_COLD_COMPILE_SECONDS)
        if _state["registered"]:
            return
        _state["registered"] = True

    class _FirstCompile(event.Listener):
        def on_start(self, ev):
            data = ev.data or {}
            _announce(data.get("dispatcher"), stream)

        def on_end(self, ev):
            pass

    event.register("numba:compile", _FirstCompile())


__all__ = ["watch_compilation", "compile_line", "COLD_COMPILE_SECONDS", "SAME_AS", "DEFAULT_COLD_COMPILE_SECONDS"]
