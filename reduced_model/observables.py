"""Observables of a run (spec 1.4): rotation frequencies with standard errors, the
regime with its confidence, the return map and the swinging statistics.

Conventions: a change of π of an angle is one rotation (a half-turn); frequencies are such
half-turns per unit t̃ = γ̇ t ("per γ̇"); multiply by γ̇* for half-turns per τ, halve for
revolutions (2π turns). θ decreases while the
cell tumbles and φ decreases while the membrane tank-treads, so the rotation counts
are of downward section crossings (θ = π/2 − nπ, φ = −mπ).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from reduced_model import events as _events, integrators as _int, steps as _steps
from reduced_model.simulate import Accuracy, Run, frequency_units, reduce_angles, run

#: the regimes a run is classified into (spec 1.4); else it is UNDETERMINED
REGIMES = ("TT", "TB", "locked", "intermittent")
#: the regime of a run that cannot be trusted (failed, measured nothing, did not settle);
#: ``Classification.undetermined_reason`` says why
UNDETERMINED = "undetermined"
#: a TT or TB orbit has settled when its swinging amplitudes (θ, α13) agree between the two
#: halves of the measurement to SETTLE_ABSOLUTE + SETTLE_RELATIVE × amplitude (rad, α13):
#: amplitudes are 10⁻⁵ … 10⁻¹, and 1 % is below every digit the tables print
SETTLE_ABSOLUTE = 1e-5
SETTLE_RELATIVE = 1e-2
#: largest p tried when looking for p:q locking on the return map
MAX_LOCK_PERIOD = 12
#: a p:q cycle is accepted when |φ_{n+p} − φ_n + qπ| stays below this (rad) on every
#: measured crossing; intermittent orbits slip by ~π within the run
LOCK_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Frequency:
    """Rotation frequency from section-crossing times: f = 1/T with T the slope of a
    least-squares fit of t_n against n; ``stderr`` from the fit's residuals (0 for an
    exactly periodic sequence, NaN with fewer than three crossings)."""

    value: float
    stderr: float
    crossings: int


def crossing_frequency(times: np.ndarray, fallback_rotations: float, duration: float) -> Frequency:
    """f from crossing times; 0 when no section was crossed; with one crossing, the
    lifted-angle estimate max(0, rotations)/duration."""
    n = times.size
    if n >= 3:
        idx = np.arange(n, dtype=float)
        coef, res, *_ = np.polyfit(idx, times, 1, full=True)
        period = coef[0]
        resid = times - np.polyval(coef, idx)
        dof = n - 2
        s2 = float(resid @ resid) / dof if dof > 0 else 0.0
        se_period = math.sqrt(s2 / float(((idx - idx.mean()) ** 2).sum()))
        return Frequency(1.0 / period, se_period / period ** 2, n)
    if n == 2:
        return Frequency(1.0 / (times[1] - times[0]), math.nan, n)
    if n == 0:  # no section crossed: the angle did not rotate in the measurement
        return Frequency(0.0, math.nan, n)
    f = max(0.0, fallback_rotations) / duration if duration > 0 else 0.0
    return Frequency(f, math.nan, n)


def return_map(run_: Run) -> np.ndarray:
    """φ_n (lifted, rad) at the successive crossings θ = π/2 − nπ (spec 1.4)."""
    return run_.events_of(_events.EV_THETA_SECTION)[:, 2].copy()


def detect_locking(phi_n: np.ndarray, max_period: int = MAX_LOCK_PERIOD,
                   tol: float = LOCK_TOLERANCE):
    """Smallest p ≤ max_period with φ_{n+p} = φ_n − qπ (q ≥ 1) on every crossing.

    Returns (p, q, residual) or None. Needs at least p + 3 crossings for period p.
    """
    for p in range(1, max_period + 1):
        if phi_n.size < p + 3:
            break
        d = phi_n[p:] - phi_n[:-p]
        q = int(round(-float(np.mean(d)) / math.pi))
        if q < 1:
            continue
        residual = float(np.max(np.abs(d + q * math.pi)))
        if residual < tol:
            g = math.gcd(p, q)
            return p // g, q // g, residual
    return None


def _wrapped_lag(t_from: np.ndarray, t_to: np.ndarray, period: float) -> float:
    """Mean of (t_to − t_from) over matched periods, wrapped into [−½, ½) of the period,
    as a fraction of the period (NaN when either list is empty)."""
    if t_from.size == 0 or t_to.size == 0 or not math.isfinite(period) or period <= 0:
        return math.nan
    lags = []
    for t in t_from:
        k = int(np.argmin(np.abs(t_to - t)))
        lag = (t_to[k] - t) / period
        lags.append(lag - math.floor(lag + 0.5))
    # average on the circle so that lags near ±½ do not cancel
    z = np.mean(np.exp(2j * math.pi * np.asarray(lags)))
    return float(np.angle(z) / (2 * math.pi))


@dataclass
class Classification:
    """Regime and observables of one run (spec 1.4). Frequencies are per γ̇."""

    regime: str
    ratio: list | None
    f_theta: float
    f_phi: float
    f_theta_stderr: float
    f_phi_stderr: float
    rotation_number: float          # f_theta / f_phi (NaN when f_phi = 0)
    rotation_number_stderr: float
    theta_rotations: int            # θ-section crossings counted
    phi_rotations: int              # φ-section crossings counted
    decided_by: str                 # "counts", "return map" or "B (no barrier)"
    swinging: dict = field(default_factory=dict)
    shear_rate: float = math.nan    # γ̇* (NaN when the model has none)
    lock_residual: float = math.nan
    method: str = ""
    status: str = "ok"
    n_steps: int = 0
    measured_time: float = 0.0
    settled: bool | None = None     # TT/TB: the swinging envelope is stationary (None: not measurable)
    envelope_change: float = math.nan  # see envelope_change(); ≤ SETTLE_ABSOLUTE when settled
    undetermined_reason: str = ""   # why the regime is "undetermined" (empty otherwise)

    @property
    def f_theta_per_tau(self) -> float:
        return self.f_theta * self.shear_rate

    @property
    def f_phi_per_tau(self) -> float:
        return self.f_phi * self.shear_rate

    def as_dict(self) -> dict:
        d = asdict(self)
        d["f_theta_per_tau"] = self.f_theta_per_tau
        d["f_phi_per_tau"] = self.f_phi_per_tau
        return d


def wrap_half_turn(angle: float) -> float:
    """An angle reduced into [−π/2, π/2) (θ and φ are defined modulo π)."""
    return (angle + 0.5 * math.pi) % math.pi - 0.5 * math.pi


def swinging_statistics(run_: Run, f_phi: float) -> dict:
    """Means (θ, φ reduced into [−π/2, π/2)) and peak-to-peak amplitudes of θ, φ, α13 over
    the measurement; in TT the
    period T_tt = 1/f_phi (φ advances by π per swing) and the lags
    t_Δ^max = t(α13 max) − t(θ max), t_Δ^min likewise, as fractions of T_tt."""
    s = run_.summary
    # Means of a bounded angle are reported in [−π/2, π/2): the equations are π-periodic,
    # and a cell that tumbled during the transient swings about θ_tt − nπ.
    stats = {
        "theta_mean": wrap_half_turn(float(s[_int.S_MEAN_THETA])),
        "theta_amplitude": float(s[_int.S_MAX_THETA] - s[_int.S_MIN_THETA]),
        "phi_mean": wrap_half_turn(float(s[_int.S_MEAN_PHI])),
        "phi_amplitude": float(s[_int.S_MAX_PHI] - s[_int.S_MIN_PHI]),
        "alpha13_mean": float(s[_int.S_MEAN_ALPHA]),
        "alpha13_amplitude": float(s[_int.S_MAX_ALPHA] - s[_int.S_MIN_ALPHA]),
        "alpha13_max": float(s[_int.S_MAX_ALPHA]),
        "alpha13_min": float(s[_int.S_MIN_ALPHA]),
    }
    period = 1.0 / f_phi if f_phi > 0 else math.nan
    stats["T_tt"] = period
    t_th_max = run_.events_of(_events.EV_THETA_MAX)[:, 0]
    t_th_min = run_.events_of(_events.EV_THETA_MIN)[:, 0]
    t_al_max = run_.events_of(_events.EV_ALPHA_MAX)[:, 0]
    t_al_min = run_.events_of(_events.EV_ALPHA_MIN)[:, 0]
    stats["t_delta_max"] = _wrapped_lag(t_th_max, t_al_max, period)
    stats["t_delta_min"] = _wrapped_lag(t_th_min, t_al_min, period)
    return stats


def envelope_change(run_: Run) -> float:
    """How much the swinging envelope still changes within the measurement: the
    peak-to-peak amplitudes of θ (when it swings) and of α13 over the first and the second
    half of the measurement, from their extrema events; returns the largest
    |A₂ − A₁| − SETTLE_RELATIVE · max(A₁, A₂) (rad or α13 units; ≤ SETTLE_ABSOLUTE when
    settled). A decaying transient (a relaxation slower than the transient) shrinks
    between the halves; a stationary orbit — periodic or quasi-periodic — does not. NaN
    when no variable has at least two maxima and two minima in each half."""
    t0, t1 = run_.t_start, run_.t_end
    mid = 0.5 * (t0 + t1)
    worst = math.nan
    for kmax, kmin, col in ((_events.EV_THETA_MAX, _events.EV_THETA_MIN, 1), (_events.EV_ALPHA_MAX, _events.EV_ALPHA_MIN, 3)):
        hi, lo = run_.events_of(kmax), run_.events_of(kmin)
        amps = []
        for a, b in ((t0, mid), (mid, t1 + 1e-12)):
            h = hi[(hi[:, 0] >= a) & (hi[:, 0] < b), col]
            m = lo[(lo[:, 0] >= a) & (lo[:, 0] < b), col]
            if h.size < 2 or m.size < 2:
                break
            amps.append(float(h.max() - m.min()))
        if len(amps) == 2:
            change = abs(amps[1] - amps[0]) - SETTLE_RELATIVE * max(amps)
            worst = change if math.isnan(worst) else max(worst, change)
    return worst


def undetermined(c: Classification, reason: str) -> Classification:
    """The classification ``c`` marked undetermined (its measured numbers kept for a look,
    the regime not to be trusted), with the reason."""
    from dataclasses import replace

    return replace(c, regime=UNDETERMINED, ratio=None, undetermined_reason=reason)


#: without a barrier a cell with B within this (relative) of 1 sits on the KS boundary, the
#: saddle-node where θ settles at 0: it tank-treads (regime maps at η_eff* = η_c* put every
#: U_e = 0 point there, and rounding moved them between TT and TB from one CPU to another)
B_BOUNDARY_RTOL = 1e-9


def _decide_regime(run_: Run, ft, fp, th_events, d_theta, d_phi):
    """The regime of :func:`classify_run` and what decided it: (regime, ratio,
    lock_residual, decided_by, f_θ, f_φ), the frequencies those of whole locked cycles when
    the run is locked."""
    model = run_.model
    theta_rot = ft.crossings >= 2
    phi_rot = fp.crossings >= 2
    ratio = None
    lock_residual = math.nan
    decided_by = "counts"
    if not model.has_barrier and hasattr(model, "factors"):
        b = float(model.factors.B)
        # B = 1 is the KS saddle-node: θ settles at 0 (the limit of the TT branch), and a B
        # that rounding puts a few ulp below 1 must not make it tumble on one CPU only
        regime = "TT" if b >= 1.0 - B_BOUNDARY_RTOL else "TB"
        decided_by = "B (no barrier)"
    elif theta_rot and phi_rot:
        lock = detect_locking(return_map(run_))
        decided_by = "return map"
        if lock is not None:
            regime = "locked"
            ratio = [lock[0], lock[1]]
            lock_residual = lock[2]
            # time whole cycles: p θ-rotations and q φ-rotations per period of the cycle
            n_cycles = (th_events.shape[0] - 1) // lock[0]
            period = (th_events[n_cycles * lock[0], 0] - th_events[0, 0]) / n_cycles
            ft = Frequency(lock[0] / period, ft.stderr, ft.crossings)
            fp = Frequency(lock[1] / period, fp.stderr, fp.crossings)
        else:
            regime = "intermittent"
    elif theta_rot:
        regime = "TB"
    elif phi_rot:
        regime = "TT"
    else:  # neither completed two rotations: the faster-drifting angle decides
        regime = "TT" if abs(d_phi) >= abs(d_theta) else "TB"
        decided_by = "drift (no complete rotation: extend t_measure)"
    return regime, ratio, lock_residual, decided_by, ft, fp


def _rotation_number(ft, fp):
    """ρ = f_θ/f_φ and its standard error (NaN when φ does not rotate)."""
    if fp.value > 0:
        rho = ft.value / fp.value
        terms = [(f.stderr / f.value) ** 2 for f in (ft, fp) if f.value > 0]
        rho_se = rho * math.sqrt(sum(terms)) if terms and all(map(math.isfinite, terms)) else math.nan
    else:
        rho, rho_se = math.nan, math.nan
    return rho, rho_se


def classify_run(run_: Run) -> Classification:
    """Regime of a finished run (spec 1.4).

    - no barrier (U_e = 0): decided by B (TT for B > 1, TB for B < 1), because φ then
      drifts even while the cell tumbles;
    - θ rotates and φ stays bounded: TB; φ rotates and θ bounded: TT;
    - both rotate: p:q locked when the θ-section return map has a p-cycle
      φ_{n+p} = φ_n − qπ, otherwise intermittent.
    A rotating angle is one whose section was crossed at least twice in the measurement.
    """
    model = run_.model
    s = run_.summary
    duration = run_.duration
    th_events = run_.events_of(_events.EV_THETA_SECTION)
    ph_events = run_.events_of(_events.EV_PHI_SECTION)
    d_theta = (s[_int.S_THETA_START] - run_.y_final[0]) / math.pi
    d_phi = (s[_int.S_PHI_START] - run_.y_final[1]) / math.pi
    ft = crossing_frequency(th_events[:, 0], d_theta, duration)
    fp = crossing_frequency(ph_events[:, 0], d_phi, duration)
    regime, ratio, lock_residual, decided_by, ft, fp = _decide_regime(run_, ft, fp, th_events, d_theta, d_phi)
    if regime == "TB" and th_events.shape[0] >= 2 and ph_events.shape[0] >= 1:
        # φ drifting while the cell tumbles crosses its sections irregularly; its mean
        # rate over whole tumbling periods (θ's clock) is exact when U_e = 0, where
        # dφ/dt̃ depends on θ alone
        span = th_events[-1, 0] - th_events[0, 0]
        fp = Frequency(max(0.0, -(th_events[-1, 2] - th_events[0, 2]) / math.pi / span),
                       fp.stderr, fp.crossings)
    rho, rho_se = _rotation_number(ft, fp)
    swing = swinging_statistics(run_, fp.value)
    # a rotating angle has no swing: its mean and peak-to-peak are not reported
    if ft.crossings >= 2 or regime in ("locked", "intermittent"):
        swing["theta_mean"] = swing["theta_amplitude"] = math.nan
    if fp.crossings >= 2 or regime in ("locked", "intermittent"):
        swing["phi_mean"] = swing["phi_amplitude"] = math.nan
    if regime != "TT":
        swing["T_tt"] = swing["t_delta_max"] = swing["t_delta_min"] = math.nan
    drift = envelope_change(run_) if regime in ("TT", "TB") else math.nan
    settled = None if math.isnan(drift) else bool(drift <= SETTLE_ABSOLUTE)
    out = Classification(
        regime=regime, ratio=ratio, f_theta=ft.value, f_phi=fp.value,
        f_theta_stderr=ft.stderr, f_phi_stderr=fp.stderr,
        rotation_number=rho, rotation_number_stderr=rho_se,
        theta_rotations=ft.crossings, phi_rotations=fp.crossings, decided_by=decided_by,
        swinging=swing, shear_rate=frequency_units(model),
        lock_residual=lock_residual, method=run_.method_name,
        status=_steps.STATUS_MESSAGES[run_.status], n_steps=int(s[_int.S_N_STEPS]),
        measured_time=duration, settled=settled, envelope_change=drift)
    if run_.status != _steps.STATUS_OK:
        return undetermined(out, f"the integration failed ({out.status})")
    if not duration > 0:
        return undetermined(out, "nothing was measured (measurement time 0)")
    if not (np.all(np.isfinite(run_.y_final)) and math.isfinite(ft.value) and math.isfinite(fp.value)):
        return undetermined(out, "the final state or the frequencies are not finite")
    return out


def near_rational(rho: float, max_period: int = MAX_LOCK_PERIOD, rel_tol: float = 2e-3):
    """(p, q) with p ≤ max_period and |ρ q/p − 1| < rel_tol, the smallest such p, or None."""
    if not (math.isfinite(rho) and rho > 0):
        return None
    for p in range(1, max_period + 1):
        q = round(p / rho)
        if q >= 1 and abs(rho * q / p - 1.0) < rel_tol:
            return p, q
    return None


def _frequency_rel_stderr(c: Classification) -> float:
    """Largest relative standard error of the rotating angles' frequencies (inf when a
    rotating angle has too few crossings for one)."""
    worst = 0.0
    for f, se in ((c.f_theta, c.f_theta_stderr), (c.f_phi, c.f_phi_stderr)):
        if f > 0:
            worst = max(worst, se / f if math.isfinite(se) else math.inf)
    return worst


def next_run(c: Classification, accuracy: Accuracy) -> Accuracy | None:
    """The settings of a point's next run from its final state, or None when it is done
    (the rule :func:`classify` and the sweeps share). Only intermittent runs go on:

    - rotation number within 0.2 % of a ratio p/q (p ≤ 12): it may still be approaching
      the locked cycle (multiplier close to 1): a transient four times longer (else none:
      the run continues from its final state, already past its transient);
    - with ``accuracy.frequency_rtol`` > 0, a frequency whose standard error exceeds that
      relative value: also a measurement four times longer (an intermittent orbit's mean
      frequency converges like 1/T).
    """
    if c.regime in ("TT", "TB") and c.settled is False:
        # still relaxing onto its cycle: a longer transient, from where it is
        return accuracy.but(t_transient=max(4.0 * accuracy.t_transient, 100.0))
    if c.regime != "intermittent":
        return None
    approaching = near_rational(c.rotation_number) is not None
    imprecise = accuracy.frequency_rtol > 0 and _frequency_rel_stderr(c) > accuracy.frequency_rtol
    if not (approaching or imprecise):
        return None
    nxt = accuracy.but(t_transient=max(4.0 * accuracy.t_transient, 100.0) if approaching else 0.0)
    if imprecise:
        sections = 4 * int(accuracy.stop_sections)
        nxt = nxt.but(t_measure=4.0 * accuracy.t_measure, stop_sections=sections,
                      max_events=max(int(accuracy.max_events), 8 * sections))
    return nxt


def classify(model, accuracy: Accuracy = Accuracy(), initial=None, extensions: int = 3) -> Classification:
    """Integrate ``model`` and classify its regime (spec 1.4).

    Runs that are not done (:func:`next_run`: an intermittent run near a ratio p/q, which
    may still be approaching a locked cycle, or whose frequency is not yet known to
    ``accuracy.frequency_rtol``) are continued from their final state, up to
    ``extensions`` times; the result says how long it ran in all (``measured_time`` is
    the last measurement).
    """
    last = run(model, accuracy, reduce_angles(initial))
    result = classify_run(last)
    current = accuracy
    for _ in range(int(extensions)):
        current = next_run(result, current)
        if current is None:
            break
        last = run(model, current, last.y_final)
        result = classify_run(last)
    return settled_or_undetermined(result)


def settled_or_undetermined(c: Classification) -> Classification:
    """After the extensions: a TT or TB run whose returns still drift is undetermined, and so
    is one decided by drift alone — a regime needs at least one full rotation of the angle
    it names (θ for TB, φ for TT) measured; a locked cell looks like either in a short
    measurement."""
    if c.regime in ("TT", "TB") and c.decided_by.startswith("drift"):
        angle = "θ" if c.regime == "TB" else "φ"
        return undetermined(c, f"no full rotation of {angle} (nor of the other angle) was measured in "
                               f"t_measure = {c.measured_time:g}; raise t_measure")
    if c.regime in ("TT", "TB") and c.settled is False:
        return undetermined(c, f"did not settle: its swinging amplitude still changes by {c.envelope_change:.2g} "
                               f"beyond 1 % between the halves of the measurement after the longest transient; "
                               f"raise t_transient")
    return c


__all__ = ["REGIMES", "UNDETERMINED", "SETTLE_ABSOLUTE", "MAX_LOCK_PERIOD", "LOCK_TOLERANCE",
           "Frequency", "crossing_frequency", "return_map", "detect_locking",
           "Classification", "wrap_half_turn", "swinging_statistics", "envelope_change",
           "undetermined", "classify_run", "near_rational", "next_run", "classify",
           "settled_or_undetermined", "B_BOUNDARY_RTOL"]
