"""``rbcshear classify``: the regime of one cell in shear (spec 1.4).

Valid model/argument combinations (anything else: one line, exit status 2):

- ``--model ks``: ``--axes A1,A2,A3`` and ``--eta-eff X``; no potential (closed form).
- ``--model fixed``: ``--potential {F0,F4,Fa}``, ``--axes``, ``--eta-eff X`` (default 1),
  and either ``--U-e X`` or ``--shear-rate X`` with ``--E0 X`` (E0* in μR0², default 0.2).
- ``--model deformable``: ``--potential {F0,Fa}``, ``--shear-rate X``, ``--eta-in X``
  (η_mb* = 3.1 η_in* unless ``--eta-mb X``), optional ``--fa-shape-term``.

All take ``--initial THETA,PHI[,ALPHA13]`` (default zeros) and the accuracy settings.
"""
from __future__ import annotations

import argparse

from pipeline.commands import CommaList, finite_float
from pipeline.commands.printing import print_table

# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).


ACCEPTS = {
    "ks": "--axes A1,A2,A3 and --eta-eff X (no potential)",
    "fixed": "--potential {F0,F4,Fa}, --axes A1,A2,A3, --eta-eff X, and --U-e X or --shear-rate X [--E0 X]",
    "deformable": "--potential {F0,Fa}, --shear-rate X, --eta-in X [--eta-mb X] [--fa-shape-term]",
}
#: arguments each model accepts (dest names); the rest must be left unset
ALLOWED = {
    "ks": {"axes", "eta_eff"},
    "fixed": {"axes", "eta_eff", "potential", "U_e", "shear_rate", "E0"},
    "deformable": {"potential", "shear_rate", "eta_in", "eta_mb", "fa_shape_term"},
}
MODEL_ARGS = ("axes", "eta_eff", "potential", "U_e", "shear_rate", "E0", "eta_in", "eta_mb",
              "fa_shape_term")
FLAG_OF = {"axes": "--axes", "eta_eff": "--eta-eff", "potential": "--potential", "U_e": "--U-e",
           "shear_rate": "--shear-rate", "E0": "--E0", "eta_in": "--eta-in",
           "eta_mb": "--eta-mb", "fa_shape_term": "--fa-shape-term"}


def add_accuracy_arguments(parser) -> None:
    """Integration settings shared by the dynamics commands."""
    g = parser.add_argument_group("accuracy")
    g.add_argument("--preset", default="standard", choices=["fast", "standard", "precise"],
                   help="accuracy preset (default standard; docs/accuracy.md states the error "
                        "each meets); the flags below override it")
    g.add_argument("--method", default="auto",
                   choices=["auto", "rk4", "dopri5", "dop853", "rosenbrock"],
                   help="integrator (default auto: DOP853, Rosenbrock where the α13 equation is stiff)")
    g.add_argument("--dt", type=finite_float, default=None, help="RK4 step in units 1/γ̇ (default 0.02 at every preset)")
    g.add_argument("--rtol", type=finite_float, default=None, help="relative tolerance (default the preset's: 1e-6 fast, 1e-9 standard, 1e-11 precise)")
    g.add_argument("--atol", type=finite_float, default=None, help="absolute tolerance (default the preset's: 1e-8 fast, 1e-11 standard, 1e-13 precise)")
    g.add_argument("--t-transient", type=finite_float, default=None,
                   help="transient discarded, units 1/γ̇ (default the preset's: 300 fast and standard, 1000 precise)")
    g.add_argument("--t-measure", type=finite_float, default=None,
                   help="longest measurement, units 1/γ̇ (default the preset's: 2000 fast, 3000 standard, 20000 precise)")
    g.add_argument("--rotations", type=int, default=None,
                   help="stop after this many θ or φ rotations (default the preset's: 20 fast, 60 standard, 200 precise)")


def accuracy_from_args(args):
    from reduced_model.presets import accuracy_preset

    changes = {"method": args.method}
    for dest, field in (("dt", "dt"), ("rtol", "rtol"), ("atol", "atol"),
                        ("t_transient", "t_transient"), ("t_measure", "t_measure"),
                        ("rotations", "stop_sections")):
        value = getattr(args, dest, None)
        if value is not None:
            changes[field] = value
    return accuracy_preset(getattr(args, "preset", None) or "standard").but(**changes)


def build_model(args):
    """The model the arguments describe; ValueError for any other combination."""
    from reduced_model.models import DeformableModel, FixedShapeModel, KSModel

    kind = args.model
    given = {name for name in MODEL_ARGS if getattr(args, name) not in (None, False)}
    extra = sorted(given - ALLOWED[kind])
    if extra:
        raise ValueError(f"--model {kind} does not take {', '.join(FLAG_OF[e] for e in extra)}; "
                         f"it accepts {ACCEPTS[kind]}")
    eta_eff = 1.0 if args.eta_eff is None else args.eta_eff
    if kind in ("ks", "fixed") and args.axes is None:
        raise ValueError(f"--model {kind} needs --axes A1,A2,A3; it accepts {ACCEPTS[kind]}")
    if kind == "ks":
        return KSModel(tuple(args.axes), eta_eff)
    if kind == "fixed":
        potential = args.potential or "F0"
        if args.U_e is not None and args.shear_rate is not None:
            raise ValueError("--model fixed takes either --U-e or --shear-rate (with --E0), not both")
        if args.U_e is None and args.shear_rate is None:
            raise ValueError(f"--model fixed needs --U-e X or --shear-rate X; it accepts {ACCEPTS['fixed']}")
        if args.E0 is not None and args.shear_rate is None:
            raise ValueError("--E0 goes with --shear-rate (with --U-e the barrier is given directly)")
        if args.U_e is not None:
            return FixedShapeModel(tuple(args.axes), args.U_e, potential, eta_eff)
        E0 = 0.2 if args.E0 is None else args.E0
        return FixedShapeModel.from_shear_rate(tuple(args.axes), args.shear_rate, E0, potential, eta_eff)
    if args.shear_rate is None or args.eta_in is None:
        raise ValueError(f"--model deformable needs --shear-rate X and --eta-in X; it accepts {ACCEPTS['deformable']}")
    potential = args.potential or "F0"
    return DeformableModel(args.shear_rate, args.eta_in, args.eta_mb, potential,
                           fa_shape_term=bool(args.fa_shape_term))


#: a result key the command line pops before printing: the exit status of a run that
#: completed but could not answer (pipeline.cli.main)
EXIT_STATUS = "__exit_status__"


def classify_handler(args) -> dict:
    from reduced_model.keller_skalak import ks_closed_form
    from reduced_model.observables import classify

    model = build_model(args)
    if args.initial is not None and len(args.initial) not in (2, 3):
        raise ValueError(f"--initial takes THETA PHI [ALPHA13]; got {len(args.initial)} values")
    if args.model == "ks":
        if args.initial is not None:
            raise ValueError("--model ks is a closed form: --initial does not apply")
        ks = ks_closed_form(*model.axes, eta_eff=model.eta_eff)
        as_dict = {k: (v.item() if hasattr(v, "item") else v) for k, v in ks.as_dict().items()}
        return {"model": "ks", "method": "closed form (spec 1.1)", "regime": as_dict["regime"],
                "ratio": None, "f_theta": as_dict["f_theta"], "f_phi": as_dict["f_phi"],
                **{k: v for k, v in as_dict.items() if k not in ("regime", "f_theta", "f_phi")}}
    result = classify(model, accuracy_from_args(args), args.initial)
    out = {"model": args.model, "regime": result.regime, "ratio": result.ratio,
           "f_theta": result.f_theta, "f_phi": result.f_phi,
           "frequency_units": "half-turns (changes of π) per unit γ̇t (per γ̇); *_per_tau: per τ = η0 R0/μ"}
    out.update({k: v for k, v in result.as_dict().items() if k not in out})
    if args.model == "fixed":
        out["U_e"] = model.U_e
    if result.regime == "undetermined":
        out[EXIT_STATUS] = 1   # printed in full, and the command says it failed
    return out


def print_classification(result: dict) -> None:

    head = f"regime: {result['regime']}"
    if result.get("ratio"):
        head += f" {result['ratio'][0]}:{result['ratio'][1]}"
    if result.get("undetermined_reason"):
        head += f" — {result['undetermined_reason']} (the numbers below are not to be trusted)"
    print(head)
    print_table({k: v for k, v in result.items() if k not in ("regime", "ratio")}, indent="  ")


def register(sub) -> None:
    p = sub.add_parser("classify", help="regime and frequencies of one cell (TT, TB, locked p:q, intermittent)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", required=True, choices=["ks", "fixed", "deformable"])
    p.add_argument("--axes", action=CommaList, count=3, metavar="A1,A2,A3",
                   help="semi-axes, comma-separated: a1 > a2 in the flow plane, a3 along the vorticity")
    p.add_argument("--eta-eff", dest="eta_eff", type=finite_float, default=None,
                   help="η_eff* = η_in* + f3 η_mb* (ks, fixed; default 1)")
    p.add_argument("--potential", default=None, choices=["F0", "F4", "Fa"])
    p.add_argument("--U-e", dest="U_e", type=finite_float, default=None,
                   help="reduced barrier U_e = E0* c0/(γ̇* V*) (fixed)")
    p.add_argument("--shear-rate", dest="shear_rate", type=finite_float, default=None,
                   help="γ̇* = γ̇ τ (fixed with --E0, deformable)")
    p.add_argument("--E0", dest="E0", type=finite_float, default=None,
                   help="barrier height E0* in μR0² (fixed with --shear-rate; default 0.2)")
    p.add_argument("--eta-in", dest="eta_in", type=finite_float, default=None, help="η_in* (deformable)")
    p.add_argument("--eta-mb", dest="eta_mb", type=finite_float, default=None,
                   help="η_mb* (deformable; default 3.1 η_in*)")
    p.add_argument("--fa-shape-term", dest="fa_shape_term", action="store_true",
                   help="deformable Fa: let ∂F*/∂α13 carry the α13 dependence of sin²ϑ (spec 1.3)")
    p.add_argument("--initial", action=CommaList, count=(2, 3), unit="rad", metavar="THETA,PHI[,ALPHA13]",
                   help="initial state in rad, comma-separated (default zeros)")
    add_accuracy_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=classify_handler, printer=print_classification)


__all__ = ["add_accuracy_arguments", "accuracy_from_args", "build_model", "classify_handler",
           "print_classification", "register", "ACCEPTS", "ALLOWED", "MODEL_ARGS", "FLAG_OF",
           "EXIT_STATUS"]
