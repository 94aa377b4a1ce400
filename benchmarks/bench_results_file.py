"""Writing and reading a results file (issue 13.1) of the size a main job writes: the
package's writer (scalar datasets by h5py's low-level calls, each with its unit) against the
same layout written with h5py's high-level calls, the alternative a user would write; medians.

    python benchmarks/bench_results_file.py [--repeat 5]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from machine import describe  # noqa: E402

from pipeline.quantities import describe as unit_of_key  # noqa: E402
from pipeline.results import load, write_tree  # noqa: E402


def main_like_tree(n_groups: int = 60) -> dict:
    """About 1150 HDF5 objects, as a main job's results: groups of scalars, words, arrays."""
    rng = np.random.default_rng(0)
    group = {f"force_pN_{i}": float(rng.random()) for i in range(12)}
    group.update(regime="TT", settled=True, n_points=7, alpha13=rng.random(24))
    return {"stages": {f"stage_{k}": dict(group) for k in range(n_groups)}}


def write_high_level(path, tree) -> None:
    """The same layout with h5py's high-level API (datasets, attrs by item assignment)."""
    def put(g, d):
        for key, v in d.items():
            if isinstance(v, dict):
                put(g.create_group(key, track_order=True), v)
            elif isinstance(v, (str, bool)):
                g.attrs[key] = v
            else:
                ds = g.create_dataset(key, data=np.asarray(v))
                ds.attrs["units"] = unit_of_key(key)[0] or "1"
    with h5py.File(path, "w", track_order=True) as fh:
        put(fh, tree)


def median_time(fn, repeat) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    tree = main_like_tree()
    with tempfile.TemporaryDirectory() as tmp:
        ours, theirs = Path(tmp) / "ours.h5", Path(tmp) / "high.h5"
        t_ours = median_time(lambda: write_tree(ours, tree), args.repeat)
        t_high = median_time(lambda: write_high_level(theirs, tree), args.repeat)
        t_load = median_time(lambda: load(ours), args.repeat)
        with h5py.File(ours) as fh:
            n = [0]
            fh.visititems(lambda *_: n.__setitem__(0, n[0] + 1))
    print(f"# results file — {describe()}")
    print(f"{n[0]} HDF5 objects, median of {args.repeat}")
    print("| task | s | ratio |\n|---|---|---|")
    print(f"| write, h5py high-level calls | {t_high:.3f} | 1 |")
    print(f"| write, pipeline.results.write_tree | {t_ours:.3f} | {t_ours / t_high:.2f} |")
    print(f"| read, pipeline.results.load | {t_load:.3f} | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
