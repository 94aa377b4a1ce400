"""``rbcshear lock-window``, ``rbcshear transitions`` and ``rbcshear sweep`` (spec 1.4).

    rbcshear lock-window --potential {F0,F4,Fa} --axes A1,A2,A3 [--eta-eff X]
                         --ratio P:Q --bracket LO,HI [--tol T] [--check] [--branches] [--json]
        → lower, upper (U_e, absolute tolerance T), width, the branch of each edge
          (phi_lower, phi_upper: φ of the cycle on the section θ = π/2); with --branches
          the coexisting cycles, with --check the count checks just inside and outside
          each edge (each costs 10–20× the edge search; null without). A progress
          bar over the search's steps (bracket, edges, branches, checks) on stderr when
          it is a terminal (not with ``rbcshear --quiet``).

    rbcshear transitions --model deformable --potential {F0,Fa} --eta-in X [--eta-mb X]
                         [--fa-shape-term] [--tol T] [--bracket-tb LO,HI]
                         [--bracket-tt LO,HI] [--finite-run] [--json]
        → shear_rate_tb, shear_rate_tt (γ̇*, absolute tolerance T) with their
          uncertainties (both searches at once, one per core); with --finite-run also the
          finite-run (count-bisection) estimates they correct (null without it).

    rbcshear sweep --model {fixed,deformable} ... --U-e LO,HI,N | --shear-rate LO,HI,N
                   [--log] [--continuation {none,up,down}] [--workers N] [--json]
        → the regime, ratio, f_theta, f_phi (half-turns per γ̇) and rotation number at each point.

JSON keys ``lower``, ``upper``, ``shear_rate_tb``, ``shear_rate_tt`` are part of the
interface. Bad arguments give one line naming the argument and exit status 2.
"""
from __future__ import annotations

import argparse

from pipeline.commands import CommaList, finite_float, positive_int
from pipeline.commands.printing import print_table
from pipeline.concurrency import run_jobs
from pipeline.progress import progress_bar


# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).


def _check_axes(axes) -> tuple[float, float, float]:
    a1, a2, a3 = axes
    for label, value in zip(("A1", "A2", "A3"), axes):
        if not value > 0:
            raise ValueError(f"--axes {label} must be > 0; got {value:.15g}")
    if not a1 > a2:
        raise ValueError(f"--axes: A1 must be > A2 (A1 is the long axis in the flow plane); "
                         f"got A1={a1:.15g}, A2={a2:.15g}")
    return float(a1), float(a2), float(a3)


def _check_positive(flag: str, value) -> float:
    if value is None or not value > 0:
        raise ValueError(f"{flag} must be a finite number > 0; got {value}")
    return float(value)


def _check_bracket(flag: str, bracket, lower_bound=0.0, strict=False):
    if bracket is None:
        return None
    lo, hi = bracket
    if strict and not lo > lower_bound:
        raise ValueError(f"{flag}: LO must be > {lower_bound:g}; got LO={lo:.15g}")
    if not lo >= lower_bound:
        raise ValueError(f"{flag}: LO must be >= {lower_bound:g}; got LO={lo:.15g}")
    if not hi > lo:
        raise ValueError(f"{flag}: LO must be < HI (an empty bracket holds nothing); got "
                         f"LO={lo:.15g}, HI={hi:.15g}")
    return float(lo), float(hi)


def _map_settings(args):
    from reduced_model.cycle_functions import MapSettings

    changes = {}
    if args.rtol is not None:
        changes["rtol"] = _check_positive("--rtol", args.rtol)
        changes["atol"] = 1e-2 * changes["rtol"]
    return MapSettings(**changes)


# --- lock-window --------------------------------------------------------------------------
def lock_window_handler(args) -> dict:
    from reduced_model.models import FixedShapeModel
    from reduced_model.locking_windows import locking_window, parse_ratio

    axes = _check_axes(args.axes)
    eta_eff = _check_positive("--eta-eff", args.eta_eff)
    try:
        ratio = parse_ratio(args.ratio)
    except ValueError as exc:
        raise ValueError(f"--ratio: {exc}") from None
    bracket = _check_bracket("--bracket", args.bracket)
    tol = _check_positive("--tol", args.tol)
    model = FixedShapeModel(axes, 0.0, args.potential, eta_eff)
    bar = progress_bar(1, "lock-window")
    bar.unit = "step"

    def progress(done, total, step):
        bar.total, bar.n = total, done
        bar.set_postfix_str(step)   # refreshes the bar

    try:
        window = locking_window(model, ratio, bracket, tol, _map_settings(args),
                                check=args.check and not args.no_check,
                                branches=args.branches and not args.no_branches,
                                progress=None if bar.disable else progress)
    finally:
        bar.close()
    out = {"lower": window.lower, "upper": window.upper, "width": window.width,
           "ratio": list(window.ratio), "tol": tol, "units": "U_e = E0* c0/(γ̇* V*)",
           "potential": args.potential, "axes": list(axes), "eta_eff": eta_eff}
    out.update({k: v for k, v in window.as_dict().items() if k not in out})
    return out


def print_lock_window(result: dict) -> None:

    p, q = result["ratio"]
    print(f"{p}:{q} window of {result['potential']} {result['axes']} eta_eff={result['eta_eff']:g}: "
          f"U_e in [{result['lower']:.10g}, {result['upper']:.10g}] (tol {result['tol']:g})")
    print_table({k: v for k, v in result.items() if k not in ("lower", "upper")}, indent="  ")


# --- transitions --------------------------------------------------------------------------
def transitions_handler(args) -> dict:
    from reduced_model.models import DeformableModel
    from reduced_model.regime_transitions import TransitionNotFound, transition

    if args.model != "deformable":
        raise ValueError(f"--model must be deformable (the transitions γ̇*_tb, γ̇*_tt are of "
                         f"the deformable cell); got {args.model!r}")
    eta_in = _check_positive("--eta-in", args.eta_in)
    if args.eta_mb is not None and not args.eta_mb >= 0:
        raise ValueError(f"--eta-mb must be a finite number >= 0; got {args.eta_mb}")
    if args.fa_shape_term and args.potential != "Fa":
        raise ValueError("--fa-shape-term applies only to --potential Fa")
    tol = _check_positive("--tol", args.tol)
    brackets = {"TB": _check_bracket("--bracket-tb", args.bracket_tb, strict=True),
                "TT": _check_bracket("--bracket-tt", args.bracket_tt, strict=True)}
    model = DeformableModel(1.0, eta_in, args.eta_mb, args.potential,
                            fa_shape_term=bool(args.fa_shape_term))
    settings = _map_settings(args)
    finite_run = bool(args.finite_run) and not args.no_finite_run
    found, notes = {}, {}

    def search(k):
        try:
            return transition(model, k, tol, brackets[k], settings, finite_run=finite_run)
        except TransitionNotFound as exc:   # e.g. no TT at any γ̇* for a viscous cell
            return str(exc)
        except ValueError as exc:
            return exc

    # TB and TT are independent and their kernels release the GIL: both at once
    bar = progress_bar(2, "transitions" + (" + finite-run bisections" if finite_run else ""))
    results = run_jobs([lambda k=k: search(k) for k in ("TB", "TT")],
                       progress=lambda done, total: bar.update(1))
    bar.close()
    for k, res in zip(("TB", "TT"), results):
        if isinstance(res, Exception):
            if brackets[k] is not None:
                raise ValueError(f"--bracket-{k.lower()}: {res}") from None
            raise res
        found[k] = None if isinstance(res, str) else res
        if isinstance(res, str):
            notes[k] = res
    tb, tt = found["TB"], found["TT"]

    def field(t, name):
        return None if t is None else getattr(t, name)

    out = {"shear_rate_tb": field(tb, "shear_rate"), "shear_rate_tt": field(tt, "shear_rate"),
           "shear_rate_tb_uncertainty": field(tb, "uncertainty"),
           "shear_rate_tt_uncertainty": field(tt, "uncertainty"),
           "finite_run_tb": field(tb, "finite_run"), "finite_run_tt": field(tt, "finite_run"),
           "bias_tb": field(tb, "bias"), "bias_tt": field(tt, "bias"), "tol": tol,
           "potential": args.potential, "eta_in": eta_in, "eta_mb": model.eta_mb,
           "method": "saddle-node of the TB cycle (θ-section map) and of the TT cycle "
                     "(φ-section map), Brent's method in γ̇*",
           "finite_run_method": None if not finite_run else
           "bisection on classify() counts with the default run (300 + up to 3000 /γ̇, "
           "60 rotations)",
           "notes": notes,
           "tb": None if tb is None else tb.as_dict(), "tt": None if tt is None else tt.as_dict()}
    if tb is None and tt is None:       # no search found anything: no answer (exit status 1)
        out["__exit_status__"] = 1
        out["undetermined_reason"] = "neither the TB nor the TT search found a transition"
    return out


def print_transitions(result: dict) -> None:

    for k in ("tb", "tt"):
        value = result[f"shear_rate_{k}"]
        if value is None:
            print(f"γ̇*_{k}: none ({result['notes'].get(k.upper(), '')})")
            continue
        line = f"γ̇*_{k} = {value:.9g} ± {result[f'shear_rate_{k}_uncertainty']:.2g}"
        if result[f"finite_run_{k}"] is not None:
            line += (f"   (finite-run count estimate {result[f'finite_run_{k}']:.9g}, "
                     f"bias {result[f'bias_{k}']:+.2g})")
        print(line)
    print_table({k: v for k, v in result.items() if k not in ("tb", "tt", "notes")}, indent="  ")


# --- sweep --------------------------------------------------------------------------------
MAX_POINTS_DEFAULT = 1_000_000   # pipeline.budget.MAX_POINTS (not imported: fast --help)


def sweep_handler(args) -> dict:
    import numpy as np

    from reduced_model import grids
    from reduced_model.models import DeformableModel, FixedShapeModel

    if args.model == "fixed":
        if args.U_e is None or args.shear_rate is not None or args.eta_in is not None:
            raise ValueError("--model fixed sweeps --U-e LO,HI,N (with --potential, --axes, "
                             "--eta-eff); --shear-rate and --eta-in do not apply")
        if args.axes is None:
            raise ValueError("--model fixed needs --axes A1,A2,A3")
        axes = _check_axes(args.axes)
        eta_eff = _check_positive("--eta-eff", 1.0 if args.eta_eff is None else args.eta_eff)
        lo, hi, n = args.U_e
        _check_bracket("--U-e", (lo, hi))
        name = "U_e"
        base = FixedShapeModel(axes, 0.0, args.potential, eta_eff)
        factory = base.with_U_e
    else:
        if args.shear_rate is None or args.eta_in is None or args.U_e is not None:
            raise ValueError("--model deformable sweeps --shear-rate LO,HI,N with --eta-in X "
                             "(and --potential F0|Fa); --U-e does not apply")
        if args.axes is not None or args.eta_eff is not None:
            raise ValueError("--model deformable does not take --axes or --eta-eff")
        if args.potential not in ("F0", "Fa"):
            raise ValueError(f"--potential of the deformable model must be F0 or Fa; got {args.potential}")
        eta_in = _check_positive("--eta-in", args.eta_in)
        lo, hi, n = args.shear_rate
        _check_bracket("--shear-rate", (lo, hi), strict=True)
        name = "shear_rate"
        base = DeformableModel(1.0, eta_in, potential=args.potential)
        factory = base.with_shear_rate
    if n != int(n) or n < 1:
        raise ValueError(f"--{name.replace('_', '-')} N (number of points) must be a positive "
                         f"integer; got {n:g}")
    n = int(n)
    from pipeline.budget import refuse_above
    refuse_above(f"--{name.replace('_', '-')} with {n} points", n, args.max_points, "points", "--max-points N")
    if args.log:
        if not lo > 0:
            raise ValueError(f"--log needs LO > 0; got {lo:g}")
        values = np.geomspace(lo, hi, n)
    else:
        values = np.linspace(lo, hi, n)
    from reduced_model.presets import accuracy_preset, sweep_accuracy_preset
    acc = accuracy_preset(args.preset) if args.no_early_stop else sweep_accuracy_preset(args.preset)
    if args.t_measure is not None:
        acc = acc.but(t_measure=_check_positive("--t-measure", args.t_measure))
    cont = None if args.continuation == "none" else name
    bar = progress_bar(len(values), "sweep")

    def advance(chunk):
        bar.n = chunk.done
        bar.refresh()

    try:
        res = grids.grid_sweep(factory, {name: values}, acc, None, continuation=cont,
                                direction="up" if args.continuation != "down" else "down",
                                workers=args.workers, on_chunk=advance)
    finally:
        bar.close()
    names = res.regime_names
    return {name: values, "regime": list(names),
            "ratio": [[int(p), int(q)] if r == "locked" else None
                      for p, q, r in zip(res.ratio_p, res.ratio_q, names)],
            "f_theta": res.f_theta, "f_phi": res.f_phi,
            "f_theta_stderr": res.f_theta_stderr, "f_phi_stderr": res.f_phi_stderr,
            "rotation_number": res.rotation_number, "section_phi": res.section_phi,
            "continuation": res.continuation, "seconds": res.seconds,
            "frequency_units": "half-turns (changes of π) per unit γ̇t (per γ̇)"}


def print_sweep(result: dict) -> None:
    name = "U_e" if "U_e" in result else "shear_rate"
    # the two ratios of the figures, named as there: the rotation number f_θ/f_φ and its
    # bounded form f_θ/(f_θ + f_φ) (0 in TT, 1 in TB; pipeline.scenes.figure_style.theta_fraction)
    print(f"{name:>14s} {'regime':>13s} {'ratio':>6s} {'f_theta':>12s} {'f_phi':>12s} {'f_th/f_phi':>11s} "
          f"{'f_th/(f_th+f_phi)':>17s}")
    for i, x in enumerate(result[name]):
        r = result["ratio"][i]
        ft, fp = result["f_theta"][i], result["f_phi"][i]
        frac = ft / (ft + fp) if ft + fp > 0 else float("nan")
        print(f"{x:14.8g} {result['regime'][i]:>13s} {(f'{r[0]}:{r[1]}' if r else '-'):>6s} "
              f"{ft:12.6g} {fp:12.6g} {result['rotation_number'][i]:11.5g} {frac:17.5g}")
    print("(frequencies in half-turns, changes of π, per unit γ̇t)")
    print(f"({result['seconds']:.2f} s; continuation: {result['continuation']})")


def register(sub) -> None:
    p = sub.add_parser("lock-window", help="edges in U_e of a p:q locking window (fixed shape)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--potential", default="F0", choices=["F0", "F4", "Fa"], help="barrier form (default %(default)s)")
    p.add_argument("--axes", action=CommaList, count=3, metavar="A1,A2,A3", required=True,
                   help="semi-axes, comma-separated: a1 > a2 in the flow plane, a3 along the vorticity")
    p.add_argument("--eta-eff", dest="eta_eff", type=finite_float, default=1.0,
                   help="η_eff* (> 0, default 1)")
    p.add_argument("--ratio", default="1:1", help="P:Q, f_θ : f_φ (default 1:1)")
    p.add_argument("--bracket", action=CommaList, count=2, required=True, metavar="LO,HI",
                   help="U_e interval holding the window, comma-separated, both ends outside it")
    p.add_argument("--tol", type=finite_float, default=1e-6, help="absolute tolerance in U_e (default 1e-6)")
    p.add_argument("--rtol", type=finite_float, default=None, help="integrator tolerance (default 1e-9)")
    p.add_argument("--check", action="store_true",
                   help="also classify() just inside and outside each edge (about 10x the edge search)")
    p.add_argument("--branches", action="store_true",
                   help="also locate coexisting cycles inside the window (about 10x the edge search)")
    p.add_argument("--no-check", dest="no_check", action="store_true",
                   help="the default since issue 14 (kept so that scripts still run)")
    p.add_argument("--no-branches", dest="no_branches", action="store_true",
                   help="the default since issue 14 (kept so that scripts still run)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=lock_window_handler, printer=print_lock_window)

    p = sub.add_parser("transitions", help="γ̇*_tb and γ̇*_tt of the deformable cell",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True, help="deformable (the only model with these transitions)")
    p.add_argument("--potential", default="F0", choices=["F0", "Fa"], help="barrier form (default %(default)s)")
    p.add_argument("--eta-in", dest="eta_in", type=finite_float, required=True, help="η_in* (> 0)")
    p.add_argument("--eta-mb", dest="eta_mb", type=finite_float, default=None,
                   help="η_mb* (default 3.1 η_in*)")
    p.add_argument("--fa-shape-term", dest="fa_shape_term", action="store_true",
                   help="Fa: let ∂F*/∂α13 carry the α13 dependence of sin²ϑ (spec 1.3)")
    p.add_argument("--tol", type=finite_float, default=1e-6, help="absolute tolerance in γ̇* (default 1e-6)")
    p.add_argument("--bracket-tb", dest="bracket_tb", action=CommaList, count=2, metavar="LO,HI",
                   help="γ̇* interval around γ̇*_tb, comma-separated (default: searched from 0.005-0.1 outwards)")
    p.add_argument("--bracket-tt", dest="bracket_tt", action=CommaList, count=2, metavar="LO,HI",
                   help="γ̇* interval around γ̇*_tt, comma-separated (default: searched outwards)")
    p.add_argument("--rtol", type=finite_float, default=None, help="integrator tolerance (default 1e-9)")
    p.add_argument("--finite-run", dest="finite_run", action="store_true",
                   help="also bisect on classify() counts: the naive finite-run estimate and its "
                        "bias against the saddle-node search (about 6x the time of the search)")
    p.add_argument("--no-finite-run", dest="no_finite_run", action="store_true",
                   help="the default since issue 14 (kept so that scripts still run)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=transitions_handler, printer=print_transitions)

    p = sub.add_parser("sweep", help="classify a line of points in parallel (staircase, hysteresis)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True, choices=["fixed", "deformable"])
    p.add_argument("--potential", default="F0", choices=["F0", "F4", "Fa"], help="barrier form (default %(default)s)")
    p.add_argument("--axes", action=CommaList, count=3, metavar="A1,A2,A3",
                   help="semi-axes of the fixed model, comma-separated: a1 > a2 in the flow plane, a3")
    p.add_argument("--eta-eff", dest="eta_eff", type=finite_float, default=None)
    p.add_argument("--eta-in", dest="eta_in", type=finite_float, default=None)
    p.add_argument("--U-e", dest="U_e", action=CommaList, count=3, metavar="LO,HI,N",
                   help="the line in U_e (fixed), comma-separated: first, last value, number of points")
    p.add_argument("--shear-rate", dest="shear_rate", action=CommaList, count=3, metavar="LO,HI,N",
                   help="the line in γ̇* (deformable), comma-separated: first, last value, number of points")
    p.add_argument("--log", action="store_true", help="geometric spacing")
    p.add_argument("--continuation", default="none", choices=["none", "up", "down"],
                   help="start each point from the previous one's final state (default %(default)s)")
    p.add_argument("--workers", type=positive_int, default=None, help="threads (default all)")
    p.add_argument("--t-measure", dest="t_measure", type=finite_float, default=None,
                   help="longest measurement, units 1/γ̇ (default: the preset's)")
    p.add_argument("--preset", default="standard", choices=["fast", "standard", "precise"],
                   help="accuracy preset (default standard, docs/accuracy.md)")
    p.add_argument("--no-early-stop", action="store_true",
                   help="run every point its full length (default: a point stops once its "
                        "return map repeats to the preset's settle_tol)")
    p.add_argument("--max-points", dest="max_points", type=positive_int, default=MAX_POINTS_DEFAULT,
                   help=f"refuse a sweep of more points than this before it starts (default {MAX_POINTS_DEFAULT})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=sweep_handler, printer=print_sweep)


__all__ = ["lock_window_handler", "print_lock_window", "transitions_handler",
           "print_transitions", "sweep_handler", "print_sweep", "register",
           "MAX_POINTS_DEFAULT"]
