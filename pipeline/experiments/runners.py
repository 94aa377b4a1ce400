"""Where the searches and sweeps of a population run: this machine's cores (a thread pool
for the searches, whose kernels release the GIL; numba threads for the sweeps), or a
Dask cluster (``--scheduler ADDRESS``; the optional extra ``distributed``).

Both runners offer ``searches(tasks, tol, settings, progress)`` — for every (model, kind)
the Transition or, where there is none, the reason (a str) — and
``tank_treading(models, rates, accuracy)`` (:func:`tank_treading_of_models`). A result
does not depend on where it is computed: every search and every sweep point is the same
deterministic computation wherever it runs.
"""
from __future__ import annotations

import numpy as np

from pipeline.experiments.predictions import search_one, search_transitions, tank_treading_of_models
from pipeline.sweeps.executors import DaskExecutor


class LocalRunner:
    """This machine: ``workers`` threads (None: os.cpu_count())."""

    def __init__(self, workers: int | None = None):
        self.workers = workers

    def describe(self) -> str:
        return "local"

    def searches(self, tasks, tol, settings, progress=None) -> list:
        return search_transitions(tasks, tol, settings, self.workers, progress)

    def tank_treading(self, models, rates, accuracy) -> dict:
        return tank_treading_of_models(models, np.asarray(rates, dtype=float), accuracy, self.workers)

    def close(self) -> None:
        pass


class DaskRunner:
    """A Dask cluster at ``address`` (or an existing ``distributed.Client``): one task per
    search, ``batch_size`` sweep points per task. The connection and the missing extra
    are refused in one line by :class:`pipeline.sweeps.executors.DaskExecutor`."""

    def __init__(self, address: str | None = None, client=None, batch_size: int = 256):
        self.executor = DaskExecutor(address, batch_size=batch_size, client=client)
        self.batch_size = int(batch_size)

    def describe(self) -> str:
        return f"dask {self.executor.address}"

    def _gather(self, futures: dict, n: int, progress=None) -> list:
        from distributed import as_completed  # lazy: an optional extra (DaskExecutor checked it)
        out = [None] * n
        try:
            for done, fut in enumerate(as_completed(list(futures)), 1):
                try:
                    out[futures[fut]] = fut.result()
                except Exception as exc:  # raised on a worker: say where, in one line
                    reason = str(exc).splitlines()[0] if str(exc) else ""
                    raise ValueError(f"--scheduler {self.executor.address!r}: a task failed on a worker "
                                     f"({type(exc).__name__}: {reason}); every worker needs this version "
                                     f"of rbcshear installed") from exc
                if progress is not None:
                    progress(done, n)
        finally:
            for fut in futures:
                fut.cancel()
        return out

    def searches(self, tasks, tol, settings, progress=None) -> list:
        client = self.executor.client()
        futures = {client.submit(search_one, t[0], t[1], tol, settings, t[2] if len(t) > 2 else None, pure=False): i
                   for i, t in enumerate(tasks)}
        return self._gather(futures, len(futures), progress)

    def tank_treading(self, models, rates, accuracy) -> dict:
        client = self.executor.client()
        rates = np.asarray(rates, dtype=float)
        b = self.batch_size
        starts = list(range(0, len(models), b))
        futures = {client.submit(tank_treading_of_models, models[s:s + b], rates[s:s + b], accuracy, 1,
                                 pure=False): i for i, s in enumerate(starts)}
        parts = self._gather(futures, len(futures))
        out = {k: (v if k == "units" else []) for k, v in parts[0].items()}
        for part in parts:
            for k, v in part.items():
                if k != "units":
                    out[k].extend(v)
        return out

    def close(self) -> None:
        self.executor.close()


def make_runner(scheduler: str | None = None, workers: int | None = None):
    """DaskRunner when a scheduler address is named, else LocalRunner."""
    return DaskRunner(scheduler) if scheduler else LocalRunner(workers)


__all__ = ["LocalRunner", "DaskRunner", "make_runner"]
