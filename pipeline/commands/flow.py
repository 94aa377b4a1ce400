"""``rbcshear flow``: the RBC mesh in unbounded simple shear (issue 22, docs/flow.md).

    rbcshear flow --shear-stress PA | --shear-rate GSTAR [--viscosity-ratio L]
                  [--outer-viscosity MPAS] --strain S [--vertices N] [--out DIR] [--json]

The trajectory (θ, φ, α13 against strain), the regime, ⟨θ⟩, f/γ̇ and the swinging of the
cell at N vertices, each with its numerical error estimated from a second run at ≈ N/2
(:func:`pipeline.flow_study.flow_study`), the cost, and with ``--out`` a ParaView series
of the cell in flow (time = strain) and flow.json. Units: Pa, mPa·s, γ̇* = γ̇η0R0/μ,
angles in degrees (``*_deg``), frequencies per γ̇ and per τ = η0R0/μ. λ = 1 is explicit;
λ ≠ 1 solves the double-layer equation by GMRES at every velocity (≈ 10–20 times dearer).

JSON keys (part of the interface): ``shear_stress_Pa``, ``shear_rate_reduced``,
``shear_rate_per_s``, ``outer_viscosity_mPas``, ``viscosity_ratio``, ``strain``, ``regime``,
``regime_agrees``, ``theta_mean_deg``, ``f_phi_per_gamma``, ``errors`` {observable: estimate},
``fine`` and ``coarse`` (per resolution: n_vertices, the observables, checks, cost),
``trajectory`` {strain, theta_rad, phi_rad, alpha13}, ``written``.
"""
from __future__ import annotations

import math
import os
import sys

from pipeline.commands import finite_float, format_value
from pipeline.progress import progress_enabled

__all__ = ["register", "run_flow", "print_flow", "flow_case"]

# Lazy imports: the handlers import mesh_sim, reduced_model and the flow study inside, as
# every command module does, so that building the parser (`rbcshear --help`) stays fast
# (docs/performance.md).

#: a run longer than this many strain units is refused (a TT period is ~10–30)
MAX_STRAIN = 2000.0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "flow", help="the RBC mesh in simple shear flow (boundary integrals)",
        description="Move the relaxed RBC mesh with unbounded simple shear (Stokes flow; viscosity ratio "
                    "1 by the single layer, else the double layer and GMRES) "
                    "and report theta, phi, alpha13 against strain, the regime, <theta> and f/gamma with "
                    "errors estimated from two resolutions (docs/flow.md).")
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--shear-stress", type=finite_float, metavar="PA", help="shear stress eta0*gamma in Pa")
    g.add_argument("--shear-rate", type=finite_float, metavar="GSTAR",
                   help="reduced shear rate gamma* = gamma*eta0*R0/mu")
    p.add_argument("--viscosity-ratio", type=finite_float, default=1.0, metavar="L",
                   help="lambda = eta_in/eta0 (default 1, explicit; otherwise GMRES on the double layer, "
                        "0.05..20)")
    p.add_argument("--outer-viscosity", type=finite_float, default=None, metavar="MPAS",
                   help="eta0 in mPa*s (default eta_in/lambda = 10 mPa*s)")
    p.add_argument("--strain", type=finite_float, required=True, metavar="S", help="total strain gamma*t")
    p.add_argument("--vertices", type=int, default=578, metavar="N",
                   help="mesh vertices of the fine run (default 578; the coarse run has N/2)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write the ParaView series flow.pvd (one VTU per unit strain) and flow.json here")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run_flow, printer=print_flow)


def flow_case(args):
    """The checked :class:`~pipeline.flow_study.FlowCase` of the arguments (ValueError naming
    the flag, before any work)."""
    from mesh_sim.mesh import MAX_VERTICES, MIN_VERTICES
    from pipeline.flow_study import ETA_IN_PA_S, MU_OVER_R0_PA, FlowCase

    lam = args.viscosity_ratio
    if not 0.05 <= lam <= 20.0:
        raise ValueError(f"--viscosity-ratio {lam:g}: must lie in [0.05, 20] (at 0 the double-layer equation "
                         f"is singular; beyond 20 only the rigid limit is tested, "
                         f"in mesh_sim.flow_checks.rigid_limit_jeffery)")
    if args.outer_viscosity is not None and not args.outer_viscosity > 0:
        raise ValueError(f"--outer-viscosity {args.outer_viscosity:g}: must be > 0 mPa*s")
    eta0 = args.outer_viscosity * 1e-3 if args.outer_viscosity is not None else ETA_IN_PA_S / lam
    if args.shear_stress is not None:
        if not args.shear_stress > 0:
            raise ValueError(f"--shear-stress {args.shear_stress:g}: must be > 0 Pa")
        rate = args.shear_stress / eta0
    else:
        if not args.shear_rate > 0:
            raise ValueError(f"--shear-rate {args.shear_rate:g}: must be > 0")
        rate = args.shear_rate * MU_OVER_R0_PA / eta0
    if not 0 < args.strain <= MAX_STRAIN:
        raise ValueError(f"--strain {args.strain:g}: must be > 0 and at most {MAX_STRAIN:g}")
    n = args.vertices
    if not MIN_VERTICES * 2 <= n <= MAX_VERTICES:
        raise ValueError(f"--vertices {n}: must be an integer between {2 * MIN_VERTICES} and {MAX_VERTICES} "
                         f"(the coarse run has N/2)")
    if args.out and os.path.exists(args.out) and not os.path.isdir(args.out):
        raise ValueError(f"--out {args.out!r}: exists and is not a directory")
    return FlowCase(eta0=eta0, shear_rate=rate, viscosity_ratio=lam, strain=float(args.strain), n_vertices=n)


def _resolution_json(run):
    skip = ("trajectory", "states", "rest", "final")
    return {k: v for k, v in run.items() if k not in skip}


def run_flow(args) -> dict:
    """``rbcshear flow``: check, run the two resolutions, write the series, return the JSON."""
    from pipeline.flow_study import flow_study

    case = flow_case(args)
    bar = None
    if progress_enabled():
        from tqdm.auto import tqdm

        bar = tqdm(total=2 * case.strain, file=sys.stderr, unit="strain", desc="flow")
    done = [0.0, 0.0]

    def progress(strain):
        if bar is not None:
            if strain < done[1]:
                done[0] += done[1]
            done[1] = strain
            bar.n = done[0] + strain
            bar.refresh()

    try:
        study = flow_study(case, progress)
    finally:
        if bar is not None:
            bar.close()
    fine, coarse = study["fine"], study["coarse"]
    traj = fine["trajectory"]
    result = dict(shear_stress_Pa=case.shear_stress, shear_rate_reduced=case.shear_rate_reduced,
                  shear_rate_per_s=case.shear_rate, outer_viscosity_mPas=case.eta0 * 1e3,
                  viscosity_ratio=case.viscosity_ratio, strain=case.strain,
                  regime=fine.get("regime"), regime_agrees=study["regime_agrees"],
                  theta_mean_deg=fine.get("theta_mean_deg"), f_phi_per_gamma=fine.get("f_phi_per_gamma"),
                  f_theta_per_gamma=fine.get("f_theta_per_gamma"), errors=study["errors"],
                  fine=_resolution_json(fine), coarse=_resolution_json(coarse),
                  trajectory=dict(strain=traj[:, 0].tolist(), theta_rad=traj[:, 1].tolist(),
                                  phi_rad=traj[:, 2].tolist(), alpha13=traj[:, 3].tolist()),
                  note="errors: Richardson estimates of the N run from the N/2 run for a first-order "
                       "quadrature; regime_agrees: both resolutions give the same regime")
    if fine["checks"]["status"] != "ok" or coarse["checks"]["status"] != "ok":
        result["__exit_status__"] = 1
    if args.out:
        result["written"] = _write_files(args.out, fine, result)
    return result


def _write_files(folder, fine, result) -> list:
    """The ParaView series (one VTU per unit strain, time = strain) and flow.json."""
    import json

    from pipeline.commands.printing import json_safe
    from pipeline.outputs import atomic_path
    from pipeline.state_series import SeriesState, write_state_series

    os.makedirs(folder, exist_ok=True)
    rest = fine["rest"]
    width = len(str(len(fine["states"])))
    series = [SeriesState(s, f"flow_{i:0{width}d}.vtu", x, None, dict(strain=s))
              for i, (s, x) in enumerate(fine["states"])]
    written = [str(p) for p in write_state_series(folder, "flow.pvd", series, rest.model, rest.faces,
                                                  rest.vertices, "strain (gamma t)")]
    path = os.path.join(folder, "flow.json")
    with atomic_path(path) as tmp:
        with open(tmp, "w") as fh:
            json.dump(json_safe({k: v for k, v in result.items() if k != "__exit_status__"}), fh, indent=2)
    written.append(path)
    return [os.path.abspath(p) for p in written]


def print_flow(result: dict) -> None:
    f, c, e = result["fine"], result["coarse"], result["errors"]
    print(f"flow: tau = {result['shear_stress_Pa']:.4g} Pa, gamma* = {result['shear_rate_reduced']:.4g} "
          f"(gamma = {result['shear_rate_per_s']:.4g} /s), eta0 = {result['outer_viscosity_mPas']:.4g} mPa*s, "
          f"lambda = {result['viscosity_ratio']:g}, strain {result['strain']:g}")
    print(f"{'quantity':<22} {'N=' + str(f['n_vertices']):>12} {'N=' + str(c['n_vertices']):>12} {'error':>10}")
    print(f"{'regime':<22} {f.get('regime', 'none'):>12} {c.get('regime', 'none'):>12} "
          f"{'agree' if result['regime_agrees'] else 'DIFFER':>10}")
    for key in ("theta_mean_deg", "theta_amplitude_deg", "f_phi_per_gamma", "f_theta_per_gamma", "alpha13_mean",
                "alpha13_amplitude"):
        print(f"{key:<22} {format_value(f.get(key)):>12} {format_value(c.get(key)):>12} "
              f"{format_value(e.get(key), '.2g'):>10}")
    for r in (f, c):
        if r.get("undetermined_reason"):
            print(f"N={r['n_vertices']}: regime undetermined: {r['undetermined_reason']}")
    for name, r in (("N=" + str(f["n_vertices"]), f), ("N=" + str(c["n_vertices"]), c)):
        k, s = r["checks"], r["cost"]
        print(f"{name}: {k['status']}; {s['steps']} steps in {s['wall_s']:.1f} s, lambda_max = "
              f"{s['lambda_max_per_strain']:.3g} per strain, dA/A per strain {k['area_drift_per_strain']:.1e}, "
              f"dV/V per strain {k['volume_drift_per_strain']:.1e}, smallest angle {k['min_angle_deg']:.1f} deg")
    if "written" in result:
        print(f"wrote {len(result['written'])} files")
    if not math.isfinite(result.get("f_phi_per_gamma") or math.nan):
        print("f/gamma: none measured")
