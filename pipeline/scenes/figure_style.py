"""What every figure of a scene shares: the regime colours, axis labels and spacing, the
Agg backend, saving with the scene's metadata, and the angle and rotation-number helpers
the figures plot."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from pipeline.outputs import save_figure


REGIME_COLORS = {"TT": "#4477aa", "TB": "#ee6677", "1:1": "#228833", "locked": "#ccbb44",
                 "intermittent": "#aaaaaa", "failed": "#000000"}


# --- figures --------------------------------------------------------------------------
def pyplot():
    """pyplot on the file-only Agg backend (no display is needed or probed)."""
    matplotlib.use("Agg")
    return plt


def axis_label(tree, i=0) -> str:
    name = tree["axes"][i]
    units = tree["axis_units"][i]
    sym = {"U_e": r"$U_e$", "eta_eff": r"$\eta_{eff}^*$", "aspect": r"$L_2/L_1$",
           "shear_rate": r"$\dot\gamma^*$" if units == "reduced" else r"$\dot\gamma$ (s$^{-1}$)",
           "eta_in": r"$\eta_{in}^*$", "outer_viscosity": r"$\eta_0$ (mPa·s)"}
    return sym.get(name, name)


def is_log_spaced(tree, i=0) -> bool:
    x = np.asarray(tree["coords"][tree["axes"][i]], dtype=float)
    if x.size < 3 or np.any(x <= 0):
        return False
    r = x[1:] / x[:-1]
    return bool(np.allclose(r, r[0], rtol=1e-6) and not np.allclose(np.diff(x), np.diff(x)[0], rtol=1e-6))


def save_scene_figure(ctx, fig, folder: Path, what: str, written: list):
    plt = pyplot()
    scene = ctx.scene
    label = f"{scene.name}: {scene.summary}" if scene.summary else scene.name
    files = save_figure(fig, folder / f"{scene.name}_{what}", label, tuple(scene.output["formats"]))
    plt.close(fig)
    written.extend(f.name for f in files)


def wrap_angle(a):
    """An angle (rad) reduced into [−π/2, π/2): the means of lifted angles are defined
    modulo π (the cell is symmetric under θ → θ + π, the membrane under φ → φ + π)."""
    return (np.asarray(a, dtype=float) + 0.5 * math.pi) % math.pi - 0.5 * math.pi


def regime_group(label: str) -> str:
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


def regime_scatter(ax, x, y, labels, annotate=True):
    groups = np.array([regime_group(str(lab)) for lab in labels], dtype=object)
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


__all__ = ["REGIME_COLORS", "pyplot", "axis_label", "is_log_spaced", "save_scene_figure",
           "wrap_angle", "regime_group", "theta_fraction", "regime_scatter"]
