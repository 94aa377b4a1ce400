"""``rbcshear infer`` by the posterior of a population on a calibration family (issue 21;
docs/experiments.md §8), and ``--cell`` of ``thresholds`` and ``population``.

    rbcshear infer --data A.csv [--data B.csv] [--fit eta_mb,sfs,kappa] [--coefficients family|FAMILY.h5]
                   [--shear-modulus 6] [--bending-rigidity 0.2] [--stress-free-volume disc]
                   [--reduced-volume 0.64] [--eta-in 10] [--membrane-viscosity ETA_MB]
                   [--preset fast|standard] [--steps N] [--burn N] [--walkers N] [--seed S]
                   [--validate leave-one-viscosity-out|leave-one-donor-out|angle-to-frequency]
                   [--bootstrap N] [--out CELL.json|DIR] [--no-figures] [--json]

JSON keys (interface): ``parameters`` {name: {``median``, ``interval68``, ``interval95``,
``units``, ``at_bound``, ``prior``, ``prior_source``}}, ``spreads``, ``noise``,
``donor_offsets``, ``correlation``, ``sampler`` (``converged``, ``tau_max``,
``effective_samples``), ``predictive`` (per group), ``scores``, ``defaults_scores``,
``surrogate``, ``seconds``, ``notes``, ``cell_file``, ``figures``; with ``--validate``:
``mode``, ``folds`` [{``fold``, ``scores``, ``defaults_scores``, ``beats_defaults``,
``verdict``}], ``summary``.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

from pipeline.commands import format_value

# Lazy imports: the handlers import the inference (emcee, the reduced model's kernels,
# matplotlib) inside; this module is imported to build the parser, where they would cost
# seconds of `rbcshear --help` (pipeline/commands/inference.py says the same).

__all__ = ["run_posterior", "print_posterior", "base_cell_of", "cell_file_target"]

#: the base cell's flags: (flag, attribute, parameter)
_BASE_FLAGS = (("--shear-modulus", "shear_modulus", "mu"), ("--bending-rigidity", "bending_rigidity", "kappa"),
               ("--reduced-volume", "reduced_volume", "v_star"), ("--eta-in", "eta_in", "eta_in"),
               ("--membrane-viscosity", "membrane_viscosity", "eta_mb"))


def base_cell_of(args, vsf_max) -> dict:
    """The base cell (values of the parameters not fitted, centres of log-normal priors) from
    the flags, each checked against its box (:data:`~pipeline.experiments.cell_space.CELL_PARAMETERS`)."""
    from pipeline.experiments.cell_space import CELL_PARAMETERS

    base = {}
    for flag, attr, name in _BASE_FLAGS:
        v = getattr(args, attr, None)
        if v is None:
            continue
        lo, hi = CELL_PARAMETERS[name].bounds
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(f"{flag} {v:g}: outside the family model's range {lo:g} ... {hi:g} "
                             f"{CELL_PARAMETERS[name].units}")
        base[name] = float(v)
    sf = getattr(args, "stress_free_volume", None)
    if sf is not None and str(sf).strip().lower() not in ("disc", "rest"):
        try:
            v = float(sf)
        except ValueError:
            v = math.nan
        v_star = base.get("v_star", CELL_PARAMETERS["v_star"].default)
        vmax = vsf_max
        if not (math.isfinite(v) and v_star <= v <= vmax):
            raise ValueError(f"--stress-free-volume {sf!r}: accepted disc or a reduced volume in "
                             f"[{v_star:g}, {vmax:g}] (the family's stress-free range)")
        base["sfs"] = (v - v_star) / (vmax - v_star)
    return base


def cell_file_target(out: str) -> tuple[Path, Path]:
    """(cell file, figure folder) of ``--out``: a path ending in .json is the cell file (its
    figures beside it); otherwise a folder holding ``cell.json`` and the figures."""
    p = Path(out)
    if p.suffix.lower() == ".json":
        return p, p.parent if str(p.parent) else Path(".")
    return p / "cell.json", p


def _family(args):
    from pipeline.calibration.family_file import FamilyFileError, read_family
    from pipeline.experiments.coefficients import SHIPPED_FAMILY, is_family_file

    name = args.coefficients or "family"
    path = SHIPPED_FAMILY if name == "family" else Path(name)
    if not path.is_file():
        raise ValueError(f"--coefficients {name!r}: no such family file ({path})")
    if not is_family_file(path):
        raise ValueError(f"--coefficients {name!r}: the posterior needs a calibration family (family or a file of "
                         f"rbcshear family build); a single coefficient set goes with --method least-squares")
    try:
        return read_family(path)
    except FamilyFileError as exc:
        raise ValueError(f"--coefficients {name!r}: {str(exc).splitlines()[0]}") from None


def _settings(args):
    import dataclasses

    from pipeline.experiments.population_inference import FAST, PosteriorSettings

    s = FAST if args.preset == "fast" else PosteriorSettings()
    kw = {}
    for flag, attr in (("--steps", "steps"), ("--burn", "burn"), ("--walkers", "walkers")):
        v = getattr(args, attr)
        if v is not None:
            if v < (1 if attr != "burn" else 0):
                raise ValueError(f"{flag} {v}: must be an integer >= {1 if attr != 'burn' else 0}")
            kw[attr] = int(v)
    if kw.get("walkers") is not None and kw["walkers"] < 2:
        raise ValueError(f"--walkers {kw['walkers']}: at least 2")
    return dataclasses.replace(s, seed=int(args.seed), **kw)


def run_posterior(args, fit) -> dict:
    """The posterior (or ``--validate``) of ``infer``; writes the cell file and figures."""
    from pipeline.experiments.data import read_data_files
    from pipeline.experiments.population_inference import donor_bootstrap, infer_population, validate
    from pipeline.outputs import check_output_dir

    family = _family(args)
    from pipeline.experiments.cell_space import FamilyCellModel
    vmax = FamilyCellModel(family).vsf_max
    base = base_cell_of(args, vmax)
    settings = _settings(args)
    cell_path, fig_dir = cell_file_target(args.out)
    if not args.no_figures:
        check_output_dir(fig_dir, "--out")
    data = read_data_files(args.data, args.outer_viscosity)
    _refuse_unbounded(args, data, fit, settings)
    say = (lambda s: sys.stderr.write(f"infer: {s}\n")) if _progress() else None
    if args.validate:
        res = validate(data, family, fit, args.validate, base, args.potential, settings, args.workers, say=say)
        res["method"] = "posterior"
        return res
    res = infer_population(data, family, fit, base, args.potential, settings, args.workers, say=say)
    if args.bootstrap:
        res["donor_bootstrap"] = donor_bootstrap(res, args.bootstrap, settings.seed)
    from pipeline.experiments.cell_file import write_cell_file
    command = "rbcshear infer " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "rbcshear infer"
    res["cell_file"] = str(write_cell_file(cell_path, res, command))
    res["figures"] = []
    if not args.no_figures:
        from pipeline.experiments.posterior_figures import posterior_figures
        res["figures"] = [str(p) for p in posterior_figures(res, fig_dir, command)]
    res["method"] = "posterior"
    res.pop("_objects", None)
    return res


def _refuse_unbounded(args, data, fit, settings) -> None:
    """Bounded work: the surrogates' model runs (conditions x nodes of the coarse grid and of
    every fine grid the chain may need, with their checks; per fold with --validate) against
    --max-runs, before any run."""
    from pipeline.budget import refuse_above
    from pipeline.experiments.population_inference import MAX_RECENTRINGS

    conditions = {(g.outer_viscosity_mpas, g.shear_rate_per_s) for m in data for g in m.groups()}
    k = len(fit)
    per_fit = settings.coarse_points ** k + (1 + MAX_RECENTRINGS) * (settings.points ** k + settings.check_samples)
    folds = 1 if not args.validate else max(len({c[0] for c in conditions}), 7)
    refuse_above(f"infer on {len(conditions)} conditions", len(conditions) * per_fit * folds, args.max_runs,
                 "model runs", "--max-runs")


def _progress():
    from pipeline.progress import progress_enabled
    return progress_enabled()


def print_posterior(result: dict) -> None:
    if "folds" in result:
        return _print_validation(result)
    f = format_value
    s = result["sampler"]
    conv = "converged" if s["converged"] else "NOT CONVERGED"
    print(f"infer (posterior): {', '.join(result['fit'])} on {result['family']}; {result['observations']} cells in "
          f"{result['groups']} groups, {result['units']} units (donors or cells); {conv} "
          f"({s['walkers']} walkers x {s['steps']} steps, tau_max {s['tau_max']:.0f}, "
          f"{s['effective_samples']:.0f} effective samples)")
    print(f"  {'population mean':<18s} {'median':>11s} {'68 %':>26s} {'95 %':>26s}  units")
    for n, p in result["parameters"].items():
        flag = f"  AT {p['at_bound'].upper()}" if p["at_bound"] else ""
        i68 = f"[{f(p['interval68'][0], '.4g')}, {f(p['interval68'][1], '.4g')}]"
        i95 = f"[{f(p['interval95'][0], '.4g')}, {f(p['interval95'][1], '.4g')}]"
        print(f"  {n:<18s} {f(p['median'], '.4g'):>11s} {i68:>26s} {i95:>26s}  {p['units']}{flag}")
    for n, v in result["spreads"].items():
        flag = "  at its prior's largest" if v.get("at_bound") else ""
        print(f"  {'cell spread ' + n:<26s} {f(v['median'], '.3g'):>8s} "
              f"[{f(v['interval95'][0], '.3g')}, {f(v['interval95'][1], '.3g')}] {v['units']}{flag}")
    for q, v in result["noise"].items():
        print(f"  {'noise ' + q:<26s} {f(v['median'], '.3g'):>8s} [{f(v['interval95'][0], '.3g')}, "
              f"{f(v['interval95'][1], '.3g')}] {v['units']}")
    for q, v in result.get("donor_offsets", {}).items():
        print(f"  {'donor offset ' + q:<26s} {f(v['median'], '.3g'):>8s} [{f(v['interval95'][0], '.3g')}, "
              f"{f(v['interval95'][1], '.3g')}] {v['units']}")
    names = result["correlation"]["names"]
    for i, row in enumerate(result["correlation"]["matrix"]):
        print(f"  corr {names[i]:<10s}" + " ".join(f(v, "+.3f").rjust(7) for v in row))
    sc, dc = result["scores"], result["defaults_scores"]
    print(f"  group medians: chi2 {sc['chi2']:.0f} (defaults {dc['chi2']:.0f}); predicted medians inside the "
          f"measured quartiles {sc['inside_quartiles']} of {sc['groups']} (defaults {dc['inside_quartiles']})")
    print(f"  {'eta0 mPa s':>10s} {'quantity':<24s} {'groups':>6s} {'mean resid (sigma)':>18s} {'in IQR':>6s}")
    for row in _by_viscosity(sc["rows"]):
        print(f"  {row[0]:>10g} {row[1]:<24s} {row[2]:>6d} {row[3]:>+18.2f} {row[4]:>6d}")
    t = result["seconds"]
    print(f"  time: surrogates {t['surrogates']:.0f} s, posterior {t['posterior']:.0f} s, total {t['total']:.0f} s")
    if "donor_bootstrap" in result:
        b = result["donor_bootstrap"]
        print("  donor bootstrap sd / posterior sd: " + ", ".join(f"{n} {v:.2f}" for n, v in b["ratio"].items())
              + f" ({b['resamples']} resamples, {b['failures']} failed)")
    for note in result["notes"]:
        print(f"  note: {note}")
    print(f"cell file: {result['cell_file']}")
    for p in result.get("figures", []):
        print(f"figure: {p}")


def _by_viscosity(rows):
    import numpy as np
    keys = sorted({(r["outer_viscosity_mpas"], r["quantity"]) for r in rows})
    out = []
    for e, q in keys:
        sel = [r for r in rows if r["outer_viscosity_mpas"] == e and r["quantity"] == q]
        res = [r["residual_sigma"] for r in sel if r["residual_sigma"] is not None and math.isfinite(r["residual_sigma"])]
        out.append((e, q, len(sel), float(np.mean(res)) if res else math.nan, sum(r["inside_quartiles"] for r in sel)))
    return out


def _print_validation(result):
    print(f"infer --validate {result['mode']}: {', '.join(result['fit'])} ({result['seconds']:.0f} s)")
    print(f"  {'fold':<44s} {'held out':>8s} {'chi2':>9s} {'defaults':>9s} {'in IQR':>7s} {'dflt':>5s} "
          f"{'cov68':>6s} {'cov95':>6s}")
    for fo in result["folds"]:
        s, d = fo["scores"], fo["defaults_scores"]
        print(f"  {fo['fold']:<44s} {fo['held_out_groups']:>8d} {s['chi2']:>9.0f} {d['chi2']:>9.0f} "
              f"{s['inside_quartiles']:>7d} {d['inside_quartiles']:>5d} {format_value(s.get('coverage68'), '.2f'):>6s} "
              f"{format_value(s.get('coverage95'), '.2f'):>6s}  {'' if fo['beats_defaults'] else 'NOT BETTER'}")
        for row in _by_viscosity(s["rows"]):
            dd = [r for r in d["rows"] if r["outer_viscosity_mpas"] == row[0] and r["quantity"] == row[1]]
            dres = [r["residual_sigma"] for r in dd if r["residual_sigma"] is not None and math.isfinite(r["residual_sigma"])]
            dmean = sum(dres) / len(dres) if dres else math.nan
            print(f"      eta0 {row[0]:g} {row[1]}: mean residual {row[3]:+.2f} sigma (defaults {dmean:+.2f}), "
                  f"{row[4]} of {row[2]} inside the quartiles")
    print(f"  {result['summary']}")
