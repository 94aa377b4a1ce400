"""Compiled integrators of the reduced model, generic over the right-hand sides.

Every kernel takes the model as its compile-time tag (``rhs.model_tag(code)``, a tuple whose
length names the model) and calls the scalar, tuple-returning right-hand side: numba
compiles one specialised copy per model, and every kernel is cached on disk (a compiled
function handed over as an argument would not be: its type differs in every process).

Methods (``METHOD_*``):

- ``rk4``: classical fixed-step Runge–Kutta, order 4;
- ``dopri5``: Dormand–Prince 5(4), adaptive, FSAL;
- ``dop853``: Dormand–Prince 8(5,3), adaptive (the tableau and error norm of Hairer's
  DOP853; the tableaus are SciPy's, vendored in :mod:`reduced_model.tableaus`, so that both
  sides of a comparison use the same coefficients);
- ``rosenbrock``: Kaps–Rentrop/Shampine 4(3) linearly implicit (L-stable enough for the
  stiff α13 equation at small γ̇*; finite-difference Jacobian of the 3×3 system).

All act on the state y = (θ, φ, α13) with time t̃ = γ̇ t. The observing driver
:func:`integrate_observed` records, after a transient, the events the observables need,
each located on the method's own solution (not by interpolation):

- crossings of the sections θ = π/2 − nπ (downwards, the return-map section of spec 1.4)
  and φ = −mπ, found by Newton iteration on the step length with the method's own
  sub-steps, so the event is exact to the method's local error;
- local extrema of θ, φ and α13 (sign changes of their rates), refined by secant
  iteration on the rate at a sub-step;
- time averages (cubic-Hermite quadrature, 4th order) and extreme values.

Error control of the adaptive methods: the scale of component i is
sc_i = atol + rtol·π for the (lifted) angles and sc = atol + rtol·max(|α13|, |α13_new|)
for the elongation; a step is accepted when the RMS of err_i/sc_i is ≤ 1.
"""
from __future__ import annotations

import numba
import numpy as np
from reduced_model import tableaus as _tab
from reduced_model.rhs import rhs, rhs_into

METHOD_RK4 = 0
METHOD_DOPRI5 = 1
METHOD_DOP853 = 2
METHOD_ROSENBROCK = 3
METHOD_CODES = {"rk4": METHOD_RK4, "dopri5": METHOD_DOPRI5, "dop853": METHOD_DOP853,
                "rosenbrock": METHOD_ROSENBROCK}

# --- explicit tableaus, padded to one shape so that one kernel serves all ----------
_S_MAX = 12


def _explicit_tableaus():
    a = np.zeros((3, _S_MAX, _S_MAX))
    b = np.zeros((3, _S_MAX))
    c = np.zeros((3, _S_MAX))
    e5 = np.zeros((3, _S_MAX + 1))
    e3 = np.zeros((3, _S_MAX + 1))
    stages = np.zeros(3, dtype=np.int64)
    err_order = np.zeros(3, dtype=np.int64)
    # classical RK4 (no error estimate: fixed step)
    a[0, 1, 0] = 0.5
    a[0, 2, 1] = 0.5
    a[0, 3, 2] = 1.0
    b[0, :4] = (1 / 6, 1 / 3, 1 / 3, 1 / 6)
    c[0, :4] = (0.0, 0.5, 0.5, 1.0)
    stages[0] = 4
    # Dormand–Prince 5(4): error weights act on the 7 stages incl. the FSAL one
    s = _tab.DP54_N_STAGES
    a[1, :s, :s - 1] = _tab.DP54_A
    b[1, :s] = _tab.DP54_B
    c[1, :s] = _tab.DP54_C
    e5[1, :s + 1] = _tab.DP54_E
    stages[1] = s
    err_order[1] = _tab.DP54_ERROR_ORDER
    # DOP853
    s = _tab.DOP853_N_STAGES
    a[2, :s, :s] = _tab.DOP853_A[:s, :s]
    b[2, :s] = _tab.DOP853_B
    c[2, :s] = _tab.DOP853_C[:s]
    e5[2, :s + 1] = _tab.DOP853_E5
    e3[2, :s + 1] = _tab.DOP853_E3
    stages[2] = s
    err_order[2] = 7
    return a, b, c, e5, e3, stages, err_order


TAB_A, TAB_B, TAB_C, TAB_E5, TAB_E3, TAB_STAGES, TAB_ERR_ORDER = _explicit_tableaus()

# Kaps–Rentrop / Shampine 4(3) Rosenbrock constants (autonomous form).
_GAM = 0.5
_A21, _A31, _A32 = 2.0, 48.0 / 25.0, 6.0 / 25.0
_C21, _C31, _C32 = -8.0, 372.0 / 25.0, 12.0 / 5.0
_C41, _C42, _C43 = -112.0 / 125.0, -54.0 / 125.0, -2.0 / 5.0
_B1, _B2, _B3, _B4 = 19.0 / 9.0, 0.5, 25.0 / 108.0, 125.0 / 108.0
_E1, _E2, _E3, _E4 = 17.0 / 54.0, 7.0 / 36.0, 0.0, 125.0 / 108.0

# --- summary vector layout of integrate_observed ----------------------------------
(S_T_FINAL, S_T_MEAS_START, S_N_STEPS, S_N_REJECTED, S_N_EVALS, S_STATUS,
 S_MEAN_THETA, S_MEAN_PHI, S_MEAN_ALPHA,
 S_MIN_THETA, S_MAX_THETA, S_MIN_PHI, S_MAX_PHI, S_MIN_ALPHA, S_MAX_ALPHA,
 S_THETA_START, S_PHI_START, S_ALPHA_START,
 S_N_EVENTS, S_OVERFLOW, S_N_THETA_SECTIONS, S_N_PHI_SECTIONS, S_H_LAST) = range(23)
N_SUMMARY = 24

STATUS_OK = 0
STATUS_MAX_STEPS = 1
STATUS_STEP_UNDERFLOW = 2
STATUS_NONFINITE = 3
STATUS_MESSAGES = {
    STATUS_OK: "ok",
    STATUS_MAX_STEPS: "maximum number of steps reached before the end time",
    STATUS_STEP_UNDERFLOW: "step size underflow (the tolerance cannot be met)",
    STATUS_NONFINITE: "the state became non-finite",
}

# event kinds (column 4 of the event buffer; columns 0..3 are t, θ, φ, α13)
EV_THETA_SECTION = 0   # θ = π/2 − nπ crossed downwards
EV_PHI_SECTION = 1     # φ = −mπ crossed downwards
EV_THETA_MAX, EV_THETA_MIN = 2, 3
EV_PHI_MAX, EV_PHI_MIN = 4, 5
EV_ALPHA_MAX, EV_ALPHA_MIN = 6, 7
N_EVENT_COLS = 5


@numba.njit(cache=True, error_model="numpy")
def _new_work():
    # K: stage derivatives (13 × 3); v: 8 scratch vectors; jac, lu: 3×3
    return np.empty((_S_MAX + 1, 3)), np.empty((8, 3)), np.empty((3, 3)), np.empty((3, 3))


# --- explicit Runge–Kutta ----------------------------------------------------------
@numba.njit(cache=True, error_model="numpy", inline="always")
def _rk4_stages(model, p, y, f, h, K, ytmp, ynew):
    """Classical RK4 written out on scalars (the hot path of fixed-step runs)."""
    y0 = y[0]
    y1 = y[1]
    y2 = y[2]
    a0 = f[0]
    a1 = f[1]
    a2 = f[2]
    half = 0.5 * h
    b0, b1, b2 = rhs(model, y0 + half * a0, y1 + half * a1, y2 + half * a2, p)
    c0, c1, c2 = rhs(model, y0 + half * b0, y1 + half * b1, y2 + half * b2, p)
    d0, d1, d2 = rhs(model, y0 + h * c0, y1 + h * c1, y2 + h * c2, p)
    sixth = h / 6.0
    ynew[0] = y0 + sixth * (a0 + 2.0 * (b0 + c0) + d0)
    ynew[1] = y1 + sixth * (a1 + 2.0 * (b1 + c1) + d1)
    ynew[2] = y2 + sixth * (a2 + 2.0 * (b2 + c2) + d2)
    return 3


@numba.njit(cache=True, error_model="numpy", inline="always")
def _erk_stages(model, p, y, f, h, tab, K, ytmp, ynew):
    """Stages of explicit tableau ``tab`` from (y, f = rhs(y)); writes y_{n+1} into ynew."""
    s = TAB_STAGES[tab]
    for j in range(3):
        K[0, j] = f[j]
    for i in range(1, s):
        for j in range(3):
            acc = 0.0
            for m in range(i):
                acc += TAB_A[tab, i, m] * K[m, j]
            ytmp[j] = y[j] + h * acc
        rhs_into(model, ytmp, p, K[i])
    for j in range(3):
        acc = 0.0
        for m in range(s):
            acc += TAB_B[tab, m] * K[m, j]
        ynew[j] = y[j] + h * acc
    return s - 1  # right-hand-side evaluations made (K[0] was given)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _error_scale(i, y, ynew, rtol, atol):
    if i < 2:  # lifted angles: absolute control at the scale of π
        return atol + rtol * np.pi
    return atol + rtol * max(abs(y[i]), abs(ynew[i]))


@numba.njit(cache=True, error_model="numpy", inline="always")
def _erk_error_norm(tab, y, ynew, h, K, rtol, atol):
    """Scaled error norm of an embedded step (Hairer's norms; K[s] = rhs(y_new))."""
    s = TAB_STAGES[tab]
    if tab == 2:  # DOP853: combined 5th/3rd-order estimate
        n5 = 0.0
        n3 = 0.0
        for j in range(3):
            sc = _error_scale(j, y, ynew, rtol, atol)
            e5 = 0.0
            e3 = 0.0
            for m in range(s + 1):
                e5 += TAB_E5[tab, m] * K[m, j]
                e3 += TAB_E3[tab, m] * K[m, j]
            n5 += (e5 / sc) ** 2
            n3 += (e3 / sc) ** 2
        if n5 == 0.0 and n3 == 0.0:
            return 0.0
        return abs(h) * n5 / np.sqrt((n5 + 0.01 * n3) * 3.0)
    acc = 0.0
    for j in range(3):
        sc = _error_scale(j, y, ynew, rtol, atol)
        e = 0.0
        for m in range(s + 1):
            e += TAB_E5[tab, m] * K[m, j]
        acc += (h * e / sc) ** 2
    return np.sqrt(acc / 3.0)


# --- Rosenbrock ----------------------------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def _jacobian_fd(model, p, y, f, jac, ytmp, ftmp):
    """Forward-difference Jacobian ∂f_i/∂y_j of the 3×3 system."""
    for j in range(3):
        for i in range(3):
            ytmp[i] = y[i]
        dy = 1.4901161193847656e-08 * max(1.0, abs(y[j]))
        ytmp[j] = y[j] + dy
        rhs_into(model, ytmp, p, ftmp)
        for i in range(3):
            jac[i, j] = (ftmp[i] - f[i]) / dy


@numba.njit(cache=True, error_model="numpy")
def _lu_factor3(m, piv):
    """In-place LU with partial pivoting of a 3×3 matrix; returns False if singular."""
    for k in range(3):
        best = k
        for i in range(k + 1, 3):
            if abs(m[i, k]) > abs(m[best, k]):
                best = i
        piv[k] = best
        if m[best, k] == 0.0:
            return False
        if best != k:
            for j in range(3):
                tmp = m[k, j]
                m[k, j] = m[best, j]
                m[best, j] = tmp
        for i in range(k + 1, 3):
            m[i, k] /= m[k, k]
            for j in range(k + 1, 3):
                m[i, j] -= m[i, k] * m[k, j]
    return True


@numba.njit(cache=True, error_model="numpy")
def _lu_solve3(lu, piv, b):
    for k in range(3):
        pk = int(piv[k])
        if pk != k:
            tmp = b[k]
            b[k] = b[pk]
            b[pk] = tmp
    for i in range(3):
        for j in range(i):
            b[i] -= lu[i, j] * b[j]
    for i in range(2, -1, -1):
        for j in range(i + 1, 3):
            b[i] -= lu[i, j] * b[j]
        b[i] /= lu[i, i]


@numba.njit(cache=True, error_model="numpy")
def _rosenbrock_step(model, p, y, f, h, jac, lu, K, V, ynew, err):
    """One Kaps–Rentrop step of size h with Jacobian ``jac`` at y; returns rhs evaluations.

    K rows 0..3 hold g1..g4; V rows 0..1 are scratch. err receives the embedded error.
    """
    piv = V[7]
    for i in range(3):
        for j in range(3):
            lu[i, j] = -jac[i, j]
        lu[i, i] += 1.0 / (_GAM * h)
    if not _lu_factor3(lu, piv):
        for j in range(3):
            ynew[j] = np.nan
        return 0
    g1 = K[0]
    g2 = K[1]
    g3 = K[2]
    g4 = K[3]
    ytmp = V[0]
    ftmp = V[1]
    for j in range(3):
        g1[j] = f[j]
    _lu_solve3(lu, piv, g1)
    for j in range(3):
        ytmp[j] = y[j] + _A21 * g1[j]
    rhs_into(model, ytmp, p, ftmp)
    for j in range(3):
        g2[j] = ftmp[j] + _C21 * g1[j] / h
    _lu_solve3(lu, piv, g2)
    for j in range(3):
        ytmp[j] = y[j] + _A31 * g1[j] + _A32 * g2[j]
    rhs_into(model, ytmp, p, ftmp)
    for j in range(3):
        g3[j] = ftmp[j] + (_C31 * g1[j] + _C32 * g2[j]) / h
    _lu_solve3(lu, piv, g3)
    for j in range(3):
        g4[j] = ftmp[j] + (_C41 * g1[j] + _C42 * g2[j] + _C43 * g3[j]) / h
    _lu_solve3(lu, piv, g4)
    for j in range(3):
        ynew[j] = y[j] + _B1 * g1[j] + _B2 * g2[j] + _B3 * g3[j] + _B4 * g4[j]
        err[j] = _E1 * g1[j] + _E2 * g2[j] + _E3 * g3[j] + _E4 * g4[j]
    return 2


@numba.njit(cache=True, error_model="numpy")
def _scaled_rms(err, y, ynew, rtol, atol):
    acc = 0.0
    for j in range(3):
        acc += (err[j] / _error_scale(j, y, ynew, rtol, atol)) ** 2
    return np.sqrt(acc / 3.0)


# --- one step of any method --------------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def substep(method, model, p, y, f, tau, K, V, jac, lu, out):
    """One step of length tau with no error control (used to locate events on the
    method's own solution). Returns the number of rhs evaluations."""
    if tau <= 0.0:
        for j in range(3):
            out[j] = y[j]
        return 0
    if method == METHOD_ROSENBROCK:
        return _rosenbrock_step(model, p, y, f, tau, jac, lu, K, V, out, V[2])
    if method == METHOD_RK4:
        return _rk4_stages(model, p, y, f, tau, K, V[0], out)
    tab = 2 if method == METHOD_DOP853 else 1
    return _erk_stages(model, p, y, f, tau, tab, K, V[0], out)


@numba.njit(cache=True, error_model="numpy", inline="always")
def advance(method, model, p, y, f, h, h_max, rtol, atol, K, V, jac, lu, ynew, fnew, counters):
    """Take one accepted step from (y, f) starting with trial size h.

    Writes y_{n+1} into ynew and rhs(y_{n+1}) into fnew; returns (h_taken, h_next,
    status). ``counters`` = [rhs evaluations, rejected steps] is incremented.
    The Rosenbrock Jacobian ``jac`` is computed here at y (once per accepted step).
    """
    if method == METHOD_RK4:
        counters[0] += _rk4_stages(model, p, y, f, h, K, V[0], ynew) + 1
        rhs_into(model, ynew, p, fnew)
        return h, h, STATUS_OK
    if method == METHOD_ROSENBROCK:
        _jacobian_fd(model, p, y, f, jac, V[0], V[1])
        counters[0] += 3
    tab = 2 if method == METHOD_DOP853 else 1
    if method == METHOD_ROSENBROCK:
        exponent = -1.0 / 4.0
    else:
        exponent = -1.0 / (TAB_ERR_ORDER[tab] + 1.0)
    h_min = 1e-14 * max(1.0, h_max)
    while True:
        if h < h_min:
            return h, h, STATUS_STEP_UNDERFLOW
        if method == METHOD_ROSENBROCK:
            counters[0] += _rosenbrock_step(model, p, y, f, h, jac, lu, K, V, ynew, V[2])
            rhs_into(model, ynew, p, fnew)
            counters[0] += 1
            err = _scaled_rms(V[2], y, ynew, rtol, atol)
        else:
            counters[0] += _erk_stages(model, p, y, f, h, tab, K, V[0], ynew)
            rhs_into(model, ynew, p, fnew)
            counters[0] += 1
            s = TAB_STAGES[tab]
            for j in range(3):
                K[s, j] = fnew[j]
            err = _erk_error_norm(tab, y, ynew, h, K, rtol, atol)
        if not np.isfinite(err):
            h *= 0.25
            counters[1] += 1
            continue
        if err <= 1.0:
            if err == 0.0:
                factor = 5.0
            else:
                factor = min(5.0, max(0.2, 0.9 * err ** exponent))
            return h, min(h * factor, h_max), STATUS_OK
        counters[1] += 1
        h *= max(0.2, 0.9 * err ** exponent)


# --- event location ------------------------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def _locate_level(method, model, p, y, f, ynew, h, comp, level, K, V, jac, lu, out, fout):
    """Sub-step τ∈(0, h] at which component ``comp`` equals ``level`` on the method's
    solution; Newton on τ with d y_comp/dτ = f_comp(y(τ)). Writes y(τ), f(y(τ))."""
    # linear guess between the step's end points
    span = ynew[comp] - y[comp]
    tau = h * (level - y[comp]) / span if span != 0.0 else 0.5 * h
    for _ in range(8):
        tau = min(max(tau, 1e-300), h)
        substep(method, model, p, y, f, tau, K, V, jac, lu, out)
        rhs_into(model, out, p, fout)
        g = out[comp] - level
        slope = fout[comp]
        if slope == 0.0:
            break
        dtau = g / slope
        tau -= dtau
        if abs(dtau) <= 1e-14 * max(h, 1e-300) + 1e-15:
            break
    tau = min(max(tau, 0.0), h)
    substep(method, model, p, y, f, tau, K, V, jac, lu, out)
    rhs_into(model, out, p, fout)
    return tau


@numba.njit(cache=True, error_model="numpy")
def _hermite_rate_root(y0, y1, m0, m1, h):
    """Root s∈[0,1] of the derivative of the cubic Hermite interpolant on one step."""
    delta = y1 - y0
    qa = 3.0 * (-2.0 * delta + h * (m0 + m1))
    qb = 2.0 * (3.0 * delta - h * (2.0 * m0 + m1))
    qc = h * m0
    if abs(qa) < 1e-14 * (abs(qb) + abs(qc)):
        return min(max(-qc / qb, 0.0), 1.0) if qb != 0.0 else 0.5
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        disc = 0.0
    sq = np.sqrt(disc)
    q = -0.5 * (qb + (sq if qb >= 0 else -sq))
    r1 = q / qa
    r2 = qc / q if q != 0.0 else r1
    if 0.0 <= r1 <= 1.0:
        return r1
    if 0.0 <= r2 <= 1.0:
        return r2
    return min(max(r1, 0.0), 1.0)


@numba.njit(cache=True, error_model="numpy")
def _locate_extremum(method, model, p, y, f, ynew, fnew, h, comp, K, V, jac, lu, out, fout):
    """Sub-step τ at which the rate of ``comp`` vanishes: Hermite guess, then secant on
    f_comp(y(τ)) with the method's own sub-steps. Writes y(τ) and f(y(τ))."""
    s0 = _hermite_rate_root(y[comp], ynew[comp], f[comp], fnew[comp], h)
    ta = s0 * h
    tb = min(h, ta + 1e-3 * h) if ta < 0.5 * h else max(0.0, ta - 1e-3 * h)
    substep(method, model, p, y, f, ta, K, V, jac, lu, out)
    rhs_into(model, out, p, fout)
    ga = fout[comp]
    for _ in range(10):
        substep(method, model, p, y, f, tb, K, V, jac, lu, out)
        rhs_into(model, out, p, fout)
        gb = fout[comp]
        if gb == ga or gb == 0.0:
            break
        tc = tb - gb * (tb - ta) / (gb - ga)
        ta, ga = tb, gb
        tb = min(max(tc, 0.0), h)
        if abs(tb - ta) <= 1e-11 * h:
            break
    substep(method, model, p, y, f, tb, K, V, jac, lu, out)
    rhs_into(model, out, p, fout)
    return tb


@numba.njit(cache=True, error_model="numpy")
def _record(events, n, cap, t, y, kind):
    if n < cap:
        events[n, 0] = t
        events[n, 1] = y[0]
        events[n, 2] = y[1]
        events[n, 3] = y[2]
        events[n, 4] = kind
    return n + 1


@numba.njit(cache=True, error_model="numpy")
def first_theta_level(theta0):
    """The first section θ = π/2 − nπ strictly below θ0."""
    n = np.floor((0.5 * np.pi - theta0) / np.pi) + 1.0
    return 0.5 * np.pi - n * np.pi


@numba.njit(cache=True, error_model="numpy")
def first_phi_level(phi0):
    """The first section φ = −mπ strictly below φ0."""
    return np.pi * (np.ceil(phi0 / np.pi) - 1.0)


# --- early stopping: the section return map has settled on a cycle -----------------
#: longest period p (in section crossings) the settle test tries (= observables'
#: MAX_LOCK_PERIOD)
SETTLE_MAX_PERIOD = 12
#: consecutive returns that must repeat for the orbit to count as settled
SETTLE_REPEATS = 3
#: fewest measured crossings of the settled section before the measurement may stop
#: (frequencies come from a line fit to the crossing times)
SETTLE_MIN_SECTIONS = 8
#: ring of the last section values kept per section (≥ SETTLE_MAX_PERIOD + SETTLE_REPEATS)
SETTLE_RING = 16


@numba.njit(cache=True, error_model="numpy")
def _ring_push(ring, count, value):
    ring[count % SETTLE_RING] = value
    return count + 1


@numba.njit(cache=True, error_model="numpy")
def settled(ring, count, tol):
    """|q| when the last SETTLE_REPEATS returns of a section map repeat with some period
    p ≤ SETTLE_MAX_PERIOD: |x_n − x_{n−p} + qπ| < tol (rad) for one integer q, i.e. the
    orbit lies on a p-cycle of the map to within ``tol`` (a TB or TT cycle has q = 0 on
    the bounded angle, a p:q locked cycle q ≥ 1 on the rotating one); −1 when it does not.
    ring: the last values (see _ring_push), count: how many were pushed."""
    for period in range(1, SETTLE_MAX_PERIOD + 1):
        if count < period + SETTLE_REPEATS:
            return -1
        ok = True
        q0 = 0.0
        for r in range(SETTLE_REPEATS):
            n = count - 1 - r
            d = ring[n % SETTLE_RING] - ring[(n - period) % SETTLE_RING]
            q = np.floor(-d / np.pi + 0.5)
            if r == 0:
                q0 = q
            elif q != q0:
                ok = False
                break
            if abs(d + q0 * np.pi) >= tol:
                ok = False
                break
        if ok:
            return int(abs(q0))
    return -1


@numba.njit(cache=True, error_model="numpy")
def _transient_return(method, model, p, y, f, ynew, h, comp, level, K, V, jac, lu, out, fout,
                      ring, n_ring, tol):
    """During the transient: locate the crossing of section ``comp`` (0: θ, 1: φ) at
    ``level`` in the step, push the other angle's value on ``ring`` and test it
    (:func:`settled`). Returns (new ring count, settled's q or −1)."""
    _locate_level(method, model, p, y, f, ynew, h, comp, level, K, V, jac, lu, out, fout)
    n_ring = _ring_push(ring, n_ring, out[1 - comp])
    return n_ring, settled(ring, n_ring, tol)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _step_to(method, model, p, t, target, h, h_max, rtol, atol, K, V, jac, lu, y, f, ynew,
             fnew, counters):
    """One accepted step from (t, y) towards ``target``, clipped so as not to pass it.

    Returns (t_new, h_taken, h_next, status); a clipped step accepted whole lands exactly on
    ``target``, and the trial step for the next one is not shrunk by the clipping.
    """
    h_try = h
    clipped = False
    if t + h_try >= target:
        h_try = target - t
        clipped = True
    h_taken, h_next, st = advance(method, model, p, y, f, h_try, h_max, rtol, atol,
                                       K, V, jac, lu, ynew, fnew, counters)
    if st != STATUS_OK:
        return t, h_taken, h, st
    if clipped and h_taken == h_try:
        return target, h_taken, (h if method == METHOD_RK4 else max(h, h_next)), st
    return t + h_taken, h_taken, h_next, st


# --- drivers -------------------------------------------------------------------------
@numba.njit(cache=True, error_model="numpy")
def integrate_observed(model, p, y0, t_transient, t_measure, method, h_init, rtol, atol,
                       h_max, max_steps, stop_sections, settle_tol, events, summary, y_final):
    """Integrate from y0 over t̃ ∈ [0, t_transient + t_measure]; observe after the transient.

    Parameters
    ----------
    model, p : right-hand side code and its parameter vector (see :mod:`reduced_model.rhs`)
    y0 : (3,) initial (θ, φ, α13)
    t_transient, t_measure : durations in units 1/γ̇
    method : METHOD_* code; h_init : first (RK4: every) step; rtol, atol : tolerances of the
        adaptive methods; h_max : largest step; max_steps : cap on accepted steps
    stop_sections : stop the measurement once this many θ- or φ-sections were crossed
        (0 = never); frequencies are then taken from the crossing times
    settle_tol : early stopping (0 = off). The value of φ at every θ-section crossing and
        of θ at every φ-section crossing is kept; once either return map repeats to within
        settle_tol rad (:func:`settled`: the orbit is on a TT, TB or p:q cycle), the
        transient ends there, and the measurement ends as soon as it has seen the cycle
        repeat again with at least SETTLE_MIN_SECTIONS crossings of that section. An orbit
        that is not on a cycle (intermittent, quasi-periodic) never settles and runs the
        full length.
    events : (cap, 5) output buffer [t, θ, φ, α13, kind] (see EV_*); summary : (N_SUMMARY,)
        output (see S_*); y_final : (3,) output state
    """
    K, V, jac, lu = _new_work()
    y = V[3]
    f = V[4]
    ynew = V[5]
    fnew = V[6]
    out = np.empty(3)
    fout = np.empty(3)
    counters = np.zeros(2, dtype=np.int64)
    cap = events.shape[0]
    for j in range(3):
        y[j] = y0[j]
    rhs_into(model, y, p, f)
    counters[0] += 1
    t = 0.0
    t_end = t_transient + t_measure
    h = min(h_init, h_max)
    status = STATUS_OK
    theta_level = first_theta_level(y[0])
    phi_level = first_phi_level(y[1])
    measuring = t_transient <= 0.0
    n_events = 0
    n_theta = 0
    n_phi = 0
    integ = np.zeros(3)
    lo = np.empty(3)
    hi = np.empty(3)
    for j in range(3):
        lo[j] = y[j]
        hi[j] = y[j]
        summary[S_THETA_START + j] = y[j]
    t_meas_start = 0.0
    steps = 0
    # returns of the two sections (φ at θ-crossings, θ at φ-crossings) for early stopping
    early = settle_tol > 0.0
    ring_theta = np.empty(SETTLE_RING)
    ring_phi = np.empty(SETTLE_RING)
    n_ring_theta = 0
    n_ring_phi = 0
    settled_now = False
    while t < t_end:
        if steps >= max_steps:
            status = STATUS_MAX_STEPS
            break
        target = t_end if measuring else t_transient
        t_new, h_taken, h, st = _step_to(method, model, p, t, target, h, h_max, rtol, atol,
                                         K, V, jac, lu, y, f, ynew, fnew, counters)
        if st != STATUS_OK:
            status = st
            break
        if not (np.isfinite(ynew[0]) and np.isfinite(ynew[1]) and np.isfinite(ynew[2])):
            status = STATUS_NONFINITE
            break
        steps += 1
        if measuring:
            while ynew[0] < theta_level:
                tau = _locate_level(method, model, p, y, f, ynew, h_taken, 0, theta_level,
                                    K, V, jac, lu, out, fout)
                out[0] = theta_level
                n_events = _record(events, n_events, cap, t + tau, out, EV_THETA_SECTION)
                n_theta += 1
                theta_level -= np.pi
                if early:
                    n_ring_theta = _ring_push(ring_theta, n_ring_theta, out[1])
                    if n_theta >= SETTLE_MIN_SECTIONS:
                        # a locked cycle (φ rotates too) stops once φ has crossed often
                        # enough for the regime test (two crossings) and its frequency
                        q = settled(ring_theta, n_ring_theta, settle_tol)
                        if q == 0 or (q > 0 and n_phi >= 3):
                            settled_now = True
            while ynew[1] < phi_level:
                tau = _locate_level(method, model, p, y, f, ynew, h_taken, 1, phi_level,
                                    K, V, jac, lu, out, fout)
                out[1] = phi_level
                n_events = _record(events, n_events, cap, t + tau, out, EV_PHI_SECTION)
                n_phi += 1
                phi_level -= np.pi
                if early:
                    n_ring_phi = _ring_push(ring_phi, n_ring_phi, out[0])
                    # only a TT cycle stops here: a locked one (q ≥ 1) stops on the
                    # θ-section map, the return map its classification reads
                    if n_phi >= SETTLE_MIN_SECTIONS and settled(ring_phi, n_ring_phi, settle_tol) == 0:
                        settled_now = True
            for c in range(3):
                rising = f[c] > 0.0 and fnew[c] <= 0.0
                falling = f[c] < 0.0 and fnew[c] >= 0.0
                if rising or falling:
                    tau = _locate_extremum(method, model, p, y, f, ynew, fnew, h_taken, c,
                                           K, V, jac, lu, out, fout)
                    kind = EV_THETA_MAX + 2 * c + (0 if rising else 1)
                    n_events = _record(events, n_events, cap, t + tau, out, kind)
                    lo[c] = min(lo[c], out[c])
                    hi[c] = max(hi[c], out[c])
            for j in range(3):
                # cubic-Hermite quadrature of the step (4th order)
                integ[j] += 0.5 * h_taken * (y[j] + ynew[j]) + h_taken * h_taken / 12.0 * (f[j] - fnew[j])
                lo[j] = min(lo[j], ynew[j])
                hi[j] = max(hi[j], ynew[j])
        else:
            while ynew[0] < theta_level:
                if early:
                    n_ring_theta, q = _transient_return(method, model, p, y, f, ynew, h_taken, 0,
                                                        theta_level, K, V, jac, lu, out, fout,
                                                        ring_theta, n_ring_theta, settle_tol)
                    settled_now = settled_now or q >= 0
                theta_level -= np.pi
            while ynew[1] < phi_level:
                if early:
                    n_ring_phi, q = _transient_return(method, model, p, y, f, ynew, h_taken, 1,
                                                      phi_level, K, V, jac, lu, out, fout,
                                                      ring_phi, n_ring_phi, settle_tol)
                    settled_now = settled_now or q >= 0
                phi_level -= np.pi
        t = t_new
        for j in range(3):
            y[j] = ynew[j]
            f[j] = fnew[j]
        if not measuring and (t >= t_transient or settled_now):
            # the transient ends at its time or as soon as the orbit is on a cycle; the
            # measurement then needs the cycle to repeat in crossings of its own
            measuring = True
            settled_now = False
            n_ring_theta = 0
            n_ring_phi = 0
            t_meas_start = t
            for j in range(3):
                lo[j] = y[j]
                hi[j] = y[j]
                summary[S_THETA_START + j] = y[j]
        if measuring and stop_sections > 0 and (n_theta >= stop_sections or n_phi >= stop_sections):
            break
        if measuring and settled_now:
            break
    duration = t - t_meas_start
    for j in range(3):
        y_final[j] = y[j]
        summary[S_MEAN_THETA + j] = integ[j] / duration if duration > 0 else y[j]
    summary[S_MIN_THETA] = lo[0]
    summary[S_MAX_THETA] = hi[0]
    summary[S_MIN_PHI] = lo[1]
    summary[S_MAX_PHI] = hi[1]
    summary[S_MIN_ALPHA] = lo[2]
    summary[S_MAX_ALPHA] = hi[2]
    summary[S_T_FINAL] = t
    summary[S_T_MEAS_START] = t_meas_start
    summary[S_N_STEPS] = steps
    summary[S_N_REJECTED] = counters[1]
    summary[S_N_EVALS] = counters[0]
    summary[S_STATUS] = status
    summary[S_N_EVENTS] = n_events
    summary[S_OVERFLOW] = 1.0 if n_events > cap else 0.0
    summary[S_N_THETA_SECTIONS] = n_theta
    summary[S_N_PHI_SECTIONS] = n_phi
    summary[S_H_LAST] = h


@numba.njit(cache=True, error_model="numpy")
def integrate_samples(model, p, y0, t_samples, method, h_init, rtol, atol, h_max,
                      max_steps, out):
    """Trajectory at the increasing times ``t_samples`` (units 1/γ̇, first ≥ 0).

    Steps are clipped to land on every sample time. out: (len(t_samples), 3).
    Returns (status, accepted steps, rhs evaluations).
    """
    K, V, jac, lu = _new_work()
    y = V[3]
    f = V[4]
    ynew = V[5]
    fnew = V[6]
    counters = np.zeros(2, dtype=np.int64)
    for j in range(3):
        y[j] = y0[j]
    rhs_into(model, y, p, f)
    counters[0] += 1
    t = 0.0
    h = min(h_init, h_max)
    steps = 0
    for k in range(t_samples.shape[0]):
        target = t_samples[k]
        while t < target:
            if steps >= max_steps:
                for kk in range(k, t_samples.shape[0]):
                    for j in range(3):
                        out[kk, j] = np.nan
                return STATUS_MAX_STEPS, steps, counters[0]
            t, h_taken, h, st = _step_to(method, model, p, t, target, h, h_max, rtol, atol,
                                         K, V, jac, lu, y, f, ynew, fnew, counters)
            if st != STATUS_OK:
                for kk in range(k, t_samples.shape[0]):
                    for j in range(3):
                        out[kk, j] = np.nan
                return st, steps, counters[0]
            steps += 1
            for j in range(3):
                y[j] = ynew[j]
                f[j] = fnew[j]
        for j in range(3):
            out[k, j] = y[j]
    return STATUS_OK, steps, counters[0]


@numba.njit(cache=True, error_model="numpy")
def integrate_fixed_steps(method, model, p, y0, h, n_steps, out):
    """n_steps steps of constant size h of any method, without error control (the
    Rosenbrock Jacobian is refreshed every step). Writes the final state into ``out``.
    Used to measure each method's convergence order."""
    K, V, jac, lu = _new_work()
    y = V[3]
    f = V[4]
    for j in range(3):
        y[j] = y0[j]
    for _ in range(n_steps):
        rhs_into(model, y, p, f)
        if method == METHOD_RK4:  # the inlined hot paths
            _rk4_stages(model, p, y, f, h, K, V[0], out)
        elif method == METHOD_DOPRI5:
            _erk_stages(model, p, y, f, h, 1, K, V[0], out)
        elif method == METHOD_DOP853:
            _erk_stages(model, p, y, f, h, 2, K, V[0], out)
        else:
            if method == METHOD_ROSENBROCK:
                _jacobian_fd(model, p, y, f, jac, V[0], V[1])
            substep(method, model, p, y, f, h, K, V, jac, lu, out)
        for j in range(3):
            y[j] = out[j]


__all__ = ["EV_THETA_SECTION", "EV_PHI_SECTION", "substep", "advance", "first_theta_level",
           "first_phi_level", "SETTLE_MAX_PERIOD", "SETTLE_REPEATS", "SETTLE_MIN_SECTIONS",
           "SETTLE_RING", "settled", "integrate_observed", "integrate_samples",
           "integrate_fixed_steps"]
