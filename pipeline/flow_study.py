"""The RBC mesh in shear flow at two resolutions, classified like the reduced model
(issue 22; docs/flow.md): what ``rbcshear flow`` computes.

Units: shear stress Pa, viscosities Pa·s inside (mPa·s at the command line), shear rate
1/s, γ̇* = γ̇ η0 R0/μ (spec 0), strain = γ̇t, angles rad (and degrees in the names ``*_deg``),
frequencies per γ̇ (half-turns, changes of π, per unit strain) and per τ = η0R0/μ.

One run: the relaxed rest state (spec 2.1) in unbounded simple shear at viscosity ratio λ
(:mod:`mesh_sim.stokes`, :mod:`mesh_sim.stokes_double`, :mod:`mesh_sim.flow_run`), θ, φ, α13 sampled every
``SAMPLE_STRAIN`` (:class:`mesh_sim.flow_shape.BodyFrameTracker`), classified by the rules
of the reduced model (:func:`reduced_model.series_observables.classify_series`) over the
second half of the strain, then over the whole periods that fit in it
(:func:`classify_window`). The study runs N and a coarse
N_c ≈ N/2 (h ratio √2); the numerical error of a number q is estimated as the Richardson
difference of a first-order method, |q(N) − q(N_c)| / ((N/N_c)^{1/2} − 1) (the order 1
measured for the quadrature, docs/flow.md §2), and the regime counts as sure when both
resolutions agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mesh_sim.flow_run import FlowSettings, MembraneDynamics, integrate_flow
from mesh_sim.flow_shape import BodyFrameTracker
from mesh_sim.mesh import MIN_VERTICES
from mesh_sim.rest_state import build_rest_state
from mesh_sim.stokes_double import make_flow
from reduced_model.series_observables import classify_series

__all__ = ["MU_OVER_R0_PA", "ETA_IN_PA_S", "SAMPLE_STRAIN", "FlowCase", "classify_window", "run_flow_case",
           "flow_study",
           "richardson_error"]

#: μ/R0 in Pa for μ = 6 μN/m, R0 = 3.28 μm (spec 0): τ = γ̇* μ/R0
R0_UM = math.sqrt(135.0 / (4.0 * math.pi))
MU_PN_PER_UM = 6.0
MU_OVER_R0_PA = MU_PN_PER_UM / R0_UM          # pN/μm² = Pa
#: the inner viscosity of spec 0 (Pa·s): with λ given, η0 = η_in/λ unless given
ETA_IN_PA_S = 0.01
SAMPLE_STRAIN = 0.05
#: the observables compared between the resolutions
COMPARED = ("theta_mean_deg", "f_phi_per_gamma", "f_theta_per_gamma", "theta_amplitude_deg",
            "alpha13_mean", "alpha13_amplitude")


@dataclass(frozen=True)
class FlowCase:
    """The flow: η0 (Pa·s), γ̇ (1/s), λ, strain, vertices, mesh seed."""

    eta0: float
    shear_rate: float
    viscosity_ratio: float
    strain: float
    n_vertices: int

    @property
    def shear_rate_reduced(self):
        """γ̇* = γ̇ η0 R0/μ."""
        return self.shear_rate * self.eta0 / MU_OVER_R0_PA

    @property
    def shear_stress(self):
        """τ = η0 γ̇ (Pa)."""
        return self.eta0 * self.shear_rate


def _observables(c, shear_rate_reduced):
    s = c.swinging
    deg = math.degrees
    return dict(regime=c.regime, decided_by=c.decided_by, undetermined_reason=c.undetermined_reason,
                f_phi_per_gamma=c.f_phi, f_phi_stderr=c.f_phi_stderr, f_theta_per_gamma=c.f_theta,
                f_theta_stderr=c.f_theta_stderr, f_phi_per_tau=c.f_phi * shear_rate_reduced,
                theta_rotations=c.theta_rotations, phi_rotations=c.phi_rotations,
                theta_mean_deg=deg(s["theta_mean"]), theta_amplitude_deg=deg(s["theta_amplitude"]),
                phi_amplitude_deg=deg(s["phi_amplitude"]), alpha13_mean=s["alpha13_mean"],
                alpha13_amplitude=s["alpha13_amplitude"], T_tt_strain=s["T_tt"])


def classify_window(traj, shear_rate_reduced):
    """The classification of the series traj (n, 4: strain, θ, φ, α13) measured over its
    second half, then again over the whole periods of the rotating angle that fit in that
    half (so that ⟨θ⟩ and the amplitudes are averages over whole periods)."""
    t_end = traj[-1, 0]
    c = classify_series(*traj.T, t_transient=0.5 * t_end, shear_rate=shear_rate_reduced)
    f = c.f_phi if c.regime == "TT" else c.f_theta if c.regime == "TB" else math.nan
    if math.isfinite(f) and f > 0:
        periods = math.floor(0.5 * t_end * f)
        if periods >= 1:
            start = t_end - periods / f
            if traj[0, 0] <= start < traj[-4, 0]:
                c = classify_series(*traj.T, t_transient=start, shear_rate=shear_rate_reduced)
    return c


def run_flow_case(case: FlowCase, keep_every=1.0, progress=None):
    """One resolution: dict with ``trajectory`` (strain, θ, φ, α13 arrays), the
    observables, the run's ``checks`` and ``cost``, and ``states`` [(strain, x)] every
    ``keep_every`` strain (for the ParaView series), ``rest`` the rest state."""
    rest = build_rest_state(case.n_vertices)
    flow = make_flow(rest.faces, case.eta0, case.shear_rate, case.viscosity_ratio)
    dyn = MembraneDynamics(rest.model, flow)
    tracker = BodyFrameTracker(rest.vertices, rest.faces)
    rows, states = [], []

    def observe(strain, x):
        th, ph, al, _ = tracker.measure(x)
        rows.append((strain, th, ph, al))
        if not states or strain >= states[-1][0] + keep_every - 1e-9:
            states.append((strain, x.copy()))

    res = integrate_flow(dyn, rest.vertices, FlowSettings(strain=case.strain, sample_strain=SAMPLE_STRAIN),
                         observe, progress)
    traj = np.array(rows)
    out = dict(n_vertices=int(rest.n_vertices), trajectory=traj, states=states, rest=rest, final=res.x)
    rep = res.report
    if len(traj) >= 8:
        c = classify_window(traj, case.shear_rate_reduced)
        out.update(_observables(c, case.shear_rate_reduced))
        out["measured_from_strain"] = float(traj[-1, 0] - c.measured_time)
    else:
        out.update(regime="undetermined", undetermined_reason="fewer than 8 samples")
    out["checks"] = {k: rep[k] for k in ("status", "strain", "area_drift_per_strain", "volume_drift_per_strain",
                                         "projection_max", "min_angle_deg", "max_dihedral_deg")}
    out["cost"] = {k: rep[k] for k in ("wall_s", "steps", "rejected", "evaluations", "lambda_max_per_s",
                                       "lambda_max_per_strain", "dt_stability_strain", "mean_step_strain",
                                       "step_limits")}
    return out


def richardson_error(fine, coarse, n_fine, n_coarse, order=1.0):
    """|q_f − q_c| / ((h_c/h_f)^order − 1), h ∝ N^{−1/2}: the error of q_f of a method of the
    given order (NaN when either is not finite)."""
    if not (isinstance(fine, (int, float)) and isinstance(coarse, (int, float))
            and math.isfinite(fine) and math.isfinite(coarse)):
        return math.nan
    ratio = math.sqrt(n_fine / n_coarse) ** order - 1.0
    return abs(fine - coarse) / ratio


def flow_study(case: FlowCase, progress=None):
    """The fine (N) and coarse (≈ N/2) runs and the estimated errors: dict with ``fine``,
    ``coarse`` (each :func:`run_flow_case`), ``errors`` {observable: estimate} and
    ``regime_agrees``."""
    coarse_case = FlowCase(case.eta0, case.shear_rate, case.viscosity_ratio, case.strain,
                           max(MIN_VERTICES, int(round(case.n_vertices / 2))))
    fine = run_flow_case(case, progress=progress)
    coarse = run_flow_case(coarse_case, keep_every=math.inf, progress=progress)
    errors = {k: richardson_error(fine.get(k), coarse.get(k), fine["n_vertices"], coarse["n_vertices"])
              for k in COMPARED}
    return dict(fine=fine, coarse=coarse, errors=errors,
                regime_agrees=fine.get("regime") == coarse.get("regime"))
