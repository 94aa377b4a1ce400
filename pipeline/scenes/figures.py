"""The figures of a scene, drawn from its stages' result trees: :func:`draw_figures` picks
those the compute kind and ``output.plots`` ask for; each ``_fig_*`` draws one and saves it
with :func:`pipeline.outputs.save_figure` (PNG/PDF/SVG with the scene and version in the
metadata) as ``NAME_<what>.<format>``.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline.calibration.comparison import finite_or_none as _finite
from pipeline.results import coefficient_set_from_tree, coefficient_set_tree
from pipeline.scenes.figure_style import regime_scatter, save_scene_figure, theta_fraction, wrap_angle
from pipeline.scenes.figures_experiments import fig_population, fig_tank_treading, fig_thresholds
from pipeline.scenes.figures_flow import FLOW_FIGURES
from pipeline.scenes.figures_paper import fig_effective_force, fig_phase_lag_scene
from pipeline.scenes.figures_sweeps import (fig_branches, fig_map_values, fig_phase_lag, fig_regime_map,
                                            fig_rotation_number, fig_staircase_frequencies, fig_swinging,
                                            fig_tumbling)
from pipeline.scenes.report import coexistence, regime_labels, sensitivity_rows
from reduced_model.coefficients import FIXED_FITS
from pipeline.outputs import new_figure


def _wrapped_line(x, y):
    """x, y reduced mod π into [−π/2, π/2), with NaN where either wraps, so a line drawn
    through them has no streaks across the panel."""
    wx, wy = (wrap_angle(v) for v in (x, y))
    jump = np.flatnonzero((np.abs(np.diff(wx)) > 0.5 * math.pi) | (np.abs(np.diff(wy)) > 0.5 * math.pi)) + 1
    return np.insert(wx, jump, np.nan), np.insert(wy, jump, np.nan)


def _fig_trajectories(ctx, folder, written):
    runs = list(ctx.results["trajectory"]["runs"].values())
    deformable = ctx.scene.model.kind == "deformable"
    fig, axes = new_figure(len(runs), 2, figsize=(10, 2.6 * len(runs)), squeeze=False,
                             gridspec_kw={"width_ratios": [2.2, 1]})
    vary = ctx.results["trajectory"].get("vary")
    t_transient = float(ctx.scene.accuracy["accuracy"].get("t_transient", 0.0))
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
        settled = t >= min(t_transient, 0.5 * t[-1])
        row[1].plot(*_wrapped_line(np.asarray(run["phi"])[settled], np.asarray(run["theta"])[settled]), lw=0.7)
        row[1].set_title(f"after the transient (t̃ ≥ {t[settled][0]:.3g})", fontsize=8)
        row[1].set_xlabel(r"$\phi$ mod π")
        row[1].set_ylabel(r"$\theta$ mod π")
        row[1].set_xlim(-0.5 * math.pi, 0.5 * math.pi)
        row[1].set_ylim(-0.5 * math.pi, 0.5 * math.pi)
    axes[-1][0].set_xlabel(r"$\tilde t = \dot\gamma t$")
    fig.tight_layout()
    save_scene_figure(ctx, fig, folder, "trajectories", written)


def _fig_window(ctx, folder, written):
    w = ctx.results["lock_window"]["window"]
    t = ctx.results.get("sweep")
    fig, ax = new_figure(figsize=(7, 4))
    if t is not None:
        x = np.asarray(t["coords"]["U_e"], dtype=float)
        regime_scatter(ax, x, theta_fraction(t).ravel(), regime_labels(t).ravel())
    for edge in (w["lower"], w["upper"]):
        ax.axvline(edge, color="k", lw=0.8, ls="--")
    for c in coexistence(w.get("coexistence")):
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
    save_scene_figure(ctx, fig, folder, "window", written)


def _fig_return_map(ctx, folder, written):
    tree = ctx.results["return_map"]
    p, q = tree["ratio"]
    maps = list(tree["maps"].values())
    fig, axes = new_figure(1, len(maps), figsize=(4 * len(maps), 4), squeeze=False)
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
    save_scene_figure(ctx, fig, folder, "return_map", written)


def _coefficient_curves(cs_trees: dict, a: np.ndarray) -> dict:
    return {label: {n: f(a) for n, f in coefficient_set_from_tree(t).functions().items()}
            for label, t in cs_trees.items()}


#: the mesh data each coefficient function is fitted to: (family, column)
_MESH_DATA = {"F1": ("phi0", "energy_muR0sq"), "F2": ("phi90", "F2_data_muR0sq"), "alpha12": ("phi0", "alpha12"),
              "f2": ("phi0", "f2_direct"), "f3": ("phi0", "f3_direct")}
_SET_WORDS = {"calibrated": "calibrated", "fixed_fits": "fixed fits"}


def _fig_coefficients(ctx, folder, written, cs_trees: dict, fits=None, equilibria=None):
    """The five coefficient functions of each set. A calibrated function is drawn only over
    the α13 range where it holds (within its tolerance of its data; the ends dotted), the
    mesh states it was fitted to filled and the others open, so the data beyond a fit's
    range stay visible; the fixed fits (spec 1.3) over the whole axis, dashed."""
    a = np.linspace(-0.2, 0.6, 401)
    curves = _coefficient_curves(cs_trees, a)
    fig, axes = new_figure(1, 5, figsize=(17, 3.9))
    titles = {"F1": r"$F_1^*$ ($\mu R_0^2$)", "F2": r"$F_2^*$ ($\mu R_0^2$)",
              "alpha12": r"$\alpha_{12}$ (1)", "f2": r"$f_2$ (1)", "f3": r"$f_3$ (1)"}
    for ax, n in zip(axes, ("F1", "F2", "alpha12", "f2", "f3")):
        for i, (label, fns) in enumerate(curves.items()):
            fit = (fits or {}).get(n) if label != "fixed_fits" else None
            rng = fit["alpha13_range"] if fit else (None if label == "fixed_fits"
                                                    else cs_trees[label].get("alpha13_range"))
            inside = np.ones_like(a, dtype=bool) if not rng else (a >= rng[0]) & (a <= rng[1])
            y = np.where(inside, fns[n], np.nan)
            ax.plot(a, y, "-" if label != "fixed_fits" else "--", color=f"C{i}",
                    label=_SET_WORDS.get(label, label) + (" (where it holds)" if rng else ""))
            for edge in rng or ():
                ax.axvline(edge, color=f"C{i}", lw=0.6, ls=":")
        _mesh_points(ax, n, equilibria)
        ax.set_title(titles[n], fontsize=9)
        ax.set_xlabel(r"$\alpha_{13}$ (1)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle("coefficient functions; a calibrated function is drawn where it holds (dotted: its ends); "
                 "points: the mesh states (filled: fitted, open: not)", fontsize=9)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    save_scene_figure(ctx, fig, folder, "coefficients", written)


def _mesh_points(ax, name: str, equilibria) -> None:
    fam, column = _MESH_DATA[name]
    d = (equilibria or {}).get(fam, {})
    if "alpha13" not in d or column not in d:
        return
    x, y = np.asarray(d["alpha13"], dtype=float), np.asarray(d[column], dtype=float)
    used = np.asarray(d.get("fitted", np.ones_like(x)), dtype=bool)
    ok = np.isfinite(x) & np.isfinite(y)
    what = "F(a, π/2) − F(a, 0)" if name == "F2" else f"mesh ({'φ = 0' if fam == 'phi0' else 'φ = π/2'})"
    ax.plot(x[ok & used], y[ok & used], "k.", ms=4, label=what)
    ax.plot(x[ok & ~used], y[ok & ~used], "o", mfc="none", mec="0.5", ms=3, label="mesh, not fitted")
    if name == "F2":
        ax.legend(fontsize=6)


def _fig_comparison_curves(ctx, folder, written):
    sweeps = {n.replace("sweep_", ""): t for n, t in ctx.results.items() if n.startswith("sweep_")}
    if not sweeps:
        return
    res = ctx.results["comparison"]["result"]
    fig, axes = new_figure(1, 2, figsize=(12, 4))
    for i, (label, t) in enumerate(sweeps.items()):
        g = np.asarray(t["coords"]["shear_rate"], dtype=float)
        color = f"C{i}"
        axes[0].plot(g, t["f_theta"], "-", color=color, label=rf"$f_\theta$ {label}")
        axes[0].plot(g, t["f_phi"], "--", color=color, label=rf"$f_\phi$ {label}")
        tt = regime_labels(t).ravel() == "TT"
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
    axes[0].set_ylabel("half-turns (changes of $\\pi$) per unit $\\dot\\gamma t$")
    axes[1].set_ylabel("peak-to-peak amplitude")
    axes[0].set_title("frequencies (dotted: γ̇*_tb, dash-dot: γ̇*_tt)", fontsize=9)
    axes[1].set_title("swinging in tank-treading", fontsize=9)
    fig.tight_layout()
    save_scene_figure(ctx, fig, folder, "frequencies", written)


def _fig_transitions(ctx, folder, written):
    t = ctx.results["transitions"]
    if len(np.atleast_1d(t["eta_in"])) < 2:
        return
    fig, ax = new_figure(figsize=(6, 4))
    ax.errorbar(t["eta_in"], t["shear_rate_tb"], yerr=t["uncertainty_tb"], fmt="o-",
                label=r"$\dot\gamma^*_{tb}$ (largest TB)")
    ax.errorbar(t["eta_in"], t["shear_rate_tt"], yerr=t["uncertainty_tt"], fmt="s-",
                label=r"$\dot\gamma^*_{tt}$ (smallest TT)")
    ax.set_xlabel(r"$\eta_{in}^*$")
    ax.set_ylabel(r"$\dot\gamma^*$")
    # the transitions span decades as η_in* grows: log axes keep every value readable
    values = np.concatenate([np.ravel(np.asarray(t[k], dtype=float)) for k in ("shear_rate_tb", "shear_rate_tt")])
    values = values[np.isfinite(values) & (values > 0)]
    if values.size and values.max() > 10 * values.min():
        ax.set_yscale("log")
    eta = np.asarray(t["eta_in"], dtype=float)
    if eta.min() > 0 and eta.max() > 5 * eta.min():
        ax.set_xscale("log")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_scene_figure(ctx, fig, folder, "transitions", written)


def _fig_sensitivity(ctx, folder, written, t):
    """γ̇*_tb / γ̇*_tb(fixed fits) of every variant, one marker per F2 construction, with
    the ±10 % band: how far each choice moves the calibrated transition."""
    rows = sensitivity_rows(t)
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    markers = {"window": "s", "force": "D", "tangent": "o", "full": "^"}
    fig, ax = new_figure(figsize=(7.0, 3.8))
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
    save_scene_figure(ctx, fig, folder, "sensitivity", written)


def _fixed_fits_tree():
    return coefficient_set_tree(FIXED_FITS)


def draw_figures(ctx, folder: Path, written: list) -> None:
    """Every figure the scene asks for (its compute kind and ``output.plots``), into
    ``folder``; the file names are appended to ``written``."""
    r = ctx.results
    c = ctx.scene.compute
    plots = ctx.scene.output["plots"]
    if c == "trajectory":
        _fig_trajectories(ctx, folder, written)
    elif c == "staircase":
        sweeps = {n: t for n, t in r.items() if n.startswith("sweep") or n == "ks_closed_form"}
        main = next(iter(sweeps.values()))
        if "frequencies" in plots:
            fig_staircase_frequencies(ctx, folder, written, sweeps)
        if "rotation_number" in plots:
            fig_rotation_number(ctx, folder, written, sweeps)
        if "swinging" in plots:
            fig_swinging(ctx, folder, written, main)
        if "tumbling" in plots:
            fig_tumbling(ctx, folder, written, main)
        if "phase_lag" in plots:
            fig_phase_lag(ctx, folder, written, main)
        if "branches" in plots:
            fig_branches(ctx, folder, written, sweeps)
    elif c == "phase_diagram":
        for n, t in r.items():
            if not (n.startswith("sweep") or n == "ks_closed_form"):
                continue
            if "regimes" in plots:
                fig_regime_map(ctx, folder, written, n, t)
            if "rotation_number" in plots:
                fig_map_values(ctx, folder, written, n, t, "theta_fraction",
                                r"$f_\theta/(f_\theta+f_\phi)$ (0: TT, 1: TB)", "rotation_number")
            if "frequencies" in plots:
                fig_map_values(ctx, folder, written, n, t, "f_theta",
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
                          fits=t.get("fits"), equilibria=t.get("equilibria"))
    elif c == "calibration_sensitivity":
        _fig_sensitivity(ctx, folder, written, r["sensitivity"])
    elif c == "comparison":
        source = r.get("potentials") or r.get("calibration") or {}
        _fig_coefficients(ctx, folder, written, r["comparison"]["coefficients"], fits=source.get("fits"),
                          equilibria=source.get("equilibria"))
        _fig_comparison_curves(ctx, folder, written)
    elif c == "thresholds":
        fig_thresholds(ctx, folder, written)
    elif c == "tank_treading":
        fig_tank_treading(ctx, folder, written)
    elif c == "population":
        fig_population(ctx, folder, written)
    elif c == "effective_force":
        fig_effective_force(ctx, folder, written)
    elif c == "phase_lag":
        fig_phase_lag_scene(ctx, folder, written)
    elif c in FLOW_FIGURES:
        FLOW_FIGURES[c](ctx, folder, written)


__all__ = ["draw_figures"]
