"""``rbcshear population --coefficients family|FAMILY.h5``: a population of real cells whose
material parameters are drawn and whose coefficients are the calibration family's at each
cell (issue 21 item 4; docs/experiments.md §9; pipeline.experiments.family_population)."""
from __future__ import annotations

import math
import time

from pipeline import units as U
from pipeline.calibration.family_file import read_family
from pipeline.commands import format_value
from pipeline.experiments.cell_space import FamilyCellModel
from pipeline.experiments.family_population import (DEFAULT_FAMILY_SPREAD, EXACT_SCALINGS, FAMILY_SPREAD_PARAMETERS,
                                                    family_population_tank_treading, family_population_thresholds,
                                                    parse_family_spread, sample_family_population)
from pipeline.experiments.population import QUANTILE_LEVELS
from pipeline.experiments.runners import make_runner

__all__ = ["family_population_handler", "print_family_surrogate"]


def family_population_handler(args, etas, potential, label, source, base, stress_free, rates, bar) -> dict:
    """``population --coefficients family|FAMILY.h5``: every cell's material parameters drawn
    and its coefficients the family's (pipeline.experiments.family_population). The checked
    arguments come from :func:`pipeline.commands.experiments.population_handler`: η0 (mPa·s),
    the potential, the coefficients' label and file, the cell (CellParameters), its v_sf
    (None: the disc), the shear rates (1/s) and the progress bar."""

    spread = dict(DEFAULT_FAMILY_SPREAD) if args.spread is None else parse_family_spread(args.spread)
    fam = read_family(source)
    v_star = float(base.reduced_volume)
    vsf_max = max(float(v) for v in fam.grid["stress_free_volume"] if math.isfinite(float(v)))
    sf = stress_free
    cell = {"mu": args.shear_modulus, "kappa": 0.2 if args.bending_rigidity is None else args.bending_rigidity,
            "sfs": 0.0 if sf is None else (sf - v_star) / (vsf_max - v_star), "v_star": v_star,
            "eta_in": base.inner_viscosity_mpas,
            "eta_mb": base.membrane_viscosity_ratio * base.inner_viscosity_mpas * 1e-3 * U.R0_M}
    model = FamilyCellModel(fam, cell, potential)
    pop = sample_family_population(model, spread, args.samples, args.distribution, args.seed)
    runner = make_runner(args.scheduler, args.workers)
    t0 = time.perf_counter()
    results = []
    try:
        for eta0 in etas:
            entry = family_population_thresholds(pop, eta0, float(args.tol), runner=runner,
                                                 check_samples=args.check_samples, rtol=args.surrogate_rtol,
                                                 progress=bar)
            entry.pop("per_sample")
            t1 = time.perf_counter()
            entry["tank_treading"] = family_population_tank_treading(pop, eta0, rates, runner=runner)
            entry["tank_treading_seconds"] = time.perf_counter() - t1
            results.append(entry)
    finally:
        bar.close()
        runner.close()
    out = {"samples": len(pop), "seed": args.seed, "distribution": args.distribution, "family": source,
           "spread": {k: spread.get(k, 0.0) for k in FAMILY_SPREAD_PARAMETERS},
           "spread_meaning": "standard deviations around the given cell: relative for mu, kappa, eta_in, eta_mb "
                             "(lognormal: its median; normal: truncated) and v_star (normal); absolute in the "
                             "stress-free fraction u (0 = disc, 1 = the family's roundest spheroid) for sfs; "
                             "every draw truncated to the family's grid",
           "exact_scalings": list(EXACT_SCALINGS), "cell": cell, "parameter_quantiles": pop.quantiles(),
           "redrawn": pop.redrawn, "coefficients": label, "coefficients_source": source, "potential": potential,
           "tol": float(args.tol), "quantile_levels_percent": list(QUANTILE_LEVELS), "outer_viscosity_mpas": etas,
           "shear_rates_per_s": rates, "results": results, "runner": runner.describe(),
           "seconds": time.perf_counter() - t0,
           "units": {"tau_tb_Pa": "Pa", "tau_tt_Pa": "Pa", "shear_rate_tb_per_s": "1/s",
                     "shear_rate_tt_per_s": "1/s", "f_over_shear_rate": "revolutions per unit strain",
                     "theta_mean_deg": "deg", "theta_amplitude_deg": "deg (peak to peak)",
                     "outer_viscosity_mpas": "mPa·s", "shear_rates_per_s": "1/s", "mu": "pN/um",
                     "kappa": "pN*um", "sfs": "1 (fraction u)", "v_star": "1", "eta_in": "mPa*s",
                     "eta_mb": "N*s/m"}}
    if not args.no_figures:
        # lazy: matplotlib is loaded only when figures are written
        from pipeline.experiments.figures import population_figure
        out["figures"] = [str(p) for e in results for p in population_figure(out, e, args.out)]
    return out


def print_family_surrogate(s: dict) -> None:
    for kind, r in s["per_kind"].items():
        loo = r.get("leave_one_out") or {}
        err = r["max_relative_error_checked"]
        print(f"  surrogate {kind}: {r['node_count']} nodes ({r['band_searches']} of them band cells searched), "
              f"branches {loo.get('branches', {})}, {r['direct_cells']} cells reported from direct searches, "
              f"largest relative error at {len(s['checked_cells'])} checked cells {format_value(err, '.2g')}"
              f"{' (NOT within rtol ' + format(s['rtol'], 'g') + ')' if err > s['rtol'] else ''}")
    print(f"  {s['searches']} searches, {s['seconds']:.1f} s")
    for note in s["notes"].values():
        print(f"    {note}")
