"""``rbcshear barrier``: F(α13, φ) of the membrane mesh on a φ grid and which barrier shape
it supports (spec 2.5, "Beyond the two phases"; issue 10 item 4).

    rbcshear barrier --phi 0,22.5,45,67.5,90 [--alpha13 A1,A2,...] [--step DEG] [--vertices N]
                     [--out DIR] [--no-figures] [--json]

For each φ (degrees) the membrane material is turned by φ along the rest surface and held
there (:mod:`mesh_sim.hold_at_phase`); F(φ) at zero force is traced by continuation in φ
(:mod:`mesh_sim.phase_path`: 11.25° steps up from the rest state and down from the quarter
turn, warm-started; jumps, hysteresis and a line ratio on its search bound reported) and,
with ``--alpha13``, each φ is held at each given α13 from its zero-force state
(displacement control). The barrier F(φ) − F(0) (μR0²) is fitted by one-parameter
least squares to E0 sin²φ (F0), E0 sin⁴φ (F4) and E0 sin²ϑ (Fa, r = a1/a2 = L1/L2 of the
φ = 0 state at the same α13 / at zero force) (:mod:`pipeline.calibration.barrier_fits`); only states
that pass every check are fitted. F(0) is always computed (added when 0 is not in --phi).

JSON keys (interface): ``phi`` (degrees, as requested), ``energy_muR0sq`` (one per φ, zero
force), ``fits`` {``F0``, ``F4``, ``Fa``}, each {``E0``, ``rms_residual``, ...} (μR0²);
``best`` (smallest rms residual of the three); with --alpha13 ``at_alpha13``: one block
per value with the same keys. Added: ``fits.sin_power`` (E0 |sin φ|^p, with ``p``),
``best_quality`` (the best form's relative rms and a note), per φ ``branch``,
``hysteresis``, ``ratio_at_bound``, ``F_up``, ``F_down``; ``jumps``, ``monotone``,
``continuation`` (the sweeps), ``torque`` (∂F/∂φ of the data and of every fit). Also
``alpha13``, ``material_phase_deg``, ``checks``, ``states``,
``F_phi0_muR0sq``, ``r_Fa``, ``Fa_per_state_ratio``, ``units``, ``figures``,
``timings_s``. A figure F(φ) with the data and the three fitted curves per block
(``barrier_zero_force.png/.pdf``, ``barrier_alpha13_<A>.png/.pdf``) goes into --out.
Bad input: one line naming the flag, exit status 2.
"""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

from pipeline.commands import CommaList, finite_float, format_value, join_list, split_list
from pipeline.progress import progress_enabled

# The handlers' imports (the mesh, the fits and matplotlib) are lazy, inside them: the command line
# imports this module to build its parser, and `rbcshear --help` must start fast.
__all__ = ["DEFAULT_PHI", "STEP_DEG", "MAX_PHI", "FORMS", "register", "parse_phi", "run_barrier", "print_barrier"]

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

DEFAULT_PHI = "0,22.5,45,67.5,90"
STEP_DEG = 11.25               # mesh_sim.phase_path.STEP_DEG (not imported here: fast --help)
MAX_PHI = 73
FORMS = ("F0", "F4", "Fa")     # pipeline.calibration.barrier_fits.FORMS (not imported here: fast --help)
SIN_POWER = "sin_power"        # pipeline.calibration.barrier_fits.SIN_POWER


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "barrier", help="free energy of the membrane mesh on a grid of material phases phi, and barrier fits",
        description="Turn the membrane material by each phi along the surface, hold it there, relax (zero "
                    "force and optionally at given alpha13), and fit F(phi) - F(0) to E0 sin^2 phi (F0), "
                    "E0 sin^4 phi (F4) and E0 sin^2 theta (Fa) (spec 2.5).")
    p.add_argument("--phi", action=CommaList, unit="degrees", example="0,22.5,45", default=DEFAULT_PHI, metavar="P1,P2,...",
                   help=f"material phases in degrees, comma-separated (default {DEFAULT_PHI})")
    p.add_argument("--alpha13", action=CommaList, repeatable=True, example="-0.1,0.05", default=None, metavar="A1,A2,...",
                   help="also hold each phase at these alpha13 values (displacement control), "
                        "comma-separated, e.g. --alpha13=-0.1,0.05; repeatable")
    p.add_argument("--step", type=finite_float, default=STEP_DEG, metavar="DEG",
                   help=f"continuation step in phi, degrees (default {STEP_DEG:g}; 0 < DEG <= 90)")
    p.add_argument("--vertices", type=int, default=578, metavar="N", help="mesh vertices (default 578; 100..20000)")
    p.add_argument("--out", metavar="DIR", default="rbcshear-out", help="folder for the figures (default rbcshear-out)")
    p.add_argument("--no-figures", action="store_true", help="do not write figures")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run_barrier, printer=print_barrier)


def parse_phi(text) -> list:
    """--phi: comma-separated finite numbers (degrees, |φ| ≤ 360), 1..MAX_PHI of them."""
    vals = split_list("--phi", text, float, "degrees", example="0,22.5,45")
    text = join_list(text)
    bad = [v for v in vals if not (math.isfinite(v) and abs(v) <= 360.0)]
    if bad:
        raise ValueError(f"--phi {text!r}: every phase must be a finite number of degrees in [-360, 360]")
    if len(vals) > MAX_PHI:
        raise ValueError(f"--phi: at most {MAX_PHI} phases, got {len(vals)}")
    return vals


def _alphas(args) -> list:
    vals = split_list("--alpha13", args.alpha13) if args.alpha13 else []
    for a in vals:
        if not (-0.5 < a < 0.5):
            raise ValueError(f"--alpha13 {a:g}: must lie in (-0.5, 0.5)")
    return vals


def run_barrier(args) -> dict:
    """``rbcshear barrier``: F(φ) of the membrane held at each material phase (at zero
    force and at the asked α13), the three barrier forms fitted to it, and figures."""
    t_start = time.perf_counter()
    phis = parse_phi(args.phi)
    alphas = _alphas(args)
    n = args.vertices
    if not (100 <= n <= 20000):
        raise ValueError(f"--vertices {n}: must be an integer in 100..20000")
    step = args.step
    if not (0.0 < step <= 90.0):
        raise ValueError(f"--step {step:g}: must lie in (0, 90] degrees")
    out_dir = Path(args.out)
    if not args.no_figures:
        from pipeline.outputs import check_output_dir
        check_output_dir(out_dir, "--out")   # however deep (afile/sub), before the work
    timings = {}
    zero, blocks, res, unit = _run_grid(n, phis, alphas, timings, step)
    figures = []
    if not args.no_figures:
        from pipeline.calibration.barrier_figure import barrier_figure

        t = time.perf_counter()
        scene = (f"rbcshear barrier --phi {join_list(args.phi)} --step {step:g} --vertices {n}"
                 + "".join(f" --alpha13 {a:g}" for a in alphas))
        figures += barrier_figure(zero, out_dir, scene, "barrier_zero_force")
        for a, b in zip(alphas, blocks):
            figures += barrier_figure(b, out_dir, scene, f"barrier_alpha13_{a:+.3f}")
        timings["figures"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t_start
    result = {
        "n_vertices": int(n),
        "phi": list(phis),
        "energy_muR0sq": zero["energy_muR0sq"],
        "barrier_muR0sq": zero["barrier_muR0sq"],
        "F_phi0_muR0sq": zero["F_phi0_muR0sq"],
        "alpha13": zero["alpha13"],
        "force_pN": zero["force_pN"],
        "material_phase_deg": zero["material_phase_deg"],
        "hold_ratio": zero["hold_ratio"],
        "state_ratio": zero["state_ratio"],
        "max_holding_force_pN": zero["max_holding_force_pN"],
        "checks": zero["checks"],
        "fits": zero["fits"],
        "best": zero["best"],
        "best_quality": zero["best_quality"],
        "branch": zero["continuation"]["branch"],
        "F_up": zero["continuation"]["F_up"],
        "F_down": zero["continuation"]["F_down"],
        "hysteresis": zero["continuation"]["hysteresis"],
        "ratio_at_bound": zero["continuation"]["ratio_at_bound"],
        "jumps": zero["continuation"]["jumps"],
        "monotone": zero["continuation"]["monotone"],
        "continuation": zero["continuation"],
        "torque": zero["torque"],
        "r_Fa": zero["r_Fa"],
        "Fa_per_state_ratio": zero.get("Fa_per_state_ratio"),
        "n_fitted": zero["n_fitted"],
        "excluded_phi_deg": zero["excluded_phi_deg"],
        "states": zero["states"],
        "at_alpha13": blocks,
        "hold": {"ratio_mode": "min", "module": "mesh_sim.phase_path",
                 "description": "tracer lines at the ellipse-scaled angles psi_p + phi, point symmetry, x3 rims on "
                                "x3, section axes on x1/x2, mean material phase = phi; line ratio minimising F, "
                                "searched from the neighbouring node's; traced by continuation in phi"},
        "units": {"phi": "deg", "energy": "muR0^2 (mu S/(4 pi)), above the rest state",
                  "energy_unit_pNum": unit, "force": "pN", "lengths": "um"},
        "figures": figures,
        "timings_s": timings,
    }
    if zero.get("fit_note"):
        result["fit_note"] = zero["fit_note"]
    return result


def _run_grid(n: int, phis: list, alphas: list, timings: dict, step: float):
    """:func:`pipeline.calibration.barrier_grid.barrier_blocks` with a progress bar."""
    from mesh_sim.phase_path import path_nodes
    from pipeline.calibration.barrier_grid import barrier_blocks, grid_phases

    bar = None
    if progress_enabled():
        from tqdm.auto import tqdm
        pos, neg = path_nodes(grid_phases(phis), step)
        total = 2 * (len(pos) + len(neg)) + len(grid_phases(phis)) * len(alphas)
        bar = tqdm(total=total, desc="barrier", file=sys.stderr, leave=False)
    try:
        return barrier_blocks(n, phis, alphas, timings, step_deg=step,
                              progress=(lambda m: (bar.set_postfix_str(m), bar.update(1))) if bar else None)
    finally:
        if bar is not None:
            bar.close()


def _fmt(v, spec=".4f"):
    return format_value(v, spec)


def _print_block(b) -> None:
    cont = b.get("continuation")
    print(f"  {'phi':>7s} {'F-F(0)':>9s} {'alpha13':>8s} {'f pN':>6s} {'phase':>7s} {'r':>6s} {'L1/L2':>6s} "
          f"{'hold pN':>7s}" + (f" {'F up':>7s} {'F down':>7s} {'branch':>6s}" if cont else "") + "  checks")
    for k, p in enumerate(b["phi"]):
        c = b["checks"][k]
        extra = ""
        if cont:
            extra = (f" {_fmt(cont['F_up'][k]):>7s} {_fmt(cont['F_down'][k]):>7s} {cont['branch'][k]:>6s}"
                     + (" r on its bound;" if cont["ratio_at_bound"][k] else ""))
        print(f"  {p:7.2f} {_fmt(b['barrier_muR0sq'][k]):>9s} {_fmt(b['alpha13'][k], '+.4f'):>8s} "
              f"{_fmt(b['force_pN'][k], '+.2f'):>6s} {_fmt(b['material_phase_deg'][k], '.2f'):>7s} "
              f"{_fmt(b['hold_ratio'][k], '.3f'):>6s} {_fmt(b['state_ratio'][k], '.3f'):>6s} "
              f"{_fmt(b['max_holding_force_pN'][k], '.2f'):>7s}{extra}  "
              f"{'ok' if c['ok'] else 'FAILED: ' + '; '.join(c['reasons'])}")
    print(f"  fits of F - F(0) = E0 s(phi) over {b.get('n_fitted')} valid phases (Fa: r = {b['r_Fa']:.3f}):")
    for name in FORMS + (SIN_POWER,):
        f = b["fits"].get(name, {})
        mark = "*" if name == b.get("best") else " "
        extra = f"   p = {_fmt(f.get('p'), '.3f')}" if name == SIN_POWER else ""
        print(f"   {mark}{name:<9s} E0 = {_fmt(f.get('E0'))} muR0^2   rms residual {_fmt(f.get('rms_residual'))}"
              f"   max |residual| {_fmt(f.get('max_abs_residual'))}{extra}")
    if b.get("best_quality"):
        print(f"  {b['best_quality']['note']}")
    if cont:
        for j in cont["jumps"]:
            print(f"  jump ({j['direction']}, {j['from_deg']:g} -> {j['to_deg']:g} deg): {'; '.join(j['reasons'])}")
        print("  F(phi) " + ("monotone on 0..90 deg" if cont["monotone"] else "NOT monotone: " + ", ".join(
            f"{d['from_deg']:g} -> {d['to_deg']:g} deg falls {-d['dF']:.4f} ({'/'.join(d['branches'])})"
            for d in cont["decreases"])))
    if b.get("fit_note"):
        print(f"  note: {b['fit_note']}")


def print_barrier(result: dict) -> None:
    print(f"membrane barrier F(phi), N = {result['n_vertices']}; energies in muR0^2 = "
          f"{result['units']['energy_unit_pNum']:.2f} pN um above rest; F(0) = {_fmt(result['F_phi0_muR0sq'])}")
    print("zero force:")
    _print_block({**result, "label": "zero force"})
    for b in result.get("at_alpha13") or []:
        print(f"alpha13 = {b['target_alpha13']:g} (displacement control):  F(0) = {_fmt(b['F_phi0_muR0sq'])}")
        _print_block(b)
    print(f"best form (smallest rms residual): zero force {result.get('best')}"
          + "".join(f", alpha13 {b['target_alpha13']:g} {b.get('best')}" for b in result.get("at_alpha13") or []))
    if result.get("figures"):
        print("figures: " + ", ".join(result["figures"]))
    t = result.get("timings_s") or {}
    print("time (s): " + ", ".join(f"{k} {v:.1f}" for k, v in t.items()))
