"""The plan of a scene: the stages it needs, each with its cache key, whether it is cached
and why it is needed (what ``rbcshear run --dry-run`` prints).

:func:`build_stages` decides the stages from the scene alone (mesh work only for a
calibration that is not cached; the closed form where it is exact); :func:`make_plan`
adds the keys: sha256 over the stage's parameters, its inputs' keys, the package version
and the source of the modules that compute it (:data:`CODE_MODULES`).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline import units as U
from pipeline.cache import Cache, code_hash, stage_key
from pipeline.calibration.options import CALIBRATION_CODE
from pipeline.scenes.family_scene import FAMILY_CODE, family_stage_params
from pipeline.scenes.flow_scenes import FLOW_CODE, FLOW_REDUCED_CODE, FLOW_STAGE_BUILDERS
from pipeline.scenes.schema import Axis
from pipeline.scenes.stage_specs import FIGURE_STAGE_BUILDERS, StageSpec, potentials_stage, sweep_stage_params
from pipeline.scenes.vocabulary import EXPERIMENT_COMPUTES
from pipeline.scenes.scene import Scene


# --- the plan -------------------------------------------------------------------------
#: the reduced-model modules every dynamics stage depends on
_CORE = ("reduced_model.__init__", "reduced_model.coefficients", "reduced_model.integrators",
         "reduced_model.explicit_rk", "reduced_model.rosenbrock", "reduced_model.steps",
         "reduced_model.events", "reduced_model.settle", "reduced_model.tableaus",
         "reduced_model.models", "reduced_model.observables", "reduced_model.potentials",
         "reduced_model.rhs", "reduced_model.shape_factors", "reduced_model.ellipsoid_surface",
         "reduced_model.axes", "reduced_model.elliptic", "reduced_model.simulate",
         "reduced_model.keller_skalak")
#: the section-map searches (locking windows, transitions)
_SEARCHES = ("reduced_model.section_maps", "reduced_model.cycle_functions", "reduced_model.edges",
             "reduced_model.locking_windows", "reduced_model.regime_transitions")
#: the sweeps (results, driver, continuation, grids, adaptive sampling)
_SWEEPS = ("reduced_model.sweep_results", "reduced_model.sweeps", "reduced_model.continuation",
           "reduced_model.grids", "reduced_model.adaptive")
#: the scene modules that shape every stage's parameters and run it
_PIPE = ("pipeline.scenes.vocabulary", "pipeline.scenes.schema", "pipeline.scenes.model_choice",
         "pipeline.scenes.tasks", "pipeline.scenes.scene", "pipeline.scenes.stage_specs", "pipeline.scenes.plan",
         "pipeline.scenes.models", "pipeline.scenes.context", "pipeline.scenes.stages",
         "pipeline.scenes.stages_experiments", "pipeline.scenes.run",
         "pipeline.units", "pipeline.results")
#: the modules that make a calibration's numbers: every mesh module and the calibration's
#: own (pipeline.calibration.options.CALIBRATION_CODE, one list for both), and its file
_CALIBRATION = ("mesh_sim.*",) + tuple(
    p[:-3].replace("/", ".") for p in CALIBRATION_CODE if not p.startswith("mesh_sim/")) + \
    ("pipeline.calibration.potentials_file",)
#: source modules whose code makes each stage's result (part of its cache key);
#: "pkg.*" hashes every module of a package
CODE_MODULES = {
    "potentials": ("pipeline.calibration.potentials_file", "pipeline.calibration.polynomial") + _PIPE,
    "calibration": _CALIBRATION + _PIPE,
    "family": _CALIBRATION + FAMILY_CODE + _PIPE,
    "calibration_sensitivity": _CALIBRATION + ("pipeline.calibration.comparison",
                                               "pipeline.calibration.sensitivity",
                                               *_SEARCHES, *_SWEEPS)
    + _CORE + _PIPE,
    "trajectory": _CORE + _PIPE,
    "sweep": _CORE + (*_SWEEPS, "pipeline.sweeps.store",
                      "pipeline.sweeps.executors") + _PIPE,
    "band_sweep": _CORE + (*_SWEEPS, "pipeline.scenes.band") + _PIPE,
    "ks_closed_form": ("reduced_model.keller_skalak", "reduced_model.shape_factors",
                       "reduced_model.ellipsoid_surface", "reduced_model.axes", "reduced_model.elliptic") + _PIPE,
    "transitions": _CORE + (*_SEARCHES, *_SWEEPS) + _PIPE,
    "lock_window": _CORE + _SEARCHES + _PIPE,
    "return_map": _CORE + _SEARCHES + _PIPE,
    "comparison": _CORE + (*_SEARCHES, *_SWEEPS,
                           "pipeline.calibration.comparison") + _PIPE,
    "thresholds": _CORE + (*_SEARCHES, "pipeline.experiments.cell",
                           "pipeline.experiments.predictions") + _PIPE,
    "tank_treading": _CORE + (*_SWEEPS, "pipeline.experiments.cell",
                              "pipeline.experiments.predictions") + _PIPE,
    "population": _CORE + (*_SEARCHES, *_SWEEPS, "pipeline.experiments.*") + _PIPE,
    "mesh_flow_checks": FLOW_CODE + _PIPE,
    "flow_mesh": FLOW_CODE + _PIPE,
    "flow_reduced": _CORE + _SEARCHES + FLOW_REDUCED_CODE + _PIPE,
    "stretch_snapshot": ("mesh_sim.*", "pipeline.calibration.potentials_file", "pipeline.scenes.stages_paper") + _PIPE,
    "outputs": ("pipeline.scenes.report", "pipeline.scenes.report_paper", "pipeline.scenes.report_figures", "pipeline.scenes.figures",
                "pipeline.scenes.figure_style", "pipeline.scenes.figures_paper",
                "pipeline.scenes.figures_sweeps", "pipeline.scenes.figures_experiments", "pipeline.scenes.output_folder",
                "pipeline.scenes.figures_flow", "pipeline.scenes.flow_scenes", "pipeline.scenes.band",
                "pipeline.scenes.figures_comparison",
                "pipeline.outputs") + _PIPE,
}


def code_modules(kind: str) -> tuple:
    """The source modules whose code is part of the cache key of a stage of ``kind``."""
    return CODE_MODULES[kind]


@dataclass
class Plan:
    """A scene's plan: the :class:`Scene`, its stages (:class:`StageSpec`, in order, each with
    its cache key, cached or not and why) and the coefficient set used (``coefficients``:
    fixed_fits, shipped, file, calibrate or none; ``coefficients_source`` its file)."""
    scene: Scene
    stages: list
    coefficients: str
    coefficients_source: str | None

    @property
    def model(self) -> str:
        return self.scene.model.kind

    def stage(self, name: str) -> StageSpec:
        for s in self.stages:
            if s.name == name:
                return s
        raise KeyError(name)

    def as_dict(self) -> dict:
        m = self.scene.model
        return {"scene": self.scene.name, "path": str(self.scene.path),
                "summary": self.scene.summary, "compute": self.scene.compute,
                "model": m.kind, "model_detail": m.detail, "model_why": m.why,
                "coefficients": self.coefficients,
                "coefficients_source": self.coefficients_source,
                "units": units_used(self.scene),
                "accuracy": self.scene.accuracy["preset"],
                "output_folder": str(self.scene.output_folder),
                "stages": [s.as_dict() for s in self.stages]}


def units_used(scene: Scene) -> dict:
    """What the scene's numbers are in, and every conversion made."""
    m = scene.model
    physical = bool(m.physical_shear_rate is not None or "eta_in" in m.units or
                    any(a.units in ("1/s", "mPa·s") for a in scene.axes) or
                    scene.compute in EXPERIMENT_COMPUTES)
    out = {"input": "physical" if physical else "reduced",
           "time": "t̃ = γ̇t (durations in units of 1/γ̇)",
           "frequencies": ("f_θ, f_φ in half-turns (changes of π) per unit γ̇t; per τ = f·γ̇*; "
                           "*_rev_per_s in revolutions (2π turns) per second = f·γ̇/2 where γ̇ in s⁻¹ is known")}
    out.update(m.units)
    for a in scene.axes:
        if a.units == "1/s":
            out[f"sweep.{a.name}"] = (f"shear rate in s⁻¹, converted per point with γ̇* = γ̇ η0 R0/μ "
                                      f"(R0 = {U.R0_UM:.4f} μm, μ = {U.SHEAR_MODULUS_N_PER_M:g} N/m)")
        if a.units == "mPa·s":
            out[f"sweep.{a.name}"] = (f"outer viscosity η0 in mPa·s, η_in* = η_in/η0 with "
                                      f"η_in = {m.inner_viscosity:g} mPa·s")
    if scene.compute in EXPERIMENT_COMPUTES:
        out["conditions"] = (f"outer viscosities η0 in mPa·s (η_in* = η_in/η0, η_in = {m.inner_viscosity:g} mPa·s), "
                             f"shear rates γ̇ in s⁻¹ (γ̇* = γ̇ η0 R0/μ); stresses τ = η0 γ̇ in Pa")
        out["tank_treading_frequency"] = ("f/γ̇ in revolutions of a material point per unit strain "
                                          "(= f_φ/2: the model counts half-turns of φ)")
    return out


def coefficient_stage(scene: Scene) -> tuple[list, str, str | None]:
    """The stage that supplies the coefficient set (none for the fixed fits)."""
    m = scene.model
    if m.kind == "mesh" and m.coefficients_file:     # the mesh's data, read from the file
        return [potentials_stage(m, _rel(m.coefficients_file))], m.coefficients, str(Path(m.coefficients_file))
    if m.kind != "deformable":
        return [], "none", None
    if m.coefficients == "fixed_fits":
        return [], "fixed_fits", "spec 1.3 fixed-fit table (built in)"
    if m.coefficients == "calibrate":
        return [calibration_stage(scene, {})], "calibrate", "calibrated now from the membrane mesh"
    return [potentials_stage(m, _rel(m.coefficients_file))], m.coefficients, str(Path(m.coefficients_file))


def calibration_stage(scene: Scene, task: dict) -> StageSpec:
    """The ``calibration`` stage (mesh work) with the spec-0 defaults (N = 578, μ = 6 pN/μm, κ
    = 0.2 pN·μm, S = 135 μm², V = 94 μm³) overridden by the scene's ``[calibration]`` table
    ``task``."""
    params = {"n_vertices": 578, "shear_modulus": 6.0, "bending_rigidity": 0.2,
              "area": 135.0, "volume": 94.0}
    params.update(task)
    return StageSpec("calibration", "calibration",
                     f"regenerate F1, F2, α12, f2, f3 from the {params['n_vertices']}-vertex "
                     f"membrane mesh (mesh work)", params)


def _rel(path) -> str:
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def _grid_text(axes) -> str:
    return " × ".join(f"{len(a.values)} {a.label}" for a in axes)


def build_stages(scene: Scene) -> tuple[list, str, str | None]:
    """The stages of a scene (without keys), the coefficient-set label and its source:
    the coefficient stage (if any), the compute kind's stages, the outputs."""
    stages, coeff, source = coefficient_stage(scene)
    coeff_inputs = [s.name for s in stages]
    if scene.compute == "calibration":
        coeff, source = "calibrate", "calibrated now from the membrane mesh"
    elif scene.compute in ("calibration_sensitivity", "family"):
        coeff, source = "calibrate", "calibrated now from the membrane mesh, one calibration per variant or node"
    stages += _STAGE_BUILDERS[scene.compute](scene, coeff_inputs, coeff)
    stages.append(outputs_stage(scene, [s.name for s in stages]))
    return stages, coeff, source


def outputs_stage(scene: Scene, inputs: list) -> StageSpec:
    """The last stage: results HDF5, figures and report from the stages ``inputs``."""
    m, compute = scene.model, scene.compute
    fmt = ", ".join(scene.output["formats"])
    return StageSpec("outputs", "outputs",
                     f"results HDF5, figures ({fmt})"
                            + (", report.md" if scene.output["report"] else "")
                            + f" in {scene.output['folder']}",
                            {"scene": scene.name, "summary": scene.summary,
                             "compute": compute, "output": {k: v for k, v in scene.output.items()
                                                            if k != "folder"},
                             "units": units_used(scene), "task": scene.task,
                             "model": m.key_params(),
                             "data": [{"name": d["name"], "sha256": d["sha256"]} for d in scene.data]},
                     inputs)




def _calibration_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'calibration' (after the coefficient stage)."""
    out = []
    out.append(calibration_stage(scene, scene.task))
    return out


def _calibration_sensitivity_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'calibration_sensitivity' (after the coefficient stage)."""
    t = scene.task
    out = []
    out.append(StageSpec("sensitivity", "calibration_sensitivity",
                         f"calibrate the one-at-a-time variants around the {t['preset']} mesh preset "
                         f"(branch, N, local area, patch diameter; mesh work) and the transitions each "
                         f"F2 construction gives (eta_in* = {t['eta_in']:g}, {t['potential']})", dict(t)))
    return out


def _trajectory_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'trajectory' (after the coefficient stage)."""
    m, acc, t, mdesc = scene.model, scene.accuracy, scene.task, scene.model.detail
    out = []
    n = len(t["values"]) if t["values"] else 1
    out.append(StageSpec("trajectory", "trajectory",
                         f"integrate {n} trajectory(ies) to t̃ = {t['t_end']:g} with "
                         f"{t['samples']} samples and classify each ({mdesc})",
                         {"model": m.key_params(), "task": t, "accuracy": acc["accuracy"],
                          "extensions": acc["extensions"]}, coeff_inputs))
    return out


def _sweep_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'staircase' or 'phase_diagram' (after the coefficient stage)."""
    m, acc, mdesc = scene.model, scene.accuracy, scene.model.detail
    out = []
    axes = scene.axes
    what = "frequency staircase" if scene.compute == "staircase" else "regime map"
    if m.closed_form:
        out.append(StageSpec("ks_closed_form", "ks_closed_form",
                             f"{what} over {_grid_text(axes)}: no barrier, so the "
                             f"Keller–Skalak closed form gives every point exactly (no integration)",
                             {"model": m.key_params(), "axes": [a.as_dict() for a in axes]}))
    else:
        dirs = {"none": [None], "up": ["up"], "down": ["down"], "both": ["up", "down"]}[scene.continuation]
        for d in dirs:
            name = "sweep" if len(dirs) == 1 else f"sweep_{d}"
            how = "" if d is None else (f"; continuation {'increasing' if d == 'up' else 'decreasing'} "
                                        f"{axes[0].parameter} (each point starts from the previous "
                                        f"one's final state)")
            opts = scene.sweep_options
            if opts["adaptive"]:
                how += (f"; adaptive: a coarse grid (≥ {opts['coarse_points']} points per axis), "
                        f"refined only where neighbouring regimes differ")
            if opts["early_stop"] and acc["settle_tol"] > 0:
                how += f"; a point stops once its return map repeats to {acc['settle_tol']:g} rad"
            out.append(StageSpec(name, "sweep",
                                 f"{what}: classify {_grid_text(axes)} points ({mdesc}){how}; "
                                 f"resumable (finished chunks kept on disk)",
                                 sweep_stage_params(scene, axes, d), list(coeff_inputs)))
    if any(p in scene.output["plots"] for p in ("swinging", "tumbling")):
        out.append(StageSpec("transitions", "transitions",
                             "γ̇*_tb and γ̇*_tt (root finding on the section maps) to put "
                             "the swinging and tumbling statistics on γ̇*/γ̇*_tt and γ̇*/γ̇*_tb",
                             {"model": m.key_params(), "axes": [],
                              "tol": acc["transition_tol"], "map": acc["map"],
                              "brackets": {}, "finite_run": False}, list(coeff_inputs)))
    return out


def _transitions_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'transitions' (after the coefficient stage)."""
    m, acc, t, mdesc = scene.model, scene.accuracy, scene.task, scene.model.detail
    out = []
    n = len(scene.axes[0].values) if scene.axes else 1
    out.append(StageSpec("transitions", "transitions",
                         f"γ̇*_tb and γ̇*_tt at {n} viscosity value(s) by root finding on the "
                         f"section maps (saddle-nodes, to ±{t['tol']:g}; {mdesc})",
                         {"model": m.key_params(), "axes": [a.as_dict() for a in scene.axes],
                          "tol": t["tol"], "map": acc["map"],
                          "brackets": {"TB": t["bracket_tb"], "TT": t["bracket_tt"]},
                          "finite_run": t["finite_run"], "accuracy": acc["accuracy"]},
                         list(coeff_inputs)))
    return out


def _lock_window_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'lock_window' (after the coefficient stage)."""
    m, acc, t = scene.model, scene.accuracy, scene.task
    out = []
    p, q = t["ratio"]
    out.append(StageSpec("lock_window", "lock_window",
                         f"edges of the {p}:{q} window in U_e within {t['bracket']} by root "
                         f"finding on the return map (saddle-nodes, to ±{t['tol']:g})"
                         + ("; count checks next to each edge" if t["check"] else "")
                         + ("; coexisting branches" if t["branches"] else ""),
                         {"model": m.key_params(), "task": t, "map": acc["map"]}))
    if t["figure_points"] > 0:
        lo, hi = t["bracket"]
        ax = Axis("x", "U_e", "reduced", np.linspace(lo, hi, t["figure_points"]).tolist(), "linear")
        out.append(StageSpec("sweep", "sweep",
                             f"rotation number at {t['figure_points']} U_e across the bracket "
                             f"(for the figure; set lock_window.figure_points = 0 to skip)",
                             sweep_stage_params(scene, [ax], None)))
    return out


def _return_map_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'return_map' (after the coefficient stage)."""
    m, acc, t, mdesc = scene.model, scene.accuracy, scene.task, scene.model.detail
    out = []
    out.append(StageSpec("return_map", "return_map",
                         f"the θ-section map φ_n → φ_(n+1) at {len(t['values'])} value(s) of "
                         f"{t['vary']}: the exact map on {t['map_points']} starts and an orbit "
                         f"of {t['crossings']} crossings ({mdesc})",
                         {"model": m.key_params(), "task": t, "accuracy": acc["accuracy"],
                          "map": acc["map"]}, list(coeff_inputs)))
    return out


def _comparison_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """The stages of compute = 'comparison' (after the coefficient stage)."""
    m, acc, t = scene.model, scene.accuracy, scene.task
    out = []
    out.append(StageSpec("comparison", "comparison",
                         f"γ̇*_tb, γ̇*_tt, TT frequency and swinging amplitude at γ̇* = "
                         f"{', '.join(f'{g:g}' for g in t['shear_rates'])} for the "
                         f"{coeff} set and the fixed fits (deformable model)",
                         {"model": m.key_params(), "task": {k: v for k, v in t.items() if k != "band_points"},
                          "accuracy": acc["accuracy"], "map": acc["map"], "extensions": acc["extensions"]},
                         list(coeff_inputs)))
    if scene.axes:
        for label in ("calibrated", "fixed_fits"):
            words = "calibrated" if label == "calibrated" else "fixed-fit"
            params = dict(sweep_stage_params(scene, scene.axes, None), set=label)
            out.append(StageSpec(f"sweep_{label}", "sweep",
                                 f"frequency curve over {_grid_text(scene.axes)} with the "
                                 f"{words} coefficients (for the figures)",
                                 params, list(coeff_inputs) if label == "calibrated" else []))
            n = t["band_points"]
            if n > 0:
                # after the transitions are known: points inside the intermittent band and
                # just around it, which a regular grid steps over
                out.append(StageSpec(f"band_{label}", "band_sweep",
                                     f"{n} more γ̇* in and around the intermittent band [γ̇*_tb, γ̇*_tt] "
                                     f"of the {words} coefficients, placed once the comparison has found "
                                     f"them (for the figures)",
                                     {k: params[k] for k in ("model", "accuracy", "extensions", "set")}
                                     | {"points": n},
                                     ["comparison"] + (list(coeff_inputs) if label == "calibrated" else [])))
    return out


def _experiment_sets(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """(label, inputs, words) of each coefficient set an experiment compute runs with: the
    scene's set, and the fixed fits beside it when asked."""
    if coeff == "fixed_fits":
        return [("fixed_fits", [], "the fixed fits")]
    sets = [("calibrated", list(coeff_inputs), f"the {coeff} set")]
    if scene.task["with_fixed_fits"]:
        sets.append(("fixed_fits", [], "the fixed fits"))
    return sets


def _thresholds_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """One stage per coefficient set: γ̇*_tb, γ̇*_tt at each η0, as τ (Pa) and γ̇ (s⁻¹)."""
    m, acc, t = scene.model, scene.accuracy, scene.task
    sets = _experiment_sets(scene, coeff_inputs, coeff)
    out = []
    for label, inputs, words in sets:
        etas = ", ".join(f"{e:g}" for e in t["outer_viscosities"])
        out.append(StageSpec("thresholds" if len(sets) == 1 else f"thresholds_{label}", "thresholds",
                             f"threshold stresses τ_tb, τ_tt (Pa) at η0 = {etas} mPa·s with {words} "
                             f"(η_in = {m.inner_viscosity:g} mPa·s; root finding to ±{t['tol']:g} in γ̇*)",
                             {"model": m.key_params(), "task": t, "map": acc["map"], "set": label}, inputs))
    return out


def _tank_treading_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """One stage per coefficient set: f/γ̇ and ⟨θ⟩ over the curves' shear rates at each η0
    and at every measured group's condition."""
    m, acc, t = scene.model, scene.accuracy, scene.task
    sets = _experiment_sets(scene, coeff_inputs, coeff)
    n = len(t["outer_viscosities"]) * len(t["shear_rates"]) + len(t["groups"])
    out = []
    for label, inputs, words in sets:
        out.append(StageSpec("tank_treading" if len(sets) == 1 else f"tank_treading_{label}", "tank_treading",
                             f"tank-treading frequency f/γ̇ and inclination ⟨θ⟩ with {words}: {n} runs "
                             f"({len(t['shear_rates'])} shear rates at each of {len(t['outer_viscosities'])} "
                             f"η0 and {len(t['groups'])} measured conditions)",
                             {"model": m.key_params(), "task": t, "accuracy": acc["accuracy"],
                              "extensions": acc["extensions"], "set": label}, inputs))
    return out


def _population_stages(scene: Scene, coeff_inputs: list, coeff: str) -> list:
    """One stage per coefficient set: the sampled cells' thresholds (through the checked
    surrogate) and tank-treading quantities at each η0."""
    m, acc, t = scene.model, scene.accuracy, scene.task
    sets = _experiment_sets(scene, coeff_inputs, coeff)
    spread = ", ".join(f"{k} {v:g}" for k, v in t["spread"].items()) or "none"
    out = []
    for label, inputs, words in sets:
        out.append(StageSpec("population" if len(sets) == 1 else f"population_{label}", "population",
                             f"{t['samples']} cells ({t['distribution']}; relative spread {spread}; seed "
                             f"{t['seed']}) with {words}: τ_tb, τ_tt at η0 = "
                             f"{', '.join(f'{e:g}' for e in t['outer_viscosities'])} mPa·s"
                             + (f", f/γ̇ and ⟨θ⟩ at {len(t['shear_rates'])} shear rate(s)" if t["shear_rates"] else ""),
                             {"model": m.key_params(), "task": t, "map": acc["map"], "set": label}, inputs))
    return out


_STAGE_BUILDERS = {
    "calibration": _calibration_stages, "calibration_sensitivity": _calibration_sensitivity_stages,
    "family": lambda scene, inputs, coeff: [StageSpec("family", "family", "calibrate every node of the family grid (mesh work)", family_stage_params(scene.task))],
    "trajectory": _trajectory_stages, "staircase": _sweep_stages, "phase_diagram": _sweep_stages,
    "transitions": _transitions_stages, "lock_window": _lock_window_stages, "return_map": _return_map_stages,
    "comparison": _comparison_stages, "thresholds": _thresholds_stages,
    "tank_treading": _tank_treading_stages, "population": _population_stages, **FIGURE_STAGE_BUILDERS,
    **FLOW_STAGE_BUILDERS}


def make_plan(scene: Scene, cache=None, force=()) -> Plan:
    """The plan of ``scene``: stages with cache keys, cached flags and why.

    force : stage names to recompute; their dependents are recomputed too. ValueError for
    a name that is not in the plan."""

    cache = cache or Cache()
    stages, coeff, source = build_stages(scene)
    names = [s.name for s in stages]
    for f in force:
        if f not in names:
            raise ValueError(f"--force: no stage {f!r} in the plan of {scene.name}; its stages: "
                             f"{', '.join(names)}")
    forced = set(force)
    for s in stages:  # dependents of a forced stage are forced too
        if forced & set(s.inputs):
            forced.add(s.name)
    keys = {}
    for s in stages:
        code = code_hash(code_modules(s.kind))
        s.key = stage_key(s.kind, s.params, {i: keys[i] for i in s.inputs}, code)
        keys[s.name] = s.key
        s.forced = s.name in forced
        state, why = cache.check(s.key)
        s.cached = state == "hit" and not s.forced
        if s.forced:
            s.cache_note = f"forced (--force {', '.join(sorted(set(force)))})"
        elif state == "invalid":
            s.cache_note = f"cached entry failed validation ({why}): recomputed"
        elif state == "hit":
            s.cache_note = "cached"
    return Plan(scene, stages, coeff, source)


#: the reduced-model modules every dynamics stage depends on
__all__ = ["StageSpec", "Plan", "units_used", "coefficient_stage", "calibration_stage",
           "build_stages", "outputs_stage", "make_plan", "CODE_MODULES", "code_modules"]
