"""Sensitivity of the calibrated transitions to the calibration's choices (issue 10 item 5).

A calibration has choices a physicist may question: the quarter-turn branch (spec 2.4:
``symmetric`` or ``free``), the straight line F2 is taken to be (spec 2.5: ``tangent``,
``window``, ``full``), the mesh resolution N, the local-area term, and the bead-contact
(patch) diameter. :func:`sensitivity_variants` lays them out one at a time around a base
(the mesh preset's: fast N = 300, standard N = 578, precise N = 2500; symmetric branch,
local area on, 2 μm patches); :func:`run_sensitivity` calibrates each variant once and
reads every F2 construction off its summary (no extra mesh work), with the γ̇*_tb, γ̇*_tt
each gives in the deformable model (η_in* = 0.5, F0 by default) and the ratios to the
fixed fits'. One-at-a-time rather than the full factorial: 2 × 4 × 2 × 3 = 48 mesh
calibrations would take ~25 min at standard resolution; the variants cost 8.

Rows: one per (variant, construction), with ``F2_0`` and ``F2_slope`` (μR0², μR0² per
unit α13), the zero-force state (α13, μR0², up-down asymmetry, cup), γ̇*_tb, γ̇*_tt, their
ratios to the fixed fits', and the variant's calibration time (s).
"""
from __future__ import annotations

import time

from pipeline.calibration.comparison import F2_construction_transitions
from pipeline.calibration.options import F2_CONSTRUCTIONS, PHI90_BRANCHES
from pipeline.calibration.protocol import calibrate

__all__ = ["SENSITIVITY_DEFAULTS", "PRESET_BASE", "sensitivity_variants", "run_sensitivity",
           "sensitivity_table"]

#: the axes of the study and their default values
SENSITIVITY_DEFAULTS = dict(
    n_vertices=(300, 578, 1200, 2500),
    contact_diameters_um=(1.2, 2.0, 3.0),
    local_area=(True, False),
    branches=PHI90_BRANCHES,
    constructions=F2_CONSTRUCTIONS,
)
#: the base resolution of each mesh preset, and the largest N of the N axis it runs
#: (fast keeps the study under two minutes: N = 1200 and 2500 take 40 and 90 s each)
PRESET_BASE = {"fast": (300, 578), "standard": (578, 200_000), "precise": (2500, 200_000)}
BASE_DIAMETER_UM = 2.0


def sensitivity_variants(preset="standard", n_vertices=SENSITIVITY_DEFAULTS["n_vertices"],
                         contact_diameters_um=SENSITIVITY_DEFAULTS["contact_diameters_um"],
                         local_area=SENSITIVITY_DEFAULTS["local_area"],
                         branches=SENSITIVITY_DEFAULTS["branches"]) -> list:
    """The one-at-a-time variants around the preset's base: a list of dicts {name,
    changed (the axis varied, 'base' for the base), n_vertices, branch, local_area,
    contact_diameter_um}. Under ``fast`` the N axis stops at 578."""
    if preset not in PRESET_BASE:
        raise ValueError(f"preset={preset!r}: accepted {', '.join(PRESET_BASE)}")
    for b in branches:
        if b not in PHI90_BRANCHES:
            raise ValueError(f"branches: {b!r} is not a branch; accepted {', '.join(PHI90_BRANCHES)}")
    n_base, n_cap = PRESET_BASE[preset]
    base = dict(n_vertices=n_base, branch="symmetric", local_area=True, contact_diameter_um=BASE_DIAMETER_UM)
    out = [dict(name="base", changed="base", **base)]
    for b in branches:
        if b != base["branch"]:
            out.append(dict(base, name=f"branch {b}", changed="branch", branch=b))
    for n in n_vertices:
        if int(n) != n_base and int(n) <= n_cap:
            out.append(dict(base, name=f"N {int(n)}", changed="n_vertices", n_vertices=int(n)))
    for la in local_area:
        if bool(la) != base["local_area"]:
            out.append(dict(base, name="local area off" if not la else "local area on", changed="local_area",
                            local_area=bool(la)))
    for d in contact_diameters_um:
        if float(d) != base["contact_diameter_um"]:
            out.append(dict(base, name=f"patches {float(d):g} um", changed="contact_diameter_um",
                            contact_diameter_um=float(d)))
    return out


def run_sensitivity(variants, preset="standard", constructions=F2_CONSTRUCTIONS, eta_in=0.5, potential="F0",
                    progress=None) -> dict:
    """Calibrate every variant (mesh preset ``preset`` for the tolerance and stretch
    points; each variant's own N) and report every F2 construction of each.

    progress: optional callable(done, total, name). Returns {rows: [...], variants,
    preset, eta_in, potential, fixed_fits: {shear_rate_tb, shear_rate_tt}, seconds}."""
    for c in constructions:
        if c not in F2_CONSTRUCTIONS:
            raise ValueError(f"constructions: {c!r} is not an F2 construction; accepted {', '.join(F2_CONSTRUCTIONS)}")
    rows, fixed, t_all = [], None, time.perf_counter()
    for k, v in enumerate(variants):
        if progress:
            progress(k, len(variants), v["name"])
        t0 = time.perf_counter()
        cal = calibrate(v["n_vertices"], preset=preset, progress=False, phi90_branch=v["branch"],
                        local_area=v["local_area"], contact_diameter_um=v["contact_diameter_um"],
                        mirror_softening=False)
        seconds = time.perf_counter() - t0
        s = cal.parameters["summary"]
        z = s["quarter_turn_zero_force"]
        trans = F2_construction_transitions(cal, eta_in, potential)
        fixed = trans["fixed_fits"]
        for c in constructions:
            line = s["F2_constructions"].get(c)
            t = trans.get(c, {})
            rows.append(dict(
                variant=v["name"], changed=v["changed"], branch=v["branch"], n_vertices=v["n_vertices"],
                local_area=v["local_area"], contact_diameter_um=v["contact_diameter_um"], construction=c,
                F2_0=None if line is None else line["coefficients"].get("a^0"),
                F2_slope=None if line is None else line["coefficients"].get("a^1"),
                zero_force_alpha13=z["alpha13"], zero_force_energy_muR0sq=z["energy_muR0sq"],
                zero_force_asymmetry=z.get("asymmetry"), cup=bool(z.get("cup")),
                shear_rate_tb=t.get("shear_rate_tb"), shear_rate_tt=t.get("shear_rate_tt"),
                ratio_tb=t.get("ratio_tb"), ratio_tt=t.get("ratio_tt"), calibration_seconds=seconds,
                phi0_alpha13_range=list(cal.fits["F1"].x_range),
                errors="; ".join(f"{k}: {m.split(' (model ')[0]}" for k, m in (t.get("errors") or {}).items())))
    if progress:
        progress(len(variants), len(variants), "done")
    return dict(rows=rows, variants=list(variants), preset=preset, eta_in=float(eta_in), potential=potential,
                fixed_fits=None if fixed is None else dict(shear_rate_tb=fixed["shear_rate_tb"],
                                                          shear_rate_tt=fixed["shear_rate_tt"]),
                seconds=time.perf_counter() - t_all)


def sensitivity_table(result) -> list:
    """Markdown lines of the study: one row per (variant, construction)."""
    lines = ["| variant | F2 | F2(0) μR0² | slope | zero-force F μR0² (α13, asym.) | γ̇*_tb | γ̇*_tt | ratio tb, tt |",
             "|---|---|---|---|---|---|---|---|"]

    def f(v, spec=".4g"):
        return "—" if v is None else format(v, spec)

    for r in result["rows"]:
        cup = ", cup" if r["cup"] else ""
        lines.append(f"| {r['variant']} | {r['construction']} | {f(r['F2_0'])} | {f(r['F2_slope'])} | "
                     f"{f(r['zero_force_energy_muR0sq'])} ({f(r['zero_force_alpha13'], '.3f')}, "
                     f"{f(r['zero_force_asymmetry'], '+.3f')}{cup}) | {f(r['shear_rate_tb'])} | "
                     f"{f(r['shear_rate_tt'])} | {f(r['ratio_tb'], '.3f')}, {f(r['ratio_tt'], '.3f')} |")
    failed = [r for r in result["rows"] if r.get("errors")]
    if failed:
        lines += ["", "Transition searches that failed (— above):", ""]
        lines += [f"- {r['variant']}, F2 {r['construction']}: {r['errors']}" for r in failed]
    return lines


__all__ = ["SENSITIVITY_DEFAULTS", "PRESET_BASE", "sensitivity_variants", "run_sensitivity",
           "sensitivity_table"]
