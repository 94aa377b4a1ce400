"""``rbcshear thresholds`` and ``rbcshear population``: the transitions in the experiment's
own terms (docs/experiments.md §3, §5).

    rbcshear thresholds --outer-viscosity 10,25,50,100 [--coefficients fixed|shipped|family|FILE.h5]
                        [--shear-modulus 6] [--bending-rigidity 0.2] [--stress-free-volume disc]
                        [--reduced-volume 0.64] [--membrane-viscosity ETA_MB]
                        [--potential F0|Fa] [--inner-viscosity 10] [--tol 1e-6]
                        [--workers N] [--out DIR] [--no-figures] [--json]
        → per η0 (mPa·s): tau_tb_Pa, tau_tt_Pa (threshold shear stresses τ = η0 γ̇),
          shear_rate_tb_per_s, shear_rate_tt_per_s, and the reduced values γ̇*, η_in*;
          a log–log figure of τ against η0.

    rbcshear population --outer-viscosity X[,Y...] [--spread mu=0.2,eta_in=0.3,...]
                        [--distribution lognormal|normal] [--samples 1000] [--seed 0]
                        [--shear-rates 8,32,128] [--coefficients ...] [--potential F0|Fa]
                        [--scheduler ADDRESS] [--out DIR] [--no-figures] [--json]
        → per η0: quantiles (2.5, 16, 50, 84, 97.5 %) and histograms of τ_tb, τ_tt (Pa),
          γ̇_tb, γ̇_tt (1/s), and at each shear rate of f/γ̇ and ⟨θ⟩ (deg); the surrogate
          of the searches with its measured error.

JSON keys ``outer_viscosity_mpas``, ``tau_tb_Pa``, ``tau_tt_Pa``, ``shear_rate_tb_per_s``,
``shear_rate_tt_per_s`` are part of the interface. Bad arguments give one line naming the
argument and exit status 2.
"""
from __future__ import annotations

import argparse
import math
import time

from pipeline.commands import CommaList, finite_float, format_value, non_negative_int, positive_int, split_list


# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).

DEFAULT_OUT = "rbcshear-out"
POTENTIALS = ("F0", "Fa")
MAX_SAMPLES = 1_000_000
#: the most transition searches a command may be estimated to need (--max-searches raises it):
#: ~1.3 CPU-s each, so ~45 min on two cores
MAX_SEARCHES = 4000
#: the highest sparse-grid level a population's surrogate may start at (level_count(6) = 65
#: nodes on an axis; the default --max-nodes 80 is reached well before)
MAX_LEVEL = 6


def _number_list(flag: str, text: str, unit: str) -> list[float]:
    """'10,25,50' → [10.0, 25.0, 50.0], each finite and > 0 (one-line ValueError)."""
    values = split_list(flag, text, finite_float, unit, example="10,25,50")
    for v in values:
        if not v > 0:
            raise ValueError(f"{flag}: '{v:g}' is not a number > 0; give values in {unit} separated by "
                             f"commas, e.g. 10,25,50")
    return values


def _potential(text: str) -> str:
    if text == "F4":
        raise ValueError("--potential F4: the transitions are those of the deformable cell, whose barrier "
                         "is F0 or Fa; F4 is a barrier of the fixed-shape model only")
    if text not in POTENTIALS:
        raise ValueError(f"--potential {text!r}: accepted: F0, Fa")
    return text


def _positive(flag: str, value) -> float:
    if value is None or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{flag} must be a finite number > 0; got {value}")
    return float(value)


class _Bar:
    """progress(done, total) of successive batches onto one tqdm bar (stderr, tty only)."""

    def __init__(self, desc: str):
        from pipeline.progress import progress_bar
        self.bar = progress_bar(0, desc)
        self.last = 0

    def __call__(self, done: int, total: int) -> None:
        if self.last == 0:
            self.bar.total = (self.bar.total or 0) + total
            self.bar.refresh()
        self.bar.update(done - self.last)
        self.last = 0 if done >= total else done

    def close(self) -> None:
        self.bar.close()


def _common(args):
    """The checked arguments both commands share: (η0 list, potential, coefficients, label, source)."""
    from pipeline.budget import refuse_above
    from pipeline.experiments.coefficients import coefficient_set_named
    from pipeline.outputs import check_output_dir

    etas = _number_list("--outer-viscosity", args.outer_viscosity, "mPa·s")
    # bounded work: each η0 costs two searches (~1.3 CPU-s each) in thresholds, and a
    # surrogate of up to --max-nodes nodes (two searches each) plus its checks in population
    population = hasattr(args, "max_nodes")
    per_eta = 2 * (args.max_nodes + max(args.check_samples, 0) + 1) if population else 2
    refuse_above(f"{'population' if population else 'thresholds'} over {len(etas)} outer viscosities",
                 per_eta * len(etas), getattr(args, "max_searches", MAX_SEARCHES), "transition searches",
                 "--max-searches")
    potential = _potential(args.potential)
    _positive("--inner-viscosity", args.inner_viscosity)
    _positive("--tol", args.tol)
    if not args.no_figures:
        check_output_dir(args.out, "--out")  # before the searches, not after them
    cell, point = cell_of(args)
    cs, label, source = coefficient_set_named(args.coefficients, cell=point)
    return etas, potential, cs, label, source, cell


def cell_of(args):
    """(CellParameters, family point) of the cell flags: --shear-modulus (pN/um),
    --bending-rigidity (pN*um), --stress-free-volume (disc or v_sf), --reduced-volume,
    --inner-viscosity (mPa*s), --membrane-viscosity (N*s/m). The bending rigidity and the
    stress-free shape change only a family's coefficients: with another set they are refused."""
    from pipeline import units as U
    from pipeline.experiments.cell import CellParameters
    from pipeline.experiments.coefficients import family_cell, uses_family

    mu = _positive("--shear-modulus", args.shear_modulus)
    v_star = _positive("--reduced-volume", args.reduced_volume)
    if not v_star < 1:
        raise ValueError(f"--reduced-volume must be a reduced volume V* in (0, 1); got {v_star:g}")
    family = uses_family(args.coefficients)
    for flag, value in (("--bending-rigidity", args.bending_rigidity), ("--stress-free-volume", args.stress_free_volume)):
        if value is not None and not family:
            raise ValueError(f"{flag}: changes the membrane's calibration; it needs --coefficients family or a "
                             f"family file (the set {args.coefficients!r} is calibrated at one cell)")
    kappa = 0.2 if args.bending_rigidity is None else _positive("--bending-rigidity", args.bending_rigidity)
    sf = _stress_free(args.stress_free_volume, v_star)
    kw = dict(shear_modulus_n_per_m=mu * 1e-6, inner_viscosity_mpas=_positive("--inner-viscosity", args.inner_viscosity),
              reduced_volume=v_star)
    if args.membrane_viscosity is not None:
        eta_mb = _positive("--membrane-viscosity", args.membrane_viscosity)
        # eta_mb* / eta_in* = eta_mb / (eta_in R0): a 2D viscosity (N s/m) over a 3D one times R0
        kw["membrane_viscosity_ratio"] = eta_mb / (kw["inner_viscosity_mpas"] * 1e-3 * U.R0_M)
    return CellParameters(**kw), (family_cell(mu, kappa, sf, v_star) if family else None)


def _stress_free(text, v_star):
    if text is None or str(text).strip().lower() in ("disc", "rest"):
        return None
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v_star < v < 1):
        raise ValueError(f"--stress-free-volume {text!r}: accepted disc (the default) or the reduced volume of the "
                         f"stress-free spheroid, a number in ({v_star:g}, 1) (above the cell's --reduced-volume)")
    return v


# --- thresholds ---------------------------------------------------------------------------
def _from_cell_file(args, draws: int, what: str) -> dict:
    """``--cell CELL.json``: the thresholds of the inferred population (median cell, 95 %
    predictive interval over ``draws`` cells; pipeline.experiments.cell_file.cell_thresholds)."""
    from pipeline.budget import refuse_above
    from pipeline.experiments.cell_file import CellFileError, cell_thresholds, read_cell_file

    etas = _number_list("--outer-viscosity", args.outer_viscosity, "mPa·s")
    for flag, attr in (("--bending-rigidity", "bending_rigidity"), ("--stress-free-volume", "stress_free_volume"),
                       ("--membrane-viscosity", "membrane_viscosity")):
        if getattr(args, attr, None) is not None:
            raise ValueError(f"{flag}: --cell gives the cell (the posterior of rbcshear infer); leave {flag} out")
    if args.coefficients != "fixed":
        raise ValueError("--coefficients: --cell takes its coefficients from the family the cell was inferred on")
    refuse_above(f"{what} --cell over {len(etas)} outer viscosities", 2 * len(etas) * (draws + 1),
                 getattr(args, "max_searches", MAX_SEARCHES), "transition searches", "--max-searches")
    _positive("--tol", args.tol)
    try:
        doc = read_cell_file(args.cell)
    except CellFileError as exc:
        raise ValueError(f"--cell {exc}") from None
    t0 = time.perf_counter()
    bar = _Bar(f"{what} of the inferred cells")
    try:
        out = cell_thresholds(doc, etas, draws=draws, seed=getattr(args, "seed", 0), tol=float(args.tol),
                              workers=args.workers, progress=bar, path=args.cell)
    except CellFileError as exc:
        raise ValueError(f"--cell {exc}") from None
    finally:
        bar.close()
    out.update(cell_file=str(args.cell), fit=doc["fit"], potential=doc.get("potential", "F0"),
               tol=float(args.tol), seconds=time.perf_counter() - t0, method="cell file: " + out["interval_meaning"])
    _fails_everywhere(out, [v is None for v in out["tau_tt_Pa"]], "τ_tt")
    return out


def print_cell_thresholds(result: dict) -> None:
    f = format_value
    print(f"threshold stresses of the inferred population ({result['cell_file']}; fitted "
          f"{', '.join(result['fit'])}; {result['draws']} predictive cells, tol {result['tol']:g} in γ̇*)")
    mc = result["median_cell"]
    print("  median cell: " + ", ".join(f"{k} {f(v, '.4g') if not isinstance(v, str) else v}"
                                        for k, v in mc.items() if k != "sfs_fraction"))
    print(f"{'η0 (mPa·s)':>11s} {'τ_tb (Pa)':>10s} {'95 %':>20s} {'τ_tt (Pa)':>10s} {'95 %':>20s} "
          f"{'⟨θ⟩ above τ_tt':>15s}")
    for i, eta in enumerate(result["outer_viscosity_mpas"]):
        def iv(key):
            v = result[key][i]
            return "none" if v is None else f"[{f(v[0], '.3g')}, {f(v[1], '.3g')}]"
        print(f"{eta:11.4g} {f(result['tau_tb_Pa'][i], '.3g'):>10s} {iv('tau_tb_Pa_interval95'):>20s} "
              f"{f(result['tau_tt_Pa'][i], '.3g'):>10s} {iv('tau_tt_Pa_interval95'):>20s} "
              f"{f(result['theta_above_tt_deg'][i], '.3g'):>13s}°")
        for kind in ("tb", "tt"):
            frac = result[f"no_transition_fraction_{kind}"][i]
            if frac:
                print(f"    {frac:.0%} of the drawn cells have no {kind.upper()} transition")
    print(f"({result['seconds']:.1f} s; {result['interval_meaning']})")


def thresholds_handler(args) -> dict:
    from pipeline.experiments.figures import thresholds_figure
    from pipeline.experiments.predictions import threshold_stresses

    if args.cell is not None:
        return _from_cell_file(args, args.draws, "thresholds")
    etas, potential, cs, label, source, cell = _common(args)
    t0 = time.perf_counter()
    bar = _Bar("threshold searches")
    try:
        result = threshold_stresses(cs, etas, cell, potential, float(args.tol), progress=bar,
                                    workers=args.workers)
    finally:
        bar.close()
    result.update(coefficients=label, coefficients_source=source, potential=potential,
                  tol=float(args.tol), tol_units="γ̇* (absolute)", seconds=time.perf_counter() - t0,
                  method="rbcshear transitions at η_in* = η_in/η0; τ = γ̇* μ/R0, γ̇ = γ̇* μ/(η0 R0)")
    if not args.no_figures:
        result["figures"] = [str(p) for p in thresholds_figure(result, args.out)]
    _fails_everywhere(result, [v is None or not math.isfinite(v) for v in result["tau_tb_Pa"]], "τ_tb")
    return result


def _fails_everywhere(result: dict, failed: list, what: str) -> None:
    """A search that failed at every η0 cannot answer: exit status 1 (the table is printed)."""
    if failed and all(failed):
        result["__exit_status__"] = 1
        result["undetermined_reason"] = (f"the {what} search found no transition at any of the "
                                         f"{len(failed)} outer viscosities")


def print_thresholds(result: dict) -> None:
    if "cell_file" in result:
        return print_cell_thresholds(result)
    print(f"threshold stresses ({result['coefficients']}, {result['potential']}, "
          f"η_in = {result['cell']['inner_viscosity_mpas']:g} mPa·s, tol {result['tol']:g} in γ̇*)")
    print(f"{'η0 (mPa·s)':>11s} {'τ_tb (Pa)':>11s} {'τ_tt (Pa)':>11s} {'γ̇_tb (1/s)':>12s} "
          f"{'γ̇_tt (1/s)':>12s} {'η_in*':>8s}")
    for i, eta in enumerate(result["outer_viscosity_mpas"]):
        print(f"{eta:11.4g} {format_value(result['tau_tb_Pa'][i]):>11s} "
              f"{format_value(result['tau_tt_Pa'][i]):>11s} {format_value(result['shear_rate_tb_per_s'][i]):>12s} "
              f"{format_value(result['shear_rate_tt_per_s'][i]):>12s} "
              f"{format_value(result['reduced_inner_viscosity'][i]):>8s}")
    for i, why in result["missing"].items():
        for kind, text in why.items():
            print(f"  η0 = {result['outer_viscosity_mpas'][int(i)]:g}: no {kind}: {text}")
    print(f"({result['seconds']:.1f} s)")
    for f in result.get("figures", []):
        print(f"figure: {f}")


# --- population ---------------------------------------------------------------------------
def population_handler(args) -> dict:
    from pipeline.experiments.population import (DEFAULT_SPREAD, QUANTILE_LEVELS, SPREAD_PARAMETERS,
                                                 parse_spread, population_tank_treading,
                                                 population_thresholds, sample_population)
    from pipeline.experiments.coefficients import uses_family
    from pipeline.experiments.runners import make_runner

    if args.cell is not None:
        if args.spread is not None:
            raise ValueError("--spread: --cell draws the cells from the inferred population; leave --spread out")
        return _from_cell_file(args, args.samples, "population")
    etas, potential, cs, label, source, base = _common(args)
    if args.samples > MAX_SAMPLES:
        raise ValueError(f"--samples {args.samples}: at most {MAX_SAMPLES}")
    if args.check_samples < 0:
        raise ValueError(f"--check-samples {args.check_samples}: must be an integer >= 0")
    if not 0 < args.surrogate_rtol < 1:
        raise ValueError(f"--surrogate-rtol {args.surrogate_rtol:g}: must be in (0, 1) (a relative error)")
    if uses_family(args.coefficients):
        # lazy: the family's populations need the family reader and the RBF surrogate only here
        from pipeline.commands.population_family import family_population_handler
        rates = [] if args.shear_rates is None else _number_list("--shear-rates", args.shear_rates, "1/s")
        out = family_population_handler(args, etas, potential, label, source, base,
                                        _stress_free(args.stress_free_volume, base.reduced_volume), rates,
                                        _Bar("population searches"))
        _fails_everywhere(out, [e["tau_tb_Pa"].get("missing", 0) >= out["samples"] for e in out["results"]], "τ_tb")
        return out
    spread = dict(DEFAULT_SPREAD) if args.spread is None else parse_spread(args.spread)
    rates = [] if args.shear_rates is None else _number_list("--shear-rates", args.shear_rates, "1/s")
    if args.level > MAX_LEVEL:
        raise ValueError(f"--level {args.level}: at most {MAX_LEVEL} (a level-{args.level} grid has "
                         f"{2 ** min(args.level, 60) + 1} nodes on each axis; --max-nodes bounds the refinement)")
    pop = sample_population(base, spread, args.samples, args.distribution, args.seed)
    runner = make_runner(args.scheduler, args.workers)
    t0 = time.perf_counter()
    bar = _Bar("population searches")
    results = []
    try:
        for eta0 in etas:
            entry = population_thresholds(cs, eta0, pop, potential, float(args.tol), runner=runner,
                                          level=args.level, max_nodes=args.max_nodes,
                                          check_samples=args.check_samples, progress=bar)
            entry.pop("per_sample")
            t1 = time.perf_counter()
            entry["tank_treading"] = population_tank_treading(cs, eta0, pop, rates, potential, runner=runner)
            entry["tank_treading_seconds"] = time.perf_counter() - t1
            results.append(entry)
    finally:
        bar.close()
        runner.close()
    out = {"samples": len(pop), "seed": args.seed, "distribution": args.distribution,
           "spread": {k: spread.get(k, 0.0) for k in SPREAD_PARAMETERS}, "spread_meaning":
           "relative standard deviations around the given cell (lognormal: its median)",
           "cell": base.__dict__.copy(), "parameter_quantiles": pop.quantiles(), "redrawn": pop.redrawn,
           "coefficients": label, "coefficients_source": source, "potential": potential,
           "tol": float(args.tol), "quantile_levels_percent": list(QUANTILE_LEVELS),
           "outer_viscosity_mpas": etas, "shear_rates_per_s": rates, "results": results,
           "runner": runner.describe(), "seconds": time.perf_counter() - t0,
           "units": {"tau_tb_Pa": "Pa", "tau_tt_Pa": "Pa", "shear_rate_tb_per_s": "1/s",
                     "shear_rate_tt_per_s": "1/s", "f_over_shear_rate": "revolutions per unit strain",
                     "theta_mean_deg": "deg", "theta_amplitude_deg": "deg (peak to peak)",
                     "outer_viscosity_mpas": "mPa·s", "shear_rates_per_s": "1/s"}}
    if not args.no_figures:
        from pipeline.experiments.figures import population_figure
        out["figures"] = [str(p) for e in results for p in population_figure(out, e, args.out)]
    _fails_everywhere(out, [e["tau_tb_Pa"].get("missing", 0) >= len(pop) for e in results], "τ_tb")
    return out


def _quantile_line(name: str, summary: dict) -> str:
    q = " ".join(format_value(v, ".4g").rjust(10) for v in summary["quantiles"])
    extra = f"  ({summary['missing']} without)" if summary["missing"] else ""
    return f"  {name:<22s}{q}{extra}"


def print_population(result: dict) -> None:
    if "cell_file" in result:
        print_cell_thresholds(result)
        levels = " ".join(f"{q:>8g}%" for q in result["quantile_levels"])
        print(f"  distribution over the drawn cells   {levels}")
        for i, eta in enumerate(result["outer_viscosity_mpas"]):
            for kind in ("tb", "tt"):
                q = result[f"tau_{kind}_Pa_quantiles"][i]
                row = "none" if q is None else " ".join(format_value(v, ".3g").rjust(9) for v in q)
                print(f"  η0 {eta:g}: τ_{kind} (Pa) {row}")
        return
    levels = " ".join(f"{q:>9g}%" for q in result["quantile_levels_percent"])
    print(f"population of {result['samples']} cells ({result['distribution']}, seed {result['seed']}; "
          f"spread {', '.join(f'{k}={v:g}' for k, v in result['spread'].items() if v)})")
    if "family" in result:
        print(f"  coefficients of every cell from the family {result['family']}; {result['redrawn']['outside_family']} "
              f"draws outside it drawn again; exact scaling: {'; '.join(result['exact_scalings'])}")
    for e in result["results"]:
        s = e["surrogate"]
        print(f"η0 = {e['outer_viscosity_mpas']:g} mPa·s   {'quantiles':<12s}{levels}")
        for key, name in (("tau_tb_Pa", "τ_tb (Pa)"), ("tau_tt_Pa", "τ_tt (Pa)"),
                          ("shear_rate_tb_per_s", "γ̇_tb (1/s)"), ("shear_rate_tt_per_s", "γ̇_tt (1/s)")):
            print(_quantile_line(name, e[key]))
        for row in e["tank_treading"]:
            g = row["shear_rate_per_s"]
            print(_quantile_line(f"f/γ̇ at {g:g}/s", row["f_over_shear_rate"]))
            print(_quantile_line(f"⟨θ⟩ (deg) at {g:g}/s", row["theta_mean_deg"]))
        if "per_kind" in s:
            # lazy: only a family's population has this record (see population_handler)
            from pipeline.commands.population_family import print_family_surrogate
            print_family_surrogate(s)
            continue
        err = s["max_relative_error_checked"]
        print(f"  surrogate: {s['node_count']} nodes ({s['nodes']} on the axes), {s['method']}, largest relative "
              f"error at {s['checked_samples']} checked cells {format_value(err, '.2g')}; "
              f"{s['searches']} searches, {s['seconds']:.1f} s")
        for note in list(s["notes"].values()) + s["refinements"]:
            print(f"    {note}")
    print(f"({result['seconds']:.1f} s, {result['runner']})")
    for f in result.get("figures", []):
        print(f"figure: {f}")


def _add_common(p, out: str, tol: float) -> None:
    p.add_argument("--outer-viscosity", dest="outer_viscosity", action=CommaList, unit="mPa·s", example="10,25,50", required=True,
                   metavar="ETA1,ETA2,...",
                   help="outer (suspending medium) viscosities η0, mPa·s, comma-separated")
    p.add_argument("--coefficients", default="fixed",
                   help="fixed (spec 1.3 fits, default), shipped (data/calibration_N578.h5), family (the shipped "
                        "family data/family_N578.h5 at the cell below) or FILE.h5 (a potentials or family file)")
    p.add_argument("--shear-modulus", dest="shear_modulus", type=finite_float, default=6.0, metavar="MU",
                   help="shear modulus mu, pN/um (default 6 = 6e-6 N/m)")
    p.add_argument("--bending-rigidity", dest="bending_rigidity", type=finite_float, default=None, metavar="KAPPA",
                   help="bending rigidity kappa, pN*um (default 0.2 = 2e-19 J; a family's coefficients only)")
    p.add_argument("--stress-free-volume", dest="stress_free_volume", default=None, metavar="disc|V_SF",
                   help="the network's stress-free shape: disc (default) or a spheroid's reduced volume "
                        "(a family's coefficients only)")
    p.add_argument("--reduced-volume", dest="reduced_volume", type=finite_float, default=0.64, metavar="V*",
                   help="the cell's reduced volume V* (default 0.64)")
    p.add_argument("--membrane-viscosity", dest="membrane_viscosity", type=finite_float, default=None, metavar="ETA_MB",
                   help="membrane viscosity, N*s/m (a 2D viscosity; default: eta_mb/eta_in = 3.1 R0)")
    p.add_argument("--potential", default="F0", help="barrier of the deformable cell: F0 (default) or Fa")
    p.add_argument("--inner-viscosity", dest="inner_viscosity", type=finite_float, default=10.0,
                   help="cytoplasm viscosity η_in, mPa·s (default 10)")
    p.add_argument("--tol", type=finite_float, default=tol,
                   help=f"absolute tolerance of each search in γ̇* (default {tol:g})")
    p.add_argument("--workers", type=positive_int, default=None, help="threads (default all cores)")
    p.add_argument("--max-searches", dest="max_searches", type=positive_int, default=MAX_SEARCHES,
                   help=f"refuse a command estimated to need more transition searches (~1.3 CPU-s each) "
                        f"than this (default {MAX_SEARCHES})")
    p.add_argument("--cell", default=None, metavar="CELL.json",
                   help="predict from the population inferred by rbcshear infer (its cell file): the median cell "
                        "and predictive intervals over drawn cells")
    p.add_argument("--out", default=f"{DEFAULT_OUT}/{out}", help=f"figure folder (default {DEFAULT_OUT}/{out})")
    p.add_argument("--no-figures", dest="no_figures", action="store_true", help="write no figure")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def register(sub) -> None:
    p = sub.add_parser("thresholds", help="threshold shear stresses τ_tb, τ_tt (Pa) over η0",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_common(p, "thresholds", 1e-6)
    p.add_argument("--draws", type=positive_int, default=20,
                   help="with --cell: predictive cells searched for the 95 %% intervals (default 20; ~6 s each "
                        "for four viscosities)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="with --cell: random seed of the draws (default 0)")
    p.set_defaults(handler=thresholds_handler, printer=print_thresholds)

    p = sub.add_parser("population", help="distributions of τ_tb, τ_tt, f/γ̇, ⟨θ⟩ over a population",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    _add_common(p, "population", 1e-5)
    p.add_argument("--spread", default=None,
                   help="standard deviations, comma-separated NAME=SD. With a fixed or calibrated set: relative, of mu, "
                        "eta_in, eta_mb_ratio, v_star, barrier (default mu=0.2,eta_in=0.3,eta_mb_ratio=0.2,v_star=0.05,"
                        "barrier=0.3). With --coefficients family: of mu, kappa, v_star, eta_in, eta_mb (relative) and "
                        "sfs (absolute, in the stress-free fraction; default mu=0.2,kappa=0.3,v_star=0.03,eta_in=0.3,"
                        "eta_mb=0.3)")
    p.add_argument("--distribution", default="lognormal", choices=["lognormal", "normal"],
                   help="lognormal (default; median = the given cell) or normal (truncated at 0)")
    p.add_argument("--samples", type=positive_int, default=1000, help="cells (default 1000)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="random seed, an integer >= 0 (default 0)")
    p.add_argument("--shear-rates", dest="shear_rates", action=CommaList, unit="1/s", example="10,100,1000", default=None,
                   metavar="G1,G2,...",
                   help="shear rates γ̇ (1/s) for f/γ̇ and ⟨θ⟩, comma-separated (default: none)")
    p.add_argument("--level", type=positive_int, default=2,
                   help="sparse-grid level of the surrogate to start with (default 2: 5 nodes on each axis)")
    p.add_argument("--max-nodes", dest="max_nodes", type=positive_int, default=80,
                   help="most surrogate nodes its refinement may reach (default 80)")
    p.add_argument("--check-samples", dest="check_samples", type=int, default=4,
                   help="random cells searched directly to measure the surrogate's error (default 4)")
    p.add_argument("--surrogate-rtol", dest="surrogate_rtol", type=finite_float, default=0.02, metavar="RTOL",
                   help="with --coefficients family: the relative error in the reduced shear rate a surrogate value "
                        "is trusted to; cells past it are searched directly (default 0.02; coarser is faster "
                        "where the population straddles the tank-treading onset's pole)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="a Dask scheduler (tcp://host:8786) to run the searches and sweeps on "
                        "(optional extra: pip install 'rbcshear[distributed]')")
    p.set_defaults(handler=population_handler, printer=print_population)


__all__ = ["thresholds_handler", "print_thresholds", "print_cell_thresholds", "population_handler", "print_population",
           "register", "DEFAULT_OUT", "POTENTIALS", "MAX_SAMPLES"]
