"""Resumable HDF5 sweep files (architecture "Files": an interrupted sweep resumes and a
crash loses nothing already finished).

A sweep file belongs to one sweep, named by the sweep's cache key (its parameters, the
grid, the accuracy, the continuation and the code hash; see :mod:`pipeline.cache`). It
holds, flat over the grid (C order):

    attrs      schema "rbcshear.sweep", schema_version, key, shape (JSON), created_utc
    done       uint8 (n,): 1 where the point is finished and stored
    point_crc  uint32 (n,): CRC-32 of each stored point's values, checked on resume (a point
               whose values were altered or damaged is recomputed, never resumed)
    coords/<axis>   the grid values of each axis
    (every numeric dataset with ``units``, ``model_unit`` where it is in a model unit, and a
    ``long_name``: the vocabulary of the results files, :mod:`pipeline.quantities`)
    <field>    every array of :class:`reduced_model.sweep_results.SweepResult` (regime, ratio_p,
               ratio_q, f_theta, ..., y_final (n, 3), status, shear_rate) and
               swinging/<key>, preallocated with the "not computed" fill values

The file is created complete (every dataset preallocated, contiguous) by an atomic
rename, and each finished chunk is written in place: the values first, flushed, then
their ``done`` flags. A kill while a chunk is written leaves those points not done (they
are recomputed); a file that cannot be read at all is started again (and says so).

:func:`run_sweep` computes only the points not yet done: independent points through
:func:`reduced_model.sweeps.iter_sweep`, continuation sweeps through
:func:`reduced_model.continuation.iter_continuation`, each row restarting at its first missing
step from the stored final state of the step before it (angles reduced mod π, exactly as
the continuation does), so a resumed sweep ends with the same numbers as an
uninterrupted one (tested).
"""
from __future__ import annotations

import datetime as _dt
import json
import os
import subprocess
import sys
import zlib
from pathlib import Path
from typing import Callable

import h5py
import numpy as np

from pipeline.outputs import atomic_path
from pipeline.quantities import describe, file_units
from pipeline.sweeps.executors import LocalExecutor
from reduced_model import steps as _steps
from reduced_model.adaptive import DEFAULT_COARSE_POINTS, AdaptivePlan
from reduced_model.simulate import initial_state
from reduced_model.continuation import wrap_angles
from reduced_model.grids import adaptive_fill
from reduced_model.sweep_results import SweepResult
from reduced_model.sweeps import initial_states

SCHEMA = "rbcshear.sweep"
SCHEMA_VERSION = 2   # 2: per-point CRC-32 of the stored values (point_crc)


def _empty(n: int):
    return SweepResult.empty((n,))


def _fields(result) -> list[tuple[str, np.ndarray]]:
    """(name, array) of every array of a SweepResult ('swinging/<key>' for swinging)."""
    return list(result.arrays())  # the SweepResult's own list of its arrays


def point_crcs(columns: list) -> np.ndarray:
    """CRC-32 of each point's stored values: ``columns`` a list of arrays with the points
    along axis 0 (the fields in file order); returns uint32 (k,)."""

    rows = np.hstack([np.ascontiguousarray(c).reshape(len(c), -1).view(np.uint8) for c in columns])
    return np.array([zlib.crc32(r.tobytes()) for r in rows], dtype=np.uint32)


_PROBE = ("import sys, h5py\n"
          "with h5py.File(sys.argv[1], 'r') as fh:\n"
          "    fh.visititems(lambda name, obj: obj[()] if isinstance(obj, h5py.Dataset) else None)\n"
          "    [fh.attrs[k] for k in fh.attrs]\n")


def _readable_in_a_child(path) -> bool:
    """Whether a child process reads the whole file without *crashing*. A damaged HDF5
    file can crash the library itself (a segmentation fault, found by the fuzzing test),
    which no exception handler catches; resuming from such a file must not take the run
    down. A Python-level error (exit status 1: unreadable, locked by another process)
    counts as no crash: :meth:`SweepStore.open` handles those itself."""

    try:
        res = subprocess.run([sys.executable, "-c", _PROBE, str(path)], capture_output=True, text=True,
                             timeout=120)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode >= 0          # < 0: killed by a signal (the library crashed)


def _not_a_link(path: Path) -> Path:
    """``path``, refused (ValueError) when it is a symbolic link: a sweep file is written in
    place, and a link planted at its name would have its target written."""
    if os.path.islink(path):
        raise ValueError(f"{path}: is a symbolic link; rbcshear does not write through it")
    return path


class SweepFileBusy(RuntimeError):
    """The sweep file is held by another process (it is never restarted then)."""


def _labelled(ds, unit: str, long_name: str | None) -> None:
    """A numeric dataset's ``units``, ``model_unit`` and ``long_name`` (the results files'
    vocabulary, :mod:`pipeline.quantities`)."""
    if ds.dtype.kind not in "iuf" or not unit:      # (a gap of the vocabulary: a test finds it)
        return
    units, model_unit = file_units(unit)
    ds.attrs["units"] = units
    if model_unit:
        ds.attrs["model_unit"] = model_unit
    if long_name:
        ds.attrs["long_name"] = long_name


class SweepStore:
    """One sweep's HDF5 file (see the module docstring)."""

    def __init__(self, path, key: str, shape, coords: dict):
        self.path = Path(path)
        self.key = str(key)
        self.shape = tuple(int(s) for s in shape)
        self.n = int(np.prod(self.shape))
        self.coords = {k: np.asarray(v, dtype=float) for k, v in coords.items()}
        self.state = ""

    # -- creation / opening
    def open(self) -> str:
        """Open the file for this key, or create it; returns "new", "resumed" (with how many
        stored points failed their checksum) or "restarted (<why>)" (a file of another
        sweep, of another version, or damaged).

        A resumed file is not written into: its points whose CRC-32 holds are copied into a
        fresh file (atomic rename over the old one), so a damaged file can cost the points
        it lost, never a crash of the HDF5 library in a write or a resumed wrong value."""
        why, kept = None, None
        if self.path.exists() and not _readable_in_a_child(self.path):
            why = "damaged: reading it crashes the HDF5 library"
        elif self.path.exists():
            try:
                with h5py.File(self.path, "r") as fh:
                    if fh.attrs.get("schema") != SCHEMA or int(fh.attrs.get("schema_version", -1)) != SCHEMA_VERSION:
                        why = "not a sweep file of this version"
                    elif fh.attrs.get("key") != self.key:
                        why = "it belongs to another sweep"
                    elif tuple(json.loads(fh.attrs["shape"])) != self.shape:
                        why = "its grid shape differs"
                    else:
                        names = [n for n, _ in _fields(_empty(1))]
                        kept = ({n: fh[n][()] for n in names}, fh["done"][()].astype(bool), fh["point_crc"][()])
                        if any(len(v) != self.n for v in kept[0].values()) or len(kept[1]) != self.n:
                            why, kept = "its arrays have the wrong length", None
            except (OSError, KeyError, ValueError, TypeError, RuntimeError) as exc:
                if isinstance(exc, BlockingIOError) or "unable to lock" in str(exc).lower():
                    # another process has it open: never write an empty file over its work
                    raise SweepFileBusy(f"{self.path}: the sweep file is open in another process "
                                        f"(another run computes this sweep); not restarted") from None
                why, kept = f"unreadable ({type(exc).__name__})", None
        self._create()
        if kept is None:
            self.state = "new" if why is None else f"restarted ({why})"
            return self.state
        values, done, crc = kept
        idx = np.flatnonzero(done)
        good = idx[point_crcs([values[n][idx] for n in values]) == crc[idx]] if idx.size else idx
        if good.size:
            with h5py.File(_not_a_link(self.path), "r+") as fh:
                for n, arr in values.items():
                    fh[n][good] = arr[good]
                fh["point_crc"][good] = crc[good]
                fh.flush()
                fh["done"][good] = 1
        bad = int(idx.size - good.size)
        self.state = "resumed" + (f" ({bad} stored points failed their checksum: recomputed)" if bad else "")
        return self.state

    def _create(self) -> None:
        with atomic_path(self.path) as tmp:
            with h5py.File(tmp, "w") as fh:
                fh.attrs["schema"] = SCHEMA
                fh.attrs["schema_version"] = SCHEMA_VERSION
                fh.attrs["key"] = self.key
                fh.attrs["shape"] = json.dumps(list(self.shape))
                fh.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
                _labelled(fh.create_dataset("done", data=np.zeros(self.n, dtype=np.uint8)),
                          "1", "1 where the point is finished and stored")
                _labelled(fh.create_dataset("point_crc", data=np.zeros(self.n, dtype=np.uint32)),
                          "1", "CRC-32 of the point's stored values")
                cg = fh.create_group("coords")
                for k, v in self.coords.items():
                    _labelled(cg.create_dataset(k, data=v), *describe(k, ("coords",)))
                for name, arr in _fields(_empty(self.n)):
                    *groups, leaf = name.split("/")
                    _labelled(fh.create_dataset(name, data=arr), *describe(leaf, groups))

    # -- reading
    def done_mask(self) -> np.ndarray:
        with h5py.File(self.path, "r") as fh:
            return fh["done"][()].astype(bool)

    def read(self, names=None) -> dict:
        with h5py.File(self.path, "r") as fh:
            names = names or [n for n, _ in _fields(_empty(1))]
            return {n: fh[n][()] for n in names}

    def result(self):
        """The stored points as a SweepResult of the grid's shape (not-done points keep
        the fill values: regime −1, NaN)."""
        flat = _empty(self.n)
        data = self.read()
        for name, _ in _fields(flat):
            if name.startswith("swinging/"):
                flat.swinging[name.split("/", 1)[1]] = data[name]
            else:
                setattr(flat, name, data[name])
        out = flat.reshaped(self.shape)
        out.coords = dict(self.coords)
        return out

    # -- writing
    def write_chunk(self, grid_indices, part) -> None:
        """Store the flat SweepResult ``part`` at ``grid_indices`` (flat grid indices):
        values first (flushed), then their done flags."""
        idx = np.asarray(grid_indices, dtype=np.int64).ravel()
        order = np.argsort(idx, kind="stable")
        sidx = idx[order]
        with h5py.File(_not_a_link(self.path), "r+") as fh:
            cols = []
            for name, arr in _fields(part):
                src = arr.reshape(idx.size, 3) if name == "y_final" else arr.reshape(idx.size)
                fh[name][sidx] = src[order]
                cols.append(np.asarray(src[order], dtype=fh[name].dtype))   # as the file holds it
            fh["point_crc"][sidx] = point_crcs(cols)
            fh.flush()
            fh["done"][sidx] = 1
            fh.flush()


def continuation_rows(shape, axis: int, direction: str) -> np.ndarray:
    """Flat grid indices arranged (rows, steps): each row one combination of the other
    axes, its steps along ``axis`` in increasing order ('up') or decreasing ('down') —
    the arrangement of :func:`reduced_model.grids.grid_sweep`."""
    grid = np.arange(int(np.prod(shape))).reshape(shape)
    rows = np.moveaxis(grid, axis, -1).reshape(-1, shape[axis])
    return rows[:, ::-1] if direction == "down" else rows


def run_sweep(store: SweepStore, models: list, accuracy, initial=None, *,
              continuation_axis: int | None = None, direction: str = "up",
              workers: int | None = None, chunk_size: int | None = None, extensions: int = 3,
              adaptive: bool = False, coarse_points: int | None = None, executor=None,
              progress=None, on_chunk: Callable | None = None) -> tuple:
    """Compute the points of ``store`` not yet done and return (SweepResult, info).

    models : the model of every grid point, flat in C order over ``store.shape``;
    initial : (θ, φ[, α13]) for every point (or the first point of each continued row),
    None for zeros; continuation_axis / direction : as in ``grid_sweep``;
    adaptive / coarse_points : adaptive sampling (:mod:`reduced_model.adaptive`; not with
    continuation): the plan is rebuilt from the points already stored, so a resumed
    adaptive sweep asks for exactly the points the uninterrupted one would;
    executor : where the points run (:mod:`pipeline.sweeps.executors`; default the local cores
    with ``workers`` threads and ``chunk_size``); progress : an object with ``update(n)``
    (e.g. tqdm); on_chunk(grid_indices) is called after each chunk is stored.
    info: {points, already_done, computed, file_state, executor[, levels]}.
    """

    ex = executor if executor is not None else LocalExecutor(workers, chunk_size)
    file_state = store.state or store.open()
    done = store.done_mask()
    already = int(done.sum())
    computed = 0
    info = {"points": store.n, "already_done": already, "file_state": file_state,
            "executor": ex.describe()}

    def stored(indices, part):
        nonlocal computed
        store.write_chunk(indices, part)
        computed += len(indices)
        if progress is not None:
            progress.update(len(indices))
        if on_chunk is not None:
            on_chunk(np.asarray(indices))

    if adaptive:
        if continuation_axis is not None:
            raise ValueError("adaptive sampling needs independent points: no continuation")
        plan = AdaptivePlan(store.shape, coarse_points or DEFAULT_COARSE_POINTS)
        y0_all = initial_states(models, initial)
        result = store.result()

        def compute(todo):
            for idx, part in ex.points([models[i] for i in todo], accuracy, y0_all[todo],
                                       extensions):
                stored(todo[idx], part)
                result.set_flat(todo[idx], part)
            return result.labels().reshape(-1)[todo]

        info["levels"] = adaptive_fill(result, plan, compute)
        info["computed"] = computed
        return result, info

    if continuation_axis is None:
        missing = np.flatnonzero(~done)
        if missing.size:
            y0 = initial_states([models[i] for i in missing], initial)
            for idx, part in ex.points([models[i] for i in missing], accuracy, y0, extensions):
                stored(missing[idx], part)
    else:
        _continue_rows(store, models, accuracy, initial, continuation_axis, direction, ex,
                       extensions, done, stored)
    result = store.result()
    if continuation_axis is not None:
        result.continuation = f"{list(store.coords)[continuation_axis]} {direction}"
    info["computed"] = computed
    return result, info


def _continue_rows(store: SweepStore, models: list, accuracy, initial, axis: int, direction: str,
                   ex, extensions: int, done: np.ndarray, stored: Callable) -> None:
    """The missing steps of a continuation sweep: each row resumes at its first missing
    step from the stored (wrapped) final state of the step before it; ``stored(indices,
    part)`` keeps each finished piece."""
    already = int(done.sum())
    rows = continuation_rows(store.shape, axis, direction)
    n_steps = rows.shape[1]
    first_missing = np.array([int(np.argmax(~done[r])) if (~done[r]).any() else n_steps
                              for r in rows])
    saved = store.read(["status", "y_final"]) if already else None

    def entering_state(r: int, m: int) -> np.ndarray:
        # the state continuation hands step m of row r: the wrapped final state of the
        # last successful step before m, else the initial state
        for j in range(m - 1, -1, -1):
            g = rows[r, j]
            if saved["status"][g] == _steps.STATUS_OK:
                return wrap_angles(saved["y_final"][g])
        return initial_state(models[rows[r, 0]], initial)

    for m in sorted(set(first_missing.tolist()) - {n_steps}):
        group = np.flatnonzero(first_missing == m)
        firsts = [models[rows[r, m]] for r in group]
        start = (initial_states(firsts, initial) if m == 0 else
                 np.stack([entering_state(int(r), m) for r in group]))
        model_rows = [[models[g] for g in rows[r, m:]] for r in group]
        width = n_steps - m
        for idx, part in ex.rows(model_rows, accuracy, start, extensions):
            rl, k = np.divmod(np.asarray(idx), width)
            stored(rows[group[rl], m + k], part)


__all__ = ["SweepStore", "SweepFileBusy", "run_sweep", "continuation_rows", "SCHEMA",
           "SCHEMA_VERSION"]
