"""Finished transition searches of a stage, kept on disk as they finish, so that a stage
interrupted (Ctrl-C, a killed job) resumes without repeating them (issue 24 item 6: the
population stage's ≈ 190 s of surrogate searches restarted from zero).

:class:`SearchStore` is one small HDF5 file per stage key in the cache's folder of
resumable files (``ROOT/sweeps/<key>.h5``, schema ``rbcshear.sweep`` with the key, so
``rbcshear cache list`` shows it as partial and resumable and ``cache clean`` removes
it): every finished search under the hash of what it depends on (the model, the kind,
the tolerance, the search settings: their reprs, exact for floats). Each write replaces
the file atomically (nothing half-written); a file that is not ours or unreadable is
ignored and rewritten. The stage removes it once its entry is stored.

:class:`ResumableRunner` wraps a runner (:mod:`pipeline.experiments.runners`): its
``searches`` return stored results and compute only the others, storing each as it
finishes (on this machine's threads; on a cluster, chunk by chunk). ``on_search(reused)``
is called after every search (a progress bar; reused: whether it came from the file).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import threading

from pipeline.cache import Cache
from pipeline.cache.cleaning import SWEEP_SCHEMA, owns_sweep
from pipeline.concurrency import run_jobs
from pipeline.experiments.predictions import search_one
from pipeline.experiments.runners import LocalRunner
from pipeline.outputs import atomic_path
from reduced_model.regime_transitions import Transition


def search_key(model, kind: str, tol: float, settings, hint=None) -> str:
    """The hash of what one transition search depends on (a hint's bracket too: the
    boundary it finds may differ within tol; without a hint the key is as before)."""
    parts = (repr(model), str(kind), repr(float(tol)), repr(settings)) + (() if hint is None else (repr(float(hint)),))
    return hashlib.sha256("\0".join(parts).encode()).hexdigest()


def _record(result) -> dict:
    if isinstance(result, str):
        return {"missing": result}
    return {"transition": dataclasses.asdict(result)}


def _result(record: dict):
    if "missing" in record:
        return str(record["missing"])
    return Transition(**record["transition"])


class SearchStore:
    """The finished searches of the stage ``key`` in ``cache`` (read at start if the file
    is ours; written atomically after every :meth:`put`)."""

    def __init__(self, cache: Cache, key: str):
        self.cache, self.key = cache, key
        self.path = cache.sweep_path(key)
        self.records: dict[str, dict] = {}
        self.loaded = 0
        self._lock = threading.Lock()
        if owns_sweep(cache, self.path):
            try:
                import h5py  # lazy: h5py loads only when a stored file is there to read

                with h5py.File(self.path, "r", locking=False) as fh:
                    if fh.attrs.get("kind") == "searches":
                        self.records = json.loads(fh.attrs["searches"])
            except (OSError, ValueError, KeyError):
                self.records = {}       # unreadable: computed again (and the file rewritten)
        self.loaded = len(self.records)

    def get(self, k: str):
        """The stored result of search ``k`` (a Transition or the reason none was found), or None."""
        rec = self.records.get(k)
        return None if rec is None else _result(rec)

    def put(self, k: str, result) -> None:
        with self._lock:
            self.records[k] = _record(result)
            self._write()

    def _write(self) -> None:
        import h5py  # lazy: as in __init__

        path = self.cache.prepare_sweep(self.key)   # marked, never through a planted link
        with atomic_path(path) as tmp:
            with h5py.File(tmp, "w") as fh:
                fh.attrs["schema"] = SWEEP_SCHEMA
                fh.attrs["key"] = self.key
                fh.attrs["kind"] = "searches"
                fh.attrs["searches"] = json.dumps(self.records, sort_keys=True)

    def remove(self) -> None:
        """Remove the file (the stage's entry holds the results now)."""
        if owns_sweep(self.cache, self.path):
            os.unlink(self.path)


class ResumableRunner:
    """``runner`` whose transition searches are kept in ``store`` as they finish."""

    def __init__(self, runner, store: SearchStore, on_search=None, chunk: int = 16):
        self.runner, self.store, self.on_search, self.chunk = runner, store, on_search, int(chunk)
        self.computed = self.reused = 0

    def describe(self) -> str:
        return self.runner.describe()

    def close(self) -> None:
        self.runner.close()

    def tank_treading(self, models, rates, accuracy) -> dict:
        return self.runner.tank_treading(models, rates, accuracy)

    def _done(self, reused: bool) -> None:
        if reused:
            self.reused += 1
        else:
            self.computed += 1
        if self.on_search is not None:
            self.on_search(reused)

    def searches(self, tasks, tol, settings, progress=None) -> list:
        tasks = list(tasks)
        # a task is (model, kind) or (model, kind, hint) (pipeline.experiments.predictions.search_one)
        keys = [search_key(*t[:2], tol, settings, t[2] if len(t) > 2 else None) for t in tasks]
        out = [self.store.get(k) for k in keys]
        for r in out:
            if r is not None:
                self._done(True)
        todo = [i for i, r in enumerate(out) if r is None]
        if isinstance(self.runner, LocalRunner):
            def job(i):
                res = search_one(tasks[i][0], tasks[i][1], tol, settings, tasks[i][2] if len(tasks[i]) > 2 else None)
                self.store.put(keys[i], res)
                self._done(False)
                return res

            found = run_jobs([lambda i=i: job(i) for i in todo], self.runner.workers, progress)
            for i, res in zip(todo, found):
                out[i] = res
            return out
        for start in range(0, len(todo), self.chunk):   # a cluster: stored chunk by chunk
            part = todo[start:start + self.chunk]
            for i, res in zip(part, self.runner.searches([tasks[i] for i in part], tol, settings, progress)):
                self.store.put(keys[i], res)
                self._done(False)
                out[i] = res
        return out


__all__ = ["search_key", "SearchStore", "ResumableRunner"]
