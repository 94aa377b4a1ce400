"""Figures of a population posterior (docs/experiments.md §8): the predicted distribution of
every measured group beside the measured one, a panel per quantity and η0
(``posterior_predictive``), and the posterior of the population means, pair by pair
(``posterior_means``). PNG + PDF with provenance (:func:`pipeline.outputs.save_figure`).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.ticker import NullFormatter

from pipeline.experiments.cell_space import CELL_PARAMETERS
from pipeline.outputs import new_figure, save_figure

__all__ = ["posterior_figures", "predictive_figure", "means_figure"]

_YLABEL = {"tank_treading_frequency": "f / shear rate (rev. per unit strain)",
           "inclination_angle": "inclination angle (deg)"}


def predictive_figure(result: dict, out_dir, scene: str = "") -> list:
    """Measured median and quartiles (points, bars) against the predictive median and
    quartiles (line, band) and the defaults (dashed), against γ̇, per (quantity, η0)."""
    pred = result["predictive"]
    dflt = {(r["quantity"], r["outer_viscosity_mpas"], r["shear_rate_per_s"]): r["predicted_median"]
            for r in result["defaults_scores"]["rows"]}
    panels = sorted({(g["quantity"], g["outer_viscosity_mpas"]) for g in pred})
    n = len(panels)
    cols = min(3, n)
    rows = (n + cols - 1) // cols
    fig, axes = new_figure(rows, cols, figsize=(4.2 * cols, 3.3 * rows), squeeze=False)
    for ax, (q, eta) in zip(axes.ravel(), panels):
        gs = sorted([g for g in pred if g["quantity"] == q and g["outer_viscosity_mpas"] == eta],
                    key=lambda g: g["shear_rate_per_s"])
        x = np.array([g["shear_rate_per_s"] for g in gs])
        ax.fill_between(x, [g["predicted_q25"] for g in gs], [g["predicted_q75"] for g in gs], color="C0", alpha=0.25,
                        lw=0, label="posterior predictive, quartiles")
        ax.plot(x, [g["predicted_median"] for g in gs], color="C0", lw=1.5, label="posterior predictive, median")
        d = [dflt.get((q, eta, g["shear_rate_per_s"])) for g in gs]
        d = np.array([np.nan if v is None else v for v in d], dtype=float)
        ax.plot(x, d, color="C3", ls="--", lw=1.2, label="defaults")
        med = np.array([g["median"] for g in gs])
        ax.errorbar(x, med, yerr=[med - [g["q25"] for g in gs], np.array([g["q75"] for g in gs]) - med], fmt="o",
                    color="k", ms=3.5, capsize=2, label="measured median, quartiles")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())     # a decade's minor labels collide
        ax.set_xlabel("shear rate (1/s)")
        ax.set_ylabel(_YLABEL.get(q, q))
        ax.set_title(f"η0 = {eta:g} mPa·s", fontsize=10)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    axes.ravel()[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"posterior predictive of one new cell: {', '.join(result['fit'])}", fontsize=11)
    fig.tight_layout()
    paths = save_figure(fig, Path(out_dir) / "posterior_predictive", scene or "rbcshear infer")
    return list(paths)


def means_figure(result: dict, out_dir, scene: str = "") -> list:
    """Pairwise scatter of the posterior samples of the population means (sampling
    coordinates: ln p, the stress-free fraction), with each one's histogram on the diagonal."""
    objs = result.get("_objects") or {}
    run, post = objs.get("run"), objs.get("posterior")
    if run is None:
        return []
    ch = post.split(run["chain"])[0]
    names = list(post.names)
    k = len(names)
    label = {n: (f"ln({n} / {CELL_PARAMETERS[n].units})" if CELL_PARAMETERS[n].coordinate == "log" else n)
             for n in names}
    label["sfs"] = "stress-free fraction (0 disc, 1 roundest)"
    fig, axes = new_figure(k, k, figsize=(2.6 * k, 2.6 * k), squeeze=False)
    for i in range(k):
        for j in range(k):
            ax = axes[i, j]
            if j > i:
                ax.set_visible(False)
                continue
            if i == j:
                ax.hist(ch[:, i], bins=30, color="C0", alpha=0.7)
                ax.set_ylabel("posterior samples", fontsize=8)
                # a prior bound the samples reach is drawn: the histogram is cut there, not falling
                lo, hi = post.model.coordinate_bounds(names[i])
                span = ch[:, i].max() - ch[:, i].min()
                for b in (lo, hi):
                    if abs(b - ch[:, i].min()) < 0.05 * span or abs(b - ch[:, i].max()) < 0.05 * span:
                        ax.axvline(b, color="C3", ls="--", lw=1)
                        ax.text(b, ax.get_ylim()[1] * 0.95, " prior bound", color="C3", fontsize=7,
                                ha="left" if b == lo else "right", va="top")
            else:
                ax.plot(ch[:, j], ch[:, i], ",", color="C0", alpha=0.4)
            if i == k - 1:
                ax.set_xlabel(label.get(names[j], names[j]), fontsize=8)
            if j == 0 and i > 0 and i != j:
                ax.set_ylabel(label.get(names[i], names[i]), fontsize=8)
            ax.tick_params(labelsize=7)
    fig.suptitle("posterior of the population means", fontsize=10)
    fig.tight_layout()
    paths = save_figure(fig, Path(out_dir) / "posterior_means", scene or "rbcshear infer")
    return list(paths)


def posterior_figures(result: dict, out_dir, scene: str = "") -> list:
    """Both figures; the paths written."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    return predictive_figure(result, out_dir, scene) + means_figure(result, out_dir, scene)
