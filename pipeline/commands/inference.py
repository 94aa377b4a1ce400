"""``rbcshear infer``: a cell's parameters inferred from measured tank-treading frequencies
and inclination angles (issue 12; docs/experiments.md §7).

    rbcshear infer --data FILE.csv [--data FILE2.csv] [--fit eta_mb_ratio,barrier_scale]
                   [--coefficients fixed|shipped|FILE.h5] [--potential F0|Fa]
                   [--eta-in MPAS] [--eta-mb-ratio X] [--barrier-scale X] [--shear-modulus MU]
                   [--outer-viscosity MPAS] [--max-evaluations N] [--scan-points K]
                   [--starts S] [--workers N]
                   [--out DIR] [--no-figures] [--json]
        → least squares of the chosen parameters (eta_mb_ratio = eta_mb*/eta_in*, alias
          eta_mb; barrier_scale = the factor on F2, alias E0_scale; eta_in = the
          cytoplasm viscosity in mPa s) to the group medians of the files. JSON keys
          (interface): ``parameters`` {name: {``estimate``, ``stderr``, ``stderr_scaled``,
          ``interval_68``, ``interval_68_scaled``, ``initial``, ``bounds``, ``units``,
          ``at_bound``, ``determined``}}, ``correlation`` {``names``, ``matrix``}, ``chi2``,
          ``dof``, ``chi2_per_dof``, ``residuals`` (per group), ``residual_summary``,
          ``not_tank_treading``, ``converged``, ``status``, ``message``, ``evaluations``,
          ``seconds_per_evaluation``, ``identifiability`` (notes), ``combinations`` (the
          products of the parameters the data fix, best first), ``scan``, ``starts``, ``weights``, ``data``,
          ``coefficients``, ``figures``.

The flags --eta-in, --eta-mb-ratio, --barrier-scale set the starting value of a fitted
parameter and the fixed value of the others (defaults: 10 mPa s, 3.1, 1). Bad input: one
line naming the flag, exit status 2.
"""
from __future__ import annotations

from pipeline.commands import CommaList, finite_float, format_value
from pipeline.progress import progress_enabled

# Lazy imports: the heavy modules (reduced_model's kernels, scipy.optimize, matplotlib) are
# imported inside the handler. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).

__all__ = ["DEFAULT_FIT", "METHODS", "POSTERIOR_FIT", "register", "resolve_coefficients", "run_infer",
           "run_least_squares", "print_infer"]

DEFAULT_FIT = "eta_mb_ratio,barrier_scale"
METHODS = ("auto", "posterior", "least-squares")
#: the posterior's default fitted parameters (pipeline.experiments.cell_space.DEFAULT_FIT)
POSTERIOR_FIT = ("eta_mb", "sfs", "kappa")
#: the most model runs a fit may need before it is refused (--max-runs raises it): the
#: Fischer files (19 conditions) need ~15 000
MAX_MODEL_RUNS = 200_000
_WEIGHTS = ("residual = (prediction - group median) / sigma, sigma = sqrt(pi/2) * (IQR/1.349) / sqrt(n) "
            "(standard error of a median); groups of < 3 cells take their file's pooled IQR/1.349; "
            "a group where the model does not tank-tread counts as a miss of 10 sigma")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "infer", help="infer cell parameters from measured tank-treading frequency and inclination",
        description="The posterior of a population of cells on a calibration family (default; "
                    "docs/experiments.md §8), or least squares of eta_mb_ratio, barrier_scale (and eta_in) "
                    "to measured group medians (--method least-squares; §7).")
    p.add_argument("--data", action="append", required=True, metavar="FILE.csv",
                   help="measured data (repeatable): f_over_shear_rate or theta_deg over shear_rate_1_per_s")
    p.add_argument("--method", choices=METHODS, default="auto",
                   help="posterior (a population on a calibration family), least-squares (one cell, one "
                        "coefficient set), or auto (default): least squares when --fit names eta_mb_ratio, "
                        "barrier_scale or E0_scale or --coefficients is not a family, else the posterior")
    p.add_argument("--fit", action=CommaList, item=str, example="eta_mb,sfs", default=None, metavar="P1,P2,...",
                   help=f"parameters to fit, comma-separated; posterior: eta_mb (N*s/m), sfs, kappa, mu, v_star, eta_in (default "
                        f"{','.join(POSTERIOR_FIT)}); least squares: eta_mb_ratio (alias eta_mb), barrier_scale "
                        f"(alias E0_scale), eta_in (default {DEFAULT_FIT})")
    p.add_argument("--coefficients", default=None, metavar="fixed|shipped|family|FILE.h5",
                   help="posterior: family (default: the shipped family) or a family file; least squares: the "
                        "fixed fits (spec 1.3, default), the shipped calibration, family (at the cell: "
                        "--shear-modulus, --bending-rigidity, --stress-free-volume; V* 0.64), or a potentials "
                        "or family file")
    p.add_argument("--potential", choices=("F0", "Fa"), default="F0", help="barrier form (default F0)")
    p.add_argument("--eta-in", type=finite_float, default=None, metavar="MPAS",
                   help="cytoplasm viscosity in mPa s: start (fitted) or value (default 10)")
    p.add_argument("--eta-mb-ratio", type=finite_float, default=None, metavar="X",
                   help="eta_mb*/eta_in*: start or value (default 3.1)")
    p.add_argument("--barrier-scale", type=finite_float, default=None, metavar="X",
                   help="factor on F2: start or value (default 1)")
    p.add_argument("--shear-modulus", type=finite_float, default=6.0, metavar="MU",
                   help="shear modulus in pN/um (default 6 = 6e-6 N/m)")
    p.add_argument("--bending-rigidity", type=finite_float, default=None, metavar="KAPPA",
                   help="bending rigidity in pN*um (default 0.2; with --coefficients family or a family file)")
    p.add_argument("--stress-free-volume", default=None, metavar="disc|V_SF",
                   help="stress-free shape: disc or a spheroid's reduced volume (a family's coefficients only)")
    p.add_argument("--outer-viscosity", type=finite_float, default=None, metavar="MPAS",
                   help="eta0 of files that state it neither in a column nor in the header (mPa s)")
    p.add_argument("--max-evaluations", type=int, default=80, metavar="N",
                   help="function evaluations of the optimiser (default 80; one = the model at every group; "
                        "each Jacobian costs one more per parameter)")
    p.add_argument("--scan-points", type=int, default=5, metavar="K",
                   help="start from the best points of a K^n grid about the start values (x 4^-1..1; default 5; "
                        "1: no scan)")
    p.add_argument("--starts", type=int, default=3, metavar="S",
                   help="least squares from the S best grid points, the lowest chi2 kept (default 3)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="threads of the sweeps (default: all)")
    p.add_argument("--max-runs", type=int, default=MAX_MODEL_RUNS, metavar="N",
                   help=f"refuse a fit estimated to need more model runs than this (default {MAX_MODEL_RUNS}; "
                        "about 10 ms each)")
    p.add_argument("--reduced-volume", type=finite_float, default=None, metavar="V*",
                   help="posterior: the cell's reduced volume when not fitted (default 0.64)")
    p.add_argument("--membrane-viscosity", type=finite_float, default=None, metavar="ETA_MB",
                   help="posterior: membrane viscosity in N*s/m when not fitted, and its start (default "
                        "3.1 eta_in R0 = 1.0e-7)")
    p.add_argument("--preset", choices=("fast", "standard"), default="standard",
                   help="posterior: surrogate grids and chain lengths (fast: coarser, shorter; default standard)")
    p.add_argument("--steps", type=int, default=None, metavar="N", help="posterior: chain steps kept (standard 3000)")
    p.add_argument("--burn", type=int, default=None, metavar="N", help="posterior: burn-in steps (standard 1000)")
    p.add_argument("--walkers", type=int, default=None, metavar="N", help="posterior: walkers (default max(48, 4 ndim))")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="posterior: random seed (default 0)")
    p.add_argument("--validate", default=None, metavar="MODE",
                   help="posterior: refit without part of the data and score it: leave-one-viscosity-out, "
                        "leave-one-donor-out, angle-to-frequency")
    p.add_argument("--bootstrap", type=int, default=0, metavar="N",
                   help="posterior: N donor-bootstrap refits (maximum a posteriori) to compare with the posterior's widths")
    p.add_argument("--out", metavar="CELL.json|DIR", default="rbcshear-out",
                   help="posterior: the cell file (a path ending in .json; figures beside it) or a folder for "
                        "cell.json and the figures; least squares: the figure folder (default rbcshear-out)")
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run_infer, printer=print_infer)


def resolve_coefficients(text: str, flag: str = "--coefficients", cell=None):
    """(CoefficientSet, description) of 'fixed', 'shipped', 'family' (with the ``cell``'s
    κ*, v_sf, V*) or a potentials or family file
    (:func:`pipeline.experiments.coefficients.coefficient_set_named`)."""
    from pipeline.experiments.coefficients import coefficient_set_named

    cs, label, source = coefficient_set_named(text, flag, cell=cell)
    return cs, label if label.startswith("fixed") else f"{label} ({source})"


def _family_point(args):
    """The family coordinates of the cell (κ*, v_sf, V* = 0.64) when --coefficients is a
    family; --bending-rigidity and --stress-free-volume with another set are refused."""
    from pipeline.experiments.coefficients import family_cell, uses_family

    if not uses_family(args.coefficients):
        for flag, v in (("--bending-rigidity", args.bending_rigidity), ("--stress-free-volume", args.stress_free_volume)):
            if v is not None:
                raise ValueError(f"{flag}: changes the membrane's calibration; it needs --coefficients family or a "
                                 f"family file")
        return None
    kappa = 0.2 if args.bending_rigidity is None else args.bending_rigidity
    if not kappa > 0:
        raise ValueError(f"--bending-rigidity {kappa:g}: must be a finite number > 0 (pN*um)")
    sf = args.stress_free_volume
    if sf is not None and str(sf).strip().lower() not in ("disc", "rest"):
        try:
            sf = float(sf)
        except ValueError:
            raise ValueError(f"--stress-free-volume {sf!r}: accepted disc or a reduced volume in (0.64, 1)") from None
    else:
        sf = None
    return family_cell(args.shear_modulus, kappa, sf, 0.64)


def _cell(args):
    from pipeline.experiments.cell import CellParameters

    given = {"inner_viscosity_mpas": ("--eta-in", args.eta_in), "membrane_viscosity_ratio":
             ("--eta-mb-ratio", args.eta_mb_ratio), "barrier_scale": ("--barrier-scale", args.barrier_scale)}
    kw = {}
    for field, (flag, v) in given.items():
        if v is not None:
            if not v > 0:
                raise ValueError(f"{flag} {v:g}: must be a finite number > 0")
            kw[field] = v
    if not args.shear_modulus > 0:
        raise ValueError(f"--shear-modulus {args.shear_modulus:g}: must be a finite number > 0 (pN/um)")
    return CellParameters(shear_modulus_n_per_m=args.shear_modulus * 1e-6, **kw)


def _check(args):
    from pipeline.experiments.inference import PARAMETERS, parse_fit

    try:
        fit = parse_fit(args.fit)
    except ValueError as exc:
        raise ValueError("--fit " + str(exc)[len("fit: "):]) from None
    if args.max_evaluations < 1:
        raise ValueError(f"--max-evaluations {args.max_evaluations}: must be an integer >= 1")
    if args.scan_points < 1:
        raise ValueError(f"--scan-points {args.scan_points}: must be an integer >= 1")
    if args.starts < 1:
        raise ValueError(f"--starts {args.starts}: must be an integer >= 1")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be an integer >= 1")
    if args.outer_viscosity is not None and not args.outer_viscosity > 0:
        raise ValueError(f"--outer-viscosity {args.outer_viscosity:g}: must be a finite number > 0 (mPa s)")
    cell = _cell(args)
    for name in fit:
        lo, hi = PARAMETERS[name].bounds
        v = getattr(cell, PARAMETERS[name].field)
        if not lo < v < hi:
            raise ValueError(f"{name}: start {v:g} outside the fitted range ({lo:g}, {hi:g})")
    return fit, cell


def run_infer(args) -> dict:
    from pipeline.experiments.population_inference import choose_inference_method

    method = choose_inference_method(args.method, args.fit, args.coefficients)
    if method == "posterior":
        from pipeline.commands.posterior_infer import run_posterior
        from pipeline.experiments.cell_space import DEFAULT_FIT as FIT, parse_cell_fit
        from pipeline.experiments.population_inference import VALIDATIONS
        fit = parse_cell_fit(args.fit if args.fit is not None else FIT)
        if args.validate is not None and args.validate not in VALIDATIONS:
            raise ValueError(f"--validate {args.validate!r}: accepted: {', '.join(VALIDATIONS)}")
        if args.bootstrap < 0:
            raise ValueError(f"--bootstrap {args.bootstrap}: must be an integer >= 0")
        for flag, v in (("--eta-mb-ratio", args.eta_mb_ratio), ("--barrier-scale", args.barrier_scale)):
            if v is not None:
                raise ValueError(f"{flag}: a scale factor of one coefficient set (--method least-squares); the "
                                 f"posterior's cell is given by --membrane-viscosity, --bending-rigidity, ...")
        return run_posterior(args, fit)
    for flag, v in (("--validate", args.validate), ("--reduced-volume", args.reduced_volume),
                    ("--membrane-viscosity", args.membrane_viscosity)):
        if v is not None:
            raise ValueError(f"{flag}: a flag of the posterior (--method posterior); least squares fits one cell "
                             f"of one coefficient set")
    if args.fit is None:
        args.fit = DEFAULT_FIT
    if args.coefficients is None:
        args.coefficients = "fixed"
    return run_least_squares(args)


def run_least_squares(args) -> dict:
    import sys

    from pipeline.budget import refuse_above
    from pipeline.experiments.data import read_data_files
    from pipeline.experiments.inference import Problem, infer, targets

    fit, cell = _check(args)
    if not args.no_figures:
        from pipeline.outputs import check_output_dir
        check_output_dir(args.out, "--out")   # before the fit, not after it
    data = read_data_files(args.data, args.outer_viscosity)
    coefficients, described = resolve_coefficients(args.coefficients, cell=_family_point(args))
    try:
        found = targets(data)
    except ValueError as exc:
        raise ValueError(f"--data {exc}") from None
    problem = Problem(coefficients, found, fit, cell, args.potential, workers=args.workers)
    # bounded work: model runs = conditions x (scan grid + starts x evaluations x (1 + parameters))
    runs = len(problem.conditions) * (args.scan_points ** len(fit) + args.starts * args.max_evaluations
                                      * (1 + len(fit)) + 2 * len(fit) + 2)
    refuse_above(f"infer on {len(problem.conditions)} conditions", runs, args.max_runs, "model runs",
                 "--max-runs")
    if progress_enabled():
        sys.stderr.write(f"infer: {len(problem.targets)} groups at {len(problem.conditions)} conditions ...\n")
    result = infer(problem, max_evaluations=args.max_evaluations, scan_points=args.scan_points,
                   starts=args.starts)
    result.update(weights=_WEIGHTS, coefficients=described, potential=args.potential, fit=list(fit),
                  data=[{"file": str(m.path), "quantity": m.quantity, "groups": len(m.groups()), "rows": len(m.values),
                         "outer_viscosity_source": m.outer_viscosity_source} for m in data],
                  accuracy=dict(problem.accuracy.__dict__), figures=[])
    if not args.no_figures:
        result["figures"] = _figures(args, problem, result, fit)
    if result.get("undetermined_reason"):
        result["__exit_status__"] = 1          # a fit that cannot answer: exit status 1
    return result


def _figures(args, problem, result, fit):
    from pipeline.experiments.cell import CellParameters
    from pipeline.experiments.inference_figures import correlation_figure, curves, fit_figure

    best = CellParameters(**result["cell"])
    sets = curves(problem, {"fitted": best, "start": problem.cell})
    scene = (f"rbcshear infer --data {' --data '.join(args.data)} --fit {','.join(fit)} "
             f"--coefficients {args.coefficients} --potential {args.potential}")
    written = fit_figure(result, sets, args.out, scene) + correlation_figure(result, args.out, scene)
    return [str(p) for p in written]


def print_infer(result: dict) -> None:
    if result.get("method") == "posterior":
        from pipeline.commands.posterior_infer import print_posterior
        return print_posterior(result)
    conv = "converged" if result["converged"] else "NOT CONVERGED"
    print(f"infer: {', '.join(result['fit'])} with {result['coefficients']}, potential {result['potential']}; "
          f"{len(result['residuals'])} groups; {conv} ({result['message']}); {result['evaluations']} evaluations, "
          f"{result['seconds_per_evaluation']:.2f} s each")
    f = format_value
    print(f"  chi2 {f(result['chi2'])} for {result['dof']} dof: chi2/dof {f(result['chi2_per_dof'], '.3g')} "
          f"(start {f(result['chi2_initial'])}); errors scaled by {f(result['error_scale'], '.3g')}")
    # every column is separated by at least one space: a long number never runs into its neighbour
    print(f"  {'parameter':<16s} {'estimate':>10s} {'stderr':>10s} {'scaled':>10s} {'68 % (scaled)':>22s} {'start':>8s}")
    for name, p in result["parameters"].items():
        lo, hi = p["interval_68_scaled"]
        flag = " at bound" if p["at_bound"] else ("" if p["determined"] else " undetermined")
        interval = f"[{f(lo)}, {f(hi)}]"
        print(f"  {name:<16s} {f(p['estimate']):>10s} {f(p['stderr'], '.2g'):>10s} {f(p['stderr_scaled'], '.2g'):>10s} "
              f"{interval:>22s} {f(p['initial'], '.3g'):>8s} {p['units']}{flag}")
    names = result["correlation"]["names"]
    for i, row in enumerate(result["correlation"]["matrix"]):
        print(f"  corr {names[i]:<16s}" + " ".join(f(v, "+.3f").rjust(6) for v in row))
    print(f"  {'residuals':<10s} {'eta0 mPa s':>11s} {'groups':>7s} {'TT':>4s} {'rms':>8s} {'mean':>8s} {'chi2':>9s}"
          f" {'in IQR':>7s}")
    for s in result["residual_summary"]:
        print(f"  {s['quantity'][:10]:<10s} {s['outer_viscosity_mpas']:>11g} {s['groups']:>7d} {s['tank_treading']:>4d} "
              f"{f(s['rms_residual'], '.3g'):>8s} {f(s['mean_residual'], '+.3g'):>8s} "
              f"{f(s['chi2'], '.4g'):>9s} {s['inside_quartiles']:>7d}")
    for c in result.get("combinations") or []:
        expr = " * ".join(f"{n}^{e:g}" for n, e in c["exponents"].items() if abs(e) > 0.05)
        print(f"  combination {expr:<44s} = {c['value']:.4g}  (x/÷ {format_value(c['factor_68'], '.3g')}, 68 %, scaled)")
    for note in result["identifiability"]:
        print(f"  note: {note}")
    if result.get("figures"):
        print("figures: " + ", ".join(result["figures"]))
