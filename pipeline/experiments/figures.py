"""Figures of the threshold stresses over η0 and of a population's distributions, drawn
with matplotlib's object interface (no pyplot, no backend chosen) and written with
:func:`pipeline.outputs.save_figure` (PNG and PDF, provenance in their metadata)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pipeline.outputs import save_figure


def thresholds_figure(result: dict, out_dir, scene: str = "rbcshear thresholds") -> list[Path]:
    """τ_tb and τ_tt (Pa) against η0 (mPa·s), log–log, at the computed η0 (not joined); a
    missing value is named in the corner."""
    fig = Figure(figsize=(5.6, 4.2))
    ax = fig.add_subplot()
    eta = np.asarray(result["outer_viscosity_mpas"], dtype=float)
    # the computed η0 only, not joined: τ_tt jumps where the onset leaves its pole for the
    # high-shear branch (docs/experiments.md §9)
    curves = (("tau_tb_Pa", dict(marker="v"), "τ_tb: the largest stress at which the cell tumbles"),
              ("tau_tt_Pa", dict(marker="^", mfc="none"), "τ_tt: the smallest stress at which it tank-treads"))
    for key, style, label in curves:
        tau = np.array([np.nan if v is None else v for v in result[key]], dtype=float)
        ok = np.isfinite(tau)
        ax.plot(eta[ok], tau[ok], ls="none", label=label, ms=6, **style)
    none = [f"{e:g}" for e, v in zip(eta, result["tau_tt_Pa"]) if v is None]
    if none:
        ax.text(0.02, 0.02, f"no tank-treading found (γ̇* ≤ 10³) at η0 = {', '.join(none)} mPa·s",
                transform=ax.transAxes, fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("outer (suspending medium) viscosity η0 (mPa·s)")
    ax.set_ylabel("threshold shear stress τ = η0 γ̇ (Pa)")
    cell = result.get("cell", {})
    ax.set_title(f"{result.get('coefficients', '')}, {result.get('potential', '')}; "
                 f"η_in = {cell.get('inner_viscosity_mpas', float('nan')):g} mPa·s", fontsize=9)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    ax.grid(True, which="both", alpha=0.3)
    return save_figure(fig, Path(out_dir) / "thresholds", scene)


def _histogram(ax, summary: dict, label: str, log: bool = False, unit: str = "", **style) -> None:
    """One histogram as a step line; with ``log``, on a log axis as cells per decade (the
    two thresholds have bins of their own widths: per decade they compare)."""
    counts = np.asarray(summary["histogram"]["counts"], dtype=float)
    edges = np.asarray(summary["histogram"]["bin_edges"], dtype=float)
    if counts.size == 0:
        return
    if log:
        counts = counts / np.diff(np.log10(edges))
        ax.set_xscale("log")
    ax.stairs(counts, edges, label=f"{label} (n = {summary['n']}, median {summary['median']:.3g}{unit})", **style)


def population_figure(result: dict, entry: dict, out_dir, scene: str = "rbcshear population") -> list[Path]:
    """Histograms of one η0's τ_tb and τ_tt (Pa), and, where shear rates were given, of
    f/γ̇ and ⟨θ⟩ (deg) at each rate."""
    tt = entry.get("tank_treading") or []
    panels = 3 if tt else 1
    fig = Figure(figsize=(5.0 * panels, 4.0))
    axes = [fig.add_subplot(1, panels, i + 1) for i in range(panels)]
    ax = axes[0]
    _histogram(ax, entry["tau_tb_Pa"], "τ_tb (tumbling ends)", log=True, unit=" Pa", fill=False, lw=1.5)
    _histogram(ax, entry["tau_tt_Pa"], "τ_tt (tank-treading begins)", log=True, unit=" Pa", fill=False, lw=1.5,
               ls="--")
    single = entry.get("single_cell", {})
    for key, ls in (("tau_tb_Pa", ":"), ("tau_tt_Pa", "-.")):
        if single.get(key) is not None:
            ax.axvline(single[key], color="k", ls=ls, lw=0.8)
    ax.set_xlabel("threshold shear stress τ (Pa)")
    ax.set_ylabel("cells per decade of τ")
    source = "each cell's coefficients from the family" if "family" in result else result.get("coefficients", "")
    ax.set_title(f"η0 = {entry['outer_viscosity_mpas']:g} mPa·s, {result['samples']} cells "
                 f"({result['distribution']}; {source}); lines: the given cell", fontsize=7)
    # below the axes: inside, the legend covered the histograms' tops
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    for ax, key, xlabel in ((axes[1], "f_over_shear_rate", "f/γ̇ (revolutions per unit strain)"),
                            (axes[2], "theta_mean_deg", "mean inclination ⟨θ⟩ (deg)")) if tt else ():
        for row in tt:
            _histogram(ax, row[key], f"γ̇ = {row['shear_rate_per_s']:g} s⁻¹", fill=False, lw=1.2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("tank-treading cells per bin")
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), frameon=False)
    fig.tight_layout()
    stem = f"population_eta0_{entry['outer_viscosity_mpas']:g}mPas"
    return save_figure(fig, Path(out_dir) / stem, scene)


__all__ = ["thresholds_figure", "population_figure"]
