"""Lazy public names of a package: ``from pipeline.calibration import calibrate`` imports
the submodule that defines ``calibrate`` on first use only.

Why lazy: a package's ``__init__`` that imported all its submodules would make every
light use pay for the heavy ones: reading a scene would import the mesh (scipy.optimize
0.65 s, numba 0.25 s) and the figures (matplotlib 0.45 s), measured with
``python -X importtime`` (docs/performance.md). The submodules themselves import at the top.
"""
from __future__ import annotations

import importlib

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: dict[str, tuple[str, ...]]):
    """``(__all__, __getattr__)`` for ``package`` whose public names live in submodules:
    ``exports`` maps a submodule name to the names it defines."""
    where = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name):
        if name in where:
            return getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return sorted(where), __getattr__
