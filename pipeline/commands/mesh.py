"""``rbcshear mesh`` and ``rbcshear stretch``: the membrane-mesh model (spec 2.1–2.3, issue 3).

    rbcshear mesh --vertices N [--out FILE.vtu] [--json]
    rbcshear stretch (--forces f1,f2,... | --separations d1,d2,...) [--vertices N]
                     [--patch-fraction X] [--out DIR] [--json]

JSON keys (part of the interface): ``mesh`` → ``n_vertices``, ``n_faces``, ``area_um2``,
``volume_um3``, ``min_angle_deg`` (plus the rest of the quality report); ``stretch`` →
``states``, one object per requested force/separation with ``force_pN``, ``L1_um``,
``L2_um``, ``L3_um``, ``alpha13``, ``energy_J``, ``converged`` (plus ``alpha12``, the
energy terms in pN·μm, area/volume deviations, residual force, smallest angle, ...).
Forces in pN, separations and lengths in μm, energies in J (``energy_J``, the free
energy F = bond + bending + local area) and pN·μm (``*_pNum``).
"""
from __future__ import annotations

import math
import os
import sys

from pipeline import __version__
from pipeline.commands import MISSING, CommaList, finite_float, format_value, join_list, split_list
from pipeline.commands.printing import json_safe
from pipeline.progress import progress_enabled


# ------------------------------------------------------------------ arguments
# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).


def _add_model_arguments(parser):
    parser.add_argument("--vertices", type=int, default=578, metavar="N",
                        help="number of mesh vertices (default 578; 100..200000)")
    parser.add_argument("--seed", type=int, default=0,
                        help="mesh seed: 0 = plain Fibonacci spiral, other values turn it (default 0)")
    parser.add_argument("--mesh-file", metavar="FILE", default=None,
                        help="use this closed triangulated surface (any meshio format) instead of "
                             "generating one; it is taken as the stress-free rest shape")
    parser.add_argument("--shear-modulus", type=float, default=6.0, metavar="MU",
                        help="2D shear modulus mu in pN/um (default 6)")
    parser.add_argument("--bending-modulus", type=float, default=0.2, metavar="KAPPA",
                        help="bending rigidity kappa in pN*um (default 0.2 = 2e-19 J)")
    parser.add_argument("--local-area-modulus", type=float, default=None, metavar="KD",
                        help="local area modulus k_d in pN/um (default = shear modulus)")
    parser.add_argument("--no-local-area", action="store_true",
                        help="switch the local per-triangle area term off")
    parser.add_argument("--minimizer", choices=("lbfgs", "scipy"), default="lbfgs",
                        help="energy minimizer: lbfgs = the compiled L-BFGS (default), scipy = scipy's "
                             "L-BFGS-B (docs/mesh.md)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "mesh", help="generate the RBC mesh (relaxed rest state) and report its quality",
        description="Biconcave RBC mesh with N vertices (Fibonacci sphere, Evans-Fung map, surface "
                    "smoothing), scaled to S = 135 um^2 and relaxed to V = 94 um^3; prints its quality.")
    _add_model_arguments(p)
    p.add_argument("--no-relax", action="store_true",
                   help="report the generated mesh scaled to the target area, without relaxation")
    p.add_argument("--out", metavar="FILE", default=None,
                   help="write the rest mesh (.vtu, .xdmf, .vtk, ...) with forces and energy densities")
    p.set_defaults(handler=run_mesh)

    s = subparsers.add_parser(
        "stretch", help="optical-tweezers stretching at phi = 0 (force or displacement control)",
        description="Stretch the RBC mesh between two end patches along x1 and report L1, L2, L3, "
                    "alpha13 and the energies at each equilibrium (spec 2.3).")
    group = s.add_mutually_exclusive_group(required=True)
    group.add_argument("--forces", action=CommaList, unit="pN", example="0,50,100", metavar="F1,F2,...",
                       help="force control: comma-separated forces in pN, visited in order (e.g. 0,50,100 or -1,-2)")
    group.add_argument("--separations", action=CommaList, unit="um", example="8,9,10", metavar="D1,D2,...",
                       help="displacement control: comma-separated patch-centroid separations in um")
    _add_model_arguments(s)
    s.add_argument("--patch-fraction", type=float, default=None, metavar="X",
                   help="patch = the fraction X of vertices at each x1 end (0 < X < 0.5); default: "
                        "the vertices within the contact of the bead (--contact-diameter)")
    s.add_argument("--contact-diameter", type=float, default=2.0, metavar="D",
                   help="bead contact diameter in um defining the default patches (default 2)")
    s.add_argument("--force-tol", type=float, default=1e-3, metavar="PN",
                   help="convergence: largest residual force per vertex in pN (default 1e-3)")
    s.add_argument("--max-substep", type=float, default=None, metavar="STEP",
                   help="largest load step between warm-started equilibria (pN, or um for "
                        "--separations; default 25 pN / 0.5 um)")
    s.add_argument("--max-steps", type=int, default=20_000, metavar="N",
                   help="refuse a protocol of more load steps than this before it starts (default 20000)")
    s.add_argument("--free-axis", action="store_true",
                   help="do not hold the patch centroids on the x1 axis (force control in tension only)")
    s.add_argument("--out", metavar="DIR", default=None,
                   help="write one VTU per state, their ParaView series stretch.pvd, stretch.json and the "
                        "Mills comparison figure (PNG+PDF) here")
    s.set_defaults(handler=run_stretch, printer=print_stretch)


def _finite(name, value, minimum=None, strict=False, unit=""):
    ok = value is not None and math.isfinite(value)
    if ok and minimum is not None:
        ok = value > minimum if strict else value >= minimum
    if not ok:
        rel = ">" if strict else ">="
        bound = f" {rel} {minimum:g}" if minimum is not None else ""
        raise ValueError(f"{name} {value!r}: must be a finite number{bound}{(' ' + unit) if unit else ''}")


#: the largest stretching force accepted (pN)
MAX_FORCE_PN = 500.0


def _parse_list(name, text, unit):
    return split_list(name, text, finite_float, unit)


def _model_params(args):
    _finite("--shear-modulus", args.shear_modulus, 0.0, strict=True, unit="pN/um")
    _finite("--bending-modulus", args.bending_modulus, 0.0, unit="pN*um")
    params = dict(mu=args.shear_modulus, kappa=args.bending_modulus, local_area=not args.no_local_area)
    if args.local_area_modulus is not None:
        _finite("--local-area-modulus", args.local_area_modulus, 0.0, unit="pN/um")
        params["k_local"] = args.local_area_modulus
    return params


def _rest_state(args, relax=True):
    from mesh_sim.mesh import MAX_VERTICES, MIN_VERTICES, read_mesh
    from mesh_sim.rest_state import build_rest_state, rest_state_from_mesh

    params = _model_params(args)
    if args.mesh_file is not None:
        try:
            mesh = read_mesh(args.mesh_file)
        except ValueError as exc:
            raise ValueError(str(exc).replace("mesh file ", "--mesh-file ", 1)) from None
        return rest_state_from_mesh(mesh, method=args.minimizer, **params)
    n = args.vertices
    if n < MIN_VERTICES or n > MAX_VERTICES:
        raise ValueError(f"--vertices {n}: must be an integer between {MIN_VERTICES} and {MAX_VERTICES}")
    if not relax:
        from mesh_sim.energy import EnergyModel
        from mesh_sim.mesh import biconcave_mesh, scaled_to_area
        from mesh_sim.rest_state import RestState

        m = scaled_to_area(biconcave_mesh(n, seed=args.seed))
        model = EnergyModel.from_reference(m.vertices, m.faces, 135.0, 94.0, **params)
        return RestState(m.vertices, model, [], dict(n_vertices=n, seed=args.seed, relaxed=False))
    return build_rest_state(n, seed=args.seed, method=args.minimizer, **params)


# ------------------------------------------------------------------ mesh
def run_mesh(args) -> dict:
    from mesh_sim.mesh import write_mesh
    from pipeline.state_series import vertex_data

    rest = _rest_state(args, relax=not args.no_relax)
    report = rest.quality()
    report["source"] = args.mesh_file or "generated (Fibonacci sphere + Evans-Fung map + surface smoothing)"
    report["seed"] = args.seed if args.mesh_file is None else None
    terms = rest.model.terms(rest.vertices)
    report["energy_pNum"] = {k: v for k, v in terms.items()}
    report["energy_J"] = terms["free_energy"] * 1e-18
    if args.out:
        write_mesh(args.out, rest.vertices, rest.faces, vertex_data(rest.model, rest.vertices))
        report["written"] = os.path.abspath(args.out)
    return report


# ------------------------------------------------------------------ stretch
#: the scalars of a state written as field data of its VTU (forces pN, lengths μm, energies pN·μm)
FIELD_KEYS = ("force_pN", "separation_um", "target_separation_um", "L1_um", "L2_um", "L3_um", "alpha13",
              "alpha12", "energy_J", "free_energy_pNum", "bond_energy_pNum", "bending_energy_pNum",
              "local_area_energy_pNum", "global_area_energy_pNum", "volume_energy_pNum", "area_rel_dev",
              "volume_rel_dev", "converged")
STATE_KEYS = ("force_pN", "L1_um", "L2_um", "L3_um", "alpha13", "alpha12", "energy_J", "converged")


def _state_json(rec):
    out = {k: rec[k] for k in STATE_KEYS}
    conv = rec["convergence"]
    out.update(
        separation_um=rec.get("separation_um"),
        target_separation_um=rec.get("target_separation_um"),
        free_energy_pNum=rec["free_energy_pNum"],
        bond_energy_pNum=rec["bond_energy_pNum"],
        bending_energy_pNum=rec["bending_energy_pNum"],
        local_area_energy_pNum=rec["local_area_energy_pNum"],
        global_area_penalty_pNum=rec["global_area_energy_pNum"],
        volume_penalty_pNum=rec["volume_energy_pNum"],
        constraint_energy_pNum=rec.get("constraint_energy_pNum", 0.0),
        area_rel_dev=rec["area_rel_dev"],
        volume_rel_dev=rec["volume_rel_dev"],
        max_holding_force_pN=rec.get("max_holding_force_pN", 0.0),
        separation_residual_um=rec.get("separation_residual_um"),
        max_residual_force_pN=conv["max_residual_force_pN"],
        min_angle_deg=conv["min_angle_deg"],
        n_folded_edges=conv["n_folded_edges"],
        n_sharp_edges=conv["n_sharp_edges"],
        largest_dihedral_deg=conv["largest_dihedral_deg"],
        folded=conv["folded"],
        status=conv["status"],
        n_evaluations=rec["n_evaluations_total"],
    )
    return out


def run_stretch(args) -> dict:
    """``rbcshear stretch``: check the inputs, stretch the rest state, compare with Mills,
    write the states (VTU), the Mills figure and stretch.json when ``--out`` is given."""
    mode, values = _stretch_inputs(args)
    rest = _rest_state(args)
    curve = _stretch_curve(args, rest, mode, values)
    states = [_state_json(r) for r in curve.records()]
    result = {
        "mode": mode,
        "n_vertices": int(rest.n_vertices),
        "patch_sizes": curve.parameters["patch_sizes"],
        "contact_diameter_um": args.contact_diameter if args.patch_fraction is None else None,
        "patch_fraction": args.patch_fraction,
        "model": rest.model.parameters(),
        "all_converged": curve.all_converged,
        "states": states,
    }
    datasets = _add_mills_comparison(result, curve)
    if args.out:
        result["written"] = _write_stretch_files(args, rest, curve, mode, datasets, result)
    return result


def _stretch_inputs(args) -> tuple[str, list]:
    """(mode, values) of a stretch: forces (pN) or separations (μm), checked with the other
    inputs and the work they ask for before any work; the output folder made."""
    if args.forces is not None:
        values = _parse_list("--forces", args.forces, "pN")
        mode = "force"
        big = max(abs(v) for v in values)
        if big > MAX_FORCE_PN:
            raise ValueError(f"--forces {join_list(args.forces)!r}: |f| = {big:g} pN; at most {MAX_FORCE_PN:g} pN (the network "
                             f"is validated against Mills to 200 pN, and beyond ~500 pN its triangles collapse)")
    else:
        values = _parse_list("--separations", args.separations, "um")
        mode = "displacement"
        for v in values:
            if v <= 0:
                raise ValueError(f"--separations {join_list(args.separations)!r}: separations must be > 0 um")
    if args.patch_fraction is not None:
        pf = args.patch_fraction
        if not (math.isfinite(pf) and 0.0 < pf < 0.5):
            raise ValueError(f"--patch-fraction {pf!r}: must be a number between 0 and 0.5 (exclusive)")
    _finite("--contact-diameter", args.contact_diameter, 0.0, strict=True, unit="um")
    _finite("--force-tol", args.force_tol, 0.0, strict=True, unit="pN")
    if args.max_substep is not None:
        _finite("--max-substep", args.max_substep, 0.0, strict=True)
    if args.free_axis and mode == "force" and min(values) < 0:
        raise ValueError("--free-axis: compressive forces need the patch centroids held on the axis "
                         "(drop --free-axis)")
    # the load steps the protocol will take (sub-steps of at most --max-substep from 0 pN, or
    # from the first separation), before any work
    from pipeline.budget import refuse_above
    step = args.max_substep if args.max_substep is not None else (25.0 if mode == "force" else 0.5)
    path = ([0.0] if mode == "force" else [values[0]]) + list(values)
    steps = len(values) + sum(math.ceil(abs(b - a) / step) for a, b in zip(path[:-1], path[1:]))
    refuse_above(f"--{'forces' if mode == 'force' else 'separations'}", steps, args.max_steps,
                 "load steps (equilibria)", "--max-steps N")
    if args.out:
        if os.path.exists(args.out) and not os.path.isdir(args.out):
            raise ValueError(f"--out {args.out!r}: exists and is not a directory")
        os.makedirs(args.out, exist_ok=True)

    return mode, values


def _stretch_curve(args, rest, mode: str, values: list):
    """The stretch protocol (force or displacement control) with a progress bar."""
    from mesh_sim.stretch import stretch_displacement_control, stretch_force_control

    bar = None
    if progress_enabled():
        from tqdm.auto import tqdm

        bar = tqdm(total=len(values), file=sys.stderr, unit="state", desc=f"stretch ({mode})")

    def progress(rec):
        if bar is not None:
            bar.update(1)
            bar.set_postfix(force=f"{rec['force_pN']:.1f} pN", L1=f"{rec['L1_um']:.2f}")

    common = dict(contact_diameter_um=args.contact_diameter, patch_fraction=args.patch_fraction,
                  hold_on_axis=not args.free_axis, force_tol_pN=args.force_tol, progress=progress,
                  method=args.minimizer)

    try:
        if mode == "force":
            if args.max_substep is not None:
                common["max_substep_pN"] = args.max_substep
            curve = stretch_force_control(rest, values, **common)
        else:
            if args.max_substep is not None:
                common["max_substep_um"] = args.max_substep
            curve = stretch_displacement_control(rest, values, **common)
    except ValueError as exc:
        msg = str(exc)
        for key, flag in (("contact_diameter_um=", "--contact-diameter "), ("separations=", "--separations "),
                          ("patch_fraction=", "--patch-fraction ")):
            if msg.startswith(key):
                msg = flag + msg[len(key):]
        raise ValueError(msg) from None
    finally:
        if bar is not None:
            bar.close()

    return curve


def _add_mills_comparison(result: dict, curve):
    """Put the comparison with Mills 2004 over the computed force range into ``result``;
    returns the Mills datasets (None when they cannot be read)."""
    import numpy as np

    from mesh_sim.validation import compare_with_mills, mills_datasets

    try:
        datasets = mills_datasets()
    except ValueError:
        datasets = None
    forces = curve.column("force_pN")
    uniq = np.unique(forces)
    if datasets is not None and len(uniq) >= 2:
        # one value per force (the last state at a repeated force)
        keep = [int(np.flatnonzero(forces == f)[-1]) for f in uniq]
        comp = compare_with_mills(uniq, curve.column("L1_um")[keep], curve.column("L3_um")[keep], datasets)
    if datasets is not None and len(uniq) >= 2 and comp["primary"]["DA"]["n_points"] > 0:
        result["mills"] = {
            name: {key: {k: rep[key][k] for k in ("rms_deviation_um", "n_points", "all_inside", "n_outside",
                                                  "max_excess_um")} for key in ("DA", "DT")}
            for name, rep in comp.items()}
        result["mills"]["note"] = ("model interpolated (PCHIP) at data forces inside the computed force "
                                   "range; D_A = L1, D_T = L3, unscaled")
    return datasets


def _write_stretch_files(args, rest, curve, mode: str, datasets, result: dict) -> list:
    """The states as VTU files, the Mills figure and stretch.json in ``--out``; their paths."""
    import json

    import numpy as np

    from mesh_sim.validation import plot_mills_comparison
    from pipeline.state_series import SeriesState, write_state_series

    forces = curve.column("force_pN")
    order = np.argsort(forces)
    width = len(str(len(curve.states)))
    series = []
    for i, st in enumerate(curve.states):
        rec = st.record
        tag = f"f{rec['force_pN']:.1f}pN" if mode == "force" else f"d{rec['target_separation_um']:.2f}um"
        series.append(SeriesState(rec["force_pN"] if mode == "force" else rec["target_separation_um"],
                                  f"state_{i:0{width}d}_{tag}.vtu", st.x, st.constraints,
                                  dict(state_index=i, **{k: rec.get(k, math.nan) for k in FIELD_KEYS})))
    written = [str(p) for p in write_state_series(args.out, "stretch.pvd", series, rest.model, rest.faces,
                                                  rest.vertices, "force (pN)" if mode == "force"
                                                  else "bead separation (um)")]
    if datasets is not None:
        written += plot_mills_comparison(
            forces[order], curve.column("L1_um")[order], curve.column("L3_um")[order],
            os.path.join(args.out, "mills_comparison"), datasets,
            metadata={"Creator": f"rbcshear {__version__}", "Subject": f"rbcshear stretch ({mode})"})
    summary = os.path.join(args.out, "stretch.json")
    from pipeline.outputs import atomic_path
    # a fresh private temporary (O_EXCL) renamed over the name: a link planted at either
    # name is replaced, never written through
    with atomic_path(summary) as tmp:
        with open(tmp, "w") as fh:
            json.dump(json_safe(result), fh, indent=2)
    written.append(summary)
    return [os.path.abspath(p) for p in written]


def print_stretch(result: dict) -> None:
    print(f"stretch ({result['mode']} control), N = {result['n_vertices']}, patches "
          f"{result['patch_sizes'][0]} + {result['patch_sizes'][1]} vertices")
    head = (f"{'force_pN':>9} {'L1_um':>7} {'L2_um':>7} {'L3_um':>7} {'alpha13':>8} {'alpha12':>8} "
            f"{'F_pNum':>9} {'bond':>8} {'bend':>7} {'local':>7} {'dA/A':>8} {'dV/V':>8} "
            f"{'res_pN':>8} {'minang':>6}  status")
    print(head)
    for s in result["states"]:
        print(f"{s['force_pN']:9.2f} {s['L1_um']:7.3f} {s['L2_um']:7.3f} {s['L3_um']:7.3f} "
              f"{s['alpha13']:8.4f} {s['alpha12']:8.4f} {s['free_energy_pNum']:9.3f} "
              f"{s['bond_energy_pNum']:8.3f} {s['bending_energy_pNum']:7.3f} {s['local_area_energy_pNum']:7.3f} "
              f"{s['area_rel_dev']:8.1e} {s['volume_rel_dev']:8.1e} {s['max_residual_force_pN']:8.1e} "
              f"{s['min_angle_deg']:6.1f}  {s['status']}")
    if "mills" in result:
        for name in ("primary", "alt"):
            m = result["mills"].get(name)
            if m:
                da, dt = (format_value(m[k]["rms_deviation_um"], ".3f") for k in ("DA", "DT"))
                da, dt = (v if v == MISSING else v + " um" for v in (da, dt))
                print(f"Mills 2004 ({name}): RMS dev D_A {da} "
                      f"({m['DA']['n_outside']} of {m['DA']['n_points']} outside bounds), D_T "
                      f"{dt} ({m['DT']['n_outside']} outside)")
    if "written" in result:
        print(f"wrote {len(result['written'])} files")


__all__ = ["register", "run_mesh", "run_stretch", "print_stretch", "MAX_FORCE_PN", "STATE_KEYS", "FIELD_KEYS"]
