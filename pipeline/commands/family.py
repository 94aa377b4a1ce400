"""``rbcshear family``: a calibration family over (κ*, v_sf, V*) and what it holds (issue 21).

    rbcshear family build --kappa-star LIST --sfs LIST --reduced-volume LIST
                          [--preset fast|standard] [--out FILE.h5] [--scheduler ADDRESS]
                          [--workers N] [--json]
        → a full calibration (both branches' zero-force states, the holds' budget) at every
          node, in parallel, resumable (finished nodes kept in FILE.h5.nodes/), one family
          file with every node's provenance and the leave-one-node-out errors.
    rbcshear family info FILE.h5 [--json]
        → the grid, every node (material, barrier, time) and what failed where, with the
          reason; the interpolation's measured errors.

κ* = κ/(μR0²) (μ and κ enter only through it); every node is calibrated at μ = 6 pN/μm
with κ = κ* μR0² (R0 = √(S/4π), S = 135 μm²) and V = V* (4π/3)R0³. ``--sfs``: ``disc``
(the relaxed rest shape as the stress-free shape, spec 2.1) or the reduced volume of a
stress-free oblate spheroid (spec 2.6). Bad input: one line naming the flag, exit 2.
"""
from __future__ import annotations

import argparse
import os
import time

from pipeline.commands import CommaList, format_value, join_list, positive_int

# Lazy imports: the handlers import the calibration (h5py, and in the workers the mesh's
# numba kernels) when they run; building the parser must stay cheap (`rbcshear --help`).

__all__ = ["register", "run_build", "run_info", "print_build", "print_info", "DEFAULT_OUT"]

DEFAULT_OUT = "rbcshear-out/family.h5"
PRESETS = ("fast", "standard")


def run_build(args) -> dict:
    from pipeline.calibration.family import (build_family_nodes, grid_nodes, node_dir_for, node_material,
                                             parse_kappa_star, parse_reduced_volume, parse_stress_free)
    from pipeline.calibration.family_cells import family_info
    from pipeline.calibration.family_file import read_family, write_family
    from pipeline.outputs import check_output_dir
    from pipeline.progress import progress_bar

    ks = parse_kappa_star(args.kappa_star)
    sfs = parse_stress_free(args.sfs)
    vs = parse_reduced_volume(args.reduced_volume)
    nodes = grid_nodes(ks, sfs, vs)
    if args.preset not in PRESETS:
        raise ValueError(f"--preset {args.preset!r}: accepted {', '.join(PRESETS)}")
    if not str(args.out).endswith((".h5", ".hdf5")):
        raise ValueError(f"--out {args.out!r}: a family file name ending in .h5 is required")
    check_output_dir(os.path.dirname(os.path.abspath(args.out)), "--out")
    node_dir = node_dir_for(args.out)
    t0 = time.perf_counter()
    bar = progress_bar(len(nodes), "family nodes")
    last = [0]

    def progress(done, total, label):
        bar.update(done - last[0])
        last[0] = done

    try:
        results = build_family_nodes(nodes, node_dir, preset=args.preset, workers=args.workers,
                                     scheduler=args.scheduler, progress=progress)
    finally:
        bar.close()
    build_s = time.perf_counter() - t0
    command = (f"rbcshear family build --kappa-star {join_list(args.kappa_star)} --sfs {join_list(args.sfs)} "
               f"--reduced-volume {join_list(args.reduced_volume)} --preset {args.preset}")
    attrs = dict(command=command, preset=args.preset, n_vertices="preset", scheduler=args.scheduler or "local",
                 mapping="mu = 6 pN/um, kappa = kappa* mu R0^2, S = 135 um^2, V = V* 4 pi R0^3/3",
                 build_seconds=build_s)
    write_family(args.out, results, node_material, dict(kappa_star=ks, stress_free=sfs, reduced_volume=vs), attrs)
    info = family_info(read_family(args.out))
    info.update(build_seconds=build_s, reused=sum(1 for r in results.values() if r[4]), node_dir=node_dir,
                written=os.path.abspath(args.out))
    if info["n_failed"] == info["n_nodes"]:
        info["__exit_status__"] = 1
        info["undetermined_reason"] = "every node failed"
    return info


def run_info(args) -> dict:
    from pipeline.calibration.family_cells import family_info
    from pipeline.calibration.family_file import read_family

    if not os.path.isfile(args.file):
        raise ValueError(f"FILE {args.file!r}: no such file; give a family file written by rbcshear family build")
    return family_info(read_family(args.file))


def _sf(v):
    return v if isinstance(v, str) else f"{v:g}"


def print_info(info: dict) -> None:
    g = info["grid"]
    print(f"family {info['file']} (schema {info['schema']} v{info['schema_version']}, preset {info['preset']})")
    print(f"  grid: kappa* {', '.join(f'{v:.4g}' for v in g['kappa_star'])}; v_sf "
          f"{', '.join(_sf(v) for v in g['stress_free'])}; V* {', '.join(f'{v:g}' for v in g['reduced_volume'])}")
    print(f"  mapping: {info['mapping']}")
    print(f"  {info['n_nodes']} nodes, {info['n_failed']} failed")
    print(f"  {'#':>3s} {'kappa*':>8s} {'v_sf':>5s} {'V*':>5s} {'kappa pN um':>11s} {'status':>7s} "
          f"{'barrier':>8s} {'alpha13':>8s} {'free br.':>8s} {'s':>6s}")
    for n in info["nodes"]:
        print(f"  {n['index']:3d} {n['kappa_star']:8.4g} {_sf(n['stress_free']):>5s} {n['reduced_volume']:5.3g} "
              f"{n['bending_rigidity_pNum']:11.4g} {n['status']:>7s} {format_value(n['barrier_muR0sq']):>8s} "
              f"{format_value(n['barrier_alpha13']):>8s} {format_value(n['free_branch_barrier_muR0sq']):>8s} "
              f"{format_value(n['seconds'], '.1f'):>6s}")
        if n["status"] != "ok":
            print(f"      failed: {n['reason']}")
    loo = info.get("loo", {})
    if loo:
        print("  leave-one-node-out error (largest over nodes and the alpha13 grid; rms; relative to max |value|):")
        for name, e in loo.items():
            if name == "barrier":
                print(f"    barrier  {e['max_abs_muR0sq']:.3g} mu R0^2 (rms {e['rms_muR0sq']:.3g}, "
                      f"{100 * e['max_rel']:.1f} %), its alpha13 {e['alpha13_max_abs']:.3g}")
            else:
                lo, hi = e["common_range"]
                print(f"    {name:<8s} {e['max_abs']:.3g} (rms {e['rms']:.3g}, {100 * e['max_rel']:.1f} %) "
                      f"on alpha13 {lo:.3g} … {hi:.3g}")


def print_build(info: dict) -> None:
    print_info(info)
    print(f"({info['build_seconds']:.1f} s; {info['reused']} nodes reused from {info['node_dir']})")
    print(f"written: {info['written']}")


def register(sub) -> None:
    p = sub.add_parser("family", help="a calibration family over kappa*, v_sf, V* (build, info)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    fam = p.add_subparsers(dest="family_command", metavar="build|info", parser_class=type(p))
    fam.required = True
    b = fam.add_parser("build", help="calibrate every node of a grid into one family file",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    b.add_argument("--kappa-star", dest="kappa_star", action=CommaList, item=str, example="0.00155,0.0031", required=True,
                   metavar="K1,K2,...",
                   help="kappa* = kappa/(mu R0^2) values, comma-separated (the spec's cell: 0.0031)")
    b.add_argument("--sfs", action=CommaList, item=str, example="disc,0.9", required=True, metavar="disc,V_SF,...",
                   help="stress-free shapes: disc (the relaxed rest shape) and/or reduced volumes of a "
                        "stress-free oblate spheroid in (V*, 1), comma-separated")
    b.add_argument("--reduced-volume", dest="reduced_volume", action=CommaList, item=str, example="0.58,0.64", required=True,
                   metavar="V1,V2,...",
                   help="the cell's reduced volumes V*, comma-separated (the spec's cell: 0.64)")
    b.add_argument("--preset", default="standard", help="mesh accuracy preset: fast (N 300) or standard (N 578, default)")
    b.add_argument("--out", default=DEFAULT_OUT, help=f"family file (default {DEFAULT_OUT}); nodes in FILE.nodes/")
    b.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a Dask scheduler (tcp://host:8786)")
    b.add_argument("--workers", type=positive_int, default=None, help="local processes (default all cores)")
    b.add_argument("--json", action="store_true", help="print one JSON object")
    b.set_defaults(handler=run_build, printer=print_build)
    i = fam.add_parser("info", help="the grid of a family file and what failed where")
    i.add_argument("file", metavar="FILE.h5", help="a family file")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.set_defaults(handler=run_info, printer=print_info)



