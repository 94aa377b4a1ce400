"""Accuracy presets of the mesh model, measured (issue 6, item 2).

Each preset is a set of arguments of :func:`pipeline.calibration.calibrate`: the mesh
resolution ``n_vertices``, the minimizer tolerance ``force_tol_pN`` (largest residual
force per vertex, pN; also the rest-state relaxation's), the bead-contact diameter
``contact_diameter_um`` (a model parameter: the same, 2 μm, in every preset) and the
stretch points (the φ = 0 force list and compression step, the π/2 force, compression and
descent steps). ``calibrate(preset=NAME)`` and ``rbcshear calibrate --preset NAME`` use
them; explicit arguments override a preset's values.

How they were measured (``benchmarks/bench_mesh_accuracy.py``, docs/accuracy.md, section
"Mesh model"): every knob (N, contact diameter, force_tol, φ = 0 and π/2 stretch points)
was varied alone around the shipped defaults on the spec 0 cell, and the errors it leaves
in the Mills diameters, F1, F2 and γ̇*_tb, γ̇*_tt (deformable model, F0, η_in* = 0.5)
measured against a reference computed in the same run: N = 5000 at force_tol 1e-4 pN with
twice the stretch points. The error is set by N. γ̇* converges like N^-0.5 from N = 578 on
(the reference itself is an estimated ~15 % below the N → ∞ limit); the Mills diameters,
F1 and F2 show no trend in N (each N is another Fibonacci mesh with another discrete bead
patch), only a mesh-to-mesh scatter. So the stated errors of the diameters, F1 and F2 are
the worst measured over N = 300 … 2500 rounded up, the same for all presets, and those of
γ̇* the worst of the preset's N and its neighbours (N/2, 2N) rounded up.
``tests/physics/test_mesh_presets.py`` checks them on a cell not used to choose them
(κ = 0.4 pN·μm, V = 90 μm³; γ̇* also at η_in* = 0.3).

Stated errors (``STATED_ERRORS``, against the N = 5000 mesh model, not against the
experiment): ``mills_diameters_um`` largest |ΔD_A|, |ΔD_T| at the 25 Mills forces (μm);
``F1_rel`` largest |ΔF1| over the common α13 range divided by the largest F1 there;
``F2_muR0sq`` largest |ΔF2| over the common range (μR0²; F2 crosses zero, so absolute);
``shear_rate_tb_rel``, ``shear_rate_tt_rel`` relative errors of γ̇*_tb, γ̇*_tt.

Measured cost (``COST``, seconds on a 2-core Xeon shared with another job, load ≈ 1–2.8):
one calibrate(), one Mills stretch (25 forces) and both transition searches of the spec 0
cell.
"""
from __future__ import annotations

import copy

PRESET_NAMES = ("fast", "standard", "precise")

#: the shipped defaults of pipeline.calibration.DEFAULT_OPTIONS (mesh_sim does not import
#: the pipeline; tests/unit/test_mesh_preset_options.py checks that they agree)
DEFAULT_POINTS = dict(
    phi0_forces_pN=(0.0, 1.0, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0,
                    80.0, 100.0, 120.0, 140.0, 160.0, 180.0),
    phi0_compression_step_um=0.25,
    phi90_force_step_pN=2.5,
    phi90_compression_step_um=0.1,
    phi90_descent_step_pN=1.0,
)
#: twice the stretch points: the φ = 0 midpoints added, every step halved
FINE_POINTS = dict(
    phi0_forces_pN=(0.0, 0.5, 1.0, 1.75, 2.5, 3.75, 5.0, 6.25, 7.5, 8.75, 10.0, 12.5, 15.0, 17.5, 20.0,
                    22.5, 25.0, 27.5, 30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0,
                    90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0, 160.0, 170.0, 180.0),
    phi0_compression_step_um=0.125,
    phi90_force_step_pN=1.25,
    phi90_compression_step_um=0.05,
    phi90_descent_step_pN=0.5,
)

PRESETS = {
    "fast": dict(n_vertices=300, force_tol_pN=1e-3, contact_diameter_um=2.0, **DEFAULT_POINTS),
    "standard": dict(n_vertices=578, force_tol_pN=1e-3, contact_diameter_um=2.0, **DEFAULT_POINTS),
    "precise": dict(n_vertices=2500, force_tol_pN=1e-3, contact_diameter_um=2.0, **DEFAULT_POINTS),
}

#: the errors each preset is stated (and tested) to meet; see the module docstring
STATED_ERRORS = {
    "fast": dict(mills_diameters_um=0.3, F1_rel=0.2, F2_muR0sq=0.15, shear_rate_tb_rel=0.5,
                 shear_rate_tt_rel=0.5),
    "standard": dict(mills_diameters_um=0.3, F1_rel=0.2, F2_muR0sq=0.15, shear_rate_tb_rel=0.5,
                     shear_rate_tt_rel=0.5),
    "precise": dict(mills_diameters_um=0.3, F1_rel=0.2, F2_muR0sq=0.15, shear_rate_tb_rel=0.3,
                    shear_rate_tt_rel=0.3),
}

#: measured errors on the benchmark case against N = 5000 (bench_mesh_accuracy.py, same keys)
MEASURED_ERRORS = {
    "fast": dict(mills_diameters_um=0.14, F1_rel=0.019, F2_muR0sq=0.11, shear_rate_tb_rel=0.076,
                 shear_rate_tt_rel=0.097),
    "standard": dict(mills_diameters_um=0.039, F1_rel=0.025, F2_muR0sq=0.067, shear_rate_tb_rel=0.35,
                     shear_rate_tt_rel=0.35),
    "precise": dict(mills_diameters_um=0.11, F1_rel=0.060, F2_muR0sq=0.063, shear_rate_tb_rel=0.087,
                    shear_rate_tt_rel=0.083),
}

#: measured cost in seconds: one calibrate(), one Mills stretch (25 forces), both
#: transition searches (reduced model, standard, tol 1e-6) with the calibrated set
COST = {
    "fast": dict(calibrate=6.4, mills=1.6, searches=1.4),
    "standard": dict(calibrate=10.2, mills=2.0, searches=4.3),
    "precise": dict(calibrate=79.4, mills=9.4, searches=3.5),
}


def preset(name) -> dict:
    """The preset ``name`` as keyword arguments of calibrate() (a copy)."""
    if name not in PRESETS:
        raise ValueError(f"preset={name!r}: must be one of {', '.join(PRESET_NAMES)}")
    return copy.deepcopy(PRESETS[name])


def describe_points(name) -> str:
    """The stretch points of preset ``name`` relative to the defaults, in words."""
    p = preset(name)
    n0 = len(p["phi0_forces_pN"])
    scale = p["phi90_force_step_pN"] / DEFAULT_POINTS["phi90_force_step_pN"]
    if n0 == len(DEFAULT_POINTS["phi0_forces_pN"]) and scale == 1:
        return "default"
    return f"{n0} φ=0 forces, π/2 steps ×{scale:g}"


__all__ = ["DEFAULT_POINTS", "FINE_POINTS", "STATED_ERRORS", "MEASURED_ERRORS", "COST",
           "preset", "describe_points"]
