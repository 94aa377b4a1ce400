"""The figure of ``rbcshear barrier``: F(φ) − F(0) of the membrane mesh (valid states
filled, failed ones open; with the continuation, its up and down sweeps as lines) with the
three fitted barrier forms and E0 |sin φ|^p (:mod:`pipeline.calibration.barrier_fits`), the
best form's quality in the title; PNG + PDF with provenance
(:func:`pipeline.outputs.save_figure`).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pipeline.calibration.barrier_fits import FORMS, SIN_POWER, barrier_shape
from pipeline.outputs import new_figure, save_figure

__all__ = ["barrier_figure"]


def barrier_figure(block, out_dir, scene, stem):
    """F(φ) − F(0) (data: valid filled, failed open; the continuation's sweeps) with the
    fitted curves (PNG + PDF)."""
    fig, ax = new_figure(figsize=(5.4, 3.9))
    phi = np.asarray(block["phi"], dtype=float)
    y = np.asarray(block["barrier_muR0sq"], dtype=float)
    ok = np.array([c["ok"] for c in block["checks"]], dtype=bool)
    lo, hi = min(0.0, phi.min()), max(90.0, phi.max())
    grid = np.linspace(lo, hi, 361)
    for name, style in zip(FORMS, ("-", "--", ":")):
        f = block["fits"][name]
        if f.get("E0") is not None and math.isfinite(f["E0"]):
            ax.plot(grid, f["E0"] * barrier_shape(name, np.radians(grid), block["r_Fa"]), style, lw=1.6,
                    label=f"{name}: E0 = {f['E0']:.3f}, rms {f['rms_residual']:.3f}")
    f = block["fits"].get(SIN_POWER, {})
    if f.get("E0") is not None and math.isfinite(f["E0"]):
        ax.plot(grid, f["E0"] * np.abs(np.sin(np.radians(grid))) ** f["p"], "-.", lw=1.4,
                label=f"|sin|^p: E0 = {f['E0']:.3f}, p = {f['p']:.2f}, rms {f['rms_residual']:.3f}")
    cont = block.get("continuation")
    if cont:
        ref = block["F_phi0_muR0sq"]
        for name, style, color in (("up", "^", "C4"), ("down", "v", "C5")):
            rows = cont["sweeps"][name]
            x = np.array([r["phi_deg"] for r in rows], dtype=float)
            yy = np.array([r["energy_muR0sq"] - ref for r in rows], dtype=float)
            good = np.array([bool(r.get("ok", True)) for r in rows])
            ax.plot(x, yy, "-", lw=0.6, alpha=0.6, color=color)
            ax.plot(x[good], yy[good], style, ms=3.5, color=color, label=f"continuation {name} (checks passed)")
            if (~good).any():   # a flipped or folded state: drawn, not claimed
                ax.plot(x[~good], yy[~good], style, ms=4, mfc="none", color=color,
                        label=f"continuation {name} (failed checks)")
    ax.plot(phi[ok], y[ok], "o", ms=6, color="k", label="mesh (checks passed)")
    if (~ok).any():
        ax.plot(phi[~ok], y[~ok], "x", ms=7, color="0.5", label="mesh (failed checks, not fitted)")
    ax.set_xlabel(r"material phase $\varphi$ (deg)")
    ax.set_ylabel(r"$F(\varphi) - F(0)$ ($\mu R_0^2$)")
    q = block.get("best_quality") or {}
    ax.set_title(f"barrier, {block['label']}  (Fa: r = {block['r_Fa']:.2f})\n{q.get('note', '')}", fontsize=7)
    ax.grid(alpha=0.3)
    # below the axes: inside, the legend covered the down sweep's points
    ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, frameon=False)
    written = save_figure(fig, Path(out_dir) / stem, scene)
    return [str(p) for p in written]
