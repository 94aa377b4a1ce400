"""Stage implementations: thin orchestration over ``reduced_model`` and the calibration
contract (no physics here).

:func:`execute` runs a :class:`pipeline.scenes.Plan` stage by stage: a cached stage is
read back from the cache (and says so), the others are computed and stored under their
key. Before anything runs it checks what the plan needs from outside (the shipped
calibration file, the calibration code), so a scene that cannot finish stops before any
work. Heavy imports (numba kernels, matplotlib, the mesh) happen inside the runners.

Each runner returns ``(tree, files, cleanup)``: the result tree (see
:func:`pipeline.cache.write_tree`), payload files to keep in the cache entry, and a
callable run once the entry is safely stored (e.g. removing a finished sweep file).
"""
from __future__ import annotations

import math
import sys
import tempfile
import time
from dataclasses import asdict, is_dataclass
from pathlib import Path

import numpy as np

from pipeline import units as U
from pipeline.cache import describe_holder

#: the reduced-model modules every dynamics stage depends on
_CORE = ("reduced_model.__init__", "reduced_model.coefficients", "reduced_model.integrators",
         "reduced_model.models", "reduced_model.observables", "reduced_model.potentials",
         "reduced_model.rhs", "reduced_model.shape_factors", "reduced_model.simulate",
         "reduced_model.keller_skalak")
_PIPE = ("pipeline.stages", "pipeline.scenes", "pipeline.units")
#: source modules whose code makes each stage's result (part of its cache key);
#: "pkg.*" hashes every module of a package
CODE_MODULES = {
    "potentials": ("pipeline.potentials_file", "pipeline.fits") + _PIPE,
    "calibration": ("mesh_sim.*", "pipeline.calibration", "pipeline.fits",
                    "pipeline.potentials_file") + _PIPE,
    "calibration_sensitivity": ("mesh_sim.*", "pipeline.calibration", "pipeline.fits", "pipeline.comparison",
                                "pipeline.calibration_sensitivity", "reduced_model.searches",
                                "reduced_model.sweeps") + _CORE + _PIPE,
    "trajectory": _CORE + _PIPE,
    "sweep": _CORE + ("reduced_model.sweeps", "reduced_model.adaptive", "pipeline.sweep_store") + _PIPE,
    "ks_closed_form": ("reduced_model.keller_skalak", "reduced_model.shape_factors") + _PIPE,
    "transitions": _CORE + ("reduced_model.searches", "reduced_model.sweeps") + _PIPE,
    "lock_window": _CORE + ("reduced_model.searches",) + _PIPE,
    "return_map": _CORE + ("reduced_model.searches",) + _PIPE,
    "comparison": _CORE + ("reduced_model.searches", "reduced_model.sweeps",
                           "pipeline.comparison") + _PIPE,
    "outputs": ("pipeline.report", "pipeline.outputs") + _PIPE,
}


def code_modules(kind: str) -> tuple:
    return CODE_MODULES[kind]


# --- small helpers --------------------------------------------------------------------
def progress_bar(total: int, desc: str, enabled: bool = True):
    """tqdm on stderr, shown only when stderr is a terminal."""
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, file=sys.stderr, leave=False,
                disable=not (enabled and sys.stderr.isatty()))


def to_tree(value):
    """A value made storable by :func:`pipeline.cache.write_tree` (dicts stay dicts,
    arrays stay arrays, dataclasses and objects with ``as_dict`` become dicts)."""
    if isinstance(value, dict):
        return {str(k).replace("/", "_"): to_tree(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value
    if hasattr(value, "as_dict") and callable(value.as_dict):
        return to_tree(value.as_dict())
    if is_dataclass(value) and not isinstance(value, type):
        return to_tree(asdict(value))
    if isinstance(value, (list, tuple)):
        items = [to_tree(v) for v in value]
        if any(isinstance(v, (dict, np.ndarray)) for v in items):
            return {f"item_{i}": v for i, v in enumerate(items)}
        return items
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def coefficient_set_tree(cs) -> dict:
    return {"name": cs.name, "alpha13_max": float(cs.alpha13_max),
            "alpha13_range": list(cs.alpha13_range) if cs.alpha13_range else None,
            "functions": {n: {"powers": [int(k) for k in f.powers],
                              "values": [float(v) for v in f.values]}
                          for n, f in cs.functions().items()}}


def coefficient_set_from_tree(tree: dict):
    from reduced_model.coefficients import CoefficientSet, Polynomial
    f = tree["functions"]
    rng = tree.get("alpha13_range")
    return CoefficientSet(tree["name"], *(Polynomial(tuple(f[n]["powers"]), tuple(f[n]["values"]))
                                          for n in ("F1", "F2", "alpha12", "f2", "f3")),
                          alpha13_max=float(tree["alpha13_max"]),
                          alpha13_range=tuple(rng) if rng else None)


# --- points and models ----------------------------------------------------------------
def grid_points(axes: list) -> tuple[tuple, list]:
    """(shape, points) of the product grid of ``axes`` ([{parameter, units, values}]),
    points flat in C order, each {parameter: (value, units)}."""
    shape = tuple(len(a["values"]) for a in axes)
    points = []
    for idx in np.ndindex(*shape) if shape else [()]:
        points.append({a["parameter"]: (float(a["values"][i]), a["units"]) for a, i in zip(axes, idx)})
    return shape, points


def point_params(model: dict, point: dict) -> dict:
    """Reduced parameters of one point: the scene's base model (``ModelSpec.key_params``)
    with the swept/varied values of ``point`` ({parameter: (value, units)}) converted
    from physical units where needed. Adds shear_rate_per_s and outer_viscosity (mPa·s)
    where they are known (for frequencies in Hz)."""
    kind = model["kind"]
    inner = model["inner_viscosity"]
    p = {"kind": kind, "potential": model["potential"]}

    def get(name):
        return point[name][0] if name in point else None

    if kind in ("fixed", "ks"):
        axes = tuple(model["axes"])
        if "aspect" in point:
            axes = (1.0, get("aspect"), axes[2] / axes[0])
        eta = get("eta_eff") if "eta_eff" in point else model["eta_eff"]
        if eta == "critical":
            from reduced_model.shape_factors import ellipsoid_factors
            eta = float(ellipsoid_factors(*axes).eta_c)
        p.update(axes=axes, eta_eff=float(eta))
        outer = model["outer_viscosity"]
        rate = None
        if "shear_rate" in point:
            value, units = point["shear_rate"]
            rate = float(U.reduced_shear_rate(value, outer)) if units == "1/s" else value
        elif model["shear_rate"] is not None:
            rate = model["shear_rate"]
        if "U_e" in point:
            p["U_e"] = get("U_e")
        elif rate is not None:
            p["shear_rate"], p["E0"] = rate, model["E0"]
        else:
            p["U_e"] = model["U_e"] or 0.0
        if rate is not None and outer is not None:
            p["shear_rate_per_s"] = float(U.shear_rate_per_s(rate, outer))
            p["outer_viscosity"] = outer
        return p
    # deformable
    if "eta_in" in point:
        eta_in = get("eta_in")
        outer = float(U.outer_viscosity_mpas(eta_in, inner))
    elif "outer_viscosity" in point:
        outer = get("outer_viscosity")
        eta_in = float(U.reduced_inner_viscosity(outer, inner))
    else:
        eta_in, outer = model["eta_in"], model["outer_viscosity"]
    if "shear_rate" in point:
        value, units = point["shear_rate"]
        rate = float(U.reduced_shear_rate(value, outer)) if units == "1/s" else value
    elif model["shear_rate"] is not None:
        rate = model["shear_rate"]
    elif model["physical_shear_rate"] is not None:
        rate = float(U.reduced_shear_rate(model["physical_shear_rate"], outer))
    else:
        rate = None
    p.update(eta_in=eta_in, eta_mb=model["eta_mb"], shear_rate=rate, outer_viscosity=outer,
             fa_shape_term=model["fa_shape_term"])
    if rate is not None:
        p["shear_rate_per_s"] = float(U.shear_rate_per_s(rate, outer))
    return p


class ModelFactory:
    """Builds reduced_model models from point parameters, reusing the shape factors of
    a fixed shape across points that differ only in U_e."""

    def __init__(self, coefficients=None):
        from reduced_model.coefficients import FIXED_FITS
        self.coefficients = coefficients or FIXED_FITS
        self._bases = {}

    def __call__(self, p: dict):
        from reduced_model.models import DeformableModel, FixedShapeModel, KSModel
        kind = p["kind"]
        if kind == "ks":
            return KSModel(tuple(p["axes"]), p["eta_eff"])
        if kind == "fixed":
            if "U_e" in p:
                key = (tuple(p["axes"]), p["eta_eff"], p["potential"])
                base = self._bases.get(key)
                if base is None:
                    base = self._bases[key] = FixedShapeModel(key[0], 0.0, key[2], key[1])
                return base.with_U_e(p["U_e"])
            return FixedShapeModel.from_shear_rate(tuple(p["axes"]), p["shear_rate"], p["E0"],
                                                   p["potential"], p["eta_eff"])
        if p.get("shear_rate") is None:
            raise ValueError("the deformable model needs a shear rate here")
        return DeformableModel(p["shear_rate"], p["eta_in"], p["eta_mb"], p["potential"],
                               self.coefficients, bool(p["fa_shape_term"]))


def make_accuracy(d: dict):
    from reduced_model.simulate import Accuracy
    return Accuracy(**d)


def make_map_settings(d: dict):
    from reduced_model.searches import MapSettings
    return MapSettings(**d)


def physical_frequencies(points_params: list, f: np.ndarray) -> np.ndarray:
    """f (per γ̇, flat) in Hz where a point's γ̇ in s⁻¹ is known (else NaN)."""
    rate = np.array([pp.get("shear_rate_per_s", math.nan) for pp in points_params], dtype=float)
    return U.frequency_hz(np.asarray(f, dtype=float).ravel(), rate)


# --- the run context ------------------------------------------------------------------
class Context:
    """What the runners share: the plan, the cache, earlier results, options."""

    def __init__(self, plan, cache, progress=True, workers=None, log=None, scheduler=None):
        self.plan = plan
        self.scene = plan.scene
        self.cache = cache
        self.progress = progress
        self.workers = workers if workers is not None else plan.scene.sweep_options.get("workers")
        #: a Dask scheduler address (command line first, then the scene); None: local
        self.scheduler = scheduler or plan.scene.sweep_options.get("scheduler")
        self._executor = None
        self.results: dict[str, dict] = {}
        self.entries: dict = {}
        self.log = log or (lambda text: None)

    def executor(self):
        """Where sweep points run (pipeline.executors), made once per run."""
        if self._executor is None:
            from pipeline.executors import make_executor
            opts = self.scene.sweep_options
            self._executor = make_executor(self.scheduler, self.workers,
                                           opts.get("chunk_size") or None,
                                           opts.get("batch_size") or 256)
        return self._executor

    def close(self) -> None:
        if self._executor is not None and hasattr(self._executor, "close"):
            self._executor.close()
        self._executor = None

    def coefficient_set(self, stage):
        """The coefficient set a stage's inputs supply (the fixed fits when none)."""
        from reduced_model.coefficients import FIXED_FITS
        for name in stage.inputs:
            tree = self.results.get(name, {})
            if "coefficient_set" in tree:
                return coefficient_set_from_tree(tree["coefficient_set"])
        return FIXED_FITS


# --- runners --------------------------------------------------------------------------
def _run_potentials(ctx: Context, stage):
    from pipeline.potentials_file import read_potentials
    path = Path(ctx.scene.model.coefficients_file)
    cal = read_potentials(path)
    cs = cal.coefficient_set(name=f"calibrated ({path.name})")
    tree = {"coefficient_set": coefficient_set_tree(cs), "source": str(path),
            "sha256": stage.params["sha256"],
            "fits": {n: f.as_dict() for n, f in cal.fits.items()},
            "provenance": to_tree(cal.provenance), "parameters": to_tree(cal.parameters)}
    return tree, {}, None


def calibration_available() -> bool:
    import importlib.util
    try:
        return importlib.util.find_spec("pipeline.calibration") is not None
    except (ImportError, ValueError):
        return False


def _run_calibration(ctx: Context, stage):
    try:
        from pipeline.calibration import calibrate
    except ImportError as exc:
        raise ValueError(f"calibration code not available yet (pipeline.calibration: {exc}); "
                         f"use model.coefficients = \"fixed_fits\" or \"file\"") from None
    from pipeline.potentials_file import default_provenance, read_potentials, write_potentials
    p = stage.params
    cal = calibrate(n_vertices=p["n_vertices"], shear_modulus=p["shear_modulus"],
                    bending_rigidity=p["bending_rigidity"], area=p["area"], volume=p["volume"],
                    progress=ctx.progress and sys.stderr.isatty(),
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
    from pipeline.calibration_sensitivity import run_sensitivity, sensitivity_variants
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
    from reduced_model.observables import classify
    from reduced_model.simulate import trajectory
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
            run["f_theta_hz"] = float(cls.f_theta * pp["shear_rate_per_s"])
            run["f_phi_hz"] = float(cls.f_phi * pp["shear_rate_per_s"])
        runs[f"run_{i}"] = run
        bar.update(1)
    bar.close()
    return {"runs": runs, "vary": task["vary"]}, {}, None


def sweep_tree(result, axes: list, pparams: list) -> dict:
    """A SweepResult as a result tree, with the grid and the physical frequencies."""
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
    d["f_theta_hz"] = physical_frequencies(pparams, result.f_theta).reshape(shape)
    d["f_phi_hz"] = physical_frequencies(pparams, result.f_phi).reshape(shape)
    for name in ("shear_rate_per_s", "outer_viscosity", "eta_in", "U_e", "eta_eff"):
        if any(name in pp for pp in pparams):
            d[f"point_{name}"] = np.array([pp.get(name, math.nan) for pp in pparams],
                                          dtype=float).reshape(shape)
    d["seconds"] = float(result.seconds)
    return d


def _run_sweep(ctx: Context, stage):
    from pipeline.sweep_store import SweepStore, run_sweep
    from reduced_model.coefficients import FIXED_FITS
    params = stage.params
    axes = params["axes"]
    shape, points = grid_points(axes)
    pparams = [point_params(params["model"], pt) for pt in points]
    coefficients = FIXED_FITS if params.get("set") == "fixed_fits" else ctx.coefficient_set(stage)
    factory = ModelFactory(coefficients)
    models = [factory(pp) for pp in pparams]
    acc = make_accuracy(params["accuracy"])
    path = ctx.cache.sweep_path(stage.key)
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
        from reduced_model import integrators as _int
        first = int(np.asarray(result.status).ravel()[0])
        raise RuntimeError(f"sweep {stage.name}: every one of its {store.n} points failed or is undetermined "
                           f"(the first: {_int.STATUS_MESSAGES.get(first, first)}); nothing to report")
    result.seconds = time.perf_counter() - t0
    tree = sweep_tree(result, axes, pparams)
    tree["resume"] = to_tree(info)
    return tree, {}, lambda: path.unlink(missing_ok=True)


#: hook: a callable(grid_indices) run after each stored sweep chunk (tests interrupt
#: sweeps with it)
AFTER_CHUNK = None


def _run_ks_closed_form(ctx: Context, stage):
    from reduced_model.keller_skalak import ks_closed_form
    from reduced_model.sweeps import REGIME_CODES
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
    from reduced_model.searches import transitions
    params = stage.params
    factory = ModelFactory(ctx.coefficient_set(stage))
    shape, points = grid_points(params["axes"])
    settings = make_map_settings(params["map"])
    acc = make_accuracy(params.get("accuracy") or {})
    brackets = {k: tuple(v) for k, v in (params.get("brackets") or {}).items() if v}
    out = {}
    keys = ("eta_in", "outer_viscosity", "shear_rate_tb", "shear_rate_tt", "uncertainty_tb",
            "uncertainty_tt", "shear_rate_tb_per_s", "shear_rate_tt_per_s")
    arrays = {k: np.full(len(points), np.nan) for k in keys}
    bar = progress_bar(len(points), "transitions", ctx.progress)
    for i, pt in enumerate(points):
        pp = point_params(params["model"], pt)
        pp["shear_rate"] = 0.1  # ignored by the search (it varies γ̇*)
        model = factory(pp)
        entry = {"eta_in": pp["eta_in"], "outer_viscosity": pp["outer_viscosity"]}
        try:
            tr = transitions(model, params["tol"], settings, finite_run=params["finite_run"],
                             finite_run_accuracy=acc, brackets=brackets)
        except (ValueError, RuntimeError) as exc:
            entry["error"] = str(exc).splitlines()[0]
            tr = {}
        for kind in ("TB", "TT"):
            if kind in tr:
                entry[kind] = to_tree(tr[kind].as_dict())
                low = kind.lower()
                arrays[f"shear_rate_{low}"][i] = tr[kind].shear_rate
                arrays[f"uncertainty_{low}"][i] = tr[kind].uncertainty
                arrays[f"shear_rate_{low}_per_s"][i] = float(
                    U.shear_rate_per_s(tr[kind].shear_rate, pp["outer_viscosity"]))
        arrays["eta_in"][i] = pp["eta_in"]
        arrays["outer_viscosity"][i] = pp["outer_viscosity"]
        out[f"point_{i}"] = entry
        bar.update(1)
    bar.close()
    return {"points": out, **arrays}, {}, None


def _run_lock_window(ctx: Context, stage):
    from reduced_model.searches import locking_window
    params = stage.params
    task = params["task"]
    pp = point_params(params["model"], {"U_e": (0.0, "reduced")})
    model = ModelFactory()(pp)
    w = locking_window(model, tuple(task["ratio"]), tuple(task["bracket"]), task["tol"],
                       make_map_settings(params["map"]), check=task["check"],
                       branches=task["branches"])
    return {"window": to_tree(w.as_dict()), "point": to_tree(pp)}, {}, None


def _run_return_map(ctx: Context, stage):
    from reduced_model.observables import classify_run, return_map
    from reduced_model.searches import MAP_CROSSED, SECTION_THETA, CycleFunction
    from reduced_model.simulate import run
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
    """What ``pipeline.comparison.compare`` is to return, from reduced_model alone:
    per set {shear_rate_tb, shear_rate_tt (+ uncertainties), points at ``shear_rates``:
    regime, f_theta, f_phi (per γ̇), theta/alpha13 means and amplitudes}."""
    from reduced_model.models import DeformableModel
    from reduced_model.searches import MapSettings, transitions
    from reduced_model.sweeps import sweep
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
    from reduced_model.coefficients import FIXED_FITS
    sets = {"calibrated": ctx.coefficient_set(stage), "fixed_fits": FIXED_FITS}
    acc = make_accuracy(params["accuracy"])
    compare = None
    if model["eta_mb"] is None and not model["fa_shape_term"]:  # what compare() covers
        try:
            from pipeline.comparison import compare
            source = "pipeline.comparison.compare"
        except ImportError:
            compare = None
    if compare is None:
        source = ("reduced_model.searches.transitions and reduced_model.sweeps "
                  "(pipeline.stages.compare_fallback)")
    if compare is not None:
        result = compare(sets, model["eta_in"], model["potential"], list(task["shear_rates"]),
                         acc, tol=task["tol"], settings=make_map_settings(params["map"]))
    else:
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
    from pipeline.report import write_outputs
    folder = Path(tempfile.mkdtemp(prefix="rbcshear-out-"))
    names = write_outputs(ctx, folder)
    files = {n: folder / n for n in names}

    def cleanup():
        for f in files.values():
            f.unlink(missing_ok=True)
        folder.rmdir()

    return {"files": names}, files, cleanup


RUNNERS = {"potentials": _run_potentials, "calibration": _run_calibration,
           "calibration_sensitivity": _run_calibration_sensitivity,
           "trajectory": _run_trajectory, "sweep": _run_sweep,
           "ks_closed_form": _run_ks_closed_form, "transitions": _run_transitions,
           "lock_window": _run_lock_window, "return_map": _run_return_map,
           "comparison": _run_comparison, "outputs": _run_outputs}


# --- execution ------------------------------------------------------------------------
def validate_inputs(plan) -> None:
    """Refuse (ValueError) a plan whose input files are damaged — read and checked now, in a
    dry run too, not when the stage comes (a missing file is reported by the plan)."""
    from pipeline.potentials_file import read_potentials
    for s in plan.stages:
        if s.kind == "potentials" and s.params["sha256"] != "missing":
            m = plan.scene.model
            try:
                read_potentials(m.coefficients_file)
            except (ValueError, FileNotFoundError) as exc:
                key = "the shipped calibration" if m.coefficients == "shipped" else "model.coefficients_file"
                raise ValueError(f"{plan.scene.path}: {key}: {str(exc).splitlines()[0]}") from None


def preflight(plan) -> None:
    """Refuse (ValueError) a plan that cannot finish, before any stage runs."""
    from pipeline.outputs import check_output_dir
    check_output_dir(plan.scene.output_folder, f"{plan.scene.path}: output.folder")
    validate_inputs(plan)
    for s in plan.stages:
        if s.kind == "potentials" and s.params["sha256"] == "missing":
            m = plan.scene.model
            what = ("the shipped calibration file" if m.coefficients == "shipped"
                    else "model.coefficients_file")
            raise ValueError(
                f"{plan.scene.path}: model.coefficients = \"{m.coefficients}\" needs {what} "
                f"{m.coefficients_file}, which does not exist yet (it is written by `rbcshear "
                f"calibrate --out {m.coefficients_file}`); use coefficients = \"calibrate\" "
                f"(mesh work) or \"fixed_fits\" meanwhile")
        if s.kind == "calibration" and not s.cached and not calibration_available():
            raise ValueError(f"{plan.scene.path}: calibration code not available yet "
                             f"(pipeline.calibration is missing): the stage 'calibration' "
                             f"cannot run; use model.coefficients = \"fixed_fits\" or \"file\"")


def materialize(entry, folder: Path) -> list[Path]:
    """Copy an outputs entry's files into ``folder`` (only those missing or different)."""
    import shutil

    from pipeline.cache import sha256_file
    from pipeline.outputs import atomic_path
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, info in entry.meta.get("files", {}).items():
        if name == "result.h5":
            continue
        target = folder / name
        if not (target.is_file() and target.stat().st_size == info["size"]
                and sha256_file(target) == info["sha256"]):
            with atomic_path(target) as tmp:
                shutil.copyfile(entry.file(name), tmp)
        written.append(target)
    return written


def execute(plan, cache, progress=True, log=None, scheduler=None) -> dict:
    """Run the plan; returns {stages: [{name, cached, why, status, seconds, key}],
    outputs: [paths], seconds}. scheduler: a Dask scheduler address for the sweeps
    (overrides the scene's sweep.scheduler)."""
    preflight(plan)
    ctx = Context(plan, cache, progress=progress, log=log, scheduler=scheduler)
    try:
        return _execute(plan, cache, ctx)
    finally:
        ctx.close()


def _compute_locked(plan, cache, ctx, s):
    """Compute and store one stage while holding its key's inter-process lock, so two runs
    never compute (or write the sweep file of) the same key at once: the second waits,
    says which run it waits for, and then reuses what the first stored."""
    waited = []

    def waiting(holder):
        # on stderr even with --json (stdout stays one JSON object): a run that waits says why
        waited.append(describe_holder(holder))
        sys.stderr.write(f"  {s.name}: waiting — another run holds this stage's cache key ({waited[0]})\n")

    with cache.lock(s.key, stage=s.name, scene=plan.scene.name).acquire(on_wait=waiting):
        if not s.forced:
            entry = cache.lookup(s.key)
            if entry is not None:               # the other run finished it meanwhile
                ctx.results[s.name] = entry.tree()
                by = f": {waited[0]}" if waited else ""
                return entry, f"reused (computed meanwhile by another run{by}; entry {s.key[:12]})"
        if s.cached:  # it was valid at planning time, not any more
            s.cache_note = "cached entry failed validation: recomputed"
        ctx.log(f"  {s.name}: computing — {s.why}")
        tree, files, cleanup = RUNNERS[s.kind](ctx, s)
        meta = {"stage": s.name, "kind": s.kind, "scene": plan.scene.name,
                "scene_path": str(plan.scene.path), "params": s.params,
                "inputs": {i: plan.stage(i).key for i in s.inputs}}
        entry = cache.store(s.key, meta, tree, files)
        if cleanup is not None:
            cleanup()
    ctx.results[s.name] = tree
    return entry, "computed" + (f" ({s.cache_note})" if s.cache_note and s.cache_note != "cached" else "")


def _execute(plan, cache, ctx) -> dict:
    t_start = time.perf_counter()
    records = []
    outputs = []
    for s in plan.stages:
        t0 = time.perf_counter()
        entry = cache.lookup(s.key) if s.cached else None
        if entry is not None:
            ctx.results[s.name] = entry.tree()
            status = f"reused (cache entry {s.key[:12]}, computed {entry.created})"
        else:
            entry, status = _compute_locked(plan, cache, ctx, s)
        ctx.entries[s.name] = entry
        if s.kind == "outputs":
            outputs = materialize(entry, plan.scene.output_folder)
        records.append({"name": s.name, "cached": entry is not None and status.startswith("reused"),
                        "why": s.why, "status": status, "key": s.key[:16],
                        "seconds": round(time.perf_counter() - t0, 3)})
    from pipeline.report import key_numbers
    return {"stages": records, "outputs": [str(p) for p in outputs],
            "summary": key_numbers(ctx), "seconds": round(time.perf_counter() - t_start, 3)}


__all__ = ["execute", "preflight", "validate_inputs", "CODE_MODULES", "code_modules", "point_params",
           "grid_points", "ModelFactory", "compare_fallback", "Context"]
