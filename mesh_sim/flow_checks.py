"""The membrane-in-flow checks with closed forms (spec 3.4, docs/flow.md §4), one function
each, returning the measured number beside the closed form and the run's report, for the
tests, the benchmark and the ``mesh_flow_checks`` numbers of docs/flow.md.

Units: μm, pN, s, Pa·s (= pN·s/μm²); strain = γ̇t. The shells are spheres (or spheroids)
of the area of the RBC (R = 3.28 μm) made of the spring network of spec 2.2, stress-free
in their own shape; "stiff" means the capillary number Ca = η0 γ̇ R/μ is small.

- :func:`rigid_rotation`: a stiff spherical shell turns at Ω3 = −γ̇/2 (the vorticity);
- :func:`jeffery_quarter_period`: a stiff prolate spheroid of aspect ratio r tumbles with the
  period T = 2π(r + 1/r)/γ̇ of Jeffery (1922), tan θ = −r tan(γ̇t/(r + 1/r)): from θ = 0 it
  reaches θ = −π/2 at the strain γ̇T/4 = (π/2)(r + 1/r);
- :func:`rigid_limit_jeffery`: a *soft* prolate capsule (Ca = 1, tank-treading at λ = 1)
  becomes a rigid particle as λ = η_in/η0 → ∞ (its inner viscosity stops the shape and
  the membrane, Keller & Skalak 1982) and tumbles with Jeffery's period; the departure of the
  quarter period from (π/2)(r + 1/r) is O(1/λ);
- :func:`taylor_deformation`: an initially spherical capsule at small Ca takes the Taylor
  parameter D = (5/4)(2 + ν_s)/(1 + ν_s) · Ca, Ca = η0γ̇R/G_s, of Barthès-Biesel & Rallison
  (1981) (their E_s is the surface *shear* modulus) and the inclination π/4; the network's
  moduli (spec 2.2): G_s = μ, K_s = 2μ + k_d (bonds plus local area),
  ν_s = (K_s − G_s)/(K_s + G_s) — with k_d = μ, ν_s = ½ and D = (25/12) Ca;
- :func:`dissipation`: without flow Σ F_i·u_i = −dE/dt and E never rises;
- :func:`quadrature_errors`: the single layer on a sphere against its closed forms
  (translation u = 2Rf/3η, rigid rotation u = Ω × x, a uniform pressure u = 0), and
  :func:`convergence_order`, the fitted order of an error in h ∝ N^(−1/2).
"""
from __future__ import annotations

import math

import numpy as np

from .energy import EnergyModel
from .flow_run import FlowSettings, MembraneDynamics, integrate_flow
from .flow_shape import BodyFrameTracker
from .mesh import sphere_mesh
from .stokes import StokesFlow, vertex_areas_normals
from .stokes_double import make_flow

__all__ = ["R_CELL_UM", "shell", "ellipsoid_fit", "rigid_rotation", "jeffery_quarter_period", "rigid_limit_jeffery",
           "taylor_prediction", "taylor_deformation", "dissipation", "quadrature_errors", "convergence_order"]

#: the RBC's R0 = (S/4π)^{1/2} for S = 135 μm² (spec 0)
R_CELL_UM = math.sqrt(135.0 / (4.0 * math.pi))
ETA0 = 0.01    # Pa·s
GAMMA = 10.0   # 1/s


def shell(n, aspect=1.0, mu=6.0, kappa=0.2, k_local=None):
    """(x (N,3) μm, EnergyModel) of a stress-free spheroid of N vertices: axes
    (r^{2/3}, r^{−1/3}, r^{−1/3})·R (volume of the sphere of radius R_CELL_UM), long axis x1."""
    m = sphere_mesh(n, R_CELL_UM)
    x = m.vertices * np.array([aspect ** (2 / 3), aspect ** (-1 / 3), aspect ** (-1 / 3)])
    model = EnergyModel.from_reference(x, m.faces, mu=mu, kappa=kappa, k_local=k_local)
    return x, model


def ellipsoid_fit(x):
    """(semi-axes (3,) descending, axes (3,3) as columns) of the centred quadric xᵀAx = 1
    fitted to the points x (N,3) by linear least squares."""
    y = x - x.mean(axis=0)
    design = np.column_stack([y[:, 0] ** 2, y[:, 1] ** 2, y[:, 2] ** 2, 2 * y[:, 0] * y[:, 1],
                              2 * y[:, 0] * y[:, 2], 2 * y[:, 1] * y[:, 2]])
    c = np.linalg.lstsq(design, np.ones(len(y)), rcond=None)[0]
    a = np.array([[c[0], c[3], c[4]], [c[3], c[1], c[5]], [c[4], c[5], c[2]]])
    w, v = np.linalg.eigh(a)
    return 1.0 / np.sqrt(w), v


def _run(x, model, strain, hold_area=False, observer=None, tol_um=2e-4, sample=0.05, viscosity_ratio=1.0):
    flow = make_flow(model.faces, ETA0, GAMMA, viscosity_ratio)
    dyn = MembraneDynamics(model, flow, hold_area=hold_area, hold_volume=True)
    res = integrate_flow(dyn, x, FlowSettings(strain=strain, tol_um=tol_um, sample_strain=sample),
                         observer)
    return dyn, res


def rigid_rotation(n, ca=0.005, strain=0.3):
    """A stiff sphere (μ = η0γ̇R/Ca): dict with Ω3/γ̇ fitted to the final velocity field
    (u = U + Ω × (x − c) by least squares; exact −0.5), the Taylor parameter left (exact ≈ 0)
    and the run's report."""
    mu = ETA0 * GAMMA * R_CELL_UM / ca
    x, model = shell(n, mu=mu, kappa=0.2 * mu / 6.0)
    dyn, res = _run(x, model, strain)
    u = dyn.velocity(res.x)
    r = res.x - res.x.mean(axis=0)
    # u = U + Ω × r: rows of the 3N × 6 least-squares system
    a = np.zeros((3 * n, 6))
    for k in range(3):
        a[k::3, k] = 1.0
    a[0::3, 4], a[0::3, 5] = r[:, 2], -r[:, 1]
    a[1::3, 3], a[1::3, 5] = -r[:, 2], r[:, 0]
    a[2::3, 3], a[2::3, 4] = r[:, 1], -r[:, 0]
    sol = np.linalg.lstsq(a, u.ravel(), rcond=None)[0]
    semi, _ = ellipsoid_fit(res.x)
    return dict(omega3_per_gamma=sol[5] / GAMMA, omega_other_per_gamma=float(np.hypot(sol[3], sol[4]) / GAMMA),
                taylor=float((semi[0] - semi[2]) / (semi[0] + semi[2])), report=res.report)


def jeffery_quarter_period(n, aspect=2.0, ca=0.01, viscosity_ratio=1.0):
    """A prolate spheroid capsule (stress-free in its shape, long axis on x1) at capillary
    number ca and viscosity ratio λ: dict with the strain at which θ first reaches −π/2
    (exact (π/2)(r + 1/r), a quarter of Jeffery's period, for a rigid body; NaN when θ does
    not get there within that strain + 0.3), the smallest θ (rad) and the last φ (rad) of
    the run, and the run's report."""
    mu = ETA0 * GAMMA * R_CELL_UM / ca
    x, model = shell(n, aspect=aspect, mu=mu, kappa=0.2 * mu / 6.0)
    tracker = BodyFrameTracker(x, model.faces)
    rows = []
    exact = 0.5 * math.pi * (aspect + 1.0 / aspect)
    _, res = _run(x, model, exact + 0.3, observer=lambda s, y: rows.append((s, *tracker.measure(y)[:3])),
                  tol_um=1e-3, sample=0.1, viscosity_ratio=viscosity_ratio)
    t, th, ph = np.array(rows)[:, 0], np.array(rows)[:, 1], np.array(rows)[:, 2]
    return dict(quarter_period_strain=_first_crossing(t, th, -0.5 * math.pi), exact=exact,
                theta_min=float(th.min()), phi_end=float(ph[-1]), report=res.report)


def rigid_limit_jeffery(n, viscosity_ratios=(50.0, 100.0, 200.0, 400.0), aspect=2.0, ca=1.0):
    """The rigid-particle limit λ → ∞ of a soft prolate capsule (Keller & Skalak 1982: above
    a critical λ the tank-treading ellipsoid tumbles, and as λ → ∞ its membrane stops and its
    angle obeys Jeffery 1922). Runs :func:`jeffery_quarter_period` at λ = 1 (where this capsule
    tank-treads: θ stays above −π/2) and at each λ of ``viscosity_ratios`` (ascending,
    doubling). Returns a dict: ``relative_errors`` (quarter period over (π/2)(r + 1/r),
    minus 1, one per λ), ``order`` (p of err(λ) − err(2λ) ∝ λ^(−p), the least-squares slope of
    the successive differences; 1 for an O(1/λ) departure), ``limit`` and ``slope`` of the
    least-squares fit err = limit + slope/λ (``limit`` the quadrature's residue of the rigid
    body), ``lambda_one`` (the λ = 1 run's dict) and ``runs``."""
    lams = np.asarray(viscosity_ratios, dtype=float)
    lambda_one = jeffery_quarter_period(n, aspect, ca, 1.0)
    runs = [jeffery_quarter_period(n, aspect, ca, lam) for lam in lams]
    err = np.array([r["quarter_period_strain"] / r["exact"] - 1.0 for r in runs])
    diff = err[:-1] - err[1:]
    order = (float(-np.polyfit(np.log(lams[:-1]), np.log(np.abs(diff)), 1)[0])
             if len(diff) >= 2 and np.all(np.isfinite(diff)) and np.all(diff != 0) else math.nan)
    ok = np.isfinite(err)
    limit, slope = (np.linalg.lstsq(np.column_stack([np.ones(ok.sum()), 1.0 / lams[ok]]), err[ok], rcond=None)[0]
                    if ok.sum() >= 2 else (math.nan, math.nan))
    return dict(viscosity_ratios=lams, relative_errors=err, order=order, limit=float(limit), slope=float(slope),
                lambda_one=lambda_one, runs=runs)


def _first_crossing(t, y, level):
    """The first t where y falls through level, on the cubic through the four samples
    around it (NaN when it does not)."""
    below = np.flatnonzero(y < level)
    if not len(below) or below[0] == 0:
        return math.nan
    k = int(below[0]) - 1
    lo = max(0, min(k - 1, len(t) - 4))
    c = np.polyfit(t[lo:lo + 4] - t[k], y[lo:lo + 4] - level, 3)
    roots = [r.real for r in np.roots(c) if abs(r.imag) < 1e-12 and -1e-12 <= r.real <= t[k + 1] - t[k]]
    return float(t[k] + min(roots)) if roots else math.nan


def taylor_prediction(ca, mu=6.0, k_local=None):
    """D of small-deformation theory for the network's moduli at capillary number ca."""
    kd = mu if k_local is None else k_local
    ks = 2.0 * mu + kd
    nu = (ks - mu) / (ks + mu)
    return 1.25 * (2.0 + nu) / (1.0 + nu) * ca


def _taylor_and_inclination(y):
    """(D, inclination rad in [−π/2, π/2)) of the ellipsoid fitted to y (N,3)."""
    semi, axes = ellipsoid_fit(y)
    k3 = int(np.argmax(np.abs(axes[2, :])))
    inplane = [k for k in range(3) if k != k3]
    big = inplane[int(np.argmax(semi[inplane]))]
    small = inplane[int(np.argmin(semi[inplane]))]
    incl = math.atan2(axes[1, big], axes[0, big])
    incl = (incl + 0.5 * math.pi) % math.pi - 0.5 * math.pi
    return float((semi[big] - semi[small]) / (semi[big] + semi[small])), incl


def taylor_deformation(n, ca=0.02, strain=8.0, transient=2.0, viscosity_ratio=1.0):
    """An initially spherical capsule (μ = 6 pN/μm, κ = 0.2 pN·μm, k_d = μ) at capillary
    number ca and viscosity ratio λ (D is independent of λ at leading order): dict with the time means over strain [transient, strain] of D and of the
    inclination (rad) of the fitted ellipsoid, D's range there, the prediction
    D = taylor_prediction(ca), and the run's report. D oscillates about its mean with a
    period of ≈ 3.2 strain (±5 % at N = 162, ±12 % at 642): the discrete network is not
    isotropic, and its tank-treading material turns the stiff and soft directions through
    the shape; the mean is the small-deformation D."""
    mu = 6.0
    x, model = shell(n, mu=mu)
    flow_rate = ca * mu / (ETA0 * R_CELL_UM)
    flow = make_flow(model.faces, ETA0, flow_rate, viscosity_ratio)
    dyn = MembraneDynamics(model, flow, hold_area=False, hold_volume=True)
    rows = []

    def observe(s, y):
        if s >= transient - 1e-9:
            rows.append(_taylor_and_inclination(y))

    res = integrate_flow(dyn, x, FlowSettings(strain=strain, tol_um=2e-4, sample_strain=0.1), observe)
    d, incl = np.array(rows).T
    return dict(taylor=float(d.mean()), taylor_range=(float(d.min()), float(d.max())),
                inclination=float(incl.mean()), prediction=taylor_prediction(ca), report=res.report)


def dissipation(x, model, steps=40, dt=2e-4):
    """Without flow (λ = 1, η0 = 0.01 Pa·s): the energy E_k after each of ``steps`` Heun
    steps of ``dt`` s from x, and at x the power Σ F·u (pN·μm/s) with the one-sided
    differences (E(h) − E(0))/h for h = dt, dt/2, dt/4. Returns a dict."""
    flow = StokesFlow(model.faces, ETA0, shear_rate=0.0)
    dyn = MembraneDynamics(model, flow, hold_area=False, hold_volume=False)
    e0, f = dyn.forces(x)
    u = dyn.velocity(x)
    power = float(np.sum(f * u))
    rates = []
    for h in (dt, dt / 2, dt / 4):
        k1 = u
        k2 = dyn.velocity(x + h * k1)
        rates.append((dyn.forces(x + 0.5 * h * (k1 + k2))[0] - e0) / h)
    energies = [e0]
    y = x.copy()
    for _ in range(steps):
        k1 = dyn.velocity(y)
        k2 = dyn.velocity(y + dt * k1)
        y = y + 0.5 * dt * (k1 + k2)
        energies.append(dyn.forces(y)[0])
    return dict(power=power, rates=np.array(rates), steps=np.array([dt, dt / 2, dt / 4]),
                energies=np.array(energies))


def quadrature_errors(n, radius=1.7, eta=0.01):
    """The single layer of :class:`~mesh_sim.stokes.StokesFlow` on a sphere of N = n
    vertices and radius ``radius`` (μm) in a fluid of viscosity ``eta`` (Pa·s) against three
    closed forms: dict of the largest relative errors ``translation`` (uniform traction f:
    u = 2Rf/(3η), over |u|), ``rotation`` (traction 3ηΩ × x/R: u = Ω × x, over |Ω|R) and
    ``pressure`` (traction p n: u = 0, over pR/η)."""
    m = sphere_mesh(n, radius)
    area, normal = np.zeros(n), np.zeros((n, 3))
    vertex_areas_normals(m.vertices, m.faces, area, normal)
    flow = StokesFlow(m.faces, eta)
    x = m.vertices
    f = np.array([0.3, -1.0, 0.5])
    exact = 2.0 * radius * f / (3.0 * eta)
    e_t = np.abs(flow.disturbance(x, area[:, None] * f) - exact).max() / np.linalg.norm(exact)
    omega = np.array([0.2, 0.0, 1.0])
    u = flow.disturbance(x, area[:, None] * 3.0 * eta * np.cross(omega, x) / radius)
    e_r = np.abs(u - np.cross(omega, x)).max() / (np.linalg.norm(omega) * radius)
    p = 2.0
    e_p = np.abs(flow.disturbance(x, p * area[:, None] * normal)).max() / (p * radius / eta)
    return dict(translation=float(e_t), rotation=float(e_r), pressure=float(e_p))


def convergence_order(ns, errors):
    """The order p of errors ∝ h^p, h ∝ N^(−1/2): −2 × the least-squares log–log slope of
    |error| against N (NaN with fewer than two finite, non-zero errors). A negative p says
    the error does not fall with the resolution (another error dominates)."""
    ns, errors = np.asarray(ns, dtype=float), np.abs(np.asarray(errors, dtype=float))
    ok = np.isfinite(errors) & (errors > 0) & np.isfinite(ns) & (ns > 0)
    if ok.sum() < 2:
        return math.nan
    return float(-2.0 * np.polyfit(np.log(ns[ok]), np.log(errors[ok]), 1)[0])
