"""ParaView series of a calibration's equilibria (issue 13): ``rbcshear calibrate --export-shapes DIR``.

One series per protocol path of :func:`~pipeline.calibration.protocol.calibrate` that has
states (``phi0_force``, ``phi0_compression``, ``phi90_descent``, ``phi90_force``,
``phi90_compression``, ``phi90_tension``): ``DIR/<path>.pvd`` over
``DIR/<path>/state_<k>.vtu``, k = 0, 1, … the states in protocol order. The .pvd
timestep is k (the state index along the path, not a physical time: a path's force or
separation need not be monotonic, e.g. the descent to zero force); the state's recorded
quantities are field data of its VTU: every numeric column of the calibration's
equilibria (``force_pN``, ``alpha13``, ``separation_um``, the energy terms, ``valid``,
``fitted``, ...; the units of :data:`~pipeline.calibration.options.COLUMN_UNITS`), with
``state_index`` (k) and ``row_index`` (the row in the family's equilibria). Point and cell
data are those of :mod:`pipeline.state_series` (forces per vertex, strains per
triangle against the rest shape). See docs/calibration.md, "Shapes in ParaView".
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline.calibration.options import FAMILIES
from pipeline.state_series import SeriesState, write_state_series

__all__ = ["export_shapes", "TIME_LABEL"]

#: what the .pvd timestep of an exported series is
TIME_LABEL = "state index along the protocol path (0, 1, ...); force_pN, alpha13 and the energies are field data"


def _fields(columns: dict, row: int, k: int) -> dict:
    """The numeric columns of one equilibrium row (text columns left out) and its indices."""
    out = {"state_index": k, "row_index": row}
    for key, values in columns.items():
        v = values[row]
        if isinstance(v, (bytes, str, np.bytes_, np.str_)):
            continue
        out[key] = float(v)
    return out


def export_shapes(calibration, folder) -> list[dict]:
    """Write the ParaView series of every protocol path with states of ``calibration`` (a
    :class:`~pipeline.calibration.potentials_file.Calibration` made with
    ``calibrate(keep_shapes=True)``) in ``folder`` (made if missing; files written
    atomically). Returns one dict per series: family, path, pvd (its path), n_states."""
    shapes = calibration.shapes
    if shapes is None:
        raise ValueError("export_shapes: the calibration kept no shapes (run calibrate(..., keep_shapes=True))")
    folder = Path(folder)
    out = []
    for fam in FAMILIES:
        columns = calibration.equilibria[fam]
        for path in shapes.paths[fam]:
            rows = list(path["rows"])
            if not rows:
                continue
            width = max(2, int(math.log10(len(rows))) + 1)
            name = path["name"]
            series = [SeriesState(k, f"{name}/state_{k:0{width}d}.vtu", shapes.states[fam][i].x,
                                  shapes.states[fam][i].constraints, _fields(columns, i, k))
                      for k, i in enumerate(rows)]
            written = write_state_series(folder, f"{name}.pvd", series, shapes.model, shapes.faces,
                                         shapes.rest_vertices, TIME_LABEL)
            out.append({"family": fam, "path": name, "pvd": str(written[-1]), "n_states": len(rows)})
    return out
