"""Searches on section maps: locking-window edges and the TB/TT transitions (spec 1.4).

Everything here is root finding on a section map of the flow, never counting over long
runs (counts are used only to *check* the results):

- **θ-section map** (spec 1.4, the return map): start at (θ = π/2, φ[, α13]) and
  integrate to the p-th downward crossing of θ = π/2 − nπ, i.e. the first passage below
  θ = π/2 − pπ. A p:q cycle (f_θ : f_φ = p : q, φ_{n+p} = φ_n − qπ on the lifted angle)
  is a root of

      G(φ) = φ_p(φ) − φ + qπ,

  which is π-periodic in φ. The TB cycle of the deformable cell is the case p = 1, q = 0.
- **φ-section map**: start at (θ, φ = 0[, α13]) and integrate to the first passage below
  φ = −qπ; a cycle on which θ falls by pπ per q membrane rotations is a root of
  H(θ) = θ_q(θ) − θ + pπ. The TT cycle (θ bounded) is p = 0, q = 1.

For the deformable cell the map acts on (φ, α13) (resp. (θ, α13)). The α13 equation
contracts strongly over one rotation (its relaxation rate A0 F1''/γ̇* is 10–10³ per
1/γ̇ while a rotation lasts 10–100/γ̇), so for each φ the periodic α13* is found by
iterating α13 ← α13_p(φ, α13) (with Aitken acceleration); the cycles are exactly the
roots of the reduced function G(φ) = φ_p(φ, α13*(φ)) − φ + qπ, and by the implicit-
function theorem a saddle-node of the 2D map is a double root of this G.

**Saddle-node edges.** Cycles of one ratio exist where min_φ G ≤ 0 ≤ max_φ G. Where φ
turns too fast relative to θ (the tank-treading side) G < 0 for every φ; where it turns
too slowly (the tumbling side) G > 0. An edge is therefore a zero, in the control
parameter, of max_φ G (entering from the tank-treading side) or of min_φ G (entering
from the tumbling side). The extremum over φ is taken on a uniform grid over one period
and refined by Brent's method around the best grid point; the parameter edge is found by
``scipy.optimize.brentq`` to the caller's absolute tolerance.

Where the flow never reaches the target section (pure TT for the θ-section map; TB for
the φ-section map) the run is stopped as soon as the other angle has turned by one π
more than the cycle needs, and the function is clipped to −π: only its sign matters
there.

Time is t̃ = γ̇ t; angles in radians; U_e is the reduced barrier E0* c0/(γ̇* V*).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field

import numba
import numpy as np
from scipy.optimize import brentq, minimize_scalar

from reduced_model import integrators as _int
from reduced_model.models import DeformableModel, FixedShapeModel, require_finite
from reduced_model.rhs import MODEL_DEFORMABLE, PD_ALPHA_MAX
from reduced_model.simulate import Accuracy, choose_method

# --- section-map kernel ---------------------------------------------------------------
SECTION_THETA = 0   # start on θ = π/2, stop at the first passage below θ = π/2 − pπ
SECTION_PHI = 1     # start on φ = 0, stop at the first passage below φ = −qπ

MAP_CROSSED = 0     # the target section was reached (value exact)
MAP_CLIPPED = 1     # the other angle ran past its cap first (value clipped to −π)
MAP_TIMEOUT = 2     # neither within t_max (value NaN)
MAP_FAILED = 3      # the integrator failed (value NaN)

#: value a clipped map returns (only its sign is meaningful)
CLIPPED_VALUE = -math.pi


@numba.njit(cache=True, error_model="numpy")
def section_passage(model, p, y0, comp, level, cap_comp, cap_level, t_max, method, h_init,
                    rtol, atol, h_max, max_steps, y_out):
    """Integrate from y0 until y[comp] first falls below ``level`` (located exactly on the
    method's solution, as in :func:`integrators.integrate_observed`), or y[cap_comp] falls
    below ``cap_level``, or t̃ exceeds t_max.

    y0, y_out : (3,) states (θ, φ, α13). Returns (status MAP_*, t̃ at the stop).
    """
    K, V, jac, lu = _int._new_work()
    y = V[3]
    f = V[4]
    ynew = V[5]
    fnew = V[6]
    out = np.empty(3)
    fout = np.empty(3)
    counters = np.zeros(2, dtype=np.int64)
    for j in range(3):
        y[j] = y0[j]
    _int.rhs(model, y, p, f)
    t = 0.0
    h = min(h_init, h_max)
    steps = 0
    while True:
        if steps >= max_steps or t >= t_max:
            for j in range(3):
                y_out[j] = y[j]
            return MAP_TIMEOUT, t
        h_taken, h_next, st = _int.advance(method, model, p, y, f, h, h_max, rtol, atol,
                                           K, V, jac, lu, ynew, fnew, counters)
        if st != _int.STATUS_OK or not (np.isfinite(ynew[0]) and np.isfinite(ynew[1])
                                        and np.isfinite(ynew[2])):
            for j in range(3):
                y_out[j] = np.nan
            return MAP_FAILED, t
        steps += 1
        if ynew[comp] < level:
            tau = _int._locate_level(method, model, p, y, f, ynew, h_taken, comp, level,
                                     K, V, jac, lu, out, fout)
            for j in range(3):
                y_out[j] = out[j]
            y_out[comp] = level
            return MAP_CROSSED, t + tau
        if ynew[cap_comp] < cap_level:
            for j in range(3):
                y_out[j] = ynew[j]
            return MAP_CLIPPED, t + h_taken
        t += h_taken
        for j in range(3):
            y[j] = ynew[j]
            f[j] = fnew[j]
        h = h_next


@numba.njit(cache=True, error_model="numpy")
def cycle_function(model, p, section, start, alpha_guess, n_theta, n_phi, t_max, method,
                   h_init, rtol, atol, h_max, max_steps, alpha_tol, max_alpha_iter, result):
    """Value of the cycle function at one start point of a section (see module doc).

    section SECTION_THETA: start (π/2, start, α13), G = φ_end − start + n_phi π after the
    first passage below θ = π/2 − n_theta π. SECTION_PHI: start (start, 0, α13),
    H = θ_end − start + n_theta π after the first passage below φ = −n_phi π.
    For the deformable model (model == MODEL_DEFORMABLE) α13 is iterated to its periodic
    value (|Δα13| < alpha_tol, at most max_alpha_iter maps, Aitken-accelerated).

    result : (4,) output [value, α13* at the start, t̃ of the passage, status MAP_*].
    """
    y0 = np.zeros(3)
    y1 = np.zeros(3)
    if section == SECTION_THETA:
        y0[0] = 0.5 * np.pi
        y0[1] = start
        comp = 0
        level = 0.5 * np.pi - n_theta * np.pi
        cap_comp = 1
        cap_level = start - (n_phi + 1) * np.pi
    else:
        y0[0] = start
        y0[1] = 0.0
        comp = 1
        level = -n_phi * np.pi
        cap_comp = 0
        cap_level = start - (n_theta + 1) * np.pi
    alpha = alpha_guess if model == MODEL_DEFORMABLE else 0.0
    a_hist0 = 0.0
    a_hist1 = 0.0
    status = MAP_CROSSED
    t_pass = 0.0
    for it in range(max_alpha_iter if model == MODEL_DEFORMABLE else 1):
        y0[2] = alpha
        status, t_pass = section_passage(model, p, y0, comp, level, cap_comp, cap_level,
                                         t_max, method, h_init, rtol, atol, h_max,
                                         max_steps, y1)
        if status != MAP_CROSSED or model != MODEL_DEFORMABLE:
            break
        new_alpha = y1[2]
        if abs(new_alpha - alpha) < alpha_tol:
            break
        # Aitken Δ² on every third iterate (the α13 map is a strong contraction)
        if it % 3 == 2:
            d1 = a_hist1 - a_hist0
            d2 = new_alpha - a_hist1
            den = d2 - d1
            if den != 0.0 and abs(d2) < abs(d1):
                cand = new_alpha - d2 * d2 / den
                if abs(cand) < 0.99 * p[PD_ALPHA_MAX]:  # stay inside |α13| < α13_max
                    new_alpha = cand
        a_hist0 = a_hist1
        a_hist1 = new_alpha
        alpha = new_alpha
    result[1] = alpha
    result[2] = t_pass
    result[3] = status
    if status == MAP_CROSSED:
        if section == SECTION_THETA:
            result[0] = y1[1] - start + n_phi * np.pi
        else:
            result[0] = y1[0] - start + n_theta * np.pi
    elif status == MAP_CLIPPED:
        result[0] = -np.pi
    else:
        result[0] = np.nan


@numba.njit(cache=True, error_model="numpy")
def cycle_function_grid(model, p, section, starts, alpha_guess, n_theta, n_phi, t_max,
                        method, h_init, rtol, atol, h_max, max_steps, alpha_tol,
                        max_alpha_iter, results):
    """:func:`cycle_function` at every start of ``starts`` (n,), in order; the periodic
    α13* of each point seeds the next. results : (n, 4) output."""
    guess = alpha_guess
    row = np.empty(4)
    for i in range(starts.shape[0]):
        cycle_function(model, p, section, starts[i], guess, n_theta, n_phi, t_max, method,
                       h_init, rtol, atol, h_max, max_steps, alpha_tol, max_alpha_iter, row)
        for j in range(4):
            results[i, j] = row[j]
        if row[3] == MAP_CROSSED:
            guess = row[1]


# --- Python layer ---------------------------------------------------------------------
@dataclass(frozen=True)
class MapSettings:
    """Settings of the section-map searches.

    ``rtol``/``atol``: integrator tolerances (DOP853 unless the model is stiff, see
    :func:`simulate.choose_method`); ``n_grid``: start points over one period of the
    section for the extremum search; ``start_tol``: Brent tolerance of the extremum's
    position (rad; its value is then exact to ~G''·start_tol²); ``t_max``: longest single
    passage (1/γ̇); ``alpha_tol``: convergence of the periodic α13*.
    """

    rtol: float = 1e-11
    atol: float = 1e-13
    h_init: float = 0.05
    h_max: float = 1.0
    n_grid: int = 24
    start_tol: float = 1e-7
    t_max: float = 5.0e4
    max_steps: int = 20_000_000
    alpha_tol: float = 1e-13
    max_alpha_iter: int = 40

    def __post_init__(self):
        for name in ("rtol", "atol", "h_init", "h_max", "start_tol", "t_max", "alpha_tol"):
            require_finite(name, getattr(self, name), positive=True)
        if int(self.n_grid) < 4:
            raise ValueError(f"n_grid must be >= 4; got {self.n_grid}")


@dataclass
class Extremum:
    """Extremum of a cycle function over one period of its section.

    value (rad), start (rad, position on the section in [0, π)), alpha13 (periodic α13*
    there; 0 for a fixed shape), n_roots: sign changes of the function on the grid (the
    number of cycles of the ratio that cut the section, stable and unstable together).
    """

    value: float
    start: float
    alpha13: float
    n_roots: int
    grid_values: np.ndarray = field(repr=False, default=None)


class CycleFunction:
    """G (SECTION_THETA) or H (SECTION_PHI) of a model with its parameter vector."""

    def __init__(self, model, section: int, n_theta: int, n_phi: int,
                 settings: MapSettings = MapSettings()):
        self.model = model
        self.section = int(section)
        self.n_theta = int(n_theta)
        self.n_phi = int(n_phi)
        self.settings = settings
        self.params = model.params()
        self.method, _ = choose_method(model, Accuracy(method="auto"))
        self.alpha_seed = 0.0

    def _call_args(self):
        s = self.settings
        return (float(s.t_max), self.method, float(s.h_init), float(s.rtol), float(s.atol),
                float(s.h_max), int(s.max_steps), float(s.alpha_tol), int(s.max_alpha_iter))

    def values(self, starts: np.ndarray) -> np.ndarray:
        """(n, 4) rows [value, α13*, t̃ of passage, status] at the starts (rad)."""
        starts = np.ascontiguousarray(starts, dtype=float)
        out = np.empty((starts.size, 4))
        cycle_function_grid(self.model.code, self.params, self.section, starts,
                            float(self.alpha_seed), self.n_theta, self.n_phi,
                            *self._call_args(), out)
        return out

    def value(self, start: float) -> tuple[float, float, int]:
        row = np.empty(4)
        cycle_function(self.model.code, self.params, self.section, float(start),
                       float(self.alpha_seed), self.n_theta, self.n_phi, *self._call_args(),
                       row)
        return float(row[0]), float(row[1]), int(row[3])

    def extremum(self, kind: str) -> Extremum:
        """Largest (kind='max') or smallest ('min') value over one period of starts."""
        n = int(self.settings.n_grid)
        starts = np.arange(n) * (math.pi / n)
        rows = self.values(starts)
        vals = rows[:, 0]
        status = rows[:, 3]
        if np.any(status >= MAP_TIMEOUT):
            bad = int(np.argmax(status >= MAP_TIMEOUT))
            why = "t_max reached" if status[bad] == MAP_TIMEOUT else "integration failed"
            raise RuntimeError(f"section map at start {starts[bad]:.6g} rad: {why} "
                               f"(model {self.model!r})")
        sign = 1.0 if kind == "max" else -1.0
        i = int(np.argmax(sign * vals))
        crossed = status == MAP_CROSSED
        if crossed.any():
            self.alpha_seed = float(rows[np.argmax(crossed), 1])
        signs = np.sign(vals)
        n_roots = int(np.count_nonzero(signs != np.roll(signs, -1)))
        best_val, best_start, best_alpha = float(vals[i]), float(starts[i]), float(rows[i, 1])
        if status[i] == MAP_CROSSED:
            h = math.pi / n

            def objective(x):
                v, a, st = self.value(x)
                if not math.isfinite(v):
                    return math.inf
                return -sign * v

            self.alpha_seed = best_alpha
            opt = minimize_scalar(objective, bounds=(starts[i] - h, starts[i] + h),
                                  method="bounded",
                                  options={"xatol": float(self.settings.start_tol)})
            cand = -sign * float(opt.fun)
            if sign * cand >= sign * best_val:
                best_val = cand
                best_start = float(opt.x)
                best_alpha = self.value(best_start)[1]
        return Extremum(best_val, best_start % math.pi, best_alpha, n_roots, vals)


def _family(model, parameter: str):
    """Return (factory(value) -> model, name) for the control parameter of a search."""
    if parameter == "U_e":
        if not isinstance(model, FixedShapeModel):
            raise ValueError("parameter U_e applies to a FixedShapeModel")
        return model.with_U_e
    if parameter == "shear_rate":
        if not isinstance(model, DeformableModel):
            raise ValueError("parameter shear_rate applies to a DeformableModel")
        return model.with_shear_rate
    raise ValueError(f"parameter must be U_e or shear_rate; got {parameter!r}")


def parse_ratio(text) -> tuple[int, int]:
    """'P:Q' (or a pair) → (p, q), positive integers (f_θ : f_φ = p : q)."""
    if isinstance(text, str):
        parts = text.split(":")
        if len(parts) != 2:
            raise ValueError(f"ratio must be P:Q with positive integers P, Q; got {text!r}")
        try:
            p, q = int(parts[0]), int(parts[1])
        except ValueError:
            raise ValueError(f"ratio must be P:Q with positive integers P, Q; got {text!r}") from None
    else:
        try:
            p, q = (int(v) for v in text)
        except (TypeError, ValueError):
            raise ValueError(f"ratio must be P:Q with positive integers P, Q; got {text!r}") from None
    if p < 1 or q < 1:
        raise ValueError(f"ratio must be P:Q with positive integers P, Q; got {p}:{q}")
    if math.gcd(p, q) != 1:
        raise ValueError(f"ratio P:Q must be in lowest terms; got {p}:{q} (use {p // math.gcd(p, q)}:{q // math.gcd(p, q)})")
    return p, q


def _validate_bracket(bracket, name="bracket", positive=False) -> tuple[float, float]:
    try:
        lo, hi = bracket
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be two numbers LO HI; got {bracket!r}") from None
    lo = require_finite(f"{name} LO", lo)
    hi = require_finite(f"{name} HI", hi)
    if positive and not lo > 0:
        raise ValueError(f"{name} LO must be > 0; got {lo:g}")
    if not lo >= 0:
        raise ValueError(f"{name} LO must be >= 0; got {lo:g}")
    if not hi > lo:
        raise ValueError(f"{name} must satisfy LO < HI; got LO={lo:g}, HI={hi:g}")
    return lo, hi


def _validate_tol(tol) -> float:
    tol = require_finite("tol", tol, positive=True)
    return tol


class _Indicator:
    """Cached (min G, max G) of a family of models along one control parameter."""

    def __init__(self, factory, section, n_theta, n_phi, settings):
        self.factory = factory
        self.section, self.n_theta, self.n_phi = section, n_theta, n_phi
        self.settings = settings
        self.cache: dict[tuple[float, str], Extremum] = {}
        self.alpha_seed = 0.0
        self.evaluations = 0

    def extremum(self, x: float, kind: str) -> Extremum:
        key = (float(x), kind)
        if key not in self.cache:
            fn = CycleFunction(self.factory(x), self.section, self.n_theta, self.n_phi,
                               self.settings)
            fn.alpha_seed = self.alpha_seed
            self.cache[key] = fn.extremum(kind)
            self.alpha_seed = self.cache[key].alpha13
            self.evaluations += 1
        return self.cache[key]

    def side(self, x: float) -> int:
        """−1: G < 0 everywhere (the rotating-φ side); +1: G > 0 everywhere; 0: cycles exist."""
        if self.extremum(x, "max").value < 0:
            return -1
        if self.extremum(x, "min").value > 0:
            return 1
        return 0


def _edge(indicator: _Indicator, kind: str, lo: float, hi: float, tol: float):
    """Root of the extremum ``kind`` of G in the control parameter on [lo, hi]."""
    f = lambda x: indicator.extremum(x, kind).value  # noqa: E731
    root = brentq(f, lo, hi, xtol=tol, rtol=4 * np.finfo(float).eps, maxiter=200)
    return root


# --- locking windows ------------------------------------------------------------------
@dataclass
class LockWindow:
    """A p:q locking window of the fixed-shape model in U_e (spec 1.4).

    lower, upper : edges in U_e (absolute tolerance ``tol``), both saddle-node points of
    the θ-section return map. phi_lower/phi_upper : φ (rad, mod π) on the section θ = π/2
    of the cycle born (dying) at that edge — the branch of the window. cycles_mid :
    number of p:q cycles (stable and unstable) cutting the section at the window's middle;
    more than 2 means coexisting branches. stable_phis_mid : φ of the stable cycles there.
    checks : classify() just inside/outside each edge.
    """

    ratio: tuple[int, int]
    lower: float
    upper: float
    tol: float
    lower_entered_from: str    # "TT side" (max G crosses 0) or "TB side" (min G crosses 0)
    phi_lower: float
    phi_upper: float
    cycles_mid: int
    stable_phis_mid: list
    checks: dict
    evaluations: int
    seconds: float

    @property
    def width(self) -> float:
        return self.upper - self.lower

    def as_dict(self) -> dict:
        d = asdict(self)
        d["ratio"] = list(self.ratio)
        d["width"] = self.width
        return d


def _stable_cycles(fn: CycleFunction, n: int = 96) -> tuple[int, list]:
    """Roots of G on a fine grid of starts and the stable ones (G decreasing through 0,
    since P^p is increasing: |dP^p/dφ| < 1 ⇔ dG/dφ < 0)."""
    starts = np.arange(n) * (math.pi / n)
    vals = fn.values(starts)[:, 0]
    nxt = np.roll(vals, -1)
    roots = []
    for i in range(n):
        a, b = vals[i], nxt[i]
        if np.sign(a) != np.sign(b) and np.isfinite(a) and np.isfinite(b):
            x0, x1 = starts[i], starts[i] + math.pi / n
            try:
                r = brentq(lambda x: fn.value(x)[0], x0, x1, xtol=1e-10)
            except ValueError:
                r = 0.5 * (x0 + x1)
            roots.append((r % math.pi, b < a))
    return len(roots), [r for r, stable in roots if stable]


def check_accuracy_for(ratio) -> Accuracy:
    """Run length of the count checks next to an edge: long enough to see a few slips
    through the bottleneck just outside, and to converge onto the cycle just inside."""
    p, _ = ratio
    return Accuracy(t_transient=3000.0, t_measure=60000.0, stop_sections=max(400, 40 * p),
                    max_events=200_000)


def locking_window(model: FixedShapeModel, ratio=(1, 1), bracket=(0.0, 2.0), tol=1e-6,
                   settings: MapSettings = MapSettings(), check=True,
                   check_offset: float | None = None, initial=None) -> LockWindow:
    """Edges in U_e of the p:q locking window of a fixed-shape model (spec 1.4).

    model : FixedShapeModel (its U_e is ignored; axes, potential, η_eff are used);
    ratio : (p, q) or 'P:Q', f_θ : f_φ = p : q; bracket : (LO, HI) in U_e, both outside
    the window (the window must lie inside); tol : absolute tolerance in U_e.
    check : classify() at lower ± δ and upper ± δ (δ = check_offset, default 5 % of the
    width, at least 10 tol) and report regime/ratio there.
    Raises ValueError for an invalid bracket or one that holds no p:q window.
    """
    t0 = time.perf_counter()
    if not isinstance(model, FixedShapeModel):
        raise ValueError(f"locking_window needs a FixedShapeModel; got {type(model).__name__}")
    p, q = parse_ratio(ratio) if isinstance(ratio, str) else parse_ratio(tuple(ratio))
    lo, hi = _validate_bracket(bracket, "bracket")
    tol = _validate_tol(tol)
    ind = _Indicator(model.with_U_e, SECTION_THETA, p, q, settings)
    s_lo, s_hi = ind.side(lo), ind.side(hi)
    if s_lo == 0 or s_hi == 0:
        end = f"LO={lo:g}" if s_lo == 0 else f"HI={hi:g}"
        raise ValueError(f"bracket: {end} lies inside the {p}:{q} window; give a bracket "
                         f"whose both ends are outside it")
    if s_lo == s_hi:
        # both ends on one side: look for a window inside on a coarse grid
        found = None
        for x in np.linspace(lo, hi, 33)[1:-1]:
            s = ind.side(float(x))
            if s != s_lo:
                found = float(x)
                break
        if found is None:
            side = "faster" if s_lo < 0 else "slower"
            raise ValueError(f"bracket [{lo:g}, {hi:g}] holds no {p}:{q} window (φ turns "
                             f"{side} than {q}π per {p} θ-rotations everywhere sampled)")
        if ind.side(found) == 0:
            left = _edge(ind, "max" if s_lo < 0 else "min", lo, found, tol)
            right = _edge(ind, "max" if s_hi < 0 else "min", found, hi, tol)
        else:  # the grid jumped over a window edge: a window of the other orientation
            raise ValueError(f"bracket [{lo:g}, {hi:g}] holds a {p}:{q} window whose ends "
                             f"are on one side; narrow the bracket around it")
    else:
        left = _edge(ind, "max" if s_lo < 0 else "min", lo, hi, tol)
        right = _edge(ind, "min" if s_lo < 0 else "max", lo, hi, tol)
    lower, upper = min(left, right), max(left, right)
    kind_lower = "max" if s_lo < 0 else "min"
    kind_upper = "min" if s_lo < 0 else "max"
    phi_lower = ind.extremum(lower, kind_lower).start
    phi_upper = ind.extremum(upper, kind_upper).start
    mid_fn = CycleFunction(model.with_U_e(0.5 * (lower + upper)), SECTION_THETA, p, q, settings)
    n_mid, stable_mid = _stable_cycles(mid_fn)
    evaluations = ind.evaluations
    checks = {}
    if check:
        width = upper - lower
        delta = check_offset if check_offset is not None else max(0.05 * width, 10 * tol)
        checks = check_window_edges(model, (p, q), lower, upper, delta, initial=initial)
    return LockWindow((p, q), lower, upper, tol,
                      "TT side" if s_lo < 0 else "TB side", phi_lower, phi_upper, n_mid,
                      stable_mid, checks, evaluations, time.perf_counter() - t0)


def check_window_edges(model: FixedShapeModel, ratio, lower, upper, delta, initial=None,
                       accuracy: Accuracy | None = None) -> dict:
    """classify() at lower−δ, lower+δ, upper−δ, upper+δ; 'passed' when the two inside
    points are locked p:q and the two outside points are not."""
    from reduced_model.observables import classify
    p, q = ratio
    acc = accuracy or check_accuracy_for(ratio)
    points = {"below_lower": lower - delta, "above_lower": lower + delta,
              "below_upper": upper - delta, "above_upper": upper + delta}
    out = {"offset": delta}
    ok = True
    for name, u in points.items():
        if u < 0:
            out[name] = None
            continue
        c = classify(model.with_U_e(u), acc, initial)
        locked = c.regime == "locked" and c.ratio == [p, q]
        inside = name in ("above_lower", "below_upper")
        ok &= locked == inside
        out[name] = {"U_e": u, "regime": c.regime, "ratio": c.ratio,
                     "rotation_number": c.rotation_number,
                     "theta_rotations": c.theta_rotations, "phi_rotations": c.phi_rotations}
    out["passed"] = bool(ok)
    return out


def window_side(model: FixedShapeModel, ratio, U_e, settings: MapSettings = MapSettings()):
    """(min G, max G) at U_e: min ≤ 0 ≤ max inside the p:q window, max < 0 on the TT
    side (φ too fast), min > 0 on the TB side."""
    p, q = parse_ratio(ratio) if isinstance(ratio, str) else parse_ratio(tuple(ratio))
    fn = CycleFunction(model.with_U_e(float(U_e)), SECTION_THETA, p, q, settings)
    return fn.extremum("min").value, fn.extremum("max").value


# --- transitions of the deformable cell -----------------------------------------------
@dataclass
class Transition:
    """One regime boundary in γ̇* (spec 1.4).

    shear_rate : the saddle-node of the cycle (TB: largest γ̇* with a TB cycle; TT:
    smallest γ̇* with a TT cycle); uncertainty : tol plus the shift an integration 100×
    less accurate produces (first order, through the slope of the extremum); cycle_start
    / cycle_alpha13 : the cycle at the saddle-node on its section (TB: φ at θ = π/2; TT: θ
    at φ = 0); finite_run : the boundary a count-based bisection with ``finite_run_accuracy``
    finds (None if not computed); bias = finite_run − shear_rate.
    """

    kind: str
    shear_rate: float
    uncertainty: float
    tol: float
    cycle_start: float
    cycle_alpha13: float
    slope: float
    evaluations: int
    seconds: float
    finite_run: float | None = None
    finite_run_seconds: float | None = None
    finite_run_accuracy: dict | None = None

    @property
    def bias(self):
        return None if self.finite_run is None else self.finite_run - self.shear_rate

    def as_dict(self) -> dict:
        d = asdict(self)
        d["bias"] = self.bias
        return d


_TRANSITION_SECTIONS = {"TB": (SECTION_THETA, 1, 0), "TT": (SECTION_PHI, 0, 1)}


def cycle_exists(model: DeformableModel, kind: str, settings: MapSettings = MapSettings()):
    """max over the section of the TB (kind='TB') or TT cycle function: ≥ 0 where such a
    cycle exists, < 0 where the other angle rotates."""
    section, nt, nph = _TRANSITION_SECTIONS[kind]
    return CycleFunction(model, section, nt, nph, settings).extremum("max")


def _auto_bracket(ind: _Indicator, kind: str, guess_lo: float, guess_hi: float):
    """Expand geometrically until the TB (TT) cycle exists at the low (high) end and not
    at the other."""
    exists_lo_wanted = kind == "TB"
    lo, hi = guess_lo, guess_hi
    for _ in range(12):
        e_lo = ind.extremum(lo, "max").value >= 0
        if e_lo == exists_lo_wanted:
            break
        lo /= 2.0
    else:
        raise ValueError(f"no γ̇* bracket found for the {kind} transition below {lo:g}")
    for _ in range(12):
        e_hi = ind.extremum(hi, "max").value >= 0
        if e_hi != exists_lo_wanted:
            break
        lo = hi  # hi had the low-end property: it is a better lower end
        hi *= 2.0
    else:
        raise ValueError(f"no γ̇* bracket found for the {kind} transition above {hi:g}")
    return lo, hi


def transition(model: DeformableModel, kind: str, tol=1e-6, bracket=None,
               settings: MapSettings = MapSettings(), uncertainty_rtol_factor=100.0,
               finite_run: bool = False, finite_run_accuracy: Accuracy = Accuracy(),
               initial=None) -> Transition:
    """γ̇*_tb (kind 'TB') or γ̇*_tt ('TT') of a deformable model by root finding on the
    saddle-node of the cycle (spec 1.4); its shear rate is ignored.

    bracket : (LO, HI) in γ̇*, or None to search from (0.005, 0.1) outwards.
    finite_run : also bisect on classify() counts with ``finite_run_accuracy`` (the naive,
    biased estimate) to the same tolerance.
    """
    t0 = time.perf_counter()
    if kind not in _TRANSITION_SECTIONS:
        raise ValueError(f"kind must be TB or TT; got {kind!r}")
    if not isinstance(model, DeformableModel):
        raise ValueError(f"transition needs a DeformableModel; got {type(model).__name__}")
    tol = _validate_tol(tol)
    section, nt, nph = _TRANSITION_SECTIONS[kind]
    ind = _Indicator(model.with_shear_rate, section, nt, nph, settings)
    if bracket is None:
        lo, hi = _auto_bracket(ind, kind, 0.005, 0.1)
    else:
        lo, hi = _validate_bracket(bracket, "bracket", positive=True)
        e_lo = ind.extremum(lo, "max").value >= 0
        e_hi = ind.extremum(hi, "max").value >= 0
        if e_lo == e_hi:
            state = "exists" if e_lo else "does not exist"
            raise ValueError(f"bracket [{lo:g}, {hi:g}]: the {kind} cycle {state} at both "
                             f"ends; give LO, HI on the two sides of the transition")
    root = _edge(ind, "max", lo, hi, tol)
    ext = ind.extremum(root, "max")
    # slope of the extremum in γ̇* and the integration-error share of the uncertainty
    step = max(10 * tol, 1e-6 * root)
    g_plus = ind.extremum(min(root + step, hi), "max").value
    g_minus = ind.extremum(max(root - step, lo), "max").value
    slope = (g_plus - g_minus) / (min(root + step, hi) - max(root - step, lo))
    coarse = MapSettings(**{**asdict(settings), "rtol": settings.rtol * uncertainty_rtol_factor,
                            "atol": settings.atol * uncertainty_rtol_factor})
    g_coarse = CycleFunction(model.with_shear_rate(root), section, nt, nph, coarse).extremum("max").value
    shift = abs(g_coarse - ext.value) / abs(slope) if slope != 0 else math.inf
    result = Transition(kind, root, tol + shift, tol, ext.start, ext.alpha13, slope,
                        ind.evaluations, time.perf_counter() - t0)
    if finite_run:
        t1 = time.perf_counter()
        result.finite_run = finite_run_boundary(model, kind, (lo, hi), tol,
                                                finite_run_accuracy, initial)
        result.finite_run_seconds = time.perf_counter() - t1
        result.finite_run_accuracy = asdict(finite_run_accuracy)
    return result


def finite_run_boundary(model: DeformableModel, kind: str, bracket, tol,
                        accuracy: Accuracy = Accuracy(), initial=None) -> float:
    """The naive boundary: bisection in γ̇* on classify(...).regime == kind with a finite
    run. Biased towards the rotating side (a slowly rotating angle is counted bounded)."""
    from reduced_model.observables import classify
    lo, hi = bracket
    is_kind = lambda g: classify(model.with_shear_rate(g), accuracy, initial).regime == kind  # noqa: E731
    # TB below the boundary, TT above it
    want_low = kind == "TB"
    if is_kind(lo) != want_low or is_kind(hi) == want_low:
        # the finite-run boundary must lie in the bracket; widen once each way
        lo, hi = lo / 2.0, hi * 2.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if is_kind(mid) == want_low:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def transitions(model: DeformableModel, tol=1e-6, settings: MapSettings = MapSettings(),
                finite_run: bool = False, finite_run_accuracy: Accuracy = Accuracy(),
                brackets=None, initial=None) -> dict:
    """Both transitions {'TB': Transition, 'TT': Transition} of a deformable model."""
    brackets = brackets or {}
    return {k: transition(model, k, tol, brackets.get(k), settings,
                          finite_run=finite_run, finite_run_accuracy=finite_run_accuracy,
                          initial=initial)
            for k in ("TB", "TT")}
