"""The result tree: what a stage returns, the cache stores and a results file holds
(nested dicts of numbers, strings, lists and arrays), and the coefficient-set tree.

At the bottom of :mod:`pipeline`: the scenes, the calibration and the commands use it; it
imports none of them.
"""
from __future__ import annotations

from dataclasses import asdict, is_dataclass

import numpy as np

from reduced_model.coefficients import CoefficientSet, Polynomial


def to_tree(value):
    """A value made storable by :func:`pipeline.cache.write_tree` (dicts stay dicts,
    arrays stay arrays, dataclasses and objects with ``as_dict`` become dicts)."""
    if isinstance(value, dict):
        return {str(k).replace("/", "_"): to_tree(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value
    if hasattr(value, "as_dict") and callable(value.as_dict):
        return to_tree(value.as_dict())
    if is_dataclass(value) and not isinstance(value, type):
        return to_tree(asdict(value))
    if isinstance(value, (list, tuple)):
        items = [to_tree(v) for v in value]
        if any(isinstance(v, (dict, np.ndarray)) for v in items):
            return {f"item_{i}": v for i, v in enumerate(items)}
        return items
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def coefficient_set_tree(cs) -> dict:
    """A :class:`reduced_model.coefficients.CoefficientSet` as a result tree: {name,
    alpha13_max, alpha13_range, functions: {F1, F2, alpha12, f2, f3: {powers, values}}}."""
    return {"name": cs.name, "alpha13_max": float(cs.alpha13_max),
            "alpha13_range": list(cs.alpha13_range) if cs.alpha13_range else None,
            "functions": {n: {"powers": [int(k) for k in f.powers],
                              "values": [float(v) for v in f.values]}
                          for n, f in cs.functions().items()}}


def coefficient_set_from_tree(tree: dict):
    """The :class:`reduced_model.coefficients.CoefficientSet` of a tree written by
    :func:`coefficient_set_tree`."""
    f = tree["functions"]
    rng = tree.get("alpha13_range")
    return CoefficientSet(tree["name"], *(Polynomial(tuple(f[n]["powers"]), tuple(f[n]["values"]))
                                          for n in ("F1", "F2", "alpha12", "f2", "f3")),
                          alpha13_max=float(tree["alpha13_max"]),
                          alpha13_range=tuple(rng) if rng else None)


__all__ = ["to_tree", "coefficient_set_tree", "coefficient_set_from_tree"]
