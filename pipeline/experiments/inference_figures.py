"""Figures of an inference (docs/experiments.md §7): the measured group medians with
quartile bars against the fitted (and the starting) prediction, one panel per quantity and
η0; and the correlation of the fitted parameters (matrix, and the 68 % ellipse of the
first pair in ln p). PNG + PDF with provenance (:func:`pipeline.outputs.save_figure`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from matplotlib.ticker import NullFormatter

from pipeline.experiments.inference import QUANTITY_KEYS, Problem
from pipeline.outputs import new_figure, save_figure

__all__ = ["CURVE_POINTS", "curves", "fit_figure", "correlation_figure"]

#: shear rates per η0 of the prediction curves (log-spaced over the data's range)
CURVE_POINTS = 16
_YLABEL = {"tank_treading_frequency": "f / shear rate (revolutions per unit strain)",
           "inclination_angle": "mean inclination angle (deg)"}


def curves(problem: Problem, cells: dict) -> dict:
    """Predictions over a log grid of shear rates at every η0 of the targets, for each named
    cell: {name: {η0: {shear_rate_per_s, f_over_shear_rate, theta_mean_deg}}}; one sweep
    per cell."""
    grid = {}
    for t in problem.targets:
        lo, hi = grid.get(t.outer_viscosity_mpas, (math.inf, 0.0))
        grid[t.outer_viscosity_mpas] = (min(lo, t.shear_rate_per_s), max(hi, t.shear_rate_per_s))
    conds = [(e, float(g)) for e, (lo, hi) in sorted(grid.items())
             for g in np.geomspace(lo / 1.2, hi * 1.2, CURVE_POINTS)]
    out = {}
    for name, cell in cells.items():
        res = problem.predict(cell, conds)
        per = {}
        for i, (e, g) in enumerate(conds):
            d = per.setdefault(e, {"shear_rate_per_s": [], "f_over_shear_rate": [], "theta_mean_deg": []})
            d["shear_rate_per_s"].append(g)
            d["f_over_shear_rate"].append(res["f_over_shear_rate"][i])
            d["theta_mean_deg"].append(res["theta_mean_deg"][i])
        out[name] = per
    return out


def fit_figure(result: dict, curve_sets: dict, out_dir, scene: str, stem: str = "inference_fit") -> list:
    """Data medians with quartile bars against the prediction curves, one panel per
    (quantity, η0); groups where the fitted model does not tank-tread are marked ×."""
    rows = result["residuals"]
    panels = sorted({(q["quantity"], q["outer_viscosity_mpas"]) for q in rows})
    ncol = min(3, len(panels))
    nrow = math.ceil(len(panels) / ncol)
    fig, axes = new_figure(nrow, ncol, figsize=(4.4 * ncol, 3.4 * nrow), squeeze=False)
    styles = {"fitted": dict(color="C3", lw=2.0), "start": dict(color="0.5", lw=1.2, ls="--")}
    for ax, (quantity, eta0) in zip(axes.ravel(), panels):
        sel = [q for q in rows if (q["quantity"], q["outer_viscosity_mpas"]) == (quantity, eta0)]
        g = np.array([q["shear_rate_per_s"] for q in sel])
        m = np.array([q["median"] for q in sel])
        err = np.array([[q["median"] - q["q25"] for q in sel], [q["q75"] - q["median"] for q in sel]])
        ax.errorbar(g, m, yerr=err, fmt="o", ms=4, color="C0", capsize=2, label="data: median, quartiles")
        miss = [q for q in sel if q["predicted"] is None]
        if miss:
            ax.plot([q["shear_rate_per_s"] for q in miss], [q["median"] for q in miss], "x", color="k", ms=7,
                    label="model does not tank-tread")
        for name, per in curve_sets.items():
            c = per.get(eta0)
            if c is not None:
                ax.plot(c["shear_rate_per_s"], c[QUANTITY_KEYS[quantity]], label=f"model, {name}",
                        **styles.get(name, {}))
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("shear rate (1/s)")
        ax.set_ylabel(_YLABEL[quantity])
        ax.set_title(f"eta0 = {eta0:g} mPa s", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7)
    fig.suptitle(_title(result), fontsize=9)
    fig.tight_layout()
    written = save_figure(fig, Path(out_dir) / stem, scene)
    return written


def _title(result: dict) -> str:
    parts = [f"{n} = {p['estimate']:.3g} +- {p['stderr_scaled']:.2g}" for n, p in result["parameters"].items()]
    conv = "" if result["converged"] else " (NOT CONVERGED)"
    return ", ".join(parts) + f"; chi2/dof = {result['chi2_per_dof']:.3g}{conv}"


def correlation_figure(result: dict, out_dir, scene: str, stem: str = "inference_correlation") -> list:
    """The correlation matrix of the fitted parameters and, with two or more, the 68 %
    ellipse (Laplace, errors scaled by √(χ²/dof)) of the first two in ln p."""
    names = result["correlation"]["names"]
    corr = np.asarray(result["correlation"]["matrix"], dtype=float)
    two = len(names) >= 2
    fig, axes = new_figure(1, 2 if two else 1, figsize=(9.0 if two else 4.5, 3.8), squeeze=False)
    ax = axes[0, 0]
    im = ax.imshow(corr, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(len(names)), names, rotation=30, fontsize=8)
    ax.set_yticks(range(len(names)), names, fontsize=8)
    for i in range(len(names)):
        for j in range(len(names)):
            ax.text(j, i, f"{corr[i, j]:+.2f}", ha="center", va="center", fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046)
    ax.set_title("correlation of the estimates", fontsize=9)
    if two:
        ax = axes[0, 1]
        p = [result["parameters"][n] for n in names[:2]]
        s = [q["log_stderr"] * result["error_scale"] for q in p]
        r = corr[0, 1]
        cov = np.array([[s[0] ** 2, r * s[0] * s[1]], [r * s[0] * s[1], s[1] ** 2]])
        w, v = np.linalg.eigh(cov)
        t = np.linspace(0, 2 * np.pi, 200)
        pts = v @ (np.sqrt(np.clip(w, 0, None))[:, None] * np.stack([np.cos(t), np.sin(t)]))
        c = np.log([p[0]["estimate"], p[1]["estimate"]])
        ax.plot(np.exp(c[0] + pts[0]), np.exp(c[1] + pts[1]), color="C3", label="68 % (Laplace, scaled)")
        ax.plot(*np.exp(c), "o", color="C3")
        ax.plot(p[0]["initial"], p[1]["initial"], "s", color="0.5", label="start")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(names[0])
        ax.set_ylabel(names[1])
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    written = save_figure(fig, Path(out_dir) / stem, scene)
    return written
