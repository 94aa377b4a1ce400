"""The figures of a scene's report: each embedded (its PNG or SVG) under a caption that says
what it shows, in which units (:func:`figure_lines`)."""
from __future__ import annotations

#: caption of each figure, by the part of its name after ``NAME_``
CAPTIONS = {
    "frequencies": "Rotation frequencies f_θ, f_φ (half-turns, changes of π, per unit γ̇t) against the swept "
                   "parameter; marked points are computed, lines join points of one regime only. For the main "
                   "job: the intermittent band [γ̇*_tb, γ̇*_tt] of each set shaded and shown on a linear axis, "
                   "and the peak-to-peak swinging of θ (rad) and α13 (1) in tank-treading.",
    "coefficients": "Coefficient functions F1*, F2* (μR0²), α12, f2, f3 (1) against α13 (1): the calibrated set "
                    "drawn over the range where it holds, the fixed fits (spec 1.3) dashed, the mesh states as "
                    "points, F2's zero-force state as a star.",
    "rotation_number": "f_θ/(f_θ + f_φ) (1) along the sweep: 0 tank-treading, 1 tumbling, p/(p+q) on a p:q plateau.",
    "thresholds": "Threshold shear stresses τ_tb, τ_tt (Pa) against the outer viscosity η0 (mPa·s); a threshold "
                  "not found is an ✕ at the foot of the axis.",
    "population_thresholds": "Histograms of τ_tb, τ_tt (Pa) over the sampled cells at each η0 (mPa·s); dotted: "
                             "the single cell's value.",
    "trajectories": "θ, φ (rad) and α13 (1) against γ̇t, and θ against φ (mod π) after the transient.",
    "regimes": "Regime of every grid point (colour) over the two swept parameters.",
    "transitions": "γ̇*_tb and γ̇*_tt (1) against η_in* (1), with the uncertainty of each root.",
}


def figure_lines(scene_name: str, files: list) -> list[str]:
    """``## Figures``: every PNG (else SVG) figure of ``files`` embedded with its caption."""
    prefix = f"{scene_name}_"
    stems = {}
    for f in files:
        for ext in ("png", "svg"):
            if f.endswith("." + ext) and f.startswith(prefix):
                stems.setdefault(f[: -len(ext) - 1], f)
    if not stems:
        return []
    lines = ["", "## Figures", ""]
    for n, (stem, f) in enumerate(stems.items(), 1):
        what = stem[len(prefix):]
        caption = CAPTIONS.get(what) or next((c for k, c in CAPTIONS.items() if what.startswith(k)),
                                             f"The {what.replace('_', ' ')} figure.")
        lines += [f"![{what}]({f})", "", f"*Figure {n} ({what}).* {caption}", ""]
    return lines


__all__ = ["CAPTIONS", "figure_lines"]
