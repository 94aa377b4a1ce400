"""Measured data beside predictions: a CSV file with a commented header and named columns
(the Fischer & Korzeniewski 2015 files in ``data/`` are the examples), read into
:class:`Measurements` and grouped by condition (the outer viscosity η0 and a cluster of
shear rates), each group summarised by its median and quartiles.

Measurements of single cells scatter (donors differ); a prediction is compared with the
distribution of a group, not with one number: :func:`pipeline.scenes.report.tank_treading_numbers` says, per group,
whether the prediction lies between the measured quartiles.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: the quantities a file may hold, by column name: (quantity, units, long name)
QUANTITY_COLUMNS = {
    "f_over_shear_rate": ("tank_treading_frequency", "1",
                          "tank-treading frequency over shear rate, revolutions of a material point per unit strain"),
    "theta_deg": ("inclination_angle", "deg", "mean inclination angle of the tank-treading cell to the flow"),
}
SHEAR_RATE_COLUMN = "shear_rate_1_per_s"
OUTER_VISCOSITY_COLUMN = "eta_o_mPas"
#: an optional column naming the donor of each row (an integer label)
DONOR_COLUMN = "donor"
#: two shear rates belong to one group when they differ by less than this factor (the
#: digitised abscissae of one nominal rate scatter by a few per cent; nominal rates of a
#: protocol differ by ≥ 1.4×)
GROUP_RATIO = 1.25
_HEADER_VISCOSITY = re.compile(r"viscosity\s+([0-9]+(?:\.[0-9]*)?)\s*mPa", re.IGNORECASE)


#: the values a quantity column can hold, and what a value outside them usually means
_PLAUSIBLE = {
    "f_over_shear_rate": (0.0, 1.0, "revolutions per unit strain; a tank-treading cell turns at most ~0.1 "
                                    "per unit strain: values above 1 are f in Hz, not f/shear rate"),
    "theta_deg": (-90.0, 90.0, "the inclination in degrees"),
}


class MeasurementsError(ValueError):
    """A data file that cannot be read as measurements (the message says why)."""


@dataclass
class Measurements:
    """One data file: its quantity, the shear rate (s⁻¹) and outer viscosity η0 (mPa·s) of
    every row, the measured values (in ``units``), and the header (its source)."""

    path: Path
    quantity: str              # tank_treading_frequency | inclination_angle
    column: str
    units: str
    long_name: str
    shear_rate_per_s: np.ndarray
    outer_viscosity_mpas: np.ndarray
    values: np.ndarray
    header: list = field(default_factory=list)
    outer_viscosity_source: str = "column"
    #: the donor of every row (the column ``donor``), or None where the file names none
    donor: np.ndarray | None = None

    @property
    def name(self) -> str:
        return self.path.stem

    def groups(self) -> list["Group"]:
        """The rows grouped by η0 and by clusters of shear rate (:data:`GROUP_RATIO`)."""
        out = []
        for eta0 in sorted(set(self.outer_viscosity_mpas.tolist())):
            rows = np.flatnonzero(self.outer_viscosity_mpas == eta0)
            rows = rows[np.argsort(self.shear_rate_per_s[rows], kind="stable")]
            start = 0
            for k in range(1, len(rows) + 1):
                if k == len(rows) or self.shear_rate_per_s[rows[k]] > GROUP_RATIO * self.shear_rate_per_s[rows[k - 1]]:
                    out.append(Group.of(self, eta0, rows[start:k]))
                    start = k
        return out


@dataclass
class Group:
    """The measurements at one condition: η0 (mPa·s), the shear rates' median (s⁻¹), and
    the measured values' median and quartiles (25 %, 75 %)."""

    outer_viscosity_mpas: float
    shear_rate_per_s: float
    shear_rate_range: tuple
    n: int
    median: float
    q25: float
    q75: float
    rows: np.ndarray

    @classmethod
    def of(cls, m: Measurements, eta0: float, rows: np.ndarray) -> "Group":
        v = m.values[rows]
        g = m.shear_rate_per_s[rows]
        q25, med, q75 = np.percentile(v, [25, 50, 75])
        return cls(float(eta0), float(np.median(g)), (float(g.min()), float(g.max())), int(len(rows)),
                   float(med), float(q25), float(q75), rows)

    def as_dict(self) -> dict:
        return {"outer_viscosity_mpas": self.outer_viscosity_mpas, "shear_rate_per_s": self.shear_rate_per_s,
                "shear_rate_range_per_s": list(self.shear_rate_range), "n": self.n,
                "median": self.median, "q25": self.q25, "q75": self.q75}


def read_measurements(path, outer_viscosity_mpas: float | None = None) -> Measurements:
    """Read a data CSV: ``#`` header lines, then a line of column names, then numbers.

    The shear rate is the column ``shear_rate_1_per_s`` (s⁻¹); the quantity is the first
    column named in :data:`QUANTITY_COLUMNS` (``f_over_shear_rate``: f/γ̇ with f in
    revolutions per second; ``theta_deg``: the inclination in degrees). η0 comes from the
    column ``eta_o_mPas``, else from ``outer_viscosity_mpas``, else from a header line
    naming it ("… viscosity 28.9 mPa s"); the source is recorded. MeasurementsError with
    the file and the reason otherwise.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")    # -sig: a byte-order mark (Excel's CSV) is dropped
    except (OSError, UnicodeDecodeError) as exc:
        raise MeasurementsError(f"{path}: cannot read the data file ({exc})") from None
    lines = text.splitlines()
    header = [ln[1:].strip() for ln in lines if ln.startswith("#")]
    body = [ln for ln in lines if ln.strip() and not ln.startswith("#")]
    if len(body) < 2:
        raise MeasurementsError(f"{path}: no data rows after the header")
    names = [c.strip() for c in body[0].split(",")]
    seen = set()
    for n in names:
        if not n:
            raise MeasurementsError(f"{path}: a column has no name (the names are {names})")
        if n in seen:
            raise MeasurementsError(f"{path}: the column {n!r} appears twice; give each column once")
        seen.add(n)
    try:
        table = np.array([[float(x) for x in ln.split(",")] for ln in body[1:]], dtype=float)
    except ValueError as exc:
        raise MeasurementsError(f"{path}: a data row is not numbers ({exc})") from None
    if table.ndim != 2 or table.shape[1] != len(names):
        raise MeasurementsError(f"{path}: every row must have the {len(names)} columns {names}")
    if not np.all(np.isfinite(table)):
        raise MeasurementsError(f"{path}: a value is not finite")
    col = {n: table[:, i] for i, n in enumerate(names)}
    if SHEAR_RATE_COLUMN not in col:
        raise MeasurementsError(f"{path}: needs a column {SHEAR_RATE_COLUMN!r} (shear rate in 1/s); has {names}")
    quantity_col = next((c for c in names if c in QUANTITY_COLUMNS), None)
    if quantity_col is None:
        raise MeasurementsError(f"{path}: needs one of the columns {sorted(QUANTITY_COLUMNS)}; has {names}")
    if np.any(col[SHEAR_RATE_COLUMN] <= 0):
        raise MeasurementsError(f"{path}: shear rates must be > 0")
    eta0, source = _outer_viscosity(path, col, header, outer_viscosity_mpas)
    quantity, units, long_name = QUANTITY_COLUMNS[quantity_col]
    lo, hi, hint = _PLAUSIBLE[quantity_col]
    v = col[quantity_col]
    if np.any(v < lo) or np.any(v > hi):
        raise MeasurementsError(f"{path}: {quantity_col} ranges over {v.min():g} .. {v.max():g}; accepted "
                                f"{lo:g} .. {hi:g} ({hint})")
    donor = col.get(DONOR_COLUMN)
    return Measurements(path, quantity, quantity_col, units, long_name, col[SHEAR_RATE_COLUMN],
                        eta0, col[quantity_col], header, source, None if donor is None else donor.astype(int))


def read_data_files(paths, outer_viscosity_mpas: float | None = None, flag: str = "--data") -> list:
    """:func:`read_measurements` of every path; a file that cannot be read gives one
    ValueError naming ``flag`` and the file's reason."""
    out = []
    for path in paths:
        try:
            out.append(read_measurements(path, outer_viscosity_mpas))
        except ValueError as exc:
            raise ValueError(f"{flag} {exc}") from None
    return out


def _outer_viscosity(path, col, header, given):
    """η0 of every row and its source. The file's own statement (a column, else the header)
    wins; ``given`` is the fallback for files that state none, and a ``given`` value that
    contradicts the file's (by more than 0.5 %) is refused rather than silently used or
    ignored."""
    n = len(col[SHEAR_RATE_COLUMN])
    if given is not None and not (isinstance(given, (int, float)) and math.isfinite(given) and given > 0):
        raise MeasurementsError(f"outer_viscosity: must be a number > 0 mPa·s, got {given!r}")

    def conflict(stated, where):
        if given is not None and np.any(np.abs(np.asarray(stated) - given) > 5e-3 * given):
            raise MeasurementsError(
                f"{path}: the file states an outer viscosity of {_values_text(stated)} mPa·s ({where}), "
                f"the flag {given:g}; the flag is for files that state none: drop it, or correct the file")

    if OUTER_VISCOSITY_COLUMN in col:
        if np.any(col[OUTER_VISCOSITY_COLUMN] <= 0):
            raise MeasurementsError(f"{path}: {OUTER_VISCOSITY_COLUMN} must be > 0 mPa·s in every row")
        conflict(col[OUTER_VISCOSITY_COLUMN], f"column {OUTER_VISCOSITY_COLUMN}")
        return col[OUTER_VISCOSITY_COLUMN], "column"
    for line in header[:3]:
        m = _HEADER_VISCOSITY.search(line)
        if m:
            value = float(m.group(1))
            if not value > 0:
                raise MeasurementsError(f"{path}: the header states an outer viscosity of {m.group(1)} mPa·s; "
                                        f"it must be > 0")
            conflict([value], "header")
            return np.full(n, value), f"header: {line[:80]}"
    if given is not None:
        return np.full(n, float(given)), "given"
    raise MeasurementsError(f"{path}: no outer viscosity: give a column {OUTER_VISCOSITY_COLUMN!r} (mPa·s), "
                            f"or state it (outer_viscosity) where the file is named")


def _values_text(values) -> str:
    u = sorted(set(float(v) for v in np.asarray(values).ravel()))
    return ", ".join(f"{v:g}" for v in u[:4]) + (", ..." if len(u) > 4 else "")


__all__ = ["Measurements", "Group", "MeasurementsError", "read_measurements", "read_data_files",
           "QUANTITY_COLUMNS", "SHEAR_RATE_COLUMN", "OUTER_VISCOSITY_COLUMN", "GROUP_RATIO"]
