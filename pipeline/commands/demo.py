"""``rbcshear demo``: a quick tour of the reduced model on the shipped defaults.

Prints a table and writes a figure: the fixed-shape rotation-frequency staircase over
U_e (F0, axes 1 : 0.25 : 1, η_eff* = 1) and the deformable cell's frequency, swinging
amplitude and phase lag against γ̇* (fixed fits, η_in* = 0.5).
"""
from __future__ import annotations

import sys

from pipeline.progress import progress_enabled

# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).


#: the demo's largest staircase (it also runs points/2 deformable points): a few seconds
MAX_DEMO_POINTS = 2000


def _progress(iterable, desc):
    from tqdm.auto import tqdm
    return tqdm(iterable, desc=desc, disable=not progress_enabled(), file=sys.stderr, leave=False)


def demo_handler(args) -> dict:
    from pipeline.scenes.demo import demo_tour

    if args.points < 4:
        raise ValueError(f"--points must be >= 4; got {args.points}")
    if args.points > MAX_DEMO_POINTS:
        raise ValueError(f"--points {args.points}: the demo is a quick tour, at most {MAX_DEMO_POINTS} points "
                         f"(use rbcshear sweep or a scene for more)")
    return demo_tour(args.points, args.out, _progress)


def print_demo(result: dict) -> None:
    f = result["factors"]
    print("Keller–Skalak factors of the ellipsoid 1 : 0.25 : 1 (η_eff* = 1):")
    print("  " + "  ".join(f"{k}={v:.5g}" for k, v in f.items()))
    print("\nFixed shape, F0 barrier: regime and rotation frequencies (per γ̇) against U_e")
    print(f"  {'U_e':>7s}  {'regime':<14s} {'f_theta':>10s} {'f_phi':>10s}")
    for row in result["staircase"]:
        reg = row["regime"] + (f" {row['ratio'][0]}:{row['ratio'][1]}" if row["ratio"] else "")
        print(f"  {row['U_e']:7.4f}  {reg:<14s} {row['f_theta']:10.5f} {row['f_phi']:10.5f}")
    print("\nDeformable cell (fixed fits, F0, η_in* = 0.5) against γ̇*")
    print(f"  {'γ̇*':>8s}  {'regime':<12s} {'f_theta':>9s} {'f_phi':>9s} {'θ p2p (rad)':>12s} {'tΔmax/Ttt':>10s}")
    for row in result["deformable"]:
        print(f"  {row['shear_rate']:8.4f}  {row['regime']:<12s} {row['f_theta']:9.5f} {row['f_phi']:9.5f} "
              f"{row['theta_amplitude']:12.5f} {row['t_delta_max']:10.3f}")
    print(f"\nfigure: {', '.join(result['figures'])}   ({result['seconds']:.1f} s)")


def register(sub) -> None:
    p = sub.add_parser("demo", help="quick demonstration of the reduced model (table + figure)",
                       description=__doc__)
    p.add_argument("--out", default="rbcshear-out", help="output folder (default rbcshear-out)")
    p.add_argument("--points", type=int, default=40, help="points of the U_e staircase (default 40)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=demo_handler, printer=print_demo)


__all__ = ["demo_handler", "print_demo", "register", "MAX_DEMO_POINTS"]
