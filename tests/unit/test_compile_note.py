"""The line before a cold compilation (issue 24 item 6): printed once, to stderr, before
numba compiles a cached kernel; not when the kernel is loaded from numba's cache, not for
kernels compiled in every process by design (cache=False), not with --quiet, and (as the
progress bars) only when stderr is a terminal."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from pipeline.compile_note import COLD_COMPILE_SECONDS

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[1])


    class Terminal:                # stderr as a terminal: the line is shown as the bars are
        def __init__(self, stream):
            self.stream = stream

        def isatty(self):
            return sys.argv[2] == "tty"

        def write(self, text):
            return self.stream.write(text)

        def flush(self):
            self.stream.flush()


    sys.stderr = Terminal(sys.stderr)
    from pipeline.compile_note import watch_compilation
    watch_compilation("classify")
    import numba
    import kernel_mod
    kernel_mod.uncached(1.0)       # compiled in every process: no line
    print("uncached done", file=sys.stderr)
    kernel_mod.twice(1.0)
    kernel_mod.thrice(1.0)
    print("ok", kernel_mod.twice(2.0))
""")


def _run(tmp_path, cache_dir, quiet=False, tty=True):
    (tmp_path / "kernel_mod.py").write_text(textwrap.dedent("""
        import numba

        @numba.njit(cache=True)
        def twice(x):
            return 2.0 * x

        @numba.njit(cache=True)
        def thrice(x):
            return 3.0 * x

        @numba.njit(cache=False)
        def uncached(x):
            return x
    """))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), "PYTHONPATH": f"{ROOT}{os.pathsep}{tmp_path}"}
    env.pop("RBCSHEAR_QUIET", None)
    if quiet:
        env["RBCSHEAR_QUIET"] = "1"
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(ROOT), "tty" if tty else "pipe"],
                         capture_output=True, text=True,
                         env=env, cwd=tmp_path, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok 4.0"
    return out.stderr.splitlines()


def test_one_line_before_a_cold_compilation_none_once_cached(tmp_path):
    cache = tmp_path / "numba-cache"
    cold = _run(tmp_path, cache)
    notes = [line for line in cold if line.startswith("compiling kernels once")]
    assert len(notes) == 1, cold
    assert cold.index(notes[0]) > cold.index("uncached done")   # not for the cache=False kernel
    assert f"~{COLD_COMPILE_SECONDS['classify']} s" in notes[0] and str(cache) in notes[0]
    warm = _run(tmp_path, cache)
    assert not [line for line in warm if "compiling" in line], warm


def test_quiet_or_not_a_terminal_has_no_line(tmp_path):
    lines = _run(tmp_path, tmp_path / "numba-cache", quiet=True)
    assert not [line for line in lines if "compiling" in line], lines
    lines = _run(tmp_path, tmp_path / "numba-cache2", tty=False)      # a log, --json, captured stderr
    assert not [line for line in lines if "compiling" in line], lines
