"""Sweeps of the reduced model over a grid: where the points run and where they are kept.

    executors  where points run: this machine's cores (numba threads) or a Dask cluster
    store      the resumable HDF5 sweep file and run_sweep, which computes only the points
               not yet done (on an executor) and writes each finished chunk in place

The public names are exported here and imported on first use (:mod:`pipeline.exports`).
"""
from pipeline.exports import lazy_exports

_EXPORTS = {
    "executors": ("LocalExecutor", "DaskExecutor", "make_executor"),
    "store": ("SweepStore", "SweepFileBusy", "run_sweep"),
}
__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
