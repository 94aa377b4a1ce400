"""Check that a results file is self-describing (issue 13.1): schema and version at the
root, every numeric dataset with a known ``units`` attribute, and it loads."""
from __future__ import annotations

from pathlib import Path

import h5py

from pipeline.results import SCHEMA, SCHEMA_VERSION, load


def layout_problems(path) -> list[str]:
    """What keeps the file at ``path`` from being self-describing (empty when it is)."""
    problems = []
    with h5py.File(path, "r") as fh:
        if fh.attrs.get("schema") != SCHEMA or fh.attrs.get("schema_version") != SCHEMA_VERSION:
            problems.append(f"root: schema {fh.attrs.get('schema')!r} version {fh.attrs.get('schema_version')!r}")

        def visit(name, item):
            if isinstance(item, h5py.Dataset) and item.dtype.kind in "iuf" and item.size:
                if not item.attrs.get("units"):
                    problems.append(f"{name}: no units")
            for key, value in item.attrs.items():
                if isinstance(value, str) and len(value) >= 2 and value[0] in "[{\"" and value[-1] in "]}\"":
                    problems.append(f"{name}@{key}: JSON text {value[:40]!r}")
        fh.visititems(visit)
    load(path)
    return problems


def results_files(folder) -> list[Path]:
    return sorted(Path(folder).rglob("*_results.h5")) + sorted(Path(folder).rglob("*_trajectories.h5"))
