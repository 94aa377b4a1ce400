"""The scene computes of the membrane in flow (issue 22, docs/flow.md §7):

- ``mesh_flow_checks`` (stage ``flow_checks``): the closed forms of
  :mod:`mesh_sim.flow_checks` — the single layer on a sphere (translation, rotation,
  pressure), a stiff sphere turning at −γ̇/2, a stiff spheroid's quarter Jeffery period, the
  capsule's Taylor parameter at small Ca, Σ F·u = −dE/dt without flow — at two or three
  resolutions each, with the fitted orders in h ∝ N^(−1/2);
- ``mesh_flow_vs_reduced`` (stages ``flow_mesh``, ``flow_reduced``): the relaxed RBC mesh
  in shear at each of a few shear stresses, and the deformable reduced model calibrated
  from the same mesh (the potentials file) at the same γ̇* and η_in* = λ from the mesh's
  first state, both measured by the same rules over the same window
  (:func:`pipeline.flow_study.classify_window`), the reduced model also by its own long run;
- ``mesh_flow_transition`` (the same two stages): a scan in shear stress at each viscosity
  ratio, against the reduced model's γ̇*_tb, γ̇*_tt and the inclination data of Fischer &
  Korzeniewski (2015) at the panel's viscosity nearest η0 = η_in/λ.

Units: shear stress τ = η0γ̇ in Pa, γ̇* = τ/(μ/R0) (μ/R0 = 1.83 Pa), viscosities in mPa·s,
strain γ̇t, angles in degrees in ``*_deg`` keys and rad in ``*_rad`` keys, frequencies in
rotations of π per unit strain (``*_per_gamma``). The mesh work is imported lazily: only a
stage that is not cached needs it. With a Dask scheduler (``rbcshear run --scheduler``) every
mesh run is one task (:func:`mesh_flow_point`), the same numbers as locally.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from pipeline import units as U
from pipeline.cache import sha256_file
from pipeline.progress import progress_bar
from pipeline.results import to_tree
from pipeline.scenes.stage_specs import StageSpec
from pipeline.scenes.vocabulary import DATA_DIR

__all__ = ["FLOW_CODE", "FLOW_REDUCED_CODE", "FLOW_TASKS", "FLOW_STAGE_BUILDERS", "FLOW_RUNNERS",
           "FLOW_NUMBERS", "MU_OVER_R0_PA", "run_flow_checks", "run_flow_mesh", "mesh_flow_point", "run_flow_reduced", "flow_numbers",
           "flow_report_lines", "regime_of_stress"]

#: μ/R0 in Pa (spec 0): τ = γ̇* μ/R0
MU_OVER_R0_PA = U.SHEAR_MODULUS_N_PER_M / U.R0_M
#: the modules that make the mesh's numbers
FLOW_CODE = ("mesh_sim.*", "pipeline.flow_study", "reduced_model.series_observables",
             "reduced_model.observables", "pipeline.scenes.flow_scenes")
#: the modules that make the reduced model's side (beside its core and searches)
FLOW_REDUCED_CODE = ("pipeline.flow_study", "reduced_model.series_observables", "pipeline.scenes.flow_scenes")
INCLINATION_FILE = "fischer2015_inclination_angle.csv"
_MAX_N = 2562


# --- the scene tables -------------------------------------------------------------------
def _vertex_list(c, t, key, p, default, most):
    v = c.numbers(t, key, p, default, min_length=2, ge=100)
    if any(x != int(x) or x > most for x in v):
        c.fail(f"{p}.{key}", f"vertex counts must be whole numbers from 100 to {most}, got {v}")
    if len(set(v)) != len(v):
        c.fail(f"{p}.{key}", "vertex counts must differ (they are the resolutions of a fitted order)")
    return sorted(int(x) for x in v)


def _checks_task(c, t, p, model, axes, accuracy) -> dict:
    """``[mesh_flow_checks]``: the resolutions of the quadrature checks and of the dynamic
    checks, the Taylor check's capillary number and strain, the spheroid's aspect ratio."""
    c.keys(t, p, ("quadrature_vertices", "vertices", "capillary_number", "taylor_strain", "jeffery_aspect"))
    return {"quadrature_vertices": _vertex_list(c, t, "quadrature_vertices", p, [162, 642, 2562], 10242),
            "vertices": _vertex_list(c, t, "vertices", p, [162, 322, 642], _MAX_N),
            "capillary_number": c.number(t, "capillary_number", p, 0.02, gt=0.0, le=0.1),
            "taylor_strain": c.number(t, "taylor_strain", p, 6.0, ge=3.0, le=40.0),
            "jeffery_aspect": c.number(t, "jeffery_aspect", p, 2.0, ge=1.2, le=5.0)}


def _runs_task(c, t, p, model, axes, accuracy) -> dict:
    """``[mesh_flow_vs_reduced]`` / ``[mesh_flow_transition]``: the shear stresses (Pa), the
    viscosity ratios λ (η0 = η_in/λ, η_in = 10 mPa·s), the strain of each run and the
    mesh's vertices; the transition scan also the reduced model's search tolerance."""
    scan = p == "mesh_flow_transition"
    c.keys(t, p, ("shear_stresses_Pa", "viscosity_ratios", "strain", "vertices") + (("tol",) if scan else ()))
    out = {"shear_stresses_Pa": sorted(c.numbers(t, "shear_stresses_Pa", p, [0.1, 1.0, 2.0] if not scan
                                                 else [0.05, 0.15, 0.4, 1.0, 2.0], gt=0.0)),
           "viscosity_ratios": c.numbers(t, "viscosity_ratios", p, [1.0] if not scan else [1.0, 0.179], gt=0.0),
           "strain": c.number(t, "strain", p, 60.0, ge=10.0, le=200.0),
           "vertices": c.integer(t, "vertices", p, 578 if not scan else 289, ge=100, le=_MAX_N)}
    if any(r > 10.0 or r < 0.05 for r in out["viscosity_ratios"]):
        c.fail(f"{p}.viscosity_ratios", "each viscosity ratio must lie in 0.05 … 10")
    if any(s > 10.0 for s in out["shear_stresses_Pa"]):
        c.fail(f"{p}.shear_stresses_Pa", "each shear stress must be at most 10 Pa (the mesh degrades beyond)")
    if scan:
        out["tol"] = c.number(t, "tol", p, 1e-4, gt=0.0, le=1e-2)
        path = DATA_DIR / INCLINATION_FILE
        out["inclination_data"] = {"file": INCLINATION_FILE,
                                   "sha256": sha256_file(path) if path.is_file() else "missing"}
    return out


FLOW_TASKS = {"mesh_flow_checks": _checks_task, "mesh_flow_vs_reduced": _runs_task,
              "mesh_flow_transition": _runs_task}


# --- the stages -------------------------------------------------------------------------
def _checks_stages(scene, coeff_inputs, coeff):
    t = scene.task
    return [StageSpec("flow_checks", "mesh_flow_checks",
                      f"the membrane in flow against closed forms: the sphere's single layer at N = "
                      f"{', '.join(map(str, t['quadrature_vertices']))}; rigid rotation, Jeffery's orbit (r = "
                      f"{t['jeffery_aspect']:g}), Taylor's D (Ca = {t['capillary_number']:g}) at N = "
                      f"{', '.join(map(str, t['vertices']))}; Σ F·u = −dE/dt; fitted orders (mesh work)", dict(t))]


def _runs_stages(scene, coeff_inputs, coeff):
    t = scene.task
    mesh = {k: t[k] for k in ("shear_stresses_Pa", "viscosity_ratios", "strain", "vertices")}
    n = len(t["shear_stresses_Pa"]) * len(t["viscosity_ratios"])
    lams = ", ".join(f"{x:g}" for x in t["viscosity_ratios"])
    taus = ", ".join(f"{x:g}" for x in t["shear_stresses_Pa"])
    scan = scene.compute == "mesh_flow_transition"
    return [StageSpec("flow_mesh", "flow_mesh",
                      f"the {t['vertices']}-vertex RBC in Stokes shear flow: {n} runs to strain {t['strain']:g} "
                      f"(τ = {taus} Pa at λ = {lams}; mesh work, minutes)", mesh),
            StageSpec("flow_reduced", "flow_reduced",
                      f"the deformable reduced model ({coeff} set) at the same γ̇*, η_in* = λ and start"
                      + ("; its γ̇*_tb, γ̇*_tt at each λ; the inclination data" if scan else ""),
                      dict(t, scan=scan), list(coeff_inputs) + ["flow_mesh"])]


FLOW_STAGE_BUILDERS = {"mesh_flow_checks": _checks_stages, "mesh_flow_vs_reduced": _runs_stages,
                       "mesh_flow_transition": _runs_stages}


# --- the runners ------------------------------------------------------------------------
def _params_tree(p: dict) -> dict:
    """A stage's parameters for its results, named by the vocabulary (counts as n_...)."""
    names = {"vertices": "n_vertices", "quadrature_vertices": "n_vertices_quadrature",
             "viscosity_ratios": "viscosity_ratio"}
    return to_tree({names.get(k, k): v for k, v in p.items()})


def _rows(ns, errors, exact=None):
    """One check's table: N, the errors and their fitted order."""
    # lazy: mesh_sim only where a flow stage runs
    from mesh_sim.flow_checks import convergence_order
    return {"n_vertices": np.asarray(ns), "error": np.asarray(errors, dtype=float),
            "order": convergence_order(ns, errors), **({} if exact is None else {"exact": exact})}


def run_flow_checks(ctx, stage):
    """(tree, files, cleanup) of ``mesh_flow_checks``: each check's measured numbers, its
    relative errors against the closed form at each N and the fitted order."""
    # lazy: the mesh and its kernels are needed only when this stage is not cached
    from mesh_sim import flow_checks as fc
    p = stage.params
    bar = progress_bar(len(p["quadrature_vertices"]) + 3 * len(p["vertices"]) + 1, "flow checks", ctx.progress)
    quad = []
    for n in p["quadrature_vertices"]:
        quad.append(fc.quadrature_errors(n))
        bar.update(1)
    tree = {name: _rows(p["quadrature_vertices"], [q[name] for q in quad])
            for name in ("translation", "rotation", "pressure")}
    rot, jef, tay = [], [], []
    for n in p["vertices"]:
        rot.append(fc.rigid_rotation(n))
        bar.update(1)
        jef.append(fc.jeffery_quarter_period(n, aspect=p["jeffery_aspect"]))
        bar.update(1)
        tay.append(fc.taylor_deformation(n, ca=p["capillary_number"], strain=p["taylor_strain"]))
        bar.update(1)
    ns = p["vertices"]
    tree["rigid_rotation"] = dict(_rows(ns, [r["omega3_per_gamma"] / -0.5 - 1.0 for r in rot], -0.5),
                                  omega3_per_gamma=np.array([r["omega3_per_gamma"] for r in rot]))
    exact = jef[0]["exact"]
    tree["jeffery"] = dict(_rows(ns, [j["quarter_period_strain"] / exact - 1.0 for j in jef], exact),
                           quarter_period_strain=np.array([j["quarter_period_strain"] for j in jef]))
    pred = tay[0]["prediction"]
    tree["taylor"] = dict(_rows(ns, [q["taylor"] / pred - 1.0 for q in tay], pred),
                          taylor_parameter=np.array([q["taylor"] for q in tay]),
                          inclination_deg=np.degrees([q["inclination"] for q in tay]),
                          inclination_error_deg=np.degrees([q["inclination"] for q in tay]) - 45.0)
    x, model = fc.shell(ns[0])
    d = fc.dissipation(x * np.array([1.15, 0.9, 1.0]), model)
    err = np.abs(d["rates"] + d["power"]) / d["power"]
    tree["dissipation"] = {"time_step_s": d["steps"], "error": err, "dissipated_power": d["power"],
                           "order_in_time_step": float(np.polyfit(np.log(d["steps"]), np.log(err), 1)[0]),
                           "energy_never_rises": bool(np.all(np.diff(d["energies"]) <= 0.0)), "n_vertices": ns[0]}
    bar.update(1)
    bar.close()
    tree["parameters"] = _params_tree(p)
    return tree, {}, None


def _case(tau, lam, strain, n):
    # lazy: as above
    from pipeline.flow_study import ETA_IN_PA_S, FlowCase
    eta0 = ETA_IN_PA_S / lam
    return FlowCase(eta0, tau / eta0, lam, strain, n)


def _mesh_point(res, case) -> dict:
    traj = res["trajectory"]
    out = {"shear_stress_Pa": case.shear_stress, "viscosity_ratio": case.viscosity_ratio,
           "outer_viscosity_mpas": case.eta0 * 1e3, "shear_rate_per_s": case.shear_rate,
           "reduced_shear_rate": case.shear_rate_reduced, "n_vertices": res["n_vertices"],
           "strain": traj[:, 0], "theta_rad": traj[:, 1], "phi_rad": traj[:, 2], "alpha13": traj[:, 3]}
    skip = ("trajectory", "states", "rest", "final", "n_vertices")
    out.update({k: v for k, v in res.items() if k not in skip})
    out["cost"] = {k: v for k, v in res["cost"].items() if k != "step_limits"}
    return to_tree(out)


def mesh_flow_point(tau, lam, strain, n) -> dict:
    """One mesh run at τ (Pa), λ, strain and N: its results tree (a local call or one Dask
    task; the same deterministic computation wherever it runs)."""
    # lazy: as above
    from pipeline.flow_study import run_flow_case
    case = _case(tau, lam, strain, n)
    return _mesh_point(run_flow_case(case, keep_every=math.inf), case)


def _on_cluster(address, jobs, step) -> list:
    """The jobs [(τ, λ, strain, N)] as tasks on the Dask scheduler at ``address``, in order."""
    # lazy: dask.distributed is an optional extra, needed only with --scheduler
    from distributed import as_completed
    from pipeline.sweeps.executors import DaskExecutor  # lazy: as above
    executor = DaskExecutor(address)
    try:
        client = executor.client()
        futures = {client.submit(mesh_flow_point, *job, pure=False): i for i, job in enumerate(jobs)}
        out = [None] * len(jobs)
        for fut in as_completed(list(futures)):
            try:
                out[futures[fut]] = fut.result()
            except Exception as exc:  # raised on a worker: say where, in one line
                raise ValueError(f"--scheduler {executor.address!r}: a mesh run failed on a worker "
                                 f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                                 f"every worker needs this version of rbcshear installed") from exc
            step()
        return out
    finally:
        executor.close()


def run_flow_mesh(ctx, stage):
    """The mesh runs: every (λ, τ) of the task, one resolution each (the estimate of the
    numerical error is ``rbcshear flow``'s two-resolution study, docs/flow.md §4), one after
    the other here or as tasks on a Dask cluster (``rbcshear run --scheduler ADDRESS``)."""
    p = stage.params
    jobs = [(tau, lam, p["strain"], p["vertices"]) for lam in p["viscosity_ratios"] for tau in p["shear_stresses_Pa"]]
    bar = progress_bar(len(jobs), "mesh in flow", ctx.progress)
    try:
        if ctx.scheduler:
            trees = _on_cluster(ctx.scheduler, jobs, lambda: bar.update(1))
        else:
            trees = []
            for job in jobs:
                trees.append(mesh_flow_point(*job))
                bar.update(1)
    finally:
        bar.close()
    points = {f"point_{i}": t for i, t in enumerate(trees)}
    return {"points": points, "parameters": _params_tree(p),
            "where": "dask " + str(ctx.scheduler) if ctx.scheduler else "local"}, {}, None


def _summary(c, gstar) -> dict:
    s = c.swinging
    f = c.f_theta if c.regime == "TB" else c.f_phi
    return {"regime": c.regime, "f_phi_per_gamma": c.f_phi, "f_theta_per_gamma": c.f_theta,
            "f_per_gamma": f, "decided_by": c.decided_by,
            "undetermined_reason": c.undetermined_reason or "", "theta_mean_deg": math.degrees(s["theta_mean"]),
            "theta_amplitude_deg": math.degrees(s["theta_amplitude"]), "alpha13_mean": s["alpha13_mean"],
            "alpha13_amplitude": s["alpha13_amplitude"], "reduced_shear_rate": gstar}


def _reduced_point(cs, mesh_pt):
    """The reduced model at one mesh point: its trajectory over the mesh's strain samples from
    the mesh's first state, classified over the same window, and its own long run."""
    # lazy: the flow study imports the mesh
    from pipeline.flow_study import classify_window
    from reduced_model.models import DeformableModel  # lazy: as above
    from reduced_model.observables import classify  # lazy: as above
    from reduced_model.simulate import Accuracy, trajectory  # lazy: as above
    gstar, lam = float(mesh_pt["reduced_shear_rate"]), float(mesh_pt["viscosity_ratio"])
    model = DeformableModel(gstar, lam, None, "F0", cs, False)
    s = np.asarray(mesh_pt["strain"], dtype=float)
    y0 = (float(mesh_pt["theta_rad"][0]), float(mesh_pt["phi_rad"][0]), float(mesh_pt["alpha13"][0]))
    own = to_tree(_summary(classify(model, Accuracy(), y0), gstar))
    if len(s) < 8:      # the mesh stopped at once: no window to measure over
        return {"strain": s, "theta_rad": np.full(len(s), math.nan), "phi_rad": np.full(len(s), math.nan),
                "alpha13": np.full(len(s), math.nan), "long_run": own,
                "same_window": {"regime": "undetermined", "undetermined_reason": "the mesh run stopped "
                                f"after {len(s)} samples"}}
    t, y = trajectory(model, float(s[-1] - s[0]), len(s), Accuracy(), y0)
    same = classify_window(np.column_stack([t + s[0], y]), gstar)
    return {"strain": t + s[0], "theta_rad": y[:, 0], "phi_rad": y[:, 1], "alpha13": y[:, 2],
            "same_window": to_tree(_summary(same, gstar)), "long_run": own}


def _inclination_data(eta0_mpas):
    """The Fischer 2015 rows of the panel whose η0 is nearest ``eta0_mpas`` (mPa·s)."""
    with open(DATA_DIR / INCLINATION_FILE, newline="") as fh:
        rows = [r for r in csv.reader(line for line in fh if not line.startswith("#"))][1:]
    eta = np.array([float(r[0]) for r in rows])
    panel = eta[np.argmin(np.abs(eta - eta0_mpas))]
    keep = eta == panel
    return {"outer_viscosity_mpas": float(panel),
            "shear_rate_per_s": np.array([float(r[2]) for r, k in zip(rows, keep) if k]),
            "theta_deg": np.array([float(r[3]) for r, k in zip(rows, keep) if k])}


def run_flow_reduced(ctx, stage):
    """The reduced model beside every mesh point; for the scan, its transitions at each λ
    (γ̇*, and τ in Pa) and the inclination data at the matching viscosity."""
    # lazy: the section-map searches, only for the scan
    from reduced_model.models import DeformableModel
    from reduced_model.regime_transitions import transitions  # lazy: as above
    p = stage.params
    cs = ctx.coefficient_set(stage)
    mesh = ctx.results["flow_mesh"]["points"]
    bar = progress_bar(len(mesh), "reduced model", ctx.progress)
    points = {}
    for k, pt in mesh.items():
        points[k] = _reduced_point(cs, pt)
        bar.update(1)
    bar.close()
    tree = {"points": points}
    if p["scan"]:
        per = {}
        for j, lam in enumerate(p["viscosity_ratios"]):
            tr = transitions(DeformableModel(0.1, lam, None, "F0", cs, False), p["tol"])
            entry = {"viscosity_ratio": lam, "outer_viscosity_mpas": U.INNER_VISCOSITY_MPAS / lam,
                     "missing": {k: str(v).splitlines()[0] for k, v in (tr.get("missing") or {}).items()}}
            for kind in ("TB", "TT"):
                g = float(tr[kind].shear_rate) if kind in tr else math.nan
                entry[f"shear_rate_{kind.lower()}"] = g
                entry[f"shear_stress_{kind.lower()}_Pa"] = g * MU_OVER_R0_PA
            entry["inclination_data"] = _inclination_data(U.INNER_VISCOSITY_MPAS / lam)
            per[f"ratio_{j}"] = entry
        tree["transitions"] = per
    return tree, {}, None


FLOW_RUNNERS = {"mesh_flow_checks": run_flow_checks, "flow_mesh": run_flow_mesh, "flow_reduced": run_flow_reduced}


# --- key numbers and the report ----------------------------------------------------------
def _f(v):
    try:
        v = float(v)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _point_numbers(mesh_pt, red_pt) -> dict:
    keys = ("theta_mean_deg", "f_per_gamma", "theta_amplitude_deg", "alpha13_mean", "alpha13_amplitude")
    f_mesh = mesh_pt.get("f_theta_per_gamma") if mesh_pt.get("regime") == "TB" else mesh_pt.get("f_phi_per_gamma")
    out = {"shear_stress_Pa": _f(mesh_pt["shear_stress_Pa"]), "viscosity_ratio": _f(mesh_pt["viscosity_ratio"]),
           "reduced_shear_rate": _f(mesh_pt["reduced_shear_rate"]),
           "mesh": {"regime": mesh_pt.get("regime"), "status": mesh_pt.get("checks", {}).get("status"),
                    "theta_mean_deg": _f(mesh_pt.get("theta_mean_deg")), "f_per_gamma": _f(f_mesh),
                    "theta_amplitude_deg": _f(mesh_pt.get("theta_amplitude_deg")),
                    "alpha13_mean": _f(mesh_pt.get("alpha13_mean")),
                    "alpha13_amplitude": _f(mesh_pt.get("alpha13_amplitude")),
                    "wall_s": _f(mesh_pt.get("cost", {}).get("wall_s"))}}
    for label in ("same_window", "long_run"):
        r = red_pt[label]
        out[f"reduced_{label}"] = {"regime": r.get("regime"), **{k: _f(r.get(k)) for k in keys}}
    return out


def regime_of_stress(mesh_points: list, lam: float) -> dict:
    """Where the mesh's regime changes along τ at viscosity ratio ``lam``: the last τ (Pa)
    of a non-TT regime below the first TT one, and that first TT τ (None when not seen)."""
    pts = sorted((float(p["shear_stress_Pa"]), p["mesh"]["regime"]) for p in mesh_points
                 if abs(p["viscosity_ratio"] - lam) < 1e-12)
    tt = [tau for tau, reg in pts if reg == "TT"]
    first_tt = tt[0] if tt else None
    below = [tau for tau, reg in pts if reg != "TT" and (first_tt is None or tau < first_tt)]
    return {"last_not_TT_Pa": below[-1] if below else None, "first_TT_Pa": first_tt}


def flow_numbers(r: dict, c: str) -> dict:
    """Key numbers of the flow computes from the stage results ``r``."""
    if c == "mesh_flow_checks":
        t = r["flow_checks"]
        out = {name: {"n_vertices": [int(n) for n in t[name]["n_vertices"]],
                      "relative_error": [float(e) for e in t[name]["error"]], "order": _f(t[name]["order"])}
               for name in ("translation", "rotation", "pressure", "rigid_rotation", "jeffery", "taylor")}
        d = t["dissipation"]
        out["dissipation"] = {"relative_error": [float(e) for e in d["error"]],
                              "order_in_time_step": _f(d["order_in_time_step"]),
                              "energy_never_rises": bool(d["energy_never_rises"])}
        return out
    mesh, red = r["flow_mesh"]["points"], r["flow_reduced"]["points"]
    pts = [_point_numbers(mesh[k], red[k]) for k in mesh]
    out = {"points": pts}
    if c == "mesh_flow_transition":
        out["transitions"] = []
        for e in r["flow_reduced"]["transitions"].values():
            lam = float(e["viscosity_ratio"])
            out["transitions"].append({"viscosity_ratio": lam, "reduced_shear_stress_tb_Pa": _f(e["shear_stress_tb_Pa"]),
                                       "reduced_shear_stress_tt_Pa": _f(e["shear_stress_tt_Pa"]),
                                       **{f"mesh_{k}": v for k, v in regime_of_stress(pts, lam).items()}})
    return out


#: the key numbers of each flow compute (merged into pipeline.scenes.report's table)
FLOW_NUMBERS = dict.fromkeys(("mesh_flow_checks", "mesh_flow_vs_reduced", "mesh_flow_transition"), flow_numbers)


def _cell(v, fmt):
    return "–" if v is None else (v if isinstance(v, str) else format(v, fmt))


def flow_report_lines(numbers: dict, c: str) -> list[str]:
    """Markdown tables of the key numbers of a flow compute."""
    if c == "mesh_flow_checks":
        lines = ["| check | closed form | N | relative error | fitted order (h ∝ N^−1/2) |", "|---|---|---|---|---:|"]
        forms = {"translation": "u = 2Rf/3η", "rotation": "u = Ω × x", "pressure": "u = 0",
                 "rigid_rotation": "Ω3 = −γ̇/2", "jeffery": "quarter period (π/2)(r + 1/r)",
                 "taylor": "D = (25/12) Ca"}
        for k, form in forms.items():
            d = numbers[k]
            errs = ", ".join(f"{e:.3g}" for e in d["relative_error"])
            lines.append(f"| {k.replace('_', ' ')} | {form} | {', '.join(map(str, d['n_vertices']))} | {errs} | "
                         f"{_cell(d['order'], '.2f')} |")
        d = numbers["dissipation"]
        lines += ["", "A negative order: the error does not fall with N, another error dominates it (the rigid "
                      "rotation's and the Taylor parameter's are set by Ca and the network's anisotropy; Jeffery's "
                      "keeps a residue of −0.6…−1.3 % that does not fall with N; docs/flow.md §3).", f"Without flow, |Σ F·u + dE/dt|/Σ F·u = {', '.join(f'{e:.3g}' for e in d['relative_error'])} "
                      f"for Δt, Δt/2, Δt/4 (order {d['order_in_time_step']:.2f} in Δt: the one-sided difference); "
                      f"the energy never rises: {d['energy_never_rises']}.", ""]
        return lines
    lines = ["| τ (Pa) | λ | γ̇* | who | regime | ⟨θ⟩ (deg) | f/γ̇ | θ p-p (deg) | ⟨α13⟩ | α13 p-p |",
             "|---:|---:|---:|---|---|---:|---:|---:|---:|---:|"]
    for p in numbers["points"]:
        for who in ("mesh", "reduced_same_window", "reduced_long_run"):
            q = p[who]
            lines.append(f"| {p['shear_stress_Pa']:g} | {p['viscosity_ratio']:g} | {p['reduced_shear_rate']:.3g} | "
                         f"{who.replace('_', ' ')} | {q['regime']} | {_cell(q['theta_mean_deg'], '.2f')} | "
                         f"{_cell(q['f_per_gamma'], '.4f')} | {_cell(q['theta_amplitude_deg'], '.2f')} | "
                         f"{_cell(q['alpha13_mean'], '.3f')} | {_cell(q['alpha13_amplitude'], '.3f')} |")
    lines.append("")
    for e in numbers.get("transitions", []):
        lines.append(f"- λ = {e['viscosity_ratio']:g}: reduced model τ_tb = {_cell(e['reduced_shear_stress_tb_Pa'], '.3g')} Pa, "
                     f"τ_tt = {_cell(e['reduced_shear_stress_tt_Pa'], '.3g')} Pa; mesh: last non-TT τ = "
                     f"{_cell(e['mesh_last_not_TT_Pa'], 'g')} Pa, first TT τ = {_cell(e['mesh_first_TT_Pa'], 'g')} Pa")
    return lines + [""]
