"""The figures of the experiment computes: threshold stresses against the outer viscosity
(log–log), and tank-treading frequency and inclination against the shear rate with the
measurements beside the predictions (all points faint, each group's median with its
quartiles)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.ticker import FormatStrFormatter, LogLocator, NullFormatter

from pipeline.scenes.figure_style import save_scene_figure
from pipeline.scenes.report import experiment_stages
from pipeline.outputs import new_figure

#: one colour and line per coefficient set, the same in every figure
SET_STYLES = {"calibrated": {"color": "#228833", "ls": "-", "label": "calibrated"},
              "fixed_fits": {"color": "#4477aa", "ls": "--", "label": "fixed fits"}}
_TT_LABELS = {"tank_treading_frequency": (r"$f/\dot\gamma$ (revolutions of a material point per unit strain)",
                                          "f_over_shear_rate"),
              "inclination_angle": (r"$\langle\theta\rangle$ (deg)", "theta_mean_deg")}


def fig_thresholds(ctx, folder: Path, written: list) -> None:
    """τ_tb and τ_tt (Pa) against η0 (mPa·s), log–log, one colour per coefficient set; a
    threshold not found is an ✕ at the foot of the axis, named in the legend."""
    fig, ax = new_figure(figsize=(9.0, 4.2))
    for label, t in experiment_stages(ctx.results, "thresholds").items():
        st = SET_STYLES[label]
        eta = np.asarray(t["outer_viscosity_mpas"], dtype=float)
        for kind, marker in (("tb", "v"), ("tt", "^")):
            tau = np.array([np.nan if v is None else v for v in t[f"tau_{kind}_Pa"]], dtype=float)
            # computed η0 only, not joined: τ_tt jumps where the onset leaves its pole for the
            # high-shear branch (docs/experiments.md §9); a line would claim the values between
            ax.loglog(eta, tau, marker=marker, ms=7, color=st["color"], ls="none",
                      mfc=st["color"] if st["ls"] == "-" else "none",
                      label=f"{st['label']}: τ_{kind} ({'tumbling ends' if kind == 'tb' else 'tank-treading begins'})")
            gone = ~np.isfinite(tau)
            if gone.any():   # a threshold not found is marked where it is missing, not dropped
                ax.plot(eta[gone], np.full(gone.sum(), 0.03), "x", ms=8, mew=1.5, color=st["color"],
                        transform=ax.get_xaxis_transform(), clip_on=False,
                        label=f"{st['label']}: τ_{kind} not found (missing) at this η0")
    ax.set_xlabel(r"outer viscosity $\eta_0$ (mPa·s)")
    ax.set_ylabel(r"threshold shear stress $\tau = \eta_0\dot\gamma$ (Pa)")
    ax.set_title(f"thresholds at the computed η0 (η_in = {ctx.scene.model.inner_viscosity:g} mPa·s; not joined: "
                 f"τ_tt can jump between branches)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    save_scene_figure(ctx, fig, folder, "thresholds", written)


def fig_tank_treading(ctx, folder: Path, written: list) -> None:
    """Per measured quantity (or the curves alone without data): one panel per η0 with the
    predicted curve of each set and the measurements."""
    sets = experiment_stages(ctx.results, "tank_treading")
    data = ctx.scene.data
    quantities = [d["quantity"] for d in data] or ["tank_treading_frequency", "inclination_angle"]
    for quantity in dict.fromkeys(quantities):
        files = [d for d in data if d["quantity"] == quantity]
        etas = sorted({e for d in files for e in d["points"]["outer_viscosity_mpas"]}) or \
            list(next(iter(sets.values()))["outer_viscosity_mpas"])
        _tank_treading_panels(ctx, folder, written, quantity, etas, sets, files)


def _tank_treading_panels(ctx, folder, written, quantity, etas, sets, files) -> None:
    ylabel, key = _TT_LABELS[quantity]
    n = len(etas)
    cols = min(n, 2)
    rows = math.ceil(n / cols)
    fig, axes = new_figure(rows, cols, figsize=(5.2 * cols, 3.6 * rows), squeeze=False, sharey=True)
    for ax, eta in zip(axes.ravel(), etas):
        for label, t in sets.items():
            st = SET_STYLES[label]
            k = int(np.argmin(np.abs(np.asarray(t["outer_viscosity_mpas"], dtype=float) - eta)))
            if not math.isclose(float(t["outer_viscosity_mpas"][k]), eta, rel_tol=1e-9):
                continue
            ax.semilogx(t["shear_rate_per_s"], np.asarray(t["curves"][key], dtype=float)[k], color=st["color"],
                        ls=st["ls"], label=f"{st['label']} (model)")
        for d in files:
            _measurements(ax, d, eta)
        ax.set_title(f"η0 = {eta:g} mPa·s", fontsize=9)
        # a panel spanning less than a decade labelled its minor ticks on top of each other
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel(r"shear rate $\dot\gamma$ (s$^{-1}$)")
        ax.grid(alpha=0.3, which="both")
    for ax in axes[:, 0]:
        ax.set_ylabel(ylabel, fontsize=8)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    # one legend below the panels: inside the first panel it covered the measured points
    handles = {}
    for ax in axes.ravel()[:n]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    fig.tight_layout(rect=(0, 0.035 * math.ceil(len(handles) / 3) / rows, 1, 1))
    fig.legend(list(handles.values()), list(handles), loc="lower center", ncol=3, fontsize=7, frameon=False)
    save_scene_figure(ctx, fig, folder, f"tank_treading_{key}", written)


def _measurements(ax, d: dict, eta: float) -> None:
    """All points of the file at η0 faint, each group's median with its quartiles."""
    pts = d["points"]
    sel = np.asarray(pts["outer_viscosity_mpas"]) == eta
    ax.plot(np.asarray(pts["shear_rate_per_s"])[sel], np.asarray(pts["values"])[sel], ".", color="0.6",
            ms=3, alpha=0.5, label=f"{d['name']}: measurements")
    g = [x for x in d["groups"] if x["outer_viscosity_mpas"] == eta]
    if g:
        x = np.array([x["shear_rate_per_s"] for x in g])
        med = np.array([x["median"] for x in g])
        err = np.array([[m - x["q25"] for m, x in zip(med, g)], [x["q75"] - m for m, x in zip(med, g)]])
        ax.errorbar(x, med, yerr=err, fmt="s", color="k", ms=4, capsize=2, label="median and quartiles")


def fig_population(ctx, folder: Path, written: list) -> None:
    """Histograms of τ_tb and τ_tt (Pa, log-spaced bins) over the sampled cells, one panel
    per η0, one colour per coefficient set; the single cell's values as vertical lines."""
    sets = experiment_stages(ctx.results, "population")
    etas = list(next(iter(sets.values()))["by_outer_viscosity"])
    fig, axes = new_figure(len(etas), 2, figsize=(9.0, 3.2 * len(etas)), squeeze=False)
    for row, eta in zip(axes, etas):
        for ax, kind in zip(row, ("tb", "tt")):
            counts = []
            for label, t in sets.items():
                st = SET_STYLES[label]
                e = t["by_outer_viscosity"][eta]
                h = e[f"tau_{kind}_Pa"]["histogram"]
                edges = np.asarray(h["bin_edges"], dtype=float)
                if edges.size > 1:
                    ax.stairs(np.asarray(h["counts"], dtype=float), edges, color=st["color"], ls=st["ls"],
                              label=st["label"])
                    counts.append(f"{e[f'tau_{kind}_Pa']['n']}")
                single = (e.get("single_cell") or {}).get(f"tau_{kind}_Pa")
                if single is not None:
                    ax.axvline(single, color=st["color"], lw=0.8, ls=":")
            ax.set_xscale("log")
            # a decade or less: label 1, 2, 5 × 10^k only (the default minor labels overlapped)
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(FormatStrFormatter("%g"))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(rf"$\tau_{{{kind}}}$ (Pa)")
            ax.set_ylabel("cells")
            ax.set_title(f"η0 = {eta} mPa·s: {'tumbling ends' if kind == 'tb' else 'tank-treading begins'}"
                         f" ({' / '.join(counts)} cells)", fontsize=9)
            ax.grid(alpha=0.3, which="both")
    # one legend for every panel, above them (a legend in a panel covered its histogram);
    handles = {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    handles[":  the single cell's value"] = axes[0, 0].plot([], [], ":", color="0.3", lw=0.8)[0]
    fig.legend(list(handles.values()), [k.replace(":  ", "") for k in handles], loc="upper center",
               ncol=2, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0, 1, 1 - min(0.12, 0.3 / len(etas))))
    save_scene_figure(ctx, fig, folder, "population_thresholds", written)


__all__ = ["fig_thresholds", "fig_tank_treading", "fig_population", "SET_STYLES"]
