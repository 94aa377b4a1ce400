"""The package in a notebook (issue 24 item 4): drawing figures leaves the caller's
matplotlib backend as it was (matplotlib's object API, never ``matplotlib.use`` in library
code), and progress bars go through ``tqdm.auto`` and show in a Jupyter kernel."""
import ast
import io
import sys
import types
from pathlib import Path

import matplotlib
import pytest

from pipeline.commands.scenes import run_scene

REPO = Path(__file__).resolve().parents[2]
LIBRARY = ("pipeline", "mesh_sim", "reduced_model", "rbcshear")


def _library_files():
    for package in LIBRARY:
        yield from sorted((REPO / package).rglob("*.py"))


def _calls_and_imports(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr in ("use", "switch_backend"):
                base = node.func.value
                name = base.id if isinstance(base, ast.Name) else getattr(base, "attr", "")
                if name in ("matplotlib", "mpl", "plt", "pyplot"):
                    yield "call", f"{name}.{node.func.attr}", node.lineno
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield "from", node.module, node.lineno
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield "import", a.name, node.lineno


def test_no_library_module_chooses_a_backend_or_uses_pyplot():
    bad = [(str(p.relative_to(REPO)), what, line) for p in _library_files()
           for kind, what, line in _calls_and_imports(p)
           if kind == "call" or what == "matplotlib.pyplot"]
    assert bad == []


def test_progress_bars_are_tqdm_auto():
    bad = [(str(p.relative_to(REPO)), what, line) for p in _library_files()
           for kind, what, line in _calls_and_imports(p)
           if kind in ("from", "import") and (what == "tqdm" or what.startswith("tqdm.")) and what != "tqdm.auto"]
    assert bad == []


SCENE = """\
name = "nb"
summary = "a staircase drawn inside a notebook"
compute = "staircase"

[model]
kind = "fixed"
potential = "F0"
axes = [1.0, 0.25, 1.0]

[sweep.x]
parameter = "U_e"
start = 0.74
stop = 0.82
points = 4

[accuracy]
preset = "fast"

[output]
folder = "out"
formats = ["svg"]
"""


def test_running_a_scene_keeps_the_callers_backend(tmp_path, monkeypatch):
    from pipeline.cache import Cache

    monkeypatch.chdir(tmp_path)
    before = matplotlib.get_backend()
    matplotlib.use("svg")                  # the user's choice (a notebook's, say)
    try:
        (tmp_path / "nb.toml").write_text(SCENE)
        out = run_scene(tmp_path / "nb.toml", progress=False, cache=Cache(tmp_path / "cache"))
        assert matplotlib.get_backend() == "svg"
        written = sorted(p.name for p in (tmp_path / "out").iterdir())
        assert any(n.endswith(".svg") for n in written), written
        pyplot = sys.modules.get("matplotlib.pyplot")
        assert pyplot is None or pyplot.get_fignums() == []        # nothing left open
        assert out["summary_numbers"]
    finally:
        matplotlib.use(before)


def _fake_kernel(monkeypatch, shell_name):
    shell = type(shell_name, (), {})()
    monkeypatch.setitem(sys.modules, "IPython", types.SimpleNamespace(get_ipython=lambda: shell))
    monkeypatch.setitem(sys.modules, "ipykernel", types.ModuleType("ipykernel"))


@pytest.mark.parametrize("shell, quiet, shown", [("ZMQInteractiveShell", "", True),
                                                 ("ZMQInteractiveShell", "1", False),
                                                 ("TerminalInteractiveShell", "", False)])
def test_bars_show_in_a_notebook_kernel_unless_quiet(monkeypatch, shell, quiet, shown):
    from pipeline.progress import QUIET_ENV, progress_bar, progress_enabled

    monkeypatch.setattr(sys, "stderr", io.StringIO())      # not a terminal
    monkeypatch.setenv(QUIET_ENV, quiet)
    _fake_kernel(monkeypatch, shell)
    assert progress_enabled() is shown
    if not shown:
        assert progress_bar(3, "x").disable        # the counting stand-in, no tqdm
