"""The ``--uncertainty`` flags of ``rbcshear compare``: fit uncertainty of γ̇*_tb, γ̇*_tt
from the potentials file's covariances (docs/experiments.md §6).

    rbcshear compare --uncertainty [--samples N] [--seed S] [--across-constructions]
                     [--across-branches] [--sample-tol T] [--workers N] ...
        → besides the comparison, ``uncertainty``: {``shear_rate_tb``, ``shear_rate_tt``:
          {``median``, ``interval_68``, ``interval_95``, ``width_68``, ``n``}, ``nominal``,
          ``samples``, ``failed`` {``shear_rate_tb``, ``shear_rate_tt``: count},
          ``failures`` (reasons), ``seed``, ``search_tol``, ``sources``, ``notes``,
          ``by_construction`` (with --across-constructions), ``seconds``,
          ``seconds_per_sample``} (an interface: scripts read these keys).

The machinery is :mod:`pipeline.experiments.uncertainty`; this module holds the flags,
their checks (one line naming the flag, exit status 2) and the table.
"""
from __future__ import annotations

from pipeline.commands import MISSING, finite_float, format_value
from pipeline.progress import progress_enabled

# Lazy imports: the handler imports the dynamics (pipeline.experiments.uncertainty) inside
# it; this module is imported to build the parser, and `rbcshear --help` must start fast.

__all__ = ["DEFAULT_SAMPLES", "DEFAULT_SAMPLE_TOL", "add_uncertainty_arguments", "check_uncertainty_arguments",
           "run_uncertainty", "print_uncertainty"]

DEFAULT_SAMPLES = 200
DEFAULT_SAMPLE_TOL = 1e-5     # pipeline.experiments.uncertainty.SAMPLE_TOL (fast CLI start)
#: the most coefficient sets --uncertainty draws (each ~2 s: ~3 h on two cores)
MAX_UNCERTAINTY_SAMPLES = 10_000
_SAMPLE_FLAGS = (("samples", "--samples"), ("seed", "--seed"), ("across_constructions", "--across-constructions"),
                 ("across_branches", "--across-branches"), ("sample_tol", "--sample-tol"), ("workers", "--workers"))


def add_uncertainty_arguments(p) -> None:
    """The flags, on the ``compare`` parser."""
    p.add_argument("--uncertainty", action="store_true",
                   help="also sample coefficient sets from the fits' covariances and report gamma*_tb, "
                        "gamma*_tt as medians with 68 %% and 95 %% intervals")
    p.add_argument("--samples", type=int, default=None, metavar="N",
                   help=f"coefficient sets drawn (with --uncertainty; default {DEFAULT_SAMPLES}; ~2 s each)")
    p.add_argument("--seed", type=int, default=None, metavar="S", help="random seed of the draws (default 0)")
    p.add_argument("--across-constructions", action="store_true",
                   help="each sample also picks one of the file's F2 constructions (tangent, window, full)")
    p.add_argument("--across-branches", action="store_true",
                   help="and the tangent at the other pi/2 branch's zero-force state, when the file holds it")
    p.add_argument("--sample-tol", type=finite_float, default=None, metavar="T",
                   help=f"absolute tolerance of each sample's searches in gamma* (default {DEFAULT_SAMPLE_TOL:g})")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="threads over the samples (default: all cores; the searches release the GIL)")


def check_uncertainty_arguments(args) -> None:
    """One-line errors for the flags (before any dynamics)."""
    if not args.uncertainty:
        given = [flag for name, flag in _SAMPLE_FLAGS if getattr(args, name) not in (None, False)]
        if given:
            raise ValueError(f"{given[0]}: only with --uncertainty")
        return
    if args.samples is not None and args.samples < 1:
        raise ValueError(f"--samples {args.samples}: must be an integer >= 1")
    if args.samples is not None and args.samples > MAX_UNCERTAINTY_SAMPLES:
        raise ValueError(f"--samples {args.samples}: estimated {2 * args.samples:.3g} transition searches "
                         f"(~2 s a sample), above the limit of {MAX_UNCERTAINTY_SAMPLES} samples; "
                         f"draw at most {MAX_UNCERTAINTY_SAMPLES}")
    if args.seed is not None and args.seed < 0:
        raise ValueError(f"--seed {args.seed}: must be an integer >= 0")
    if args.sample_tol is not None and not args.sample_tol > 0:
        raise ValueError(f"--sample-tol {args.sample_tol:g}: must be a finite number > 0")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be an integer >= 1")


def run_uncertainty(args, cal) -> dict:
    """The ``uncertainty`` record of ``rbcshear compare --uncertainty`` for a Calibration."""
    import sys

    from pipeline.experiments.uncertainty import transition_uncertainty

    bar = None
    if progress_enabled():
        from tqdm.auto import tqdm
        bar = tqdm(desc="uncertainty", file=sys.stderr, leave=False)

    def progress(i, n):
        bar.total = n
        bar.n = i
        bar.refresh()

    try:
        return transition_uncertainty(
            cal, args.eta_in, args.potential, samples=args.samples or DEFAULT_SAMPLES, seed=args.seed or 0,
            across_constructions=args.across_constructions, across_branches=args.across_branches,
            tol=args.sample_tol or DEFAULT_SAMPLE_TOL, workers=args.workers,
            progress=progress if bar is not None else None)
    finally:
        if bar is not None:
            bar.close()


def _interval(v):
    return MISSING if v is None else f"[{format_value(v[0], '.5g')}, {format_value(v[1], '.5g')}]"


def print_uncertainty(u: dict) -> None:
    """The table of the ``uncertainty`` record."""
    print(f"fit uncertainty ({u['samples']} samples, seed {u['seed']}, search tol {u['search_tol']:g} in gamma*; "
          f"{u['seconds']:.0f} s, {u['seconds_per_sample']:.2f} s per sample):")
    print(f"  {'':12s}{'nominal':>10s}{'median':>10s}{'68 % interval':>24s}{'95 % interval':>24s}{'failed':>8s}")
    for key, label in (("shear_rate_tb", "gamma*_tb"), ("shear_rate_tt", "gamma*_tt")):
        s = u.get(key)
        if s is None:
            continue
        print(f"  {label:12s}{format_value(u['nominal'].get(key), '.5g'):>10s}{format_value(s['median'], '.5g'):>10s}"
              f"{_interval(s['interval_68']):>24s}{_interval(s['interval_95']):>24s}{u['failed'][key]:>8d}")
        for why, n in (u.get("failures") or {}).get(key, {}).items():
            print(f"    {n} failed: {why}")
    for name, d in (u.get("by_construction") or {}).items():
        parts = [f"{k[-2:]} {format_value(v['median'], '.5g')} {_interval(v['interval_68'])} (n {v['n']})"
                 for k, v in d.items()]
        print(f"  F2 {name:<20s} " + "; ".join(parts))
    for line in u.get("sources") or []:
        print(f"  source: {line}")
    for line in u.get("notes") or []:
        print(f"  note: {line}")
