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
Brent's method (``reduced_model.scalar_solvers``, SciPy's brentq step for step) to the caller's absolute tolerance.

Where the flow never reaches the target section (pure TT for the θ-section map; TB for
the φ-section map) the run is stopped as soon as the other angle has turned by one π
more than the cycle needs, and the function is clipped to −π: only its sign matters
there.

Time is t̃ = γ̇ t; angles in radians; U_e is the reduced barrier E0* c0/(γ̇* V*).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace

import numba
import numpy as np

from reduced_model import integrators as _int
from reduced_model.models import DeformableModel, FixedShapeModel, require_finite
from reduced_model.scalar_solvers import bounded_minimum, brent_root
from reduced_model.rhs import MODEL_DEFORMABLE, PD_ALPHA_MAX, model_tag, rhs_into
from reduced_model.simulate import Accuracy, choose_method

#: the section-map kernels take the integer model code, so numba can cache them
CACHE_KERNELS = True
# The kernels are compiled with nogil=True: they release the GIL while they run (≥ 99 % of
# a search's time, cProfile), so searches of independent models run in parallel in a
# thread pool (pipeline.experiments.predictions). They share no state: every call
# allocates its own work arrays and writes only into the arrays it is given.

# --- section-map kernel ---------------------------------------------------------------
SECTION_THETA = 0   # start on θ = π/2, stop at the first passage below θ = π/2 − pπ
SECTION_PHI = 1     # start on φ = 0, stop at the first passage below φ = −qπ

MAP_CROSSED = 0     # the target section was reached (value exact)
MAP_CLIPPED = 1     # the other angle ran past its cap first (value clipped to −π)
MAP_TIMEOUT = 2     # neither within t_max (value NaN)
MAP_FAILED = 3      # the integrator failed (value NaN)

#: value a clipped map returns (only its sign is meaningful)
CLIPPED_VALUE = -math.pi
#: factor on the α13-map contraction measured at one start before it is trusted at the next
CONTRACTION_SAFETY = 100.0


@numba.njit(cache=CACHE_KERNELS, error_model="numpy", nogil=True)
def section_passage_with(model_code, p, y0, comp, level, cap_comp, cap_level, t_max, method,
                         h_init, rtol, atol, h_max, max_steps, y_out):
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
    rhs_into(model_code, y, p, f)
    t = 0.0
    h = min(h_init, h_max)
    steps = 0
    while True:
        if steps >= max_steps or t >= t_max:
            for j in range(3):
                y_out[j] = y[j]
            return MAP_TIMEOUT, t
        h_taken, h_next, st = _int.advance(method, model_code, p, y, f, h, h_max, rtol, atol,
                                                K, V, jac, lu, ynew, fnew, counters)
        if st != _int.STATUS_OK or not (np.isfinite(ynew[0]) and np.isfinite(ynew[1])
                                        and np.isfinite(ynew[2])):
            for j in range(3):  # the last good state: where it failed (for the message)
                y_out[j] = y[j]
            return MAP_FAILED, t
        steps += 1
        if ynew[comp] < level:
            tau = _int._locate_level(method, model_code, p, y, f, ynew, h_taken, comp, level,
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


@numba.njit(cache=CACHE_KERNELS, error_model="numpy", nogil=True)
def cycle_function_with(model_code, deformable, p, section, start, alpha_guess, n_theta, n_phi,
                        t_max, method, h_init, rtol, atol, h_max, max_steps, alpha_tol,
                        max_alpha_iter, contraction, result):
    """Value of the cycle function at one start point of a section (see module doc).

    section SECTION_THETA: start (π/2, start, α13), G = φ_end − start + n_phi π after the
    first passage below θ = π/2 − n_theta π. SECTION_PHI: start (start, 0, α13),
    H = θ_end − start + n_theta π after the first passage below φ = −n_phi π.
    model_code is the model's compile-time tag (rhs.model_tag); for the deformable model (deformable
    True) α13 is iterated to its periodic value (|Δα13| < alpha_tol, at most max_alpha_iter maps, Aitken-accelerated).

    contraction : a known bound on |∂α13_end/∂α13_start| (from a neighbouring start), or
    a negative number when unknown; with it the iteration stops as soon as the predicted
    error contraction·|Δα13| is below alpha_tol (one map suffices when the α13 equation
    is stiff). result : (5,) output [value, α13* at the start, t̃ of the passage, status
    MAP_*, measured contraction (−1 when not measured)]; when the integration failed,
    result[1] is the α13 of the last good state instead.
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
    alpha = alpha_guess if deformable else 0.0
    a_hist0 = 0.0
    a_hist1 = 0.0
    a_step = 0.0
    measured = -1.0
    status = MAP_CROSSED
    t_pass = 0.0
    for it in range(max_alpha_iter if deformable else 1):
        y0[2] = alpha
        status, t_pass = section_passage_with(model_code, p, y0, comp, level, cap_comp, cap_level,
                                              t_max, method, h_init, rtol, atol, h_max,
                                              max_steps, y1)
        if status != MAP_CROSSED or not deformable:
            break
        new_alpha = y1[2]
        step = abs(new_alpha - alpha)
        if it >= 1 and a_step > 0.0:
            measured = step / a_step
        if step < alpha_tol or (contraction >= 0.0 and contraction * step < alpha_tol):
            alpha = new_alpha
            break
        a_step = step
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
    result[1] = y1[2] if status == MAP_FAILED else alpha
    result[2] = t_pass
    result[3] = status
    result[4] = measured
    if status == MAP_CROSSED:
        if section == SECTION_THETA:
            result[0] = y1[1] - start + n_phi * np.pi
        else:
            result[0] = y1[0] - start + n_theta * np.pi
    elif status == MAP_CLIPPED:
        result[0] = -np.pi
    else:
        result[0] = np.nan


@numba.njit(cache=CACHE_KERNELS, error_model="numpy", nogil=True)
def cycle_function_grid_with(model_code, deformable, p, section, starts, alpha_guess, n_theta,
                             n_phi, t_max, method, h_init, rtol, atol, h_max, max_steps,
                             alpha_tol, max_alpha_iter, results):
    """:func:`cycle_function` at every start of ``starts`` (n,), in order; the periodic
    α13* of each point seeds the next, and the contraction of the α13 map measured at one
    point (times CONTRACTION_SAFETY) lets the next stop its iteration early.
    results : (n, 5) output rows as in :func:`cycle_function`."""
    guess = alpha_guess
    contraction = -1.0
    row = np.empty(5)
    for i in range(starts.shape[0]):
        cycle_function_with(model_code, deformable, p, section, starts[i], guess, n_theta, n_phi,
                            t_max, method, h_init, rtol, atol, h_max, max_steps, alpha_tol,
                            max_alpha_iter, contraction, row)
        for j in range(5):
            results[i, j] = row[j]
        if row[3] == MAP_CROSSED:
            guess = row[1]
            if row[4] >= 0.0:
                contraction = max(CONTRACTION_SAFETY * row[4], 1e-14)


def cycle_function_grid(model, p, section, starts, alpha_guess, n_theta, n_phi, t_max,
                        method, h_init, rtol, atol, h_max, max_steps, alpha_tol,
                        max_alpha_iter, results):
    """:func:`cycle_function_grid_with` for the model code ``model`` (MODEL_FIXED or
    MODEL_DEFORMABLE). Plain Python, so that the compiled right-hand side is handed over
    from Python and every kernel stays cacheable."""
    cycle_function_grid_with(model_tag(model), model == MODEL_DEFORMABLE, p, section,
                             starts, alpha_guess, n_theta, n_phi, t_max, method, h_init, rtol,
                             atol, h_max, max_steps, alpha_tol, max_alpha_iter, results)


def cycle_function(model, p, section, start, alpha_guess, n_theta, n_phi, t_max, method,
                   h_init, rtol, atol, h_max, max_steps, alpha_tol, max_alpha_iter,
                   contraction, result):
    """:func:`cycle_function_with` for the model code ``model`` (plain Python dispatch)."""
    cycle_function_with(model_tag(model), model == MODEL_DEFORMABLE, p, section,
                        start, alpha_guess, n_theta, n_phi, t_max, method, h_init, rtol, atol,
                        h_max, max_steps, alpha_tol, max_alpha_iter, contraction, result)


# --- Python layer ---------------------------------------------------------------------
@dataclass(frozen=True)
class MapSettings:
    """Settings of the section-map searches.

    ``rtol``/``atol``: integrator tolerances (DOP853 unless the model is stiff, see
    :func:`simulate.choose_method`); ``n_grid``: start points over one period of the
    section for the extremum search; ``start_tol``: Brent tolerance of the extremum's
    position (rad; its value is then exact to ~G''·start_tol²); ``t_max``: longest single
    passage (1/γ̇); ``alpha_tol``: convergence of the periodic α13*; ``n_branch_grid``:
    start points of the branch analysis (local extrema of G).
    """

    rtol: float = 1e-9
    atol: float = 1e-11
    h_init: float = 0.05
    h_max: float = 1.0
    n_grid: int = 16
    start_tol: float = 1e-6
    t_max: float = 5.0e4
    max_steps: int = 20_000_000
    alpha_tol: float = 1e-11
    max_alpha_iter: int = 40
    n_branch_grid: int = 48

    def __post_init__(self):
        for name in ("rtol", "atol", "h_init", "h_max", "start_tol", "t_max", "alpha_tol"):
            require_finite(name, getattr(self, name), positive=True)
        if int(self.n_grid) < 4 or int(self.n_branch_grid) < 4:
            raise ValueError(f"n_grid and n_branch_grid must be >= 4; got {self.n_grid}, "
                             f"{self.n_branch_grid}")

    def but(self, **changes) -> "MapSettings":
        return replace(self, **changes)


@dataclass
class Extremum:
    """Extremum of a cycle function over one period of its section.

    value (rad); start (rad, position on the section, in [0, π)); alpha13 (periodic α13*
    there; 0 for a fixed shape); n_roots: sign changes of the function on the coarse grid.
    """

    value: float
    start: float
    alpha13: float
    n_roots: int


@dataclass
class Cycle:
    """A cycle cutting the section at ``start`` (rad, in [0, π)); stable when the map's
    multiplier is below 1 (G decreasing through its root, since the map is increasing)."""

    start: float
    stable: bool


class CycleFunction:
    """G (SECTION_THETA) or H (SECTION_PHI) of one model, with its compiled parameters.

    n_theta, n_phi: the ratio (p, q) of the cycles sought (TB cycle: (1, 0) on the θ
    section; TT cycle: (0, 1) on the φ section).
    """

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
        self.contraction = -1.0
        self.evaluations = 0

    def _call_args(self):
        s = self.settings
        return (float(s.t_max), self.method, float(s.h_init), float(s.rtol), float(s.atol),
                float(s.h_max), int(s.max_steps), float(s.alpha_tol), int(s.max_alpha_iter))

    def values(self, starts: np.ndarray) -> np.ndarray:
        """(n, 5) rows [value, α13*, t̃ of passage, status, α13-map contraction] at the
        starts (rad)."""
        starts = np.ascontiguousarray(starts, dtype=float)
        out = np.empty((starts.size, 5))
        cycle_function_grid(self.model.code, self.params, self.section, starts,
                            float(self.alpha_seed), self.n_theta, self.n_phi,
                            *self._call_args(), out)
        self.evaluations += starts.size
        status = out[:, 3]
        if np.any(status >= MAP_TIMEOUT):
            bad = int(np.argmax(status >= MAP_TIMEOUT))
            why = "t_max reached" if status[bad] == MAP_TIMEOUT else \
                f"integration failed{self._failure_cause(out[bad, 1])}"
            raise RuntimeError(f"section map at start {starts[bad]:.6g} rad: {why} "
                               f"(model {self.model!r})")
        crossed = status == MAP_CROSSED
        if crossed.any():
            self.alpha_seed = float(out[np.argmax(crossed), 1])
        return out

    def _failure_cause(self, alpha13: float) -> str:
        """Why a deformable cell's integration fails where it does: the shape polynomials
        evaluated outside the α13 range they were fitted on can leave a1 > a2 (α12 in
        (0, 1)), where the Keller–Skalak factors are singular."""
        cs = getattr(self.model, "coefficients", None)
        if cs is None or not math.isfinite(alpha13):
            return ""
        a12 = float(cs.alpha12(alpha13))
        text = f" near α13 = {alpha13:.3g} (α12 = {a12:.3g} there"
        lo_hi = cs.alpha13_range
        if lo_hi is not None and not lo_hi[0] <= alpha13 <= lo_hi[1]:
            text += (f"; the set {cs.name!r} was fitted on α13 ∈ [{lo_hi[0]:.3g}, {lo_hi[1]:.3g}], "
                     f"so its polynomials are extrapolated here")
        if not 0.01 < a12 < 0.99:
            text += ("; at α12 → 0 (a1 = a2) and α12 → 1 the Keller–Skalak factors are "
                     "singular")
        return text + ")"

    def value(self, start: float) -> tuple[float, float, int]:
        """(value, α13*, status) at one start (rad)."""
        row = np.empty(5)
        cycle_function(self.model.code, self.params, self.section, float(start),
                       float(self.alpha_seed), self.n_theta, self.n_phi, *self._call_args(),
                       float(self.contraction), row)
        self.evaluations += 1
        if row[3] == MAP_CROSSED and row[4] >= 0.0:
            self.contraction = max(CONTRACTION_SAFETY * row[4], 1e-14)
        return float(row[0]), float(row[1]), int(row[3])

    def _refine(self, x0: float, h: float, sign: float):
        """Brent's method for the extremum (sign +1: max, −1: min) in [x0 − h, x0 + h]."""
        def objective(x):
            v, _, _ = self.value(x)
            return -sign * v if math.isfinite(v) else math.inf

        opt = bounded_minimum(objective, x0 - h, x0 + h, xatol=float(self.settings.start_tol))
        return float(opt.x), -sign * float(opt.fun)

    def extremum(self, kind: str) -> Extremum:
        """Largest (kind='max') or smallest ('min') value over one period of starts: the
        best of a uniform grid of ``n_grid`` starts, refined by Brent's method."""
        n = int(self.settings.n_grid)
        starts = np.arange(n) * (math.pi / n)
        rows = self.values(starts)
        vals = rows[:, 0]
        sign = 1.0 if kind == "max" else -1.0
        i = int(np.argmax(sign * vals))
        signs = np.sign(vals)
        n_roots = int(np.count_nonzero(signs != np.roll(signs, -1)))
        best_val, best_start, best_alpha = float(vals[i]), float(starts[i]), float(rows[i, 1])
        if rows[i, 3] == MAP_CROSSED:
            self.alpha_seed = best_alpha
            x, v = self._refine(starts[i], math.pi / n, sign)
            if sign * v >= sign * best_val:
                best_val, best_start = v, x
                best_alpha = self.value(x)[1]
        return Extremum(best_val, best_start % math.pi, best_alpha, n_roots)

    def local_extrema(self, n: int | None = None) -> list[tuple[str, float, float]]:
        """All local extrema over one period: [(kind 'max'|'min', start, value)], sorted
        by start, alternating; from a grid of n (default n_branch_grid) starts, each
        refined by Brent's method. Empty when the function is clipped everywhere."""
        n = int(n or self.settings.n_branch_grid)
        starts = np.arange(n) * (math.pi / n)
        rows = self.values(starts)
        vals = rows[:, 0]
        ok = rows[:, 3] == MAP_CROSSED
        out = []
        for i in range(n):
            a, b, c = vals[i - 1], vals[i], vals[(i + 1) % n]
            if not ok[i]:
                continue
            if b >= a and b > c:
                x, v = self._refine(starts[i], math.pi / n, 1.0)
                out.append(("max", x % math.pi, v))
            elif b <= a and b < c:
                x, v = self._refine(starts[i], math.pi / n, -1.0)
                out.append(("min", x % math.pi, v))
        out.sort(key=lambda e: e[1])
        return out

    def cycles(self, n: int | None = None) -> list[Cycle]:
        """The cycles of the ratio cutting the section (roots of G), with their stability:
        between consecutive local extrema G is monotone, so each sign change of the
        extremal values is one root, located by Brent's method."""
        ext = self.local_extrema(n)
        if len(ext) < 2:
            return []
        found = []
        for k in range(len(ext)):
            (_, x0, v0), (_, x1, v1) = ext[k], ext[(k + 1) % len(ext)]
            if np.sign(v0) == np.sign(v1) or v0 == 0.0:
                continue
            if x1 <= x0:
                x1 += math.pi
            root = brent_root(lambda x: self.value(x)[0], x0, x1, xtol=1e-10)
            found.append(Cycle(root % math.pi, stable=bool(v1 < v0)))
        found.sort(key=lambda c: c.start)
        return found


def parse_ratio(text) -> tuple[int, int]:
    """'P:Q' (or a pair) → (p, q), coprime positive integers (f_θ : f_φ = p : q)."""
    message = f"ratio must be P:Q with coprime positive integers P, Q; got {text!r}"
    if isinstance(text, str):
        parts = text.split(":")
        if len(parts) != 2:
            raise ValueError(message)
        try:
            p, q = int(parts[0]), int(parts[1])
        except ValueError:
            raise ValueError(message) from None
    else:
        try:
            p, q = (int(v) for v in text)
        except (TypeError, ValueError):
            raise ValueError(message) from None
    if p < 1 or q < 1 or math.gcd(p, q) != 1:
        raise ValueError(message)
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


class _Indicator:
    """Cached extrema of the cycle function of a family of models along one control
    parameter (U_e or γ̇*)."""

    def __init__(self, factory, section, n_theta, n_phi, settings):
        self.factory = factory
        self.section, self.n_theta, self.n_phi = section, n_theta, n_phi
        self.settings = settings
        self.cache: dict[tuple[float, str], Extremum] = {}
        self.alpha_seed = 0.0
        self.evaluations = 0

    def function(self, x: float) -> CycleFunction:
        fn = CycleFunction(self.factory(float(x)), self.section, self.n_theta, self.n_phi,
                           self.settings)
        fn.alpha_seed = self.alpha_seed
        return fn

    def extremum(self, x: float, kind: str) -> Extremum:
        key = (float(x), kind)
        if key not in self.cache:
            fn = self.function(x)
            self.cache[key] = fn.extremum(kind)
            self.alpha_seed = self.cache[key].alpha13
            self.evaluations += fn.evaluations
        return self.cache[key]

    def side(self, x: float) -> int:
        """−1: G < 0 everywhere (φ turns faster than the ratio: the TT side); +1: G > 0
        everywhere (the TB side); 0: cycles of the ratio exist."""
        if self.extremum(x, "max").value < 0:
            return -1
        if self.extremum(x, "min").value > 0:
            return 1
        return 0


def _edge(indicator: _Indicator, kind: str, lo: float, hi: float, tol: float) -> float:
    """Zero of the extremum ``kind`` of G in the control parameter on [lo, hi]."""
    return brent_root(lambda x: indicator.extremum(x, kind).value, lo, hi, xtol=tol,
                      rtol=4 * np.finfo(float).eps, maxiter=200)


# --- locking windows ------------------------------------------------------------------
@dataclass
class LockWindow:
    """A p:q locking window of the fixed-shape model in U_e (spec 1.4).

    lower, upper : edges in U_e (absolute tolerance ``tol``), saddle-node points of the
    θ-section return map; lower_entered_from : which side the lower edge borders ("TT
    side": max G crosses 0 there; "TB side": min G does). phi_lower / phi_upper : φ (rad,
    in [0, π)) on the section θ = π/2 of the cycle born (dying) at that edge — the branch
    it belongs to. max_cycles : most p:q cycles (stable and unstable) found cutting the
    section across the window (2 for one branch; 4 where two stable cycles coexist).
    coexistence : U_e intervals with two (or more) stable cycles, each with the φ of the
    stable cycles at its middle (there a continuation sweep shows hysteresis).
    stable_phis_mid : φ of the stable cycles at the window's middle. checks : classify()
    just inside/outside each edge (see :func:`check_window_edges`).
    """

    ratio: tuple[int, int]
    lower: float
    upper: float
    tol: float
    lower_entered_from: str
    phi_lower: float
    phi_upper: float
    max_cycles: int
    coexistence: list
    stable_phis_mid: list
    checks: dict
    evaluations: int
    seconds: float
    edge_seconds: float

    @property
    def width(self) -> float:
        return self.upper - self.lower

    def as_dict(self) -> dict:
        d = asdict(self)
        d["ratio"] = list(self.ratio)
        d["width"] = self.width
        return d


def check_accuracy_for(ratio) -> Accuracy:
    """Run of the count checks next to an edge: long enough to converge onto the cycle
    just inside (its multiplier → 1 at the saddle-node) and to see slips through the
    bottleneck just outside."""
    p, _ = ratio
    return Accuracy(t_transient=3000.0, t_measure=60000.0, stop_sections=max(400, 40 * p),
                    max_events=200_000)


def _count_cycles(fn: CycleFunction) -> tuple[int, list[float]]:
    cyc = fn.cycles()
    return len(cyc), [c.start for c in cyc if c.stable]


def _coexistence_intervals(model: FixedShapeModel, p, q, lower, upper, tol, settings,
                           n_scan=16):
    """U_e intervals inside [lower, upper] where ≥ 2 stable p:q cycles coexist: a scan of
    n_scan interior points, each change of the stable count refined by bisection to tol.
    Intervals narrower than the scan spacing can be missed."""
    def stable_count(u):
        fn = CycleFunction(model.with_U_e(u), SECTION_THETA, p, q, settings)
        n, stable = _count_cycles(fn)
        return n, stable

    xs = np.linspace(lower, upper, n_scan + 2)[1:-1]
    counts = [stable_count(float(x)) for x in xs]
    max_cycles = max([c[0] for c in counts] + [0])
    multi = [len(c[1]) >= 2 for c in counts]
    intervals = []
    i = 0
    while i < len(xs):
        if not multi[i]:
            i += 1
            continue
        j = i
        while j + 1 < len(xs) and multi[j + 1]:
            j += 1

        def refine(a, b, a_multi):
            while b - a > tol:
                m = 0.5 * (a + b)
                if (len(stable_count(m)[1]) >= 2) == a_multi:
                    a = m
                else:
                    b = m
            return 0.5 * (a + b)

        left = refine(xs[i - 1] if i > 0 else lower, xs[i], False)
        right = refine(xs[j], xs[j + 1] if j + 1 < len(xs) else upper, True)
        mid = 0.5 * (left + right)
        intervals.append({"from": left, "to": right,
                          "stable_phis": stable_count(mid)[1], "at": mid})
        i = j + 1
    return max_cycles, intervals


class _Steps:
    """The named steps of a search, reported to ``progress(done, total, step)`` as each
    starts (done = steps finished before it) and once at the end (done = total, step "");
    ``progress`` None reports nothing."""

    def __init__(self, progress, names):
        self.progress, self.names = progress, list(names)

    def start(self, name):
        if self.progress is not None:
            self.progress(self.names.index(name), len(self.names), name)

    def finish(self):
        if self.progress is not None:
            self.progress(len(self.names), len(self.names), "")


#: the checks of :func:`check_window_edges`, in the order they run
CHECK_POINTS = ("below_lower", "above_lower", "below_upper", "above_upper")


def locking_window(model: FixedShapeModel, ratio=(1, 1), bracket=(0.0, 2.0), tol=1e-6,
                   settings: MapSettings = MapSettings(), check=True,
                   check_offset: float | None = None, branches=True,
                   initial=None, progress=None) -> LockWindow:
    """Edges in U_e of the p:q locking window of a fixed-shape model (spec 1.4).

    model : FixedShapeModel (its U_e is ignored; axes, potential, η_eff* are used);
    ratio : (p, q) or 'P:Q', f_θ : f_φ = p : q; bracket : (LO, HI) in U_e, with both ends
    outside the window; tol : absolute tolerance in U_e.
    check : classify() at lower ± δ and upper ± δ (δ = check_offset, default 5 % of the
    width, at least 10 tol). branches : also locate coexisting cycles.
    progress : None or a callable progress(done, total, step) called as each step starts
    ("bracket", "lower edge", "upper edge", "branches", "check <point>") and with
    done = total at the end.
    Raises ValueError for an invalid bracket or one that holds no p:q window.
    """
    t0 = time.perf_counter()
    steps = _Steps(progress, ["bracket", "lower edge", "upper edge"] + (["branches"] if branches else [])
                   + ([f"check {name}" for name in CHECK_POINTS] if check else []))
    steps.start("bracket")
    if not isinstance(model, FixedShapeModel):
        raise ValueError(f"locking_window needs a FixedShapeModel; got {type(model).__name__}")
    p, q = parse_ratio(ratio)
    lo, hi = _validate_bracket(bracket, "bracket")
    tol = require_finite("tol", tol, positive=True)
    ind = _Indicator(model.with_U_e, SECTION_THETA, p, q, settings)
    s_lo, s_hi = ind.side(lo), ind.side(hi)
    if s_lo == 0 or s_hi == 0:
        end = f"LO={lo:g}" if s_lo == 0 else f"HI={hi:g}"
        raise ValueError(f"bracket: {end} lies inside the {p}:{q} window; give a bracket "
                         f"with both ends outside it")
    if s_lo == s_hi:
        # both ends on one side: the window, if any, lies strictly inside
        inside = None
        for x in np.linspace(lo, hi, 33)[1:-1]:
            if ind.side(float(x)) != s_lo:
                inside = float(x)
                break
        if inside is None or ind.side(inside) != 0:
            side = "faster" if s_lo < 0 else "slower"
            raise ValueError(f"bracket [{lo:g}, {hi:g}] holds no {p}:{q} window (φ turns "
                             f"{side} than {q}π per {p} θ-rotations at both ends and at 31 "
                             f"points between)")
        kind_lower = kind_upper = "max" if s_lo < 0 else "min"
        lo_left, hi_left, lo_right, hi_right = lo, inside, inside, hi
    else:
        kind_lower = "max" if s_lo < 0 else "min"
        kind_upper = "min" if s_lo < 0 else "max"
        lo_left, hi_left, lo_right, hi_right = lo, hi, lo, hi
    steps.start("lower edge")
    left = _edge(ind, kind_lower, lo_left, hi_left, tol)
    steps.start("upper edge")
    right = _edge(ind, kind_upper, lo_right, hi_right, tol)
    lower, upper = min(left, right), max(left, right)
    phi_lower = ind.extremum(lower, kind_lower).start
    phi_upper = ind.extremum(upper, kind_upper).start
    edge_seconds = time.perf_counter() - t0
    evaluations = ind.evaluations
    mid = 0.5 * (lower + upper)
    _, stable_mid = _count_cycles(CycleFunction(model.with_U_e(mid), SECTION_THETA, p, q,
                                                settings))
    max_cycles, coexistence = 0, []
    if branches:
        steps.start("branches")
        max_cycles, coexistence = _coexistence_intervals(model, p, q, lower, upper, tol,
                                                         settings)
    checks = {}
    if check:
        delta = check_offset if check_offset is not None else max(0.05 * (upper - lower), 10 * tol)
        checks = check_window_edges(model, (p, q), lower, upper, delta, initial=initial,
                                    progress=lambda name: steps.start(f"check {name}"))
    steps.finish()
    return LockWindow((p, q), lower, upper, tol,
                      "TT side" if s_lo < 0 else "TB side", phi_lower, phi_upper, max_cycles,
                      coexistence, stable_mid, checks, evaluations,
                      time.perf_counter() - t0, edge_seconds)


def check_window_edges(model: FixedShapeModel, ratio, lower, upper, delta, initial=None,
                       accuracy: Accuracy | None = None, progress=None) -> dict:
    """classify() at lower−δ, lower+δ, upper−δ, upper+δ; 'passed' when the two inside
    points are locked p:q and the two outside points are not (points below U_e = 0 are
    skipped). progress : None or a callable progress(point) called before each
    classify() with the point's name (one of :data:`CHECK_POINTS`)."""
    from reduced_model.observables import classify
    p, q = ratio
    acc = accuracy or check_accuracy_for(ratio)
    points = dict(zip(CHECK_POINTS, (lower - delta, lower + delta, upper - delta, upper + delta)))
    out = {"offset": delta}
    ok = True
    for name, u in points.items():
        if u < 0:
            out[name] = None
            continue
        if progress is not None:
            progress(name)
        c = classify(model.with_U_e(u), acc, initial)
        locked = c.regime == "locked" and c.ratio == [p, q]
        inside = name in ("above_lower", "below_upper")
        ok &= locked == inside
        out[name] = {"U_e": u, "regime": c.regime, "ratio": c.ratio,
                     "rotation_number": c.rotation_number,
                     "theta_rotations": c.theta_rotations, "phi_rotations": c.phi_rotations}
    out["passed"] = bool(ok)
    return out


def window_bracket(model: FixedShapeModel, ratio, U_values,
                   settings: MapSettings = MapSettings()) -> tuple[float, float]:
    """A bracket (LO, HI) for :func:`locking_window` from a scan of increasing U_e values:
    the largest scanned U_e on the TT side of the p:q window (max G < 0) below the
    smallest on its TB side (min G > 0). ValueError when the scan does not straddle it."""
    p, q = parse_ratio(ratio)
    U = np.asarray(U_values, dtype=float)
    if U.ndim != 1 or U.size < 2 or np.any(np.diff(U) <= 0) or not np.all(np.isfinite(U)):
        raise ValueError("U_values must be at least two increasing finite numbers")
    ind = _Indicator(model.with_U_e, SECTION_THETA, p, q, settings)
    sides = np.array([ind.side(float(u)) for u in U])
    below = np.nonzero(sides < 0)[0]
    above = np.nonzero(sides > 0)[0]
    if below.size == 0 or above.size == 0 or above[-1] < below[0]:
        raise ValueError(f"U_e scan [{U[0]:g}, {U[-1]:g}] does not straddle the {p}:{q} window")
    hi_index = above[above > below[0]][0] if np.any(above > below[0]) else above[-1]
    lo_index = below[below < hi_index][-1]
    return float(U[lo_index]), float(U[hi_index])


def window_side(model: FixedShapeModel, ratio, U_e, settings: MapSettings = MapSettings()):
    """(min G, max G) at U_e: min ≤ 0 ≤ max inside the p:q window, max < 0 on the TT
    side (φ turns too fast), min > 0 on the TB side (too slowly). Clipped values are −π."""
    p, q = parse_ratio(ratio)
    fn = CycleFunction(model.with_U_e(float(U_e)), SECTION_THETA, p, q, settings)
    return fn.extremum("min").value, fn.extremum("max").value


# --- transitions of the deformable cell -----------------------------------------------
@dataclass
class Transition:
    """One regime boundary of the deformable cell in γ̇* (spec 1.4).

    shear_rate : the saddle-node of the cycle (TB: the largest γ̇* with a TB cycle; TT:
    the smallest γ̇* with a TT cycle), to ``tol`` plus the integration error;
    uncertainty : tol + the shift a 100× looser integration produces (first order, through
    ``slope`` = d(max G)/dγ̇*); cycle_start / cycle_alpha13 : the cycle at the saddle-node
    on its section (TB: φ at θ = π/2; TT: θ at φ = 0) and its α13.
    finite_run : the boundary a count-based bisection on classify() with
    ``finite_run_accuracy`` finds (None when not computed); bias = finite_run − shear_rate
    (expected > 0 for TB, < 0 for TT: a slowly rotating angle is counted as bounded).
    sqrt_fit : the zero of a fit of f² on the rotating side (see :func:`sqrt_law_fit`),
    when computed.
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
    sqrt_fit: dict | None = None

    @property
    def bias(self):
        return None if self.finite_run is None else self.finite_run - self.shear_rate

    def as_dict(self) -> dict:
        d = asdict(self)
        d["bias"] = self.bias
        return d


#: (section, n_theta, n_phi) of the cycle that ends at each transition
_TRANSITION_SECTIONS = {"TB": (SECTION_THETA, 1, 0), "TT": (SECTION_PHI, 0, 1)}


def cycle_exists(model: DeformableModel, kind: str, settings: MapSettings = MapSettings()) -> Extremum:
    """max over the section of the TB (kind 'TB') or TT cycle function: ≥ 0 where such a
    cycle exists, < 0 where the other angle rotates (−π when it rotates fast)."""
    section, nt, nph = _TRANSITION_SECTIONS[kind]
    return CycleFunction(model, section, nt, nph, settings).extremum("max")


def _transition_family(model, kind: str):
    """(factory of the control parameter, whether the cycle of ``kind`` exists on the low
    side of its boundary, the parameter's name, a first bracket guess).

    Deformable cell: γ̇*; TB cycles exist below γ̇*_tb, TT cycles above γ̇*_tt.
    Fixed shape: U_e (∝ 1/γ̇*); TT cycles exist below its TT boundary, TB above its own.
    """
    if kind not in _TRANSITION_SECTIONS:
        raise ValueError(f"kind must be TB or TT; got {kind!r}")
    if isinstance(model, DeformableModel):
        return model.with_shear_rate, kind == "TB", "γ̇*", (0.005, 0.1)
    if isinstance(model, FixedShapeModel):
        return model.with_U_e, kind == "TT", "U_e", (0.1, 2.0)
    raise ValueError(f"transition needs a DeformableModel or FixedShapeModel; got {type(model).__name__}")


#: range of the control parameter searched for a transition (spec: γ̇* from 1e-4 to 1e3)
TRANSITION_SEARCH_RANGE = (1e-4, 1e3)


class TransitionNotFound(ValueError):
    """The automatic bracket search found no such transition in TRANSITION_SEARCH_RANGE
    (e.g. a viscous cell that never tank-treads)."""


def _transition_bracket(ind: _Indicator, kind: str, exists_low: bool, lo: float, hi: float,
                        name: str):
    """Expand (lo, hi) geometrically (within TRANSITION_SEARCH_RANGE) until the cycle
    exists at the end where it should and not at the other."""
    exists = lambda g: ind.extremum(g, "max").value >= 0  # noqa: E731
    floor, ceiling = TRANSITION_SEARCH_RANGE
    regime = {"TB": "tumbling", "TT": "tank-treading"}[kind]
    while exists(lo) != exists_low:
        if lo <= floor:
            where = "below" if exists_low else "above"
            raise TransitionNotFound(f"no {kind} ({regime}) cycle found {where} the boundary: "
                                     f"{name} searched down to {floor:g}")
        hi, lo = lo, max(lo / 2.0, floor)
    while exists(hi) == exists_low:
        if hi >= ceiling:
            state = "persists" if exists_low else "never appears"
            raise TransitionNotFound(f"the {kind} ({regime}) cycle {state} for {name} up to "
                                     f"{ceiling:g}: no {kind} transition in that range")
        lo, hi = hi, min(hi * 2.0, ceiling)
    return lo, hi


def transition(model, kind: str, tol=1e-6, bracket=None,
               settings: MapSettings = MapSettings(), uncertainty_rtol_factor=100.0,
               finite_run: bool = False, finite_run_accuracy: Accuracy = Accuracy(),
               initial=None) -> Transition:
    """The TB or TT boundary: the saddle-node of the TB (TT) cycle, by Brent's method on
    max G in the control parameter (spec 1.4).

    Deformable cell (the model's own shear rate is ignored): γ̇*_tb (kind 'TB', the
    largest γ̇* of TB) or γ̇*_tt ('TT', the smallest γ̇* of TT). Fixed shape (its U_e is
    ignored): the U_e where TB begins (kind 'TB') or TT ends ('TT'); the result's
    ``shear_rate`` field then holds that U_e.
    bracket : (LO, HI) on the two sides of the boundary, or None to search outwards from
    (0.005, 0.1) in γ̇* (fixed shape: (0.1, 2) in U_e). finite_run : also bisect on
    classify() counts with ``finite_run_accuracy`` (the naive estimate this search corrects).
    """
    t0 = time.perf_counter()
    factory, exists_low, name, guess = _transition_family(model, kind)
    tol = require_finite("tol", tol, positive=True)
    section, nt, nph = _TRANSITION_SECTIONS[kind]
    ind = _Indicator(factory, section, nt, nph, settings)
    if bracket is None:
        lo, hi = _transition_bracket(ind, kind, exists_low, *guess, name)
    else:
        lo, hi = _validate_bracket(bracket, "bracket", positive=True)
        e_lo = ind.extremum(lo, "max").value >= 0
        e_hi = ind.extremum(hi, "max").value >= 0
        if e_lo == e_hi:
            state = "exists" if e_lo else "does not exist"
            raise ValueError(f"bracket [{lo:g}, {hi:g}]: a {kind} cycle {state} at both "
                             f"ends; give LO, HI on the two sides of the transition")
    root = _edge(ind, "max", lo, hi, tol)
    ext = ind.extremum(root, "max")
    # slope of max G in γ̇* (for the error propagation) from two nearby points
    step = max(10 * tol, 1e-6 * root)
    a, b = max(root - step, lo), min(root + step, hi)
    slope = (ind.extremum(b, "max").value - ind.extremum(a, "max").value) / (b - a)
    coarse = settings.but(rtol=settings.rtol * uncertainty_rtol_factor,
                          atol=settings.atol * uncertainty_rtol_factor)
    g_coarse = CycleFunction(factory(root), section, nt, nph, coarse).extremum("max").value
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


def finite_run_boundary(model, kind: str, bracket, tol, accuracy: Accuracy = Accuracy(),
                        initial=None) -> float:
    """The naive boundary: bisection in the control parameter (γ̇* for the deformable
    cell, U_e for a fixed shape) on classify(...).regime == kind with a finite run
    (``accuracy``), to tol. It is biased towards the rotating side: near γ̇*_tb φ turns
    at a rate ∝ √(γ̇* − γ̇*_tb) and is counted as bounded while it makes fewer than two
    turns in the run (likewise θ below γ̇*_tt). One run per point, classified by its
    counts alone (classify_run: no extension, no settle test — that is the estimator)."""
    from reduced_model.observables import classify_run
    from reduced_model.simulate import reduce_angles, run
    factory, want_low, _, _ = _transition_family(model, kind)
    lo, hi = bracket

    def low_side(x):
        return (classify_run(run(factory(x), accuracy, reduce_angles(initial))).regime == kind) == want_low

    for _ in range(8):
        if low_side(lo):
            break
        lo /= 1.5
    for _ in range(8):
        if not low_side(hi):
            break
        hi *= 1.5
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if low_side(mid):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def sqrt_law_fit(model, kind: str, boundary: float, offsets, accuracy: Accuracy | None = None,
                 initial=None, workers=None) -> dict:
    """Count-based but unbiased boundary (a cross-check of :func:`transition`): measure
    the frequency on the rotating side at boundary ± offsets (TB: f_φ; TT: f_θ) with long
    runs, and extrapolate f² to zero (spec 1.4: frequencies vanish like a square root).

    Two fits of f² against the parameter: a straight line through the three points
    nearest the boundary, and a parabola through all of them (≥ 4 offsets); ``zero`` is the
    parabola's zero (the line's with 3 offsets), ``uncertainty`` the distance between the
    two zeros plus the line's statistical error — the square-root law holds only close to
    the saddle-node, so the spread of the fits, not the scatter of f, dominates.
    Returns {'zero', 'uncertainty', 'zero_linear', 'parameter', 'f', 'f_stderr',
    'f2_over_offset'}.
    """
    from reduced_model.sweeps import sweep
    factory, exists_low, _, _ = _transition_family(model, kind)
    offsets = np.sort(np.asarray(offsets, dtype=float))
    if offsets.size < 3 or np.any(offsets <= 0) or not np.all(np.isfinite(offsets)):
        raise ValueError("offsets must be at least three positive finite numbers")
    sign = 1.0 if exists_low else -1.0      # the rotating side is where the cycle is gone
    x = boundary + sign * offsets
    acc = accuracy or Accuracy(t_transient=3000.0, t_measure=4.0e4, stop_sections=0,
                               max_events=400_000)
    res = sweep([factory(float(v)) for v in x], acc, initial, workers=workers)
    f = res.f_phi if kind == "TB" else res.f_theta
    se = res.f_phi_stderr if kind == "TB" else res.f_theta_stderr
    y = f ** 2
    # straight line through the three nearest points, with its statistical error
    coef = np.polyfit(x[:3], y[:3], 1)
    zero_lin = float(-coef[1] / coef[0])
    resid = y[:3] - np.polyval(coef, x[:3])
    stat = float(np.sqrt(resid @ resid) / abs(coef[0]))
    zero = zero_lin
    if offsets.size >= 4:
        quad = np.polyfit(x, y, 2)
        roots = np.roots(quad)
        roots = roots[np.isreal(roots)].real
        if roots.size:
            zero = float(roots[np.argmin(np.abs(roots - zero_lin))])
    return {"zero": zero, "uncertainty": abs(zero - zero_lin) + stat, "zero_linear": zero_lin,
            "parameter": x, "f": f, "f_stderr": se, "f2_over_offset": y / offsets}


def transitions(model, tol=1e-6, settings: MapSettings = MapSettings(),
                finite_run: bool = False, finite_run_accuracy: Accuracy = Accuracy(),
                brackets=None, initial=None) -> dict:
    """Both transitions of a model: {'TB': Transition, 'TT': Transition}. A transition
    the automatic search does not find in TRANSITION_SEARCH_RANGE is left out, and its
    reason is given under 'missing' ({kind: message}); given brackets must hold theirs."""
    brackets = brackets or {}
    out, missing = {}, {}
    for kind in ("TB", "TT"):
        try:
            out[kind] = transition(model, kind, tol, brackets.get(kind), settings,
                                   finite_run=finite_run,
                                   finite_run_accuracy=finite_run_accuracy, initial=initial)
        except TransitionNotFound as exc:
            missing[kind] = str(exc)
    if missing:
        out["missing"] = missing
    return out


__all__ = ["SECTION_THETA", "SECTION_PHI", "MAP_CROSSED", "MAP_CLIPPED", "MAP_TIMEOUT",
           "MAP_FAILED", "CLIPPED_VALUE", "CONTRACTION_SAFETY", "section_passage_with",
           "cycle_function_with", "cycle_function_grid_with", "cycle_function_grid",
           "cycle_function", "MapSettings", "Extremum", "Cycle", "CycleFunction",
           "parse_ratio", "LockWindow", "check_accuracy_for", "locking_window",
           "check_window_edges", "window_bracket", "window_side", "Transition",
           "cycle_exists", "TRANSITION_SEARCH_RANGE", "TransitionNotFound", "transition",
           "finite_run_boundary", "sqrt_law_fit", "transitions"]
