"""The example notebook (issue 24, item 4): ``docs/examples/quickstart.ipynb`` — a cell
classified, a small scene run, its results loaded as arrays and its figures redrawn from
the file, the shipped calibration read — executed top to bottom in an empty folder with
its own cache, every cell without an error."""
import os
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat", reason="the notebook test needs nbformat (the 'test' extra)")
nbclient = pytest.importorskip("nbclient", reason="the notebook test needs nbclient (the 'test' extra)")
pytest.importorskip("ipykernel", reason="the notebook test needs ipykernel (the 'test' extra): its kernel")

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOK = ROOT / "docs" / "examples" / "quickstart.ipynb"


def test_quickstart_notebook_runs(tmp_path, monkeypatch):
    # the kernel inherits this environment: this checkout first, a cache of its own, no bars
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv("RBCSHEAR_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("RBCSHEAR_QUIET", "1")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    t0 = time.perf_counter()
    client.execute()
    seconds = time.perf_counter() - t0
    outputs = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert "locked [1, 1]" in outputs
    assert (tmp_path / "rbcshear-out" / "quick_staircase" / "quick_staircase_results.h5").is_file()
    assert (tmp_path / "redrawn" / "quick_staircase_frequencies.png").is_file()
    assert (tmp_path / "staircase.png").is_file()
    assert seconds < 60, f"the notebook took {seconds:.0f} s (its budget: 60 s)"
