"""Outputs of a scene: the results HDF5, the figures and the Markdown report.

:func:`write_outputs` writes, into a folder, for the scene NAME:

- ``NAME_results.h5``: every stage's result tree (group per stage; see
  :func:`pipeline.cache.write_tree`), with the scene, version and units as attributes;
- figures ``NAME_<what>.png/.pdf`` via :func:`pipeline.outputs.save_figure` (scene name
  and package version in their metadata);
- ``NAME_report.md``: a short report with the key numbers (:func:`key_numbers`);
- for trajectories, the time series as CSV (one file per run) and HDF5;
- ``NAME_scene.toml``: the scene as it was run.

Frequencies are rotations (changes of π) per unit γ̇t ("per γ̇") unless named ``_hz``
(per second, where γ̇ in s⁻¹ is known) or ``_per_tau``.
"""
from __future__ import annotations

import datetime as _dt
import math
from pathlib import Path

import numpy as np

REGIME_COLORS = {"TT": "#4477aa", "TB": "#ee6677", "1:1": "#228833", "locked": "#ccbb44",
                 "intermittent": "#aaaaaa", "failed": "#000000"}


# --- key numbers ----------------------------------------------------------------------
from pipeline.comparison import finite_or_none as _finite  # noqa: E402


def _labels(tree) -> np.ndarray:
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
    labels = _labels(tree).ravel()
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
    lu, ld = _labels(up).ravel(), _labels(down).ravel()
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
    scene = ctx.scene
    r = ctx.results
    c = scene.compute
    out: dict = {}
    if c == "trajectory":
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
            if "f_theta_hz" in run:
                item.update(shear_rate_per_s=_finite(pt.get("shear_rate_per_s")),
                            f_theta_hz=_finite(run["f_theta_hz"]), f_phi_hz=_finite(run["f_phi_hz"]))
            runs.append(item)
        out["runs"] = runs
        out["vary"] = r["trajectory"].get("vary")
    elif c in ("staircase", "phase_diagram"):
        sweeps = {n: t for n, t in r.items() if n.startswith("sweep") or n == "ks_closed_form"}
        for n, t in sweeps.items():
            out[n] = staircase_numbers(t) if c == "staircase" else {
                "shape": t["shape"], "regimes": {str(k): int(v) for k, v in zip(
                    *np.unique(_labels(t).ravel().astype(str), return_counts=True))}}
        if "sweep_up" in r and "sweep_down" in r and c == "staircase":
            out["hysteresis"] = hysteresis_numbers(r["sweep_up"], r["sweep_down"])
        if "transitions" in r:
            out["transitions"] = _transition_numbers(r["transitions"])
    elif c == "transitions":
        out = _transition_numbers(r["transitions"])
    elif c == "lock_window":
        w = r["lock_window"]["window"]
        out = {"ratio": f"{w['ratio'][0]}:{w['ratio'][1]}", "lower_U_e": w["lower"],
               "upper_U_e": w["upper"], "width": w["width"], "tol": w["tol"],
               "lower_entered_from": w["lower_entered_from"], "max_cycles": w["max_cycles"],
               "coexistence": _coexistence(w.get("coexistence")),
               "checks_passed": (w.get("checks") or {}).get("passed")}
    elif c == "return_map":
        out["maps"] = []
        for m in r["return_map"]["maps"].values():
            cl = m["classification"]
            cycles = m.get("cycles") or []
            out["maps"].append({"value": m["value"], "regime": cl.get("regime"),
                                "ratio": cl.get("ratio"),
                                "rotation_number": _finite(cl.get("rotation_number")),
                                "stable_cycles": sum(1 for cy in cycles if cy[1]),
                                "unstable_cycles": sum(1 for cy in cycles if not cy[1])})
    elif c == "calibration":
        t = r["calibration"]
        out["fits"] = {n: {"coefficients": f.get("coefficients"), "alpha13_range": f.get("alpha13_range"),
                           "rms_residual": f.get("rms_residual")} for n, f in t["fits"].items()}
        out["barrier"] = _barrier(t["coefficient_set"])
        summary = (t.get("calibration_parameters") or {}).get("summary") or {}
        zero = summary.get("quarter_turn_zero_force") if isinstance(summary, dict) else None
        if isinstance(zero, dict):
            out["quarter_turn_zero_force"] = {k: zero.get(k) for k in (
                "alpha13", "energy_muR0sq", "energy_J", "ratio_to_fixed_fits", "valid") if k in zero}
    elif c == "calibration_sensitivity":
        out.update(sensitivity_numbers(r["sensitivity"]))
    elif c == "comparison":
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


def _sensitivity_rows(t) -> list:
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
    rows = _sensitivity_rows(t)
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
        import json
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
    records of pipeline.comparison.compare or the arrays of the fallback."""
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
    from pipeline.units import shear_rate_per_s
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
            item["f_phi_hz"] = f * float(shear_rate_per_s(g, outer_viscosity))
        out.append(item)
    return out


def _coexistence(items):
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
    from pipeline.stages import coefficient_set_from_tree
    cs = coefficient_set_from_tree(cs_tree)
    a = np.linspace(-0.3, 0.5, 1601)
    f = cs.F1(a) + cs.F2(a)
    i = int(np.argmin(f))
    return {"min_F1_plus_F2_muR0sq": float(f[i]), "at_alpha13": float(a[i])}


# --- figures --------------------------------------------------------------------------
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _xlabel(tree, i=0) -> str:
    name = tree["axes"][i]
    units = tree["axis_units"][i]
    sym = {"U_e": r"$U_e$", "eta_eff": r"$\eta_{eff}^*$", "aspect": r"$L_2/L_1$",
           "shear_rate": r"$\dot\gamma^*$" if units == "reduced" else r"$\dot\gamma$ (s$^{-1}$)",
           "eta_in": r"$\eta_{in}^*$", "outer_viscosity": r"$\eta_0$ (mPa·s)"}
    return sym.get(name, name)


def _is_log(tree, i=0) -> bool:
    x = np.asarray(tree["coords"][tree["axes"][i]], dtype=float)
    if x.size < 3 or np.any(x <= 0):
        return False
    r = x[1:] / x[:-1]
    return bool(np.allclose(r, r[0], rtol=1e-6) and not np.allclose(np.diff(x), np.diff(x)[0], rtol=1e-6))


def _save(ctx, fig, folder: Path, what: str, written: list):
    from pipeline.outputs import save_figure
    plt = _plt()
    scene = ctx.scene
    label = f"{scene.name}: {scene.summary}" if scene.summary else scene.name
    files = save_figure(fig, folder / f"{scene.name}_{what}", label, tuple(scene.output["formats"]))
    plt.close(fig)
    written.extend(f.name for f in files)


def wrap_angle(a):
    """An angle (rad) reduced into [−π/2, π/2): the means of lifted angles are defined
    modulo π (the cell is symmetric under θ → θ + π, the membrane under φ → φ + π)."""
    return (np.asarray(a, dtype=float) + 0.5 * math.pi) % math.pi - 0.5 * math.pi


def _group(label: str) -> str:
    return label if label in REGIME_COLORS else "locked p:q"


def theta_fraction(tree) -> np.ndarray:
    """f_θ/(f_θ + f_φ): 0 in tank-treading, 1 in tumbling, p/(p+q) on a p:q plateau — the
    bounded form of the rotation number f_θ/f_φ (which diverges as f_φ → 0)."""
    ft = np.asarray(tree["f_theta"], dtype=float)
    fp = np.asarray(tree["f_phi"], dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(ft + fp > 0, ft / (ft + fp), np.nan)
    if "inferred" in tree:
        # points an adaptive sweep did not compute: the value follows from the regime
        inferred = np.asarray(tree["inferred"], dtype=bool).reshape(out.shape)
        regime = np.asarray(tree["regime"]).reshape(out.shape)
        p = np.asarray(tree["ratio_p"], dtype=float).reshape(out.shape)
        q = np.asarray(tree["ratio_q"], dtype=float).reshape(out.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            by_label = np.select([regime == 0, regime == 1, (regime == 2) & (p + q > 0)],
                                 [0.0, 1.0, p / (p + q)], np.nan)
        out = np.where(inferred, by_label, out)
    return out


def _regime_scatter(ax, x, y, labels, annotate=True):
    groups = np.array([_group(str(lab)) for lab in labels], dtype=object)
    for g in ("TT", "intermittent", "locked p:q", "1:1", "TB", "failed"):
        sel = groups == g
        if sel.any():
            color = REGIME_COLORS.get(g, REGIME_COLORS["locked"])
            ax.plot(x[sel], y[sel], ".", ms=4, color=color, label=g)
    if annotate:  # name the plateaus of at least 3 points
        i = 0
        while i < len(labels):
            j = i
            while j + 1 < len(labels) and labels[j + 1] == labels[i]:
                j += 1
            if ":" in str(labels[i]) and j - i >= 2 and np.isfinite(y[i]):
                ax.annotate(str(labels[i]), (0.5 * (x[i] + x[j]), y[i]), textcoords="offset points",
                            xytext=(0, 5), ha="center", fontsize=6)
            i = j + 1


def _fig_staircase_frequencies(ctx, folder, written, sweeps):
    plt = _plt()
    any_tree = next(iter(sweeps.values()))
    has_hz = np.isfinite(np.asarray(any_tree.get("f_phi_hz", [np.nan]), dtype=float)).any()
    fig, axes = plt.subplots(3 if has_hz else 2, 1, figsize=(7, 7.5 if has_hz else 5.5), sharex=True)
    for n, t in sweeps.items():
        x = np.asarray(t["coords"][t["axes"][0]], dtype=float)
        tag = "" if len(sweeps) == 1 else f" ({n.replace('sweep_', '')})"
        style = "--" if n.endswith("down") else "-"
        axes[0].plot(x, t["f_theta"], style, lw=1, label=r"$f_\theta/\dot\gamma$" + tag)
        axes[0].plot(x, t["f_phi"], style, lw=1, label=r"$f_\phi/\dot\gamma$" + tag)
        labels = _labels(t).ravel()
        _regime_scatter(axes[1], x, theta_fraction(t).ravel(), labels, annotate=len(sweeps) == 1)
        if has_hz:
            axes[2].plot(x, t["f_theta_hz"], style, lw=1, label=r"$f_\theta$ (Hz)" + tag)
            axes[2].plot(x, t["f_phi_hz"], style, lw=1, label=r"$f_\phi$ (Hz)" + tag)
    axes[0].set_ylabel("rotations per unit $\\dot\\gamma t$")
    axes[0].legend(fontsize=8)
    axes[1].set_ylabel(r"$f_\theta/(f_\theta+f_\phi)$")
    handles, labs = axes[1].get_legend_handles_labels()
    uniq = dict(zip(labs, handles))
    axes[1].legend(uniq.values(), uniq.keys(), fontsize=7, ncol=4)
    if has_hz:
        axes[2].set_ylabel("rotations per second (Hz)")
        axes[2].legend(fontsize=8)
    for ax in axes:
        if _is_log(any_tree):
            ax.set_xscale("log")
    axes[-1].set_xlabel(_xlabel(any_tree))
    axes[0].set_title(ctx.scene.summary or ctx.scene.name, fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "frequencies", written)


def _fig_rotation_number(ctx, folder, written, sweeps):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for n, t in sweeps.items():
        x = np.asarray(t["coords"][t["axes"][0]], dtype=float)
        _regime_scatter(ax, x, theta_fraction(t).ravel(), _labels(t).ravel(), annotate=len(sweeps) == 1)
    t = next(iter(sweeps.values()))
    if _is_log(t):
        ax.set_xscale("log")
    ax.set_xlabel(_xlabel(t))
    ax.set_ylabel(r"$f_\theta/(f_\theta+f_\phi)$ (0: TT, 1: TB, p/(p+q): p:q locked)")
    handles, labs = ax.get_legend_handles_labels()
    uniq = dict(zip(labs, handles))
    ax.legend(uniq.values(), uniq.keys(), fontsize=7, ncol=4)
    ax.set_title("Devil's staircase: plateaus are locked p:q states", fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "rotation_number", written)


def _transition_value(ctx, kind):
    t = ctx.results.get("transitions")
    if t is None:
        return None
    return _finite(np.atleast_1d(t[f"shear_rate_{kind}"])[0])


def _fig_swinging(ctx, folder, written, t):
    plt = _plt()
    g_tt = _transition_value(ctx, "tt")
    gstar = np.asarray(t["shear_rate"], dtype=float).ravel()
    tt = _labels(t).ravel() == "TT"
    s = t["swinging"]
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    xs = gstar / g_tt if g_tt else gstar
    for ax, key, title, log in ((axes[0, 0], "theta_mean", r"$\langle\theta\rangle$ (rad, mod π)", False),
                                (axes[0, 1], "theta_amplitude", r"$\theta$ peak-to-peak (rad)", True),
                                (axes[1, 0], "alpha13_mean", r"$\langle\alpha_{13}\rangle$", False),
                                (axes[1, 1], "alpha13_amplitude", r"$\alpha_{13}$ peak-to-peak", True)):
        y = np.asarray(s[key], dtype=float).ravel()
        ax.plot(xs[tt], (wrap_angle(y) if key == "theta_mean" else y)[tt], ".-")
        ax.set_xscale("log")
        if log:
            ax.set_yscale("log")
        ax.set_ylabel(title)
        ax.set_xlabel(r"$\dot\gamma^*/\dot\gamma^*_{tt}$" if g_tt else r"$\dot\gamma^*$")
    fig.suptitle(f"tank-treading: swinging (γ̇*_tt = {g_tt:.5g})" if g_tt else "tank-treading: swinging",
                 fontsize=10)
    fig.tight_layout()
    _save(ctx, fig, folder, "swinging", written)


def _fig_tumbling(ctx, folder, written, t):
    plt = _plt()
    g_tb = _transition_value(ctx, "tb")
    gstar = np.asarray(t["shear_rate"], dtype=float).ravel()
    tb = _labels(t).ravel() == "TB"
    s = t["swinging"]
    xs = gstar / g_tb if g_tb else gstar
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    panels = ((axes[0, 0], np.asarray(t["f_theta"]).ravel(), r"$f_\theta/\dot\gamma$ (tumbling)"),
              (axes[0, 1], wrap_angle(np.asarray(s["phi_mean"]).ravel()), r"$\langle\phi\rangle$ (rad, mod π)"),
              (axes[1, 0], np.asarray(s["phi_amplitude"]).ravel(), r"$\phi$ peak-to-peak (rad)"),
              (axes[1, 1], np.asarray(s["alpha13_amplitude"]).ravel(), r"$\alpha_{13}$ peak-to-peak"))
    for ax, y, title in panels:
        ax.plot(xs[tb], y[tb], ".-")
        ax.set_xscale("log")
        ax.set_ylabel(title)
        ax.set_xlabel(r"$\dot\gamma^*/\dot\gamma^*_{tb}$" if g_tb else r"$\dot\gamma^*$")
    fig.suptitle(f"tumbling statistics (γ̇*_tb = {g_tb:.5g})" if g_tb else "tumbling statistics", fontsize=10)
    fig.tight_layout()
    _save(ctx, fig, folder, "tumbling", written)


def _fig_phase_lag(ctx, folder, written, t):
    plt = _plt()
    gstar = np.asarray(t["shear_rate"], dtype=float).ravel()
    tt = _labels(t).ravel() == "TT"
    s = t["swinging"]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(gstar[tt], np.asarray(s["t_delta_max"]).ravel()[tt], ".-",
            label=r"$t_\Delta^{max}/T_{tt}$ = t(α13 max) − t(θ max)")
    ax.plot(gstar[tt], np.asarray(s["t_delta_min"]).ravel()[tt], ".-",
            label=r"$t_\Delta^{min}/T_{tt}$")
    ax.axhline(0.25, color="0.6", lw=0.8, ls=":")
    ax.set_xscale("log")
    ax.set_xlabel(r"$\dot\gamma^*$")
    ax.set_ylabel("phase lag (fraction of the TT period)")
    ax.legend(fontsize=8)
    ax.set_title("lag between α13 and θ in tank-treading", fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "phase_lag", written)


def _fig_branches(ctx, folder, written, sweeps):
    plt = _plt()
    fig, axes = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for n, t in sweeps.items():
        x = np.asarray(t["coords"][t["axes"][0]], dtype=float)
        lab = n.replace("sweep_", "").replace("sweep", "sweep")
        mk = "^" if n.endswith("up") else "v" if n.endswith("down") else "."
        axes[0].plot(x, theta_fraction(t).ravel(), mk, ms=3, label=lab)
        locked = (np.asarray(t["regime"]).ravel() == 2) & (np.asarray(t["ratio_p"]).ravel() == 1) \
            & (np.asarray(t["ratio_q"]).ravel() == 1)
        axes[1].plot(x[locked], np.asarray(t["section_phi"]).ravel()[locked], mk, ms=3, label=lab)
    axes[0].set_ylabel(r"$f_\theta/(f_\theta+f_\phi)$")
    axes[1].set_ylabel(r"$\phi$ at $\theta=\pi/2$ (mod π), 1:1 locked")
    axes[1].set_xlabel(_xlabel(next(iter(sweeps.values()))))
    for ax in axes:
        ax.legend(fontsize=8)
    axes[0].set_title("increasing and decreasing sweeps (continuation): hysteresis where they differ",
                      fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "branches", written)


def _fig_regime_map(ctx, folder, written, name, t):
    plt = _plt()
    from matplotlib.colors import ListedColormap
    labels = _labels(t).astype(str)
    # the most frequent locked ratios get their own colour; the rest are "other p:q"
    locked, counts = np.unique([x for x in labels.ravel() if ":" in x and x != "1:1"],
                               return_counts=True)
    keep = set(locked[np.argsort(-counts)][:6].tolist()) | {"1:1"}
    labels = np.where(np.char.find(labels, ":") >= 0,
                      np.where(np.isin(labels, list(keep)), labels, "other p:q"), labels)
    order = ["TT", "TB", "intermittent", "1:1"]
    present = set(labels.ravel().tolist())
    cats = [c for c in order if c in present] + sorted(
        (c for c in present if c not in order and c != "other p:q"),
        key=lambda r: tuple(int(v) for v in r.split(":"))) + \
        (["other p:q"] if "other p:q" in present else []) + (["failed"] if "failed" in present else [])
    index = {c: i for i, c in enumerate(cats)}
    grid = np.vectorize(index.get)(labels).astype(float)
    pool = ["#ccbb44", "#aa3377", "#66ccee", "#bbbbbb", "#994f00", "#332288"]
    colors, k = [], 0
    for c in cats:
        if c in REGIME_COLORS and c != "locked":
            colors.append(REGIME_COLORS[c])
        elif c == "other p:q":
            colors.append("#dddd88")
        else:
            colors.append(pool[k % len(pool)])
            k += 1
    x = np.asarray(t["coords"][t["axes"][0]], dtype=float)
    y = np.asarray(t["coords"][t["axes"][1]], dtype=float)
    fig, ax = plt.subplots(figsize=(7, 5))
    ax.pcolormesh(x, y, grid.T, cmap=ListedColormap(colors), vmin=-0.5, vmax=len(cats) - 0.5,
                  shading="nearest")
    from matplotlib.patches import Patch
    ax.legend([Patch(color=colors[i]) for i in range(len(cats))], cats, fontsize=7, ncol=4,
              loc="upper center", bbox_to_anchor=(0.5, -0.15))
    if _is_log(t, 0):
        ax.set_xscale("log")
    if _is_log(t, 1):
        ax.set_yscale("log")
    ax.set_xlabel(_xlabel(t, 0))
    ax.set_ylabel(_xlabel(t, 1))
    ax.set_title(ctx.scene.summary or ctx.scene.name, fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "regimes" if name in ("sweep", "ks_closed_form") else f"regimes_{name}", written)


def _fig_map_values(ctx, folder, written, name, t, key, label, what):
    plt = _plt()
    x = np.asarray(t["coords"][t["axes"][0]], dtype=float)
    y = np.asarray(t["coords"][t["axes"][1]], dtype=float)
    fig, ax = plt.subplots(figsize=(7, 5))
    values = theta_fraction(t) if key == "theta_fraction" else np.asarray(t[key], dtype=float)
    mesh = ax.pcolormesh(x, y, values.T, shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=label)
    if _is_log(t, 0):
        ax.set_xscale("log")
    if _is_log(t, 1):
        ax.set_yscale("log")
    ax.set_xlabel(_xlabel(t, 0))
    ax.set_ylabel(_xlabel(t, 1))
    fig.tight_layout()
    _save(ctx, fig, folder, what if name in ("sweep", "ks_closed_form") else f"{what}_{name}", written)


def _fig_trajectories(ctx, folder, written):
    plt = _plt()
    runs = list(ctx.results["trajectory"]["runs"].values())
    deformable = ctx.scene.model.kind == "deformable"
    fig, axes = plt.subplots(len(runs), 2, figsize=(10, 2.6 * len(runs)), squeeze=False,
                             gridspec_kw={"width_ratios": [2.2, 1]})
    vary = ctx.results["trajectory"].get("vary")
    for row, run in zip(axes, runs):
        cl = run["classification"]
        head = f"{vary} = {run['value']:g}: " if vary else ""
        head += str(cl.get("regime")) + (f" {cl['ratio'][0]}:{cl['ratio'][1]}" if cl.get("ratio") else "")
        t = np.asarray(run["t"])
        row[0].plot(t, run["theta"], lw=0.8, label=r"$\theta$")
        row[0].plot(t, run["phi"], lw=0.8, label=r"$\phi$")
        if deformable:
            tw = row[0].twinx()
            tw.plot(t, run["alpha13"], lw=0.8, color="C2", label=r"$\alpha_{13}$")
            tw.set_ylabel(r"$\alpha_{13}$", color="C2")
        row[0].set_ylabel("angle (rad)")
        row[0].set_title(head, fontsize=9)
        row[0].legend(fontsize=7, loc="lower left")
        wrap = lambda a: (np.asarray(a) + 0.5 * math.pi) % math.pi - 0.5 * math.pi  # noqa: E731
        row[1].plot(wrap(run["phi"]), wrap(run["theta"]), ",", alpha=0.6)
        row[1].set_xlabel(r"$\phi$ mod π")
        row[1].set_ylabel(r"$\theta$ mod π")
        row[1].set_xlim(-0.5 * math.pi, 0.5 * math.pi)
        row[1].set_ylim(-0.5 * math.pi, 0.5 * math.pi)
    axes[-1][0].set_xlabel(r"$\tilde t = \dot\gamma t$")
    fig.tight_layout()
    _save(ctx, fig, folder, "trajectories", written)


def _export_trajectories(ctx, folder, written):
    from pipeline.cache import write_tree
    from pipeline.outputs import atomic_path
    tree = ctx.results["trajectory"]
    name = ctx.scene.name
    for i, run in enumerate(tree["runs"].values()):
        cols = {"t_reduced": run["t"], "theta_rad": run["theta"], "phi_rad": run["phi"],
                "alpha13": run["alpha13"]}
        if "t_seconds" in run:
            cols = {"t_reduced": run["t"], "t_s": run["t_seconds"], **{k: v for k, v in cols.items() if k != "t_reduced"}}
        if "csv" in ctx.scene.task["export"]:
            target = folder / f"{name}_trajectory_{i}.csv"
            with atomic_path(target) as tmp:
                header = (f"# rbcshear trajectory; scene {name}; {tree.get('vary') or 'point'}"
                          f" = {run.get('value')}; t_reduced = γ̇t; angles in rad\n")
                arr = np.column_stack([np.asarray(v, dtype=float) for v in cols.values()])
                with open(tmp, "w") as fh:
                    fh.write(header)
                    fh.write(",".join(cols) + "\n")
                    np.savetxt(fh, arr, delimiter=",", fmt="%.12g")
            written.append(target.name)
    if "hdf5" in ctx.scene.task["export"]:
        target = folder / f"{name}_trajectories.h5"
        with atomic_path(target) as tmp:
            write_tree(tmp, {"runs": tree["runs"], "units": {"t": "1/γ̇", "t_seconds": "s",
                                                             "theta": "rad", "phi": "rad"}})
        written.append(target.name)


def _fig_window(ctx, folder, written):
    plt = _plt()
    w = ctx.results["lock_window"]["window"]
    t = ctx.results.get("sweep")
    fig, ax = plt.subplots(figsize=(7, 4))
    if t is not None:
        x = np.asarray(t["coords"]["U_e"], dtype=float)
        _regime_scatter(ax, x, theta_fraction(t).ravel(), _labels(t).ravel())
    for edge in (w["lower"], w["upper"]):
        ax.axvline(edge, color="k", lw=0.8, ls="--")
    for c in _coexistence(w.get("coexistence")):
        ax.axvspan(c["from"], c["to"], color="C1", alpha=0.3, label="two stable cycles")
    ax.set_xlabel(r"$U_e$")
    ax.set_ylabel(r"$f_\theta/(f_\theta+f_\phi)$")
    p, q = w["ratio"]
    ax.set_title(f"{p}:{q} window: U_e ∈ [{w['lower']:.7g}, {w['upper']:.7g}] (saddle-nodes)", fontsize=9)
    handles, labs = ax.get_legend_handles_labels()
    uniq = dict(zip(labs, handles))
    if uniq:
        ax.legend(uniq.values(), uniq.keys(), fontsize=7, ncol=3)
    fig.tight_layout()
    _save(ctx, fig, folder, "window", written)


def _fig_return_map(ctx, folder, written):
    plt = _plt()
    tree = ctx.results["return_map"]
    p, q = tree["ratio"]
    maps = list(tree["maps"].values())
    fig, axes = plt.subplots(1, len(maps), figsize=(4 * len(maps), 4), squeeze=False)
    for ax, m in zip(axes[0], maps):
        if "next" in m:
            ax.plot(m["start"], np.asarray(m["next"]) + q * math.pi, "-", lw=1.2,
                    label=rf"$\phi_{{n+{p}}}+{q}\pi$ (exact map)")
        orbit = np.asarray(m["orbit_phi"], dtype=float)
        if orbit.size > p:
            x0 = orbit[:-p] % math.pi
            ax.plot(x0, x0 + (orbit[p:] - orbit[:-p] + q * math.pi), ".", ms=2, alpha=0.7,
                    label="orbit")
        ax.plot([0, math.pi], [0, math.pi], color="0.5", lw=0.8, label="cycles: on the diagonal")
        for cy in m.get("cycles") or []:
            ax.plot(cy[0], cy[0], "o", ms=5, mfc="k" if cy[1] else "w", mec="k")
        cl = m["classification"]
        reg = str(cl.get("regime")) + (f" {cl['ratio'][0]}:{cl['ratio'][1]}" if cl.get("ratio") else "")
        ax.set_title(f"{tree['vary']} = {m['value']:g}: {reg}", fontsize=9)
        ax.set_xlabel(r"$\phi_n$ at $\theta = \pi/2$ (mod π)")
        ax.set_xlim(0, math.pi)
    axes[0][0].set_ylabel(rf"$\phi_{{n+{p}}} + {q}\pi$")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    _save(ctx, fig, folder, "return_map", written)


def _coefficient_curves(cs_trees: dict, a: np.ndarray) -> dict:
    from pipeline.stages import coefficient_set_from_tree
    return {label: {n: f(a) for n, f in coefficient_set_from_tree(t).functions().items()}
            for label, t in cs_trees.items()}


def _fig_coefficients(ctx, folder, written, cs_trees: dict, data=None):
    plt = _plt()
    a = np.linspace(-0.2, 0.6, 401)
    curves = _coefficient_curves(cs_trees, a)
    fig, axes = plt.subplots(1, 5, figsize=(17, 3.4))
    titles = {"F1": r"$F_1^*$ ($\mu R_0^2$)", "F2": r"$F_2^*$ ($\mu R_0^2$)",
              "alpha12": r"$\alpha_{12}$", "f2": r"$f_2$", "f3": r"$f_3$"}
    for ax, n in zip(axes, ("F1", "F2", "alpha12", "f2", "f3")):
        for i, (label, fns) in enumerate(curves.items()):
            ax.plot(a, fns[n], "-" if label != "fixed_fits" else "--", color=f"C{i}", label=label)
            rng = cs_trees[label].get("alpha13_range")
            if rng:  # the α13 range the set was fitted on
                for edge in rng:
                    ax.axvline(edge, color=f"C{i}", lw=0.6, ls=":")
        ax.set_title(titles[n], fontsize=9)
        ax.set_xlabel(r"$\alpha_{13}$")
    if data:
        for fam, key, ax in (("phi0", "energy_muR0sq", axes[0]),):
            d = data.get(fam, {})
            if "alpha13" in d and key in d:
                ax.plot(d["alpha13"], d[key], "k.", ms=3, label="mesh, φ = 0")
    axes[0].legend(fontsize=7)
    fig.suptitle("coefficient functions (dotted: the α13 range each set was fitted on)", fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "coefficients", written)


def _fig_comparison_curves(ctx, folder, written):
    plt = _plt()
    sweeps = {n.replace("sweep_", ""): t for n, t in ctx.results.items() if n.startswith("sweep_")}
    if not sweeps:
        return
    res = ctx.results["comparison"]["result"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    for i, (label, t) in enumerate(sweeps.items()):
        g = np.asarray(t["coords"]["shear_rate"], dtype=float)
        color = f"C{i}"
        axes[0].plot(g, t["f_theta"], "-", color=color, label=rf"$f_\theta$ {label}")
        axes[0].plot(g, t["f_phi"], "--", color=color, label=rf"$f_\phi$ {label}")
        tt = _labels(t).ravel() == "TT"
        axes[1].plot(g[tt], np.asarray(t["swinging"]["theta_amplitude"]).ravel()[tt], "-", color=color,
                     label=rf"$\theta$ p-p {label}")
        axes[1].plot(g[tt], np.asarray(t["swinging"]["alpha13_amplitude"]).ravel()[tt], "--",
                     color=color, label=rf"$\alpha_{{13}}$ p-p {label}")
        e = res.get(label, {})
        for k, ls in (("shear_rate_tb", ":"), ("shear_rate_tt", "-.")):
            v = _finite(e.get(k))
            if v:
                for ax in axes:
                    ax.axvline(v, color=color, lw=0.8, ls=ls)
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel(r"$\dot\gamma^*$")
        ax.legend(fontsize=7)
    axes[1].set_yscale("log")
    axes[0].set_ylabel("rotations per unit $\\dot\\gamma t$")
    axes[1].set_ylabel("peak-to-peak amplitude")
    axes[0].set_title("frequencies (dotted: γ̇*_tb, dash-dot: γ̇*_tt)", fontsize=9)
    axes[1].set_title("swinging in tank-treading", fontsize=9)
    fig.tight_layout()
    _save(ctx, fig, folder, "frequencies", written)


def _fig_transitions(ctx, folder, written):
    t = ctx.results["transitions"]
    if len(np.atleast_1d(t["eta_in"])) < 2:
        return
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.errorbar(t["eta_in"], t["shear_rate_tb"], yerr=t["uncertainty_tb"], fmt="o-",
                label=r"$\dot\gamma^*_{tb}$ (largest TB)")
    ax.errorbar(t["eta_in"], t["shear_rate_tt"], yerr=t["uncertainty_tt"], fmt="s-",
                label=r"$\dot\gamma^*_{tt}$ (smallest TT)")
    ax.set_xlabel(r"$\eta_{in}^*$")
    ax.set_ylabel(r"$\dot\gamma^*$")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(ctx, fig, folder, "transitions", written)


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
    from pipeline import __version__
    from pipeline.scenes import units_used
    scene = ctx.scene
    m = scene.model
    plan = ctx.plan
    lines = [f"# {scene.name}", "", scene.summary or "", "",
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
        from pipeline.calibration_sensitivity import sensitivity_table
        lines += sensitivity_table({"rows": _sensitivity_rows(ctx.results["sensitivity"])})
    else:
        lines += _md_numbers(key_numbers(ctx))
    lines += ["", "## Files", ""] + [f"- `{f}`" for f in files]
    lines += ["", "## Stages", "", "| stage | cache key | why |", "|---|---|---|"]
    lines += [f"| {s.name} | `{s.key[:12]}` | {s.why} |" for s in plan.stages]
    return "\n".join(lines) + "\n"


def write_outputs(ctx, folder: Path) -> list[str]:
    """Write every output of the scene into ``folder``; returns the file names."""
    from pipeline import __version__
    from pipeline.cache import write_tree
    from pipeline.outputs import atomic_path
    from pipeline.scenes import units_used
    scene = ctx.scene
    name = scene.name
    written: list[str] = []
    r = ctx.results
    c = scene.compute
    plots = scene.output["plots"]
    if c == "trajectory":
        _fig_trajectories(ctx, folder, written)
        _export_trajectories(ctx, folder, written)
    elif c == "staircase":
        sweeps = {n: t for n, t in r.items() if n.startswith("sweep") or n == "ks_closed_form"}
        main = next(iter(sweeps.values()))
        if "frequencies" in plots:
            _fig_staircase_frequencies(ctx, folder, written, sweeps)
        if "rotation_number" in plots:
            _fig_rotation_number(ctx, folder, written, sweeps)
        if "swinging" in plots:
            _fig_swinging(ctx, folder, written, main)
        if "tumbling" in plots:
            _fig_tumbling(ctx, folder, written, main)
        if "phase_lag" in plots:
            _fig_phase_lag(ctx, folder, written, main)
        if "branches" in plots:
            _fig_branches(ctx, folder, written, sweeps)
    elif c == "phase_diagram":
        for n, t in r.items():
            if not (n.startswith("sweep") or n == "ks_closed_form"):
                continue
            if "regimes" in plots:
                _fig_regime_map(ctx, folder, written, n, t)
            if "rotation_number" in plots:
                _fig_map_values(ctx, folder, written, n, t, "theta_fraction",
                                r"$f_\theta/(f_\theta+f_\phi)$ (0: TT, 1: TB)", "rotation_number")
            if "frequencies" in plots:
                _fig_map_values(ctx, folder, written, n, t, "f_theta",
                                r"$f_\theta/\dot\gamma$", "f_theta")
    elif c == "transitions":
        _fig_transitions(ctx, folder, written)
    elif c == "lock_window":
        _fig_window(ctx, folder, written)
    elif c == "return_map":
        _fig_return_map(ctx, folder, written)
    elif c == "calibration":
        t = r["calibration"]
        _fig_coefficients(ctx, folder, written, {"calibrated": t["coefficient_set"],
                                                 "fixed_fits": _fixed_fits_tree()},
                          data=t.get("equilibria"))
        entry = ctx.entries.get("calibration")
        if entry is not None and entry.file("potentials.h5").is_file():
            import shutil
            target = folder / f"calibration_N{t['parameters']['n_vertices']}.h5"
            shutil.copyfile(entry.file("potentials.h5"), target)
            written.append(target.name)
    elif c == "calibration_sensitivity":
        _fig_sensitivity(ctx, folder, written, r["sensitivity"])
    elif c == "comparison":
        _fig_coefficients(ctx, folder, written, r["comparison"]["coefficients"])
        _fig_comparison_curves(ctx, folder, written)
    # results, scene, report
    results = {n: t for n, t in r.items() if n != "outputs"}
    target = folder / f"{name}_results.h5"
    with atomic_path(target) as tmp:
        write_tree(tmp, {"scene": name, "summary": scene.summary, "compute": c,
                         "model": scene.model.kind, "rbcshear_version": __version__,
                         "units": units_used(scene), "stages": results})
    written.append(target.name)
    target = folder / f"{name}_scene.toml"
    with atomic_path(target) as tmp:
        tmp.write_text(scene.text)
    written.append(target.name)
    if scene.output["report"]:
        target = folder / f"{name}_report.md"
        text = report_text(ctx, written + [target.name])
        with atomic_path(target) as tmp:
            tmp.write_text(text)
        written.append(target.name)
    return written


def _fig_sensitivity(ctx, folder, written, t):
    """γ̇*_tb / γ̇*_tb(fixed fits) of every variant, one marker per F2 construction, with
    the ±10 % band: how far each choice moves the calibrated transition."""
    plt = _plt()
    rows = _sensitivity_rows(t)
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    markers = {"tangent": "o", "window": "s", "full": "^"}
    fig, ax = plt.subplots(figsize=(7.0, 3.8))
    ax.axhspan(0.9, 1.1, color="0.9", label="within 10 % of the fixed fits")
    ax.axhline(1.0, color="0.4", lw=0.8)
    for c, m in markers.items():
        pts = [(variants.index(r["variant"]), r["ratio_tb"]) for r in rows
               if r["construction"] == c and r.get("ratio_tb") is not None]
        if pts:
            x, y = zip(*pts)
            ax.plot(x, y, m, ms=6, label=f"F2 {c}")
    ax.set_xticks(range(len(variants)), variants, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(r"$\dot\gamma^*_{tb}$ / fixed fits'")
    ax.set_title(f"calibration sensitivity (mesh preset {t.get('preset')})", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    _save(ctx, fig, folder, "sensitivity", written)


def _fixed_fits_tree():
    from pipeline.stages import coefficient_set_tree
    from reduced_model.coefficients import FIXED_FITS
    return coefficient_set_tree(FIXED_FITS)


__all__ = ["write_outputs", "key_numbers", "report_text", "staircase_numbers",
           "hysteresis_numbers"]
