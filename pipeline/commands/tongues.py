"""``rbcshear tongues`` (spec 1.2, 1.4): Arnold tongues of the fixed shape traced in a
parameter plane.

    rbcshear tongues --ratio 1:1,2:1,3:2 --plane U_e,eta_eff [--range U_LO,U_HI,S_LO,S_HI]
                     [--potential F0] [--axes 1,0.25,1] [--eta-eff X] [--start S]
                     [--tol T] [--chord-tol C] [--rtol R] [--out DIR [--map-points NU,NS]]
                     [--json]
        → for each ratio the tongue's lower and upper edges as curves of points {U_e,
          eta_eff (or aspect), residual}, its tip (null when the edges do not meet inside
          the range, with the reason), why each curve stopped and any corrector failure
          with its place. The plane is U_e,eta_eff (axes fixed) or U_e,aspect (axes (1,
          L2/L1, A3/A1), η_eff* = η_c* of each shape unless --eta-eff). --out DIR also
          writes tongues.png/.pdf: the tongues over a sampled regime map of the plane.

JSON keys ``tongues`` (a list of {``ratio``, ``lower``, ``upper``, ``tip``}) and the point
keys are part of the interface. Bad arguments give one line naming the argument and exit
status 2; no tongue traced at all exits with status 1.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.commands import CommaList, finite_float, join_list, positive_int
from pipeline.commands.printing import print_table
from pipeline.concurrency import run_jobs
from pipeline.progress import progress_bar

# Lazy imports: reduced_model's kernels and matplotlib are imported inside the handler, so
# that building the parser (every `rbcshear --help`) stays fast (docs/performance.md).


def _ratios(text: str):
    from reduced_model.locking_windows import parse_ratio

    out = []
    for part in str(text).split(","):
        try:
            out.append(parse_ratio(part.strip()))
        except ValueError as exc:
            raise ValueError(f"--ratio: {exc}") from None
    if len(set(out)) != len(out):
        raise ValueError(f"--ratio: a ratio is given twice in {text!r}")
    return out


def _plane(args):
    from reduced_model.tongues import Plane, parse_plane

    try:
        second = parse_plane(args.plane)
    except ValueError as exc:
        raise ValueError(f"--plane: {exc}") from None
    a1, a2, a3 = args.axes
    if not (a1 > 0 and a2 > 0 and a3 > 0 and a1 > a2):
        raise ValueError(f"--axes must be three numbers > 0 with A1 > A2; got {join_list(args.axes)}")
    if args.eta_eff is not None and not args.eta_eff > 0:
        raise ValueError(f"--eta-eff must be > 0; got {args.eta_eff}")
    if args.eta_eff is not None and second == "eta_eff":
        raise ValueError("--eta-eff applies to --plane U_e,aspect only (eta_eff is the plane's axis)")
    rng = args.range
    try:
        return Plane(second, (a1, a2, a3), args.potential, args.eta_eff,
                     None if rng is None else (rng[0], rng[1]), None if rng is None else (rng[2], rng[3]))
    except ValueError as exc:
        raise ValueError(f"--range: {exc}") from None


def _figure(args, plane, result) -> dict:
    """The sampled regime map of the plane (adaptive, labels only, the ``fast`` sweep preset)
    and the figure of the tongues over it; returns its files and the map's cost."""
    from pipeline.scenes.tongues_figure import tongues_figure
    from reduced_model.presets import sweep_accuracy_preset

    n_U, n_s = args.map_points
    sweep = plane.sampled_map(n_U, n_s, sweep_accuracy_preset("fast", labels_only=True), adaptive=True)
    files = tongues_figure(result, sweep, Path(args.out) / "tongues", "rbcshear tongues")
    return {"files": [str(f) for f in files], "map_points": [n_U, n_s],
            "map_seconds": sweep.seconds, "map_computed": int((~sweep.inferred).sum())}


def tongues_handler(args) -> dict:
    from reduced_model.cycle_functions import MapSettings
    from reduced_model.tongues import PLANES, TraceOptions, trace_tongue

    ratios = _ratios(args.ratio)
    plane = _plane(args)
    for flag, value in (("--tol", args.tol), ("--chord-tol", args.chord_tol)):
        if not value > 0:
            raise ValueError(f"{flag} must be > 0; got {value}")
    start = PLANES[plane.second]["start"] if args.start is None else args.start
    if not plane.s_range[0] <= start <= plane.s_range[1]:
        raise ValueError(f"--start must lie in the range of {plane.second} {list(plane.s_range)}; got {start:g}")
    settings = MapSettings() if args.rtol is None else MapSettings(rtol=args.rtol, atol=1e-2 * args.rtol)
    options = TraceOptions(chord_tol=args.chord_tol)
    if args.out is not None:
        Path(args.out).mkdir(parents=True, exist_ok=True)

    def job(ratio):
        try:
            return trace_tongue(plane, ratio, args.tol, settings, options, start).as_dict()
        except ValueError as exc:          # no window of that ratio at the start
            p, q = ratio
            return {"ratio": f"{p}:{q}", "lower": [], "upper": [], "tip": None,
                    "tip_reason": "not traced", "ends": {},
                    "failures": [{"edge": "start", "reason": str(exc), "U_e": None,
                                  plane.second: start}]}

    bar = progress_bar(len(ratios), "tongues")
    tongues = run_jobs([lambda r=r: job(r) for r in ratios], progress=lambda done, total: bar.update(1))
    bar.close()
    for t in tongues:        # failures name the second parameter as the points do
        for f in t["failures"]:
            if "s" in f:
                f[plane.second] = f.pop("s")
        for end in t["ends"].values():
            for e in end.values():
                e[plane.second] = e.pop("s")
    out = {"tongues": tongues, "plane": ["U_e", plane.second], "range": {
               "U_e": list(plane.U_range), plane.second: list(plane.s_range)},
           "potential": plane.potential, "axes": list(plane.axes),
           "eta_eff": "critical (η_c* of each shape)" if plane.second == "aspect" and plane.eta_eff is None
           else plane.eta_eff, "start": start, "tol": args.tol,
           "chord_tol": args.chord_tol * (plane.U_range[1] - plane.U_range[0]),
           "units": "U_e = E0* c0/(γ̇* V*); residual: the fold condition (extremum of G over φ), rad",
           "method": "each edge: natural-parameter continuation of the saddle-node (fold) condition "
                     "max/min_φ G = 0 of the θ-section map, secant predictor, Brent corrector along "
                     "U_e or along the second parameter where the curve turns, step adapted to the "
                     "secants' turning; tip: bisection on the window width (docs/searches.md §6)",
           "accuracy": "each point: U_e (or the second parameter, same fraction of the range) to "
                       "tol; between points linear interpolation within ≈ chord_tol "
                       "(chord_deviation of each tongue is the estimate measured on its points)",
           "seconds": sum(t.get("seconds", 0.0) for t in tongues)}
    if args.out is not None:
        out["figure"] = _figure(args, plane, out)
    if all(not t["lower"] and not t["upper"] for t in tongues):
        out["__exit_status__"] = 1
        out["undetermined_reason"] = "no tongue could be traced (see each tongue's failures)"
    return out


def print_tongues(result: dict) -> None:
    second = result["plane"][1]
    for t in result["tongues"]:
        tip = t["tip"]
        tip_text = (f"tip at U_e = {tip['U_e']:.8g}, {second} = {tip[second]:.6g} (width {tip['width']:.2g})"
                    if tip else f"no tip: {t['tip_reason']}")
        print(f"{t['ratio']} tongue: {len(t['lower'])} lower and {len(t['upper'])} upper points; {tip_text}")
        for key in ("lower", "upper"):
            for p in t[key]:
                print(f"  {key:5s} U_e = {p['U_e']:.8f}  {second} = {p[second]:.6g}  residual {p['residual']:+.1e}")
        for f in t["failures"]:
            print(f"  failure ({f.get('edge')}, {f.get('direction', '')}) at U_e = {f.get('U_e')}, "
                  f"{second} = {f.get(second)}: {f['reason']}")
    print_table({k: v for k, v in result.items() if k not in ("tongues",)}, indent="  ")


def register(sub) -> None:
    p = sub.add_parser("tongues", help="Arnold tongues (p:q locking windows) traced in a parameter plane",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ratio", default="1:1", help="locking ratios f_θ : f_φ, comma-separated P:Q,P:Q,... (default 1:1)")
    p.add_argument("--plane", default="U_e,eta_eff",
                   help="the parameter plane: U_e,eta_eff (default) or U_e,aspect (L2/L1)")
    p.add_argument("--range", action=CommaList, count=4, default=None,
                   metavar="U_LO,U_HI,S_LO,S_HI",
                   help="U_e and second-parameter ranges, comma-separated (default: the regime-map scene's, "
                        "U_e 0.6-1 x eta_eff 0.1-5 or U_e 0-1 x aspect 0.1-0.9)")
    p.add_argument("--potential", default="F0", choices=["F0", "F4", "Fa"], help="barrier form (default %(default)s)")
    p.add_argument("--axes", action=CommaList, count=3, default=[1.0, 0.25, 1.0], metavar="A1,A2,A3",
                   help="semi-axes, comma-separated (default 1,0.25,1; the aspect plane keeps A3/A1)")
    p.add_argument("--eta-eff", dest="eta_eff", type=finite_float, default=None,
                   help="η_eff* of the aspect plane (default η_c* of each shape)")
    p.add_argument("--start", type=finite_float, default=None,
                   help="second parameter where lock-window's edges start the curves (default 1 or 0.25)")
    p.add_argument("--tol", type=finite_float, default=1e-6, help="absolute tolerance in U_e of each point (default 1e-6)")
    p.add_argument("--chord-tol", dest="chord_tol", type=finite_float, default=0.00125,
                   help="largest edge-to-chord distance between points, fraction of the U_e range (default 0.00125)")
    p.add_argument("--rtol", type=finite_float, default=None, help="integrator tolerance (default 1e-9)")
    p.add_argument("--out", default=None, help="directory for tongues.png/.pdf over a sampled regime map")
    p.add_argument("--map-points", dest="map_points", action=CommaList, item=positive_int, count=2,
                   default=[61, 31], metavar="NU,NS",
                   help="points of the figure's sampled map in U_e and the second parameter, comma-separated "
                        "(default 61,31, adaptive)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=tongues_handler, printer=print_tongues)


__all__ = ["tongues_handler", "print_tongues", "register"]
