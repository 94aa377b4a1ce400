"""The stage runners of the experiment computes (``thresholds``, ``tank_treading``,
``population``): thin orchestration over :mod:`pipeline.experiments`, in physical units."""
from __future__ import annotations

import numpy as np

from pipeline.experiments.cell import CellParameters
from pipeline.experiments.population import population_tank_treading, population_thresholds, sample_population
from pipeline.experiments.predictions import tank_treading_of_models, threshold_stresses
from pipeline.experiments.runners import make_runner
from pipeline.progress import progress_bar
from pipeline.results import coefficient_set_tree, to_tree
from pipeline.scenes.context import Context
from pipeline.scenes.models import make_accuracy, make_map_settings
from pipeline.scenes.search_store import ResumableRunner, SearchStore


def stage_cell(stage) -> CellParameters:
    """The cell of an experiment stage: η_in (mPa·s) from the model, η_mb/η_in from the task."""
    return CellParameters(inner_viscosity_mpas=stage.params["model"]["inner_viscosity"],
                          membrane_viscosity_ratio=stage.params["task"]["membrane_viscosity_ratio"])


def run_thresholds(ctx: Context, stage):
    """τ_tb, τ_tt (Pa) and γ̇_tb, γ̇_tt (s⁻¹) at each η0 of the task."""
    p, t = stage.params, stage.params["task"]
    cs = ctx.coefficient_set(stage)
    bar = progress_bar(len(t["outer_viscosities"]), stage.name, ctx.progress)

    def step(done, total):
        bar.n = done
        bar.refresh()

    try:
        res = threshold_stresses(cs, t["outer_viscosities"], stage_cell(stage), p["model"]["potential"],
                                 t["tol"], make_map_settings(p["map"]), progress=step)
    finally:
        bar.close()
    res["missing"] = {str(k): v for k, v in res["missing"].items()}
    tree = to_tree(res)
    tree.update(set=p["set"], coefficient_set=coefficient_set_tree(cs))
    return tree, {}, None


def run_tank_treading(ctx: Context, stage):
    """f/γ̇ (revolutions per unit strain) and ⟨θ⟩ (deg) on the curves (each η0 × shear rate)
    and at each measured group's (η0, γ̇)."""
    p, t = stage.params, stage.params["task"]
    cs = ctx.coefficient_set(stage)
    cell = stage_cell(stage)
    pot = p["model"]["potential"]
    conditions = [(e, g) for e in t["outer_viscosities"] for g in t["shear_rates"]] + \
        [tuple(g) for g in t["groups"]]
    models = [cell.model(cs, e, cell.reduced_shear_rate(g, e), pot) for e, g in conditions]
    res = tank_treading_of_models(models, np.array([g for _, g in conditions]), make_accuracy(p["accuracy"]),
                                  ctx.workers, p["extensions"])
    n_curve = len(t["outer_viscosities"]) * len(t["shear_rates"])
    shape = (len(t["outer_viscosities"]), len(t["shear_rates"]))
    curves = {k: np.asarray(res[k][:n_curve], dtype=float).reshape(shape)
              for k in ("f_over_shear_rate", "theta_mean_deg", "theta_amplitude_deg", "reduced_shear_rate")}
    curves["regime"] = np.asarray(res["regime"][:n_curve], dtype=object).reshape(shape).tolist()
    groups = {k: res[k][n_curve:] for k in ("f_over_shear_rate", "theta_mean_deg", "theta_amplitude_deg",
                                            "regime", "reduced_shear_rate")}
    tree = {"set": p["set"], "coefficient_set": coefficient_set_tree(cs),
            "outer_viscosity_mpas": np.asarray(t["outer_viscosities"], dtype=float),
            "shear_rate_per_s": np.asarray(t["shear_rates"], dtype=float),
            "curves": to_tree(curves), "groups": to_tree(groups),
            "group_conditions": np.asarray(t["groups"], dtype=float).reshape(-1, 2),
            "units": res["units"]}
    return tree, {}, None


def run_population(ctx: Context, stage):
    """The sampled cells' thresholds (surrogate checked against direct searches) and
    tank-treading quantities at each η0 of the task."""
    p, t = stage.params, stage.params["task"]
    cs = ctx.coefficient_set(stage)
    pot = p["model"]["potential"]
    pop = sample_population(stage_cell(stage), t["spread"], t["samples"], t["distribution"], t["seed"])
    # the searches are kept as they finish: an interrupted stage resumes where it stopped
    store = SearchStore(ctx.cache, stage.key)
    bar = progress_bar(None, f"{stage.name} searches", ctx.progress)   # a count: the surrogate adds searches

    def searched(reused):
        bar.update(1)
        if on_search is not None:
            on_search(reused)

    runner = ResumableRunner(make_runner(ctx.scheduler, ctx.workers), store, searched)
    if store.loaded:
        ctx.log(f"  {stage.name}: resuming: {store.loaded} searches kept from an interrupted run")
    per_eta = {}
    etas = t["outer_viscosities"]
    try:
        for j, eta0 in enumerate(etas, 1):
            ctx.log(f"  {stage.name}: η0 = {eta0:g} mPa·s ({j} of {len(etas)}): thresholds of {len(pop)} cells "
                    f"(surrogate searches)")
            res = population_thresholds(cs, eta0, pop, pot, t["tol"], make_map_settings(p["map"]), runner=runner)
            res.pop("per_sample", None)
            if t["shear_rates"]:
                ctx.log(f"  {stage.name}: η0 = {eta0:g} mPa·s ({j} of {len(etas)}): tank-treading at "
                        f"{len(t['shear_rates'])} shear rates")
            res["tank_treading"] = population_tank_treading(cs, eta0, pop, t["shear_rates"], pot, runner=runner)
            per_eta[f"{eta0:g}"] = res
    finally:
        bar.close()
    ctx.log(f"  {stage.name}: {runner.computed} searches computed, {runner.reused} reused")
    tree = {"set": p["set"], "coefficient_set": coefficient_set_tree(cs), "samples": len(pop),
            "spread": t["spread"], "distribution": t["distribution"], "seed": t["seed"],
            "parameter_quantiles": pop.quantiles(), "redrawn": pop.redrawn,
            "by_outer_viscosity": to_tree(per_eta)}
    return tree, {}, store.remove       # the entry holds the results: the kept searches go


#: called after every search of a population stage with whether it was reused (tests
#: interrupt a stage from it); None in normal use
on_search = None


EXPERIMENT_RUNNERS = {"thresholds": run_thresholds, "tank_treading": run_tank_treading,
                      "population": run_population}


__all__ = ["stage_cell", "run_thresholds", "run_tank_treading", "run_population", "EXPERIMENT_RUNNERS"]
