"""Result trees as labelled arrays and tables: which groups are laid on a grid (a sweep, a
staircase, a regime map: ``axes`` and ``coords``), and a group as an ``xarray.Dataset``
(:func:`to_xarray`) or a ``pandas.DataFrame`` (:func:`to_dataframe`), each number with its
unit and long name. :class:`pipeline.results.ResultsTree` offers both as methods.

xarray and pandas are optional: only these two functions import them, lazily, and say how
to install them when they are missing. Below :mod:`pipeline.results` (which writes the
grids this module recognises as HDF5 dimension scales); imports nothing of the package.
"""
from __future__ import annotations

import numpy as np

__all__ = ["flat_array", "is_number", "grid_of", "member_names", "member", "to_xarray", "to_dataframe"]

#: a grid group's own bookkeeping: not laid on the grid even when its length matches
GRID_BOOKKEEPING = ("shape", "axes", "axis_units")


def is_number(v) -> bool:
    """An int or a float (numpy's too), not a flag."""
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def flat_array(value: list):
    """A list as one array when it is a flat (or rectangular) array of numbers, flags or
    words; else None (it becomes a list group)."""
    if not value:
        return np.zeros(0)
    if all(isinstance(v, str) for v in value):
        return np.asarray(value, dtype=object)
    if all(isinstance(v, (bool, np.bool_)) for v in value):
        return np.asarray(value, dtype=bool)
    if all(is_number(v) for v in value):
        return np.asarray(value, dtype=float if any(isinstance(v, (float, np.floating)) for v in value) else np.int64)
    if all(isinstance(v, list) and v and all(is_number(x) for x in v) for v in value) \
            and len({len(v) for v in value}) == 1:
        return np.asarray(value)
    return None


def grid_of(tree) -> list[tuple[str, np.ndarray]] | None:
    """The grid a result group is laid on: [(axis, values)] when ``tree`` has ``axes`` (a
    list of names) and ``coords`` (a dict of exactly those axes, each a 1-D array of
    numbers), in the order of ``axes``; else None. A sweep, a staircase and a regime map are
    such groups (:func:`pipeline.scenes.stages.sweep_tree`)."""
    if not isinstance(tree, dict):
        return None
    axes, coords = tree.get("axes"), tree.get("coords")
    if not (isinstance(axes, (list, tuple)) and axes and all(isinstance(a, str) for a in axes)
            and isinstance(coords, dict) and list(coords) == list(axes)):
        return None
    out = []
    for a in axes:
        v = coords[a]
        v = flat_array(list(v)) if isinstance(v, (list, tuple)) else v
        if not isinstance(v, np.ndarray) or v.ndim != 1 or v.dtype.kind not in "iuf" or not v.size:
            return None
        out.append((a, v))
    return out


def member_names(tree: dict, grid) -> dict:
    """{key: name in the file} of a grid group's members named like one of its axes (a
    sweep's ``shear_rate`` result beside its ``shear_rate`` axis): netCDF names a dimension
    by its coordinate variable, so the axis keeps the name and the member is stored as
    ``<key>_value``, marked ``rbcshear_key = <key>`` (read back under its key)."""
    axes = {a for a, _ in grid}
    out = {}
    for key in tree:
        if key in axes:
            name = f"{key}_value"
            while name in tree or name in axes or name in out.values():
                name += "_"
            out[key] = name
    return out


def member(tree, path: str):
    """The member of ``tree`` at the ``/``-joined ``path``; KeyError naming the path and
    what is there when it is not in the tree."""
    node = tree
    for part in [p for p in path.strip("/").split("/") if p]:
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            there = sorted(node) if isinstance(node, dict) else f"a list of {len(node)}" \
                if isinstance(node, list) else type(node).__name__
            raise KeyError(f"{path!r}: no {part!r} in the results tree (there: {there})")
    return node


def _array(value):
    """A value as an array for a variable, or None (words, flags, records)."""
    if isinstance(value, (list, tuple)):
        value = flat_array(list(value))
        if value is None:
            return None
    if isinstance(value, (bool, np.bool_)) or not (isinstance(value, np.ndarray) or is_number(value)):
        return None
    arr = np.asarray(value)
    return arr.astype(str) if arr.dtype.kind == "O" else arr


def to_xarray(node, path: str, attributes):
    """The group ``node`` (at ``path``) as an ``xarray.Dataset``: its arrays and numbers as
    variables with the attributes ``attributes(path)`` gives (``units``, ``model_unit``,
    ``long_name``); a grid group's arrays on named dimensions with the axes as coordinates
    (a member named like an axis as ``<key>_value``, as in the file), its subgroups' grid
    arrays named ``sub.key`` (``swinging.alpha13_amplitude``); other arrays on dimensions
    ``<key>_dim_<i>``; the group's words as the dataset's attributes."""
    try:
        import xarray as xr  # lazy: optional, only this function needs it
    except ImportError:
        raise ImportError("to_xarray needs xarray: pip install xarray") from None
    if not isinstance(node, dict):
        raise ValueError(f"{path!r} is not a group of the results tree; to_xarray takes a group's path")
    prefix = f"{path.strip('/')}/" if path.strip("/") else ""
    grid = grid_of(node)
    dims = [a for a, _ in grid] if grid else []
    shape = tuple(len(v) for _, v in grid) if grid else None
    coords = {a: (a, v, attributes(f"{prefix}coords/{a}")) for a, v in grid} if grid else {}
    variables = {}

    def add(name, value, vpath, on_grid_only=False):
        arr = _array(value)
        if arr is None:
            return
        if grid and arr.shape[:len(shape)] == shape and name not in GRID_BOOKKEEPING:
            vd = dims + [f"{name}_dim_{i}" for i in range(len(shape), arr.ndim)]   # y_final: (grid, 3)
        elif on_grid_only:
            return
        else:
            vd = [f"{name}_dim_{i}" for i in range(arr.ndim)]
        variables[name] = (vd, arr, attributes(vpath))

    for key, value in node.items():
        if key == "coords" and grid:
            continue
        if isinstance(value, dict):
            if grid and not grid_of(value):
                for sub, v in value.items():
                    add(f"{key}.{sub}", v, f"{prefix}{key}/{sub}", on_grid_only=True)
            continue
        add(key, value, f"{prefix}{key}")
    for key, name in (member_names(node, grid) if grid else {}).items():
        if key in variables:
            variables[name] = variables.pop(key)
    words = {k: v for k, v in node.items() if isinstance(v, str)}
    return xr.Dataset(variables, coords=coords, attrs=words)


def to_dataframe(node, path: str, attributes):
    """The member ``node`` (at ``path``) as a ``pandas.DataFrame``: a list of records one row
    each (their numbers and words); a grid group's arrays one row per grid point, the axes
    as the index; a group of equal-length 1-D arrays one column each. ``df.attrs["units"]``
    holds each column's unit (its model unit where it has one)."""
    try:
        import pandas as pd  # lazy: optional, only this function needs it
    except ImportError:
        raise ImportError("to_dataframe needs pandas: pip install pandas") from None
    prefix = f"{path.strip('/')}/" if path.strip("/") else ""
    if isinstance(node, list) and node and all(isinstance(r, dict) for r in node):
        return pd.DataFrame([{k: v for k, v in r.items() if not isinstance(v, (dict, list, np.ndarray))}
                             for r in node])
    if not isinstance(node, dict):
        raise ValueError(f"{path!r} is neither a group nor a list of records; to_dataframe takes one")

    def unit(attrs):
        return attrs.get("model_unit") or attrs.get("units", "")

    grid = grid_of(node)
    if grid:
        ds = to_xarray(node, path, attributes)
        names = [n for n, v in ds.data_vars.items() if tuple(v.dims) == tuple(a for a, _ in grid)]
        df = ds[names].to_dataframe()
        df.attrs["units"] = {n: unit(ds[n].attrs) for n in names}
        return df
    cols = {}
    for key, value in node.items():
        arr = _array(value)
        if arr is not None and arr.ndim == 1:
            cols[key] = arr
    if not cols or len({len(v) for v in cols.values()}) != 1:
        found = ", ".join(f"{k} ({len(v)})" for k, v in cols.items()) or "none"
        raise ValueError(f"{path!r} is not a table: to_dataframe needs 1-D arrays of one length "
                         f"(1-D arrays there: {found})")
    df = pd.DataFrame(cols)
    df.attrs["units"] = {k: unit(attributes(f"{prefix}{k}")) for k in cols}
    return df
