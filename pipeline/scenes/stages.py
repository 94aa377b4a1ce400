"""What each kind of stage does: one runner per stage kind (potentials, calibration,
trajectory, sweep, closed form, transitions, lock window, return map, comparison,
outputs), thin orchestration over ``reduced_model`` and :mod:`pipeline.calibration`.

Each runner takes the run :class:`Context` and its :class:`~pipeline.scenes.plan.StageSpec`
and returns ``(tree, files, cleanup)``: the result tree (see
:func:`pipeline.cache.write_tree`), payload files to keep in the cache entry, and a
callable run once the entry is safely stored (e.g. removing a finished sweep file).
"""
from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline import units as U
from pipeline.calibration.comparison import compare
from pipeline.calibration.potentials_file import default_provenance, read_potentials, write_potentials
from pipeline.concurrency import run_jobs
from pipeline.progress import progress_bar, progress_enabled
from pipeline.results import coefficient_set_tree, to_tree
from pipeline.scenes.band import run_band
from pipeline.scenes.context import Context
from pipeline.scenes.family_scene import run_family
from pipeline.scenes.flow_scenes import FLOW_RUNNERS
from pipeline.scenes.models import (ModelFactory, grid_points, make_accuracy, make_map_settings,
                                    physical_frequencies, point_params)
from pipeline.scenes.stages_experiments import EXPERIMENT_RUNNERS
from pipeline.scenes.stages_paper import PAPER_RUNNERS
from pipeline.sweeps.store import SweepStore, run_sweep
from reduced_model import steps as _steps
from reduced_model.coefficients import FIXED_FITS
from reduced_model.keller_skalak import ks_closed_form
from reduced_model.models import DeformableModel
from reduced_model.observables import classify, classify_run, return_map
from reduced_model.cycle_functions import CycleFunction, MapSettings
from reduced_model.locking_windows import locking_window
from reduced_model.section_maps import MAP_CROSSED, SECTION_THETA
from reduced_model.regime_transitions import TransitionNotFound, transition, transitions
from reduced_model.simulate import run, trajectory
from reduced_model.sweep_results import REGIME_CODES
from reduced_model.sweeps import sweep


# --- runners --------------------------------------------------------------------------
def _run_potentials(ctx: Context, stage):
    path = Path(ctx.scene.model.coefficients_file)
    cal = read_potentials(path)
    cs = cal.coefficient_set(name=f"calibrated ({path.name})")
    tree = {"coefficient_set": coefficient_set_tree(cs), "source": str(path),
            "sha256": stage.params["sha256"],
            "fits": {n: f.as_dict() for n, f in cal.fits.items()},
            "provenance": to_tree(cal.provenance), "parameters": to_tree(cal.parameters),
            "equilibria": to_tree(cal.equilibria)}
    return tree, {}, None


def _run_calibration(ctx: Context, stage):
    # lazy: the mesh (mesh_sim, its kernels) costs ≈ 0.3 s to import beyond the reduced
    # model's, and only a calibration that is not cached needs it
    from pipeline.calibration.protocol import calibrate
    p = stage.params
    cal = calibrate(n_vertices=p["n_vertices"], shear_modulus=p["shear_modulus"],
                    bending_rigidity=p["bending_rigidity"], area=p["area"], volume=p["volume"],
                    progress=ctx.progress and progress_enabled(),
                    **{k: p[k] for k in ("phi90_branch", "F2_construction") if k in p})
    if not cal.provenance:
        cal.provenance = default_provenance(command="rbcshear run", scene=ctx.scene.name)
    tmp = Path(tempfile.mkdtemp(prefix="rbcshear-cal-")) / "potentials.h5"
    write_potentials(tmp, cal)
    back = read_potentials(tmp)
    cs = back.coefficient_set(name=f"calibrated (mesh N={p['n_vertices']})")
    tree = {"coefficient_set": coefficient_set_tree(cs), "parameters": p,
            "fits": {n: f.as_dict() for n, f in back.fits.items()},
            "equilibria": to_tree(back.equilibria), "provenance": to_tree(back.provenance),
            "calibration_parameters": to_tree(back.parameters)}

    def cleanup():
        tmp.unlink(missing_ok=True)
        tmp.parent.rmdir()

    return tree, {"potentials.h5": tmp}, cleanup


def _run_calibration_sensitivity(ctx: Context, stage):
    # lazy: the mesh, as for _run_calibration
    from pipeline.calibration.sensitivity import run_sensitivity, sensitivity_variants
    t = stage.params
    variants = sensitivity_variants(t["preset"], t["n_vertices"], t["contact_diameters_um"], t["local_area"],
                                    t["branches"])
    bar = progress_bar(len(variants), "sensitivity", ctx.progress)

    def step(done, total, name):
        bar.n = done
        bar.set_postfix_str(name)
        bar.refresh()

    try:
        result = run_sensitivity(variants, t["preset"], t["constructions"], t["eta_in"], t["potential"], step)
    finally:
        bar.close()
    rows = result["rows"]
    # columns: numbers as float arrays (None → NaN), words and flags as lists
    table = {}
    for key in (rows[0] if rows else {}):
        vals = [r[key] for r in rows]
        if all(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool)) for v in vals):
            vals = np.array([np.nan if v is None else float(v) for v in vals])
        elif all(isinstance(v, list) for v in vals):
            vals = np.array(vals, dtype=float)
        table[key] = vals
    return {"rows": to_tree(table), "preset": result["preset"], "eta_in": result["eta_in"],
            "potential": result["potential"], "fixed_fits": to_tree(result["fixed_fits"]),
            "seconds": result["seconds"]}, {}, None


def _run_trajectory(ctx: Context, stage):
    params = stage.params
    task = params["task"]
    acc = make_accuracy(params["accuracy"])
    factory = ModelFactory(ctx.coefficient_set(stage))
    values = task["values"] or [None]
    runs = {}
    bar = progress_bar(len(values), "trajectory", ctx.progress)
    for i, v in enumerate(values):
        point = {} if v is None else {task["vary"]: (v, task["vary_units"])}
        pp = point_params(params["model"], point)
        model = factory(pp)
        initial = params["model"]["initial"]
        t, y = trajectory(model, task["t_end"], task["samples"], acc, initial)
        cls = classify(model, acc, initial, params["extensions"])
        run = {"point": to_tree(pp), "value": v, "t": t, "theta": y[:, 0], "phi": y[:, 1],
               "alpha13": y[:, 2], "classification": to_tree(cls.as_dict())}
        if "shear_rate_per_s" in pp:
            run["t_seconds"] = t / pp["shear_rate_per_s"]
            # revolutions (2π) per second: f_θ, f_φ count half-turns per unit strain
            run["f_theta_rev_per_s"] = float(U.revolutions_per_second(cls.f_theta, pp["shear_rate_per_s"]))
            run["f_phi_rev_per_s"] = float(U.revolutions_per_second(cls.f_phi, pp["shear_rate_per_s"]))
        runs[f"run_{i}"] = run
        bar.update(1)
    bar.close()
    return {"runs": runs, "vary": task["vary"]}, {}, None


def sweep_tree(result, axes: list, pparams: list) -> dict:
    """A SweepResult as a result tree, with the grid and the physical frequencies
    (``f_theta_rev_per_s``, ``f_phi_rev_per_s``: revolutions per second, NaN where γ̇ in s⁻¹
    is not known)."""
    d = {}
    for name, arr in result.arrays():
        if name.startswith("swinging/"):
            d.setdefault("swinging", {})[name.split("/", 1)[1]] = np.asarray(arr)
        else:
            d[name] = np.asarray(arr)
    shape = tuple(result.shape)
    d["regime_names"] = np.asarray(result.regime_names, dtype=object)
    d["shape"] = list(shape)
    d["coords"] = {a["parameter"]: np.asarray(a["values"], dtype=float) for a in axes}
    d["axes"] = [a["parameter"] for a in axes]
    d["axis_units"] = [a["units"] for a in axes]
    d["continuation"] = result.continuation
    d["f_theta_rev_per_s"] = physical_frequencies(pparams, result.f_theta).reshape(shape)
    d["f_phi_rev_per_s"] = physical_frequencies(pparams, result.f_phi).reshape(shape)
    for name in ("shear_rate_per_s", "outer_viscosity", "eta_in", "U_e", "eta_eff"):
        if any(name in pp for pp in pparams):
            d[f"point_{name}"] = np.array([pp.get(name, math.nan) for pp in pparams],
                                          dtype=float).reshape(shape)
    d["seconds"] = float(result.seconds)
    return d


def _run_sweep(ctx: Context, stage):
    params = stage.params
    axes = params["axes"]
    shape, points = grid_points(axes)
    pparams = [point_params(params["model"], pt) for pt in points]
    coefficients = FIXED_FITS if params.get("set") == "fixed_fits" else ctx.coefficient_set(stage)
    factory = ModelFactory(coefficients)
    models = [factory(pp) for pp in pparams]
    acc = make_accuracy(params["accuracy"])
    path = ctx.cache.prepare_sweep(stage.key)   # marked, and never through a planted link
    if stage.forced:
        path.unlink(missing_ok=True)
    store = SweepStore(path, stage.key, shape, {a["parameter"]: a["values"] for a in axes})
    state = store.open()
    done = int(store.done_mask().sum())
    if done:
        ctx.log(f"  {stage.name}: resuming, {done} of {store.n} points already done ({state})")
    elif state.startswith("restarted"):
        ctx.log(f"  {stage.name}: sweep file {state}")
    cont = params["continuation"]
    bar = progress_bar(store.n, stage.name, ctx.progress)
    bar.update(done)
    t0 = time.perf_counter()
    adaptive = params.get("adaptive")
    executor = ctx.executor()
    if executor.describe() != "local":
        ctx.log(f"  {stage.name}: points run on {executor.describe()}")
    result, info = run_sweep(store, models, acc, params["model"]["initial"],
                             continuation_axis=None if cont is None else cont["axis"],
                             direction="up" if cont is None else cont["direction"],
                             extensions=params["extensions"], adaptive=adaptive is not None,
                             coarse_points=adaptive["coarse_points"] if adaptive else None,
                             executor=executor, progress=bar, on_chunk=AFTER_CHUNK)
    bar.close()
    # (an adaptive sweep fills settled cells by inference: only the points it asks for are done)
    missing = 0 if adaptive else store.n - int(store.done_mask().sum())
    if missing:
        # never store a sweep with points that were not computed as a final result: the
        # resumable file keeps what is done, and the next run finishes it
        raise RuntimeError(f"sweep {stage.name}: {missing} of {store.n} points were not computed; the finished "
                           f"points are kept in {path} and the next run resumes from them")
    if store.n and np.all(np.asarray(result.regime).ravel() < 0):
        # a scene whose every point failed has answered nothing: say so, do not cache it
        first = int(np.asarray(result.status).ravel()[0])
        raise RuntimeError(f"sweep {stage.name}: every one of its {store.n} points failed or is undetermined "
                           f"(the first: {_steps.STATUS_MESSAGES.get(first, first)}); nothing to report")
    result.seconds = time.perf_counter() - t0
    tree = sweep_tree(result, axes, pparams)
    tree["resume"] = to_tree(info)
    return tree, {}, lambda: path.unlink(missing_ok=True)


#: hook: a callable(grid_indices) run after each stored sweep chunk (tests interrupt
#: sweeps with it)
AFTER_CHUNK = None


def _run_ks_closed_form(ctx: Context, stage):
    params = stage.params
    axes = params["axes"]
    shape, points = grid_points(axes)
    pparams = [point_params(params["model"], pt) for pt in points]
    a = np.array([pp["axes"] for pp in pparams], dtype=float)
    eta = np.array([pp["eta_eff"] for pp in pparams], dtype=float)
    ks = ks_closed_form(a[:, 0], a[:, 1], a[:, 2], eta)
    regime = np.array([REGIME_CODES[str(r)] for r in np.ravel(ks.regime)], dtype=np.int8)
    f_theta = np.asarray(ks.f_theta, dtype=float).ravel()
    f_phi = np.asarray(ks.f_phi, dtype=float).ravel()
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = np.where(f_phi > 0, f_theta / f_phi, np.nan)
    tree = {"closed_form": True, "shape": list(shape), "axes": [x["parameter"] for x in axes],
            "axis_units": [x["units"] for x in axes],
            "coords": {x["parameter"]: np.asarray(x["values"], dtype=float) for x in axes},
            "regime": regime.reshape(shape), "ratio_p": np.zeros(shape, dtype=np.int32),
            "ratio_q": np.zeros(shape, dtype=np.int32),
            "regime_names": np.asarray([str(r) for r in np.ravel(ks.regime)], dtype=object).reshape(shape),
            "f_theta": f_theta.reshape(shape), "f_phi": f_phi.reshape(shape),
            "rotation_number": rho.reshape(shape),
            "B": np.asarray(ks.B, dtype=float).reshape(shape),
            "theta_tt": np.asarray(ks.theta_tt, dtype=float).reshape(shape),
            "eta_eff": eta.reshape(shape), "continuation": None}
    return tree, {}, None


def _run_transitions(ctx: Context, stage):
    """Both transitions at every point of the grid: the 2 × points searches are independent
    and release the GIL, so they run in one pool over all cores."""
    params = stage.params
    factory = ModelFactory(ctx.coefficient_set(stage))
    shape, points = grid_points(params["axes"])
    settings = make_map_settings(params["map"])
    acc = make_accuracy(params.get("accuracy") or {})
    brackets = {k: tuple(v) for k, v in (params.get("brackets") or {}).items() if v}
    keys = ("eta_in", "outer_viscosity", "shear_rate_tb", "shear_rate_tt", "uncertainty_tb",
            "uncertainty_tt", "shear_rate_tb_per_s", "shear_rate_tt_per_s")
    arrays = {k: np.full(len(points), np.nan) for k in keys}
    pps = []
    for pt in points:
        pp = point_params(params["model"], pt)
        pp["shear_rate"] = 0.1  # ignored by the search (it varies γ̇*)
        pps.append(pp)
    models = [factory(pp) for pp in pps]

    def search(i, kind):
        try:
            return transition(models[i], kind, params["tol"], brackets.get(kind), settings,
                              finite_run=params["finite_run"], finite_run_accuracy=acc)
        except TransitionNotFound as exc:
            return str(exc)           # not in the search range: said under "missing"
        except (ValueError, RuntimeError) as exc:
            return exc

    jobs = [(i, kind) for i in range(len(points)) for kind in ("TB", "TT")]
    bar = progress_bar(len(jobs), "transitions", ctx.progress)
    found = dict(zip(jobs, run_jobs([lambda i=i, k=k: search(i, k) for i, k in jobs],
                                    progress=lambda done, total: bar.update(1))))
    bar.close()
    out = {}
    for i, pp in enumerate(pps):
        entry = {"eta_in": pp["eta_in"], "outer_viscosity": pp["outer_viscosity"]}
        for kind in ("TB", "TT"):
            tr = found[(i, kind)]
            if isinstance(tr, Exception):
                entry.setdefault("error", str(tr).splitlines()[0])
            elif isinstance(tr, str):
                entry.setdefault("missing", {})[kind] = tr.splitlines()[0]
            else:
                entry[kind] = to_tree(tr.as_dict())
                low = kind.lower()
                arrays[f"shear_rate_{low}"][i] = tr.shear_rate
                arrays[f"uncertainty_{low}"][i] = tr.uncertainty
                arrays[f"shear_rate_{low}_per_s"][i] = float(U.shear_rate_per_s(tr.shear_rate, pp["outer_viscosity"]))
        arrays["eta_in"][i] = pp["eta_in"]
        arrays["outer_viscosity"][i] = pp["outer_viscosity"]
        out[f"point_{i}"] = entry
    return {"points": out, **arrays}, {}, None


def _run_lock_window(ctx: Context, stage):
    params = stage.params
    task = params["task"]
    pp = point_params(params["model"], {"U_e": (0.0, "reduced")})
    model = ModelFactory()(pp)
    w = locking_window(model, tuple(task["ratio"]), tuple(task["bracket"]), task["tol"],
                       make_map_settings(params["map"]), check=task["check"],
                       branches=task["branches"])
    return {"window": to_tree(w.as_dict()), "point": to_tree(pp)}, {}, None


def _run_return_map(ctx: Context, stage):
    params = stage.params
    task = params["task"]
    p, q = task["ratio"]
    factory = ModelFactory(ctx.coefficient_set(stage))
    settings = make_map_settings(params["map"])
    acc = make_accuracy(params["accuracy"])
    n_cross = task["crossings"]
    orbit_acc = acc.but(stop_sections=n_cross, t_measure=max(acc.t_measure, 200.0 * n_cross),
                        max_events=max(acc.max_events, 20 * n_cross))
    maps = {}
    bar = progress_bar(len(task["values"]), "return map", ctx.progress)
    for i, v in enumerate(task["values"]):
        pp = point_params(params["model"], {task["vary"]: (v, task["vary_units"])})
        model = factory(pp)
        starts = np.arange(task["map_points"]) * (math.pi / task["map_points"])
        entry = {"value": v, "point": to_tree(pp), "start": starts}
        fn = CycleFunction(model, SECTION_THETA, p, q, settings)
        try:
            rows = fn.values(starts)
            crossed = rows[:, 3] == MAP_CROSSED
            entry["G"] = np.where(crossed, rows[:, 0], np.nan)
            entry["next"] = np.where(crossed, starts + rows[:, 0] - q * math.pi, np.nan)
            entry["status"] = rows[:, 3].astype(np.int8)
            entry["cycles"] = [[c.start, bool(c.stable)] for c in fn.cycles()]
        except RuntimeError as exc:
            entry["map_error"] = str(exc).splitlines()[0]
        r = run(model, orbit_acc, params["model"]["initial"])
        entry["orbit_phi"] = return_map(r)
        entry["classification"] = to_tree(classify_run(r).as_dict())
        maps[f"map_{i}"] = entry
        bar.update(1)
    bar.close()
    return {"maps": maps, "vary": task["vary"], "ratio": [p, q]}, {}, None


def compare_fallback(coefficient_sets: dict, eta_in: float, potential: str, shear_rates,
                     accuracy, *, tol=1e-5, settings=None, eta_mb=None, fa_shape_term=False,
                     extensions=3, workers=None) -> dict:
    """What ``pipeline.calibration.comparison.compare`` is to return, from reduced_model alone:
    per set {shear_rate_tb, shear_rate_tt (+ uncertainties), points at ``shear_rates``:
    regime, f_theta, f_phi (per γ̇), theta/alpha13 means and amplitudes}."""
    settings = settings or MapSettings()
    out = {}
    for label, cs in coefficient_sets.items():
        base = DeformableModel(0.1, eta_in, eta_mb, potential, cs, fa_shape_term)
        entry = {"coefficient_set": cs.name}
        try:
            tr = transitions(base, tol, settings)
            for kind in ("TB", "TT"):
                entry[f"shear_rate_{kind.lower()}"] = tr[kind].shear_rate
                entry[f"shear_rate_{kind.lower()}_uncertainty"] = tr[kind].uncertainty
        except (ValueError, RuntimeError) as exc:
            entry["transitions_error"] = str(exc).splitlines()[0]
            entry["shear_rate_tb"] = entry["shear_rate_tt"] = math.nan
        res = sweep([base.with_shear_rate(float(g)) for g in shear_rates], accuracy,
                    workers=workers, extensions=extensions)
        entry["points"] = {"shear_rate": np.asarray(shear_rates, dtype=float),
                           "regime": np.asarray(res.regime_names, dtype=object),
                           "f_theta": res.f_theta, "f_phi": res.f_phi,
                           **{k: res.swinging[k] for k in ("theta_mean", "theta_amplitude",
                                                           "alpha13_mean", "alpha13_amplitude",
                                                           "t_delta_max")}}
        out[label] = entry
    return out


def _run_comparison(ctx: Context, stage):
    params = stage.params
    task = params["task"]
    model = params["model"]
    sets = {"calibrated": ctx.coefficient_set(stage), "fixed_fits": FIXED_FITS}
    acc = make_accuracy(params["accuracy"])
    if model["eta_mb"] is None and not model["fa_shape_term"]:  # what compare() covers
        source = "pipeline.calibration.comparison.compare"
        bar = progress_bar(4 + 2 * len(task["shear_rates"]), stage.name, ctx.progress)

        def step(message):
            bar.set_postfix_str(str(message)[:40])
            bar.update(1)

        try:
            result = compare(sets, model["eta_in"], model["potential"], list(task["shear_rates"]),
                             acc, tol=task["tol"], settings=make_map_settings(params["map"]), progress=step)
        finally:
            bar.close()
    else:
        source = ("reduced_model.regime_transitions.transitions and reduced_model.sweeps "
                  "(pipeline.scenes.stages.compare_fallback)")
        result = compare_fallback(sets, model["eta_in"], model["potential"], task["shear_rates"],
                                  acc, tol=task["tol"], settings=make_map_settings(params["map"]),
                                  eta_mb=model["eta_mb"], fa_shape_term=model["fa_shape_term"],
                                  extensions=params["extensions"], workers=ctx.workers)
    outer = model["outer_viscosity"]
    physical = {}
    for label in sets:
        r = result.get(label, {}) if isinstance(result, dict) else {}
        physical[label] = {k + "_per_s": float(U.shear_rate_per_s(r[k], outer))
                           for k in ("shear_rate_tb", "shear_rate_tt")
                           if isinstance(r.get(k), (int, float)) and math.isfinite(r[k]) and r[k] > 0}
    tree = {"source": source, "result": to_tree(result), "physical": physical,
            "outer_viscosity": outer, "eta_in": model["eta_in"],
            "coefficients": {k: coefficient_set_tree(v) for k, v in sets.items()}}
    return tree, {}, None


def _run_outputs(ctx: Context, stage):
    # lazy: the figures need matplotlib (≈ 0.45 s to import, docs/performance.md), which
    # a run whose outputs are cached never needs
    from pipeline.scenes.output_folder import write_outputs
    folder = Path(tempfile.mkdtemp(prefix="rbcshear-out-"))
    names = write_outputs(ctx, folder)
    files = {n: folder / n for n in names}

    def cleanup():
        for f in files.values():
            f.unlink(missing_ok=True)
        folder.rmdir()

    return {"files": names}, files, cleanup


RUNNERS = {"potentials": _run_potentials, "calibration": _run_calibration, "family": run_family,
           "calibration_sensitivity": _run_calibration_sensitivity,
           "trajectory": _run_trajectory, "sweep": _run_sweep,
           "ks_closed_form": _run_ks_closed_form, "transitions": _run_transitions,
           "lock_window": _run_lock_window, "return_map": _run_return_map,
           "comparison": _run_comparison, "outputs": _run_outputs,
           "band_sweep": lambda ctx, stage: run_band(ctx, stage, sweep_tree), **EXPERIMENT_RUNNERS, **PAPER_RUNNERS,
           **FLOW_RUNNERS}


__all__ = ["sweep_tree", "AFTER_CHUNK", "compare_fallback", "RUNNERS"]
