"""The key numbers of a scene (what a report, ``--json`` and the summary lead with, per compute
kind: :func:`key_numbers`) and the Markdown report (:func:`report_text`). Frequencies count half-turns (changes
of π) per unit γ̇t ("per γ̇") unless named ``_rev_per_s`` (revolutions per second, γ̇ in s⁻¹ known) or ``_per_tau``.
"""
from __future__ import annotations

import datetime as _dt
import json
import math

import numpy as np

from pipeline import __version__
from pipeline.calibration.comparison import finite_or_none as _finite
from pipeline.results import coefficient_set_from_tree
from pipeline.scenes.family_scene import family_numbers
from pipeline.scenes.flow_scenes import FLOW_NUMBERS, flow_report_lines
from pipeline.scenes.plan import units_used
from pipeline.scenes.report_figures import figure_lines
from pipeline.scenes.report_paper import PAPER_NUMBERS
from pipeline.units import revolutions_per_second, shear_rate_per_s


def regime_labels(tree) -> np.ndarray:
    """Regime label per point: TT, TB, p:q for locked, intermittent, failed."""
    names = np.asarray(tree["regime_names"], dtype=object).ravel()
    p = np.asarray(tree["ratio_p"]).ravel()
    q = np.asarray(tree["ratio_q"]).ravel()
    out = names.copy()
    for i, n in enumerate(names):
        if n == "locked":
            out[i] = f"{int(p[i])}:{int(q[i])}"
    return out.reshape(np.shape(tree["regime_names"]))


def staircase_numbers(tree) -> dict:
    """Regime counts, locked plateaus (runs of ≥ 2 points), last TB / first TT point."""
    x = np.asarray(tree["coords"][tree["axes"][0]], dtype=float)
    labels = regime_labels(tree).ravel()
    counts = {}
    for lab in labels:
        counts[str(lab)] = counts.get(str(lab), 0) + 1
    plateaus = []
    i = 0
    while i < len(labels):
        j = i
        while j + 1 < len(labels) and labels[j + 1] == labels[i]:
            j += 1
        if ":" in str(labels[i]) and j > i:
            plateaus.append({"ratio": str(labels[i]), "from": float(x[i]), "to": float(x[j]),
                             "points": int(j - i + 1)})
        i = j + 1
    tb = np.flatnonzero(labels == "TB")
    tt = np.flatnonzero(labels == "TT")
    name = tree["axes"][0]
    out = {"points": int(len(labels)), "regimes": counts, "locked_plateaus": plateaus}
    if tb.size and tt.size:
        if x[tt].max() < x[tb].min():      # TT below, TB above (fixed shape in U_e)
            out[f"last_TT_{name}"] = float(x[tt].max())
            out[f"first_TB_{name}"] = float(x[tb].min())
        elif x[tb].max() < x[tt].min():    # TB below, TT above (deformable in γ̇*)
            out[f"last_TB_{name}"] = float(x[tb].max())
            out[f"first_TT_{name}"] = float(x[tt].min())
    return out


def hysteresis_numbers(up, down) -> dict:
    """Where the increasing and decreasing sweeps disagree (ratio or locked branch)."""
    x = np.asarray(up["coords"][up["axes"][0]], dtype=float)
    lu, ld = regime_labels(up).ravel(), regime_labels(down).ravel()
    su = np.asarray(up["section_phi"], dtype=float).ravel()
    sd = np.asarray(down["section_phi"], dtype=float).ravel()
    dphi = np.abs(((su - sd) + 0.5 * math.pi) % math.pi - 0.5 * math.pi)
    one_to_one = (lu == "1:1") & (ld == "1:1")
    ratio_diff = lu != ld
    branch_diff = one_to_one & (dphi > 1e-2)
    out = {"points_differing_in_regime": int(ratio_diff.sum()),
           "points_on_different_1:1_branches": int(branch_diff.sum())}
    if branch_diff.any():
        out["different_1:1_branches_from"] = float(x[branch_diff].min())
        out["different_1:1_branches_to"] = float(x[branch_diff].max())
    return out


def key_numbers(ctx) -> dict:
    """The numbers a report leads with, per compute kind (JSON-ready)."""
    c = ctx.scene.compute
    if c == "tank_treading":
        return tank_treading_numbers(ctx.results, ctx.scene.data)
    return _KEY_NUMBERS[c](ctx.results, c)


def _trajectory_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'trajectory' from the stage results ``r``."""
    out: dict = {}
    runs = []
    for run in r["trajectory"]["runs"].values():
        cl = run["classification"]
        item = {"value": run.get("value"), "regime": cl.get("regime"), "ratio": cl.get("ratio"),
                "f_theta": _finite(cl.get("f_theta")), "f_phi": _finite(cl.get("f_phi"))}
        pt = run.get("point", {})
        if pt.get("shear_rate") is not None:
            item["shear_rate"] = _finite(pt["shear_rate"])
        if "U_e" in pt:
            item["U_e"] = _finite(pt["U_e"])
        if "f_theta_rev_per_s" in run:
            item.update(shear_rate_per_s=_finite(pt.get("shear_rate_per_s")), f_theta_rev_per_s=_finite(
                run["f_theta_rev_per_s"]), f_phi_rev_per_s=_finite(run["f_phi_rev_per_s"]))
        runs.append(item)
    out["runs"] = runs
    out["vary"] = r["trajectory"].get("vary")
    return out


def _sweep_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'staircase' or 'phase_diagram' from the stage results ``r``."""
    out: dict = {}
    sweeps = {n: t for n, t in r.items() if n.startswith("sweep") or n == "ks_closed_form"}
    for n, t in sweeps.items():
        out[n] = staircase_numbers(t) if c == "staircase" else {
            "shape": t["shape"], "regimes": {str(k): int(v) for k, v in zip(
                *np.unique(regime_labels(t).ravel().astype(str), return_counts=True))}}
    if "sweep_up" in r and "sweep_down" in r and c == "staircase":
        out["hysteresis"] = hysteresis_numbers(r["sweep_up"], r["sweep_down"])
    if "transitions" in r:
        out["transitions"] = _transition_numbers(r["transitions"])
    return out


def _transitions_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'transitions' from the stage results ``r``."""
    out: dict = {}
    out = _transition_numbers(r["transitions"])
    return out


def _lock_window_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'lock_window' from the stage results ``r``."""
    out: dict = {}
    w = r["lock_window"]["window"]
    out = {"ratio": f"{w['ratio'][0]}:{w['ratio'][1]}", "lower_U_e": w["lower"],
           "upper_U_e": w["upper"], "width": w["width"], "tol": w["tol"],
           "lower_entered_from": w["lower_entered_from"], "max_cycles": w["max_cycles"],
           "coexistence": coexistence(w.get("coexistence")),
           "checks_passed": (w.get("checks") or {}).get("passed")}
    return out


def _return_map_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'return_map' from the stage results ``r``."""
    out: dict = {}
    out["maps"] = []
    for m in r["return_map"]["maps"].values():
        cl = m["classification"]
        cycles = m.get("cycles") or []
        out["maps"].append({"value": m["value"], "regime": cl.get("regime"),
                            "ratio": cl.get("ratio"),
                            "rotation_number": _finite(cl.get("rotation_number")),
                            "stable_cycles": sum(1 for cy in cycles if cy[1]),
                            "unstable_cycles": sum(1 for cy in cycles if not cy[1])})
    return out


def _calibration_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'calibration' from the stage results ``r``."""
    out: dict = {}
    t = r["calibration"]
    out["fits"] = {n: {"coefficients": f.get("coefficients"), "alpha13_range": f.get("alpha13_range"),
                       "rms_residual": f.get("rms_residual")} for n, f in t["fits"].items()}
    out["barrier"] = _barrier(t["coefficient_set"])
    summary = (t.get("calibration_parameters") or {}).get("summary") or {}
    zero = summary.get("quarter_turn_zero_force") if isinstance(summary, dict) else None
    if isinstance(zero, dict):
        out["quarter_turn_zero_force"] = {k: zero.get(k) for k in (
            "alpha13", "energy_muR0sq", "energy_J", "ratio_to_fixed_fits", "valid") if k in zero}
    return out


def _calibration_sensitivity_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'calibration_sensitivity' from the stage results ``r``."""
    out: dict = {}
    out.update(sensitivity_numbers(r["sensitivity"]))
    return out


def _comparison_numbers(r: dict, c: str) -> dict:
    """Key numbers of compute = 'comparison' from the stage results ``r``."""
    out: dict = {}
    cmp = r["comparison"]
    res = cmp["result"]
    for label in ("calibrated", "fixed_fits"):
        e = res.get(label, {})
        out[label] = {"shear_rate_tb": _finite(e.get("shear_rate_tb")),
                      "shear_rate_tt": _finite(e.get("shear_rate_tt")),
                      **cmp["physical"].get(label, {})}
        if e.get("transitions_error"):
            out[label]["error"] = e["transitions_error"]
        if e.get("errors"):
            out[label]["errors"] = e["errors"]
        out[label]["points"] = _comparison_points(e.get("points"), cmp["outer_viscosity"])
    a, b = out["calibrated"], out["fixed_fits"]
    for k in ("shear_rate_tb", "shear_rate_tt"):
        if a.get(k) and b.get(k):
            out[f"{k}_ratio_calibrated_over_fixed"] = a[k] / b[k]
    out["outer_viscosity_mpas"] = cmp["outer_viscosity"]
    out["source"] = cmp["source"]
    cal = calibration_choice(r)
    if cal:
        out["calibration"] = cal
    return out


def experiment_stages(r: dict, kind: str) -> dict:
    """{set label: result tree} of the experiment stages of ``kind`` (thresholds or
    tank_treading), the scene's set first."""
    trees = {t["set"]: t for n, t in r.items() if n == kind or n.startswith(kind + "_")}
    return dict(sorted(trees.items(), key=lambda kv: kv[0] != "calibrated"))


def _thresholds_numbers(r: dict, c: str) -> dict:
    """τ_tb, τ_tt (Pa) and γ̇_tb, γ̇_tt (s⁻¹) over η0 (mPa·s), per coefficient set."""
    keys = ("outer_viscosity_mpas", "tau_tb_Pa", "tau_tt_Pa", "shear_rate_tb_per_s", "shear_rate_tt_per_s")
    out = {}
    for label, t in experiment_stages(r, "thresholds").items():
        out[label] = {k: [_finite(v) for v in t[k]] for k in keys}
        if t.get("missing"):
            out[label]["missing"] = t["missing"]
    return out


def _quantiles(summary: dict) -> dict:
    """{median, q2.5, q16, q84, q97.5, n, missing} of a distribution summary."""
    q = summary.get("quantiles") or [None] * 5
    return {"median": q[2], "q2.5": q[0], "q16": q[1], "q84": q[3], "q97.5": q[4],
            "n": summary.get("n"), "missing": summary.get("missing")}


def _population_numbers(r: dict, c: str) -> dict:
    """Per coefficient set and η0: the quantiles of τ_tb, τ_tt (Pa) over the cells, the
    single cell's values, the surrogate's checked error; per shear rate the quantiles of
    f/γ̇ and ⟨θ⟩ over the cells that tank-tread, and the regime counts."""
    out = {}
    for label, t in experiment_stages(r, "population").items():
        per = {}
        for eta, e in t["by_outer_viscosity"].items():
            sur = e.get("surrogate", {})
            per[f"eta0_{eta}_mpas"] = {
                "tau_tb_Pa": _quantiles(e["tau_tb_Pa"]), "tau_tt_Pa": _quantiles(e["tau_tt_Pa"]),
                "single_cell": e.get("single_cell"),
                "surrogate_max_relative_error_checked": _finite(sur.get("max_relative_error_checked")),
                "surrogate_nodes": sur.get("node_count"),
                "tank_treading": [{"shear_rate_per_s": x["shear_rate_per_s"],
                                   "f_over_shear_rate_median": _quantiles(x["f_over_shear_rate"])["median"],
                                   "f_over_shear_rate_q16_q84": [_quantiles(x["f_over_shear_rate"])["q16"],
                                                                 _quantiles(x["f_over_shear_rate"])["q84"]],
                                   "theta_mean_deg_median": _quantiles(x["theta_mean_deg"])["median"],
                                   "theta_mean_deg_q16_q84": [_quantiles(x["theta_mean_deg"])["q16"],
                                                              _quantiles(x["theta_mean_deg"])["q84"]],
                                   "regimes": x["regimes"]} for x in _as_list(e.get("tank_treading"))]}
        out[label] = {"samples": t["samples"], "spread": t["spread"], "distribution": t["distribution"],
                      "seed": t["seed"], **per}
    return out


def _as_list(tree) -> list:
    """A list stored as a tree (``item_0`` …) or as a list."""
    if isinstance(tree, dict):
        return [tree[k] for k in sorted(tree, key=lambda k: int(k.split("_")[-1]))]
    return list(tree or [])


#: the prediction compared with each measured quantity
PREDICTED = {"tank_treading_frequency": "f_over_shear_rate", "inclination_angle": "theta_mean_deg"}


def tank_treading_numbers(r: dict, data: list) -> dict:
    """Per data file: each measured group's median and quartiles beside each coefficient
    set's prediction at the group's (η0, γ̇), and whether it lies inside the quartiles; and
    per set how many groups it hits."""
    sets = experiment_stages(r, "tank_treading")
    out = {}
    start = 0
    for d in data:
        groups = d["groups"]
        rows = [dict(g) for g in groups]
        hits = {}
        for label, t in sets.items():
            pred = t["groups"][PREDICTED[d["quantity"]]][start:start + len(groups)]
            inside = 0
            for row, p in zip(rows, pred):
                p = _finite(p)
                row[f"predicted_{label}"] = p
                ok = p is not None and row["q25"] <= p <= row["q75"]
                row[f"inside_{label}"] = ok if p is not None else None
                inside += bool(ok)
            hits[label] = {"inside_quartiles": inside, "groups": len(groups)}
        out[d["name"]] = {"quantity": d["quantity"], "units": d["units"], "inside": hits, "groups": rows}
        start += len(groups)
    return out


def tank_treading_tables(numbers: dict) -> list[str]:
    """Markdown: per data file, one row per measured group (η0, γ̇, n, median, quartiles)
    with each set's prediction and whether it lies inside the quartiles."""
    lines = []
    for name, d in numbers.items():
        labels = list(d["inside"])
        hits = "; ".join(f"{lab.replace('_', ' ')}: {h['inside_quartiles']} of {h['groups']} groups inside "
                         f"the quartiles" for lab, h in d["inside"].items())
        lines += [f"### {name} ({d['quantity'].replace('_', ' ')}, {d['units']})", "", hits, "",
                  "| η0 (mPa·s) | γ̇ (1/s) | n | median | quartiles | "
                  + " | ".join(f"{lab.replace('_', ' ')} | inside" for lab in labels) + " |",
                  "|" + "---|" * (5 + 2 * len(labels))]
        for g in d["groups"]:
            cells = [f"{g['outer_viscosity_mpas']:g}", f"{g['shear_rate_per_s']:.3g}", str(g["n"]),
                     f"{g['median']:.4g}", f"{g['q25']:.4g} – {g['q75']:.4g}"]
            for lab in labels:
                p = g.get(f"predicted_{lab}")
                inside = g.get(f"inside_{lab}")
                cells += [_fmt(p if p is None else float(f"{p:.4g}")),
                          "–" if inside is None else ("yes" if inside else "no")]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return lines


_KEY_NUMBERS = {
    "trajectory": _trajectory_numbers,
    "staircase": _sweep_numbers,
    "phase_diagram": _sweep_numbers,
    "transitions": _transitions_numbers,
    "lock_window": _lock_window_numbers,
    "return_map": _return_map_numbers,
    "calibration": _calibration_numbers,
    "family": family_numbers, **FLOW_NUMBERS,
    "calibration_sensitivity": _calibration_sensitivity_numbers,
    "comparison": _comparison_numbers,
    "thresholds": _thresholds_numbers,
    "population": _population_numbers, **PAPER_NUMBERS,
}


def sensitivity_rows(t) -> list:
    """The sensitivity stage's columns back as a list of row dicts."""
    cols = t["rows"]
    n = len(next(iter(cols.values()))) if cols else 0
    rows = []
    for i in range(n):
        row = {}
        for k, v in cols.items():
            x = v[i]
            x = x.decode() if isinstance(x, bytes) else x
            if isinstance(x, np.ndarray):
                row[k] = [_finite(y) for y in x]
            else:
                row[k] = _finite(x) if isinstance(x, (float, np.floating)) else (x.item() if hasattr(x, "item") else x)
        rows.append(row)
    return rows


def sensitivity_numbers(t) -> dict:
    """Key numbers of a calibration sensitivity study: the fixed fits' transitions, and per
    variant and F2 construction the line, the zero-force barrier and γ̇*_tb, γ̇*_tt with
    their ratios to the fixed fits'; the spread of the ratios over all rows."""
    rows = sensitivity_rows(t)
    ratios = [r["ratio_tb"] for r in rows if r.get("ratio_tb") is not None]
    return {"preset": t.get("preset"), "fixed_fits": t.get("fixed_fits"),
            "rows": [{k: r[k] for k in ("variant", "construction", "F2_0", "F2_slope", "zero_force_energy_muR0sq",
                                        "zero_force_alpha13", "zero_force_asymmetry", "shear_rate_tb",
                                        "shear_rate_tt", "ratio_tb", "ratio_tt")} for r in rows],
            "ratio_tb_range": [min(ratios), max(ratios)] if ratios else None}


def calibration_choice(results) -> dict:
    """Which calibration the calibrated coefficients come from (issue 10): the quarter-turn
    branch, the F2 construction, the zero-force state (α13, F μR0², up-down asymmetry) and
    the hash of the code that made it — from the potentials or calibration stage's result.
    Empty when the scene has neither (fixed fits) or the file predates these records."""
    stage = results.get("potentials") or results.get("calibration") or {}
    params = stage.get("parameters") if "parameters" in stage and "summary" in (stage.get("parameters") or {}) \
        else stage.get("calibration_parameters") or stage.get("parameters") or {}
    summary = params.get("summary") or {}
    if isinstance(summary, str):
        try:
            summary = json.loads(summary)
        except ValueError:
            return {}
    if not summary.get("phi90_branch"):
        return {}
    z = summary.get("quarter_turn_zero_force") or {}
    prov = stage.get("provenance") or {}
    return {"phi90_branch": summary.get("phi90_branch"), "F2_construction": summary.get("F2_construction"),
            "zero_force_alpha13": _finite(z.get("alpha13")), "zero_force_energy_muR0sq": _finite(z.get("energy_muR0sq")),
            "zero_force_asymmetry": _finite(z.get("asymmetry")), "cup": bool(z.get("cup", False)),
            "code_sha256": str(prov.get("code_sha256", ""))[:16]}


def _comparison_points(points, outer_viscosity) -> list:
    """TT frequency and swinging at the compared shear rates, from either the list of
    records of pipeline.calibration.comparison.compare or the arrays of the fallback."""
    if not points:
        return []
    if isinstance(points, dict) and "shear_rate" in points:       # arrays (fallback)
        n = len(np.atleast_1d(points["shear_rate"]))
        rows = [{k: (np.atleast_1d(v)[i] if np.ndim(v) else v) for k, v in points.items()}
                for i in range(n)]
        for r in rows:
            r["f_phi_per_gamma"] = r.pop("f_phi", None)
    else:                                                         # records (compare)
        rows = list(points.values()) if isinstance(points, dict) else list(points)
    out = []
    for r in rows:
        g = _finite(r.get("shear_rate"))
        f = _finite(r.get("f_phi_per_gamma"))
        item = {"shear_rate": g, "regime": str(r.get("regime")), "f_phi": f,
                "theta_amplitude": _finite(r.get("theta_amplitude")),
                "alpha13_amplitude": _finite(r.get("alpha13_amplitude"))}
        if r.get("within_fitted_range") is not None:
            # False: the run visited α13 outside the range the set was fitted on
            item["within_fitted_range"] = bool(r.get("within_fitted_range"))
        if g and f is not None and outer_viscosity:
            item["f_phi_rev_per_s"] = float(revolutions_per_second(f, shear_rate_per_s(g, outer_viscosity)))
        out.append(item)
    return out


def coexistence(items):
    """The coexistence intervals of a lock window's result (a list or dict of intervals) as
    [{from, to}] in U_e."""
    if not items:
        return []
    if isinstance(items, dict):
        items = list(items.values())
    return [{"from": i.get("from"), "to": i.get("to")} for i in items]


def _transition_numbers(t) -> dict:
    rows = []
    for i in range(len(np.atleast_1d(t["eta_in"]))):
        row = {"eta_in": _finite(t["eta_in"][i]), "outer_viscosity_mpas": _finite(t["outer_viscosity"][i])}
        for k in ("tb", "tt"):
            row[f"shear_rate_{k}"] = _finite(t[f"shear_rate_{k}"][i])
            row[f"uncertainty_{k}"] = _finite(t[f"uncertainty_{k}"][i])
            row[f"shear_rate_{k}_per_s"] = _finite(t[f"shear_rate_{k}_per_s"][i])
        err = t["points"].get(f"point_{i}", {}).get("error")
        if err:
            row["error"] = err
        rows.append(row)
    return {"transitions": rows}


def _barrier(cs_tree) -> dict:
    """min over α13 of F1 + F2 (the quarter-turn zero-force state the set implies)."""
    cs = coefficient_set_from_tree(cs_tree)
    a = np.linspace(-0.3, 0.5, 1601)
    f = cs.F1(a) + cs.F2(a)
    i = int(np.argmin(f))
    return {"min_F1_plus_F2_muR0sq": float(f[i]), "at_alpha13": float(a[i])}


# --- the report -----------------------------------------------------------------------
def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if v is None:
        return "–"
    return str(v)


def _md_numbers(d, indent="") -> list[str]:
    lines = []
    for k, v in d.items():
        if isinstance(v, dict):
            lines.append(f"{indent}- **{k}**:")
            lines.extend(_md_numbers(v, indent + "  "))
        elif isinstance(v, list) and v and isinstance(v[0], dict):
            lines.append(f"{indent}- **{k}**:")
            for item in v:
                lines.append(f"{indent}  - " + ", ".join(f"{a} = {_fmt(b)}" for a, b in item.items()))
        else:
            lines.append(f"{indent}- {k}: {_fmt(v)}")
    return lines


def report_text(ctx, files: list) -> str:
    """The Markdown report ``NAME_report.md`` of a run: model, coefficients, accuracy, units
    and conversions, key numbers, ``files`` written and the stages with their keys."""
    scene = ctx.scene
    m = scene.model
    plan = ctx.plan
    lines = [f"# {scene.name}", "", scene.summary or "", "", *([f"- reproduces: {scene.figure} of the paper"]
                                                              if scene.figure not in ("", "none", "unidentified") else []),
             f"- scene file: `{scene.path}`", f"- computes: {scene.compute}",
             f"- model: **{m.kind}** — {m.detail} ({m.why})",
             f"- coefficients: {plan.coefficients}"
             + (f" ({plan.coefficients_source})" if plan.coefficients_source else ""),
             f"- accuracy: preset {scene.accuracy['preset']}; integration {scene.accuracy['accuracy'] or 'defaults'}",
             f"- rbcshear {__version__}, written {_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')}",
             "", "## Units", ""]
    lines += [f"- {k}: {v}" for k, v in units_used(scene).items()]
    lines += ["", "## Key numbers", ""]
    if scene.compute == "calibration_sensitivity":
        # lazy: the sensitivity module imports the mesh (≈ 0.3 s), which no other
        # report needs
        from pipeline.calibration.sensitivity import sensitivity_table
        lines += sensitivity_table({"rows": sensitivity_rows(ctx.results["sensitivity"])})
    elif scene.compute == "tank_treading":
        lines += tank_treading_tables(key_numbers(ctx))
    else:
        lines += (flow_report_lines(key_numbers(ctx), scene.compute) if scene.compute in FLOW_NUMBERS
                  else _md_numbers(key_numbers(ctx)))
    lines += figure_lines(scene.name, files) + ["", "## Files", ""] + [f"- `{f}`" for f in files]
    lines += ["", "## Stages", "", "| stage | cache key | why |", "|---|---|---|"]
    lines += [f"| {s.name} | `{s.key[:12]}` | {s.why} |" for s in plan.stages]
    return "\n".join(lines) + "\n"


__all__ = ["regime_labels", "staircase_numbers", "hysteresis_numbers", "key_numbers", "sensitivity_rows",
           "sensitivity_numbers", "calibration_choice", "coexistence", "report_text", "experiment_stages",
           "tank_treading_numbers", "tank_treading_tables", "PREDICTED"]
