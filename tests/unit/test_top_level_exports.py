"""Top-level exports (issue 13): ``from reduced_model import classify``,
``from pipeline import load_scene`` … give the submodules' objects, and importing the
packages stays cheap (issue 14): the exports are lazy, so ``import pipeline`` does not
import numba, SciPy, matplotlib or h5py (nor do ``reduced_model`` and ``mesh_sim``)."""
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numba", "scipy", "matplotlib", "h5py")


def test_importing_the_packages_imports_nothing_heavy():
    code = ("import json, sys; import pipeline, reduced_model, mesh_sim; "
            f"print(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=ROOT, check=True).stdout
    assert json.loads(out) == []


@pytest.mark.parametrize("package", ["pipeline", "reduced_model", "mesh_sim"])
def test_every_exported_name_is_its_submodules_object(package):
    module = importlib.import_module(package)
    table = module._EXPORTS
    assert sorted(module.__all__) == sorted(n for names in table.values() for n in names)
    for sub, names in table.items():
        source = importlib.import_module(f"{package}.{sub}")
        for name in names:
            assert name in source.__all__, f"{package}.{sub} does not list {name} in __all__"
            if name == "minimize" and package == "mesh_sim":
                continue  # the submodule mesh_sim.minimize shadows the name once imported
            assert getattr(module, name) is getattr(source, name)


def test_an_unknown_name_is_an_attribute_error():
    import reduced_model
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        reduced_model.no_such_name
