"""The result of a sweep (spec 1.4 phase diagrams): :class:`SweepResult`, arrays over the
grid — regime codes (:data:`REGIME_CODES`), the ratio p, q of locked states (0 elsewhere),
f_θ, f_φ (rotations, i.e. half-turns or changes of π, per unit t̃ = γ̇t, "per γ̇") with standard errors, the rotation number
f_θ/f_φ with its standard error, rotation counts, swinging statistics, final states and
integrator status — and :class:`SweepChunk`, one finished chunk of a sweep.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from reduced_model import steps as _steps
from reduced_model.adaptive import NOT_COMPUTED, labels_of

#: integer codes of the regimes in a SweepResult (−1: the integration failed)
REGIME_CODES = {"TT": 0, "TB": 1, "locked": 2, "intermittent": 3}
REGIME_FAILED = -1
REGIME_NAMES = {v: k for k, v in REGIME_CODES.items()}
#: swinging statistics kept per point (keys of Classification.swinging)
SWINGING_KEYS = ("theta_mean", "theta_amplitude", "phi_mean", "phi_amplitude",
                 "alpha13_mean", "alpha13_amplitude", "alpha13_max", "alpha13_min",
                 "T_tt", "t_delta_max", "t_delta_min")
_FLOAT_FIELDS = ("f_theta", "f_phi", "f_theta_stderr", "f_phi_stderr", "rotation_number",
                 "rotation_number_stderr", "lock_residual", "measured_time")
_SECTION_FIELDS = ("section_phi", "section_theta")
_INT_FIELDS = ("theta_rotations", "phi_rotations", "n_steps")


@dataclass
class SweepResult:
    """Classifications of a set of points, as arrays of a common ``shape``.

    regime : int8 codes (REGIME_CODES, −1 failed); ratio_p, ratio_q : int (0 unless
    locked); f_theta, f_phi (per γ̇) and their stderrs; rotation_number (f_θ/f_φ) and its
    stderr; theta_rotations, phi_rotations : section crossings counted; swinging :
    dict of arrays (SWINGING_KEYS); y_final : shape + (3,); status : integrator status;
    shear_rate : γ̇* of each point (NaN for U_e models); inferred : True where an adaptive
    sweep did not compute the point but took its regime and ratio from the settled cell
    around it (:mod:`reduced_model.adaptive`; its rotation number follows from the label —
    0 in TT, p/q when locked — its other fields are NaN, status −1);
    coords : grid axes by name (for grid sweeps); seconds : wall time.
    """

    shape: tuple
    regime: np.ndarray
    ratio_p: np.ndarray
    ratio_q: np.ndarray
    f_theta: np.ndarray
    f_phi: np.ndarray
    f_theta_stderr: np.ndarray
    f_phi_stderr: np.ndarray
    rotation_number: np.ndarray
    rotation_number_stderr: np.ndarray
    lock_residual: np.ndarray
    measured_time: np.ndarray
    section_phi: np.ndarray
    section_theta: np.ndarray
    theta_rotations: np.ndarray
    phi_rotations: np.ndarray
    n_steps: np.ndarray
    swinging: dict
    y_final: np.ndarray
    status: np.ndarray
    shear_rate: np.ndarray
    inferred: np.ndarray
    coords: dict = field(default_factory=dict)
    continuation: str | None = None
    seconds: float = 0.0

    @classmethod
    def empty(cls, shape) -> "SweepResult":
        shape = tuple(int(s) for s in shape)
        nan = lambda: np.full(shape, np.nan)  # noqa: E731
        return cls(shape=shape,
                   regime=np.full(shape, REGIME_FAILED, dtype=np.int8),
                   ratio_p=np.zeros(shape, dtype=np.int32), ratio_q=np.zeros(shape, dtype=np.int32),
                   **{k: nan() for k in _FLOAT_FIELDS + _SECTION_FIELDS},
                   **{k: np.zeros(shape, dtype=np.int64) for k in _INT_FIELDS},
                   swinging={k: nan() for k in SWINGING_KEYS},
                   y_final=np.full(shape + (3,), np.nan),
                   status=np.full(shape, -1, dtype=np.int8), shear_rate=nan(),
                   inferred=np.zeros(shape, dtype=bool))

    def arrays(self):
        for name in ("regime", "ratio_p", "ratio_q", *_FLOAT_FIELDS, *_SECTION_FIELDS,
                     *_INT_FIELDS, "y_final", "status", "shear_rate", "inferred"):
            yield name, getattr(self, name)
        for k, v in self.swinging.items():
            yield "swinging/" + k, v

    def set_flat(self, flat_indices: np.ndarray, part: "SweepResult") -> None:
        """Copy a flat chunk (from :func:`iter_sweep`) into this result."""
        for name, arr in self.arrays():
            src = part.swinging[name.split("/", 1)[1]] if name.startswith("swinging/") else getattr(part, name)
            if name == "y_final":
                arr.reshape(-1, 3)[flat_indices] = src.reshape(-1, 3)
            else:
                arr.reshape(-1)[flat_indices] = src.reshape(-1)

    def reshaped(self, shape) -> "SweepResult":
        out = SweepResult.empty(shape)
        out.set_flat(np.arange(int(np.prod(shape))), self)
        out.coords, out.continuation, out.seconds = self.coords, self.continuation, self.seconds
        return out

    def labels(self) -> np.ndarray:
        """Integer label per point (regime and p:q; :func:`reduced_model.adaptive.labels_of`),
        adaptive.NOT_COMPUTED where the point was neither computed nor inferred."""
        lab = labels_of(self.regime, self.ratio_p, self.ratio_q)
        return np.where((self.status < 0) & ~self.inferred, NOT_COMPUTED, lab)

    @property
    def regime_names(self) -> np.ndarray:
        """Regime names as an object array ('failed' for −1)."""
        names = np.empty(self.shape, dtype=object)
        for code in np.unique(self.regime):
            names[self.regime == code] = REGIME_NAMES.get(int(code), "failed")
        return names

    @property
    def f_theta_per_tau(self) -> np.ndarray:
        return self.f_theta * self.shear_rate

    @property
    def f_phi_per_tau(self) -> np.ndarray:
        return self.f_phi * self.shear_rate

    def as_dict(self) -> dict:
        d = {name.replace("swinging/", "swinging_"): arr for name, arr in self.arrays()}
        d["regime_names"] = self.regime_names
        d["shape"] = list(self.shape)
        d["coords"] = {k: np.asarray(v) for k, v in self.coords.items()}
        d["continuation"] = self.continuation
        d["seconds"] = self.seconds
        return d

    def same_as(self, other: "SweepResult") -> bool:
        """Bitwise equality of every array (NaN equal to NaN)."""
        if self.shape != other.shape:
            return False
        for (name, a), (_, b) in zip(self.arrays(), other.arrays()):
            if not np.array_equal(a, b, equal_nan=np.issubdtype(a.dtype, np.floating)):
                return False
        return True


@dataclass
class SweepChunk:
    """One finished chunk: ``indices`` are flat indices into the sweep's grid, ``result``
    a flat SweepResult of the same length, ``done``/``total`` points so far."""

    indices: np.ndarray
    result: SweepResult
    done: int
    total: int


def fill_from_classification(res: SweepResult, i: int, c, status: int) -> None:
    """Store classification ``c`` of point i (and its integrator ``status``) into ``res``."""
    res.regime[i] = REGIME_CODES.get(c.regime, REGIME_FAILED) if status == _steps.STATUS_OK else REGIME_FAILED
    if c.ratio is not None:
        res.ratio_p[i], res.ratio_q[i] = c.ratio
    for k in _FLOAT_FIELDS:
        getattr(res, k)[i] = getattr(c, k)
    for k in _INT_FIELDS:
        getattr(res, k)[i] = getattr(c, k)
    for k in SWINGING_KEYS:
        res.swinging[k][i] = c.swinging.get(k, math.nan)
    res.status[i] = status
    res.shear_rate[i] = c.shear_rate


__all__ = ["REGIME_CODES", "REGIME_FAILED", "REGIME_NAMES", "SWINGING_KEYS", "SweepResult",
           "SweepChunk", "fill_from_classification"]
