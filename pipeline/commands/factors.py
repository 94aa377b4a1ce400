"""``rbcshear factors``: Keller–Skalak shape factors of one ellipsoid (spec 1.1).

    rbcshear factors --axes A1,A2,A3 [--eta-eff X] [--json]

JSON keys (part of the interface): ``f0 f1 f2 f3 c0 B eta_c``, plus ``g``, ``D``,
``eta_eff``, ``axes``, ``alpha12``, ``alpha13``, ``surface_area``, ``volume``, ``R0``,
``reduced_volume`` and the pure-KS closed forms under ``ks`` (regime, theta_tt, omega,
f_theta, f_phi per γ̇). B and the ``ks`` block are at η_eff* = 1 unless ``--eta-eff``
is given.
"""
from __future__ import annotations

import math

from pipeline.commands import CommaList


# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "factors",
        help="Keller-Skalak shape factors f0, f1, f2, f3, c0, B, eta_c of an ellipsoid",
        description="Keller-Skalak shape factors of the ellipsoid with semi-axes a1 > a2 in "
                    "the flow plane and a3 along the vorticity (any common length unit).")
    # type=float accepts "nan" and "inf"; the handler rejects them with a one-line message
    parser.add_argument("--axes", action=CommaList, item=float, count=3, required=True,
                        metavar="A1,A2,A3",
                        help="semi-axes a1 > a2 (flow plane) and a3 (vorticity), all > 0, comma-separated")
    parser.add_argument("--eta-eff", type=float, default=1.0, metavar="X",
                        help="effective internal viscosity eta_eff* = eta_in* + f3 eta_mb* "
                             "(>= 0, default 1); enters D, B and the KS block")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(handler=run_factors)


def _check_argument(name: str, value: float, lower_inclusive: bool) -> None:
    ok = math.isfinite(value) and (value >= 0.0 if lower_inclusive else value > 0.0)
    if not ok:
        accepted = "a finite number >= 0" if lower_inclusive else "a finite number > 0"
        raise ValueError(f"{name} must be {accepted}; got {value:.15g}")


def run_factors(args) -> dict:
    a1, a2, a3 = args.axes
    for label, value in zip(("A1", "A2", "A3"), (a1, a2, a3)):
        _check_argument(f"--axes {label}", value, lower_inclusive=False)
    if not a1 > a2:
        raise ValueError(f"--axes: A1 must be > A2 (A1 is the long axis in the flow plane); "
                         f"got A1={a1:.15g}, A2={a2:.15g}")
    _check_argument("--eta-eff", args.eta_eff, lower_inclusive=True)

    from reduced_model.keller_skalak import ks_closed_form_from_factors
    from reduced_model.shape_factors import ellipsoid_factors

    try:
        factors = ellipsoid_factors(a1, a2, a3, eta_eff=args.eta_eff)
    except ValueError as exc:  # e.g. an axis ratio beyond the supported range
        raise ValueError(f"--axes {a1:g} {a2:g} {a3:g}: {exc}") from None
    ks = ks_closed_form_from_factors(factors)
    scalar = lambda v: v.item()  # noqa: E731 - 0-d arrays to Python scalars
    return {
        "f0": scalar(factors.f0),
        "f1": scalar(factors.f1),
        "f2": scalar(factors.f2),
        "f3": scalar(factors.f3),
        "c0": scalar(factors.c0),
        "B": scalar(factors.B),
        "eta_c": scalar(factors.eta_c),
        "g": scalar(factors.g),
        "D": scalar(factors.D),
        "eta_eff": scalar(factors.eta_eff),
        "axes": [a1, a2, a3],
        "alpha12": (a1 - a2) / (a1 + a2),
        "alpha13": (a1 - a3) / (a1 + a3),
        "surface_area": scalar(factors.surface_area),
        "volume": scalar(factors.volume),
        "R0": scalar(factors.R0),
        "reduced_volume": scalar(factors.reduced_volume),
        "ks": {
            "regime": ks.regime.item(),
            "marginal": bool(ks.marginal),
            "theta_tt": scalar(ks.theta_tt),
            "omega": scalar(ks.omega),
            "f_theta": scalar(ks.f_theta),
            "f_phi": scalar(ks.f_phi),
            "time_unit": "1/shear_rate",
        },
    }


__all__ = ["register", "run_factors"]
