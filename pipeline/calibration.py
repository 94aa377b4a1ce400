"""Calibration of the reduced model's free energy from the membrane mesh (spec 2.5, issue 4).

:func:`calibrate` runs the whole regeneration and returns a
:class:`~pipeline.potentials_file.Calibration` (write it with
:func:`~pipeline.potentials_file.write_potentials`). Stages (each timed):

1. ``rest_state`` — the relaxed rest state (spec 2.1) for the material parameters given.
2. ``phi0_force`` — the φ = 0 family (spec 2.3) in force control: ±f on the x1-rim bead
   contacts, 0 … ``phi0_forces_pN``, warm starts.
3. ``phi0_compression`` — the φ = 0 family in displacement control below the rest
   separation (compression), in steps of ``phi0_compression_step_um``, until a state
   fails a check of spec 2.4 (thin axis no longer on x2, folds, …) or α13 falls below
   ``phi0_min_alpha13``.
4. ``phi90_zero_force`` — the quarter-turn start on the rest surface (spec 2.4) on the
   branch ``phi90_branch`` (``symmetric``, the default: the mirror hold of the face
   patches and the x3 rims on the x3 axis; ``free``: the tracer centroids alone, which
   relaxes into a cup), relaxed with the pulled-patch separation held, then the force
   lowered to zero in steps of ``phi90_descent_step_pN`` (see
   :func:`mesh_sim.quarter_turn.quarter_turn_zero_force`); on the symmetric branch the
   mirror-softening test (:func:`mesh_sim.quarter_turn.mirror_softening`); with
   ``both_branches`` the other branch's zero-force state as well, reported beside it.
5. ``phi90_force`` — force control from the zero-force state up, steps of
   ``phi90_force_step_pN``, until α13 reaches ``phi90_max_alpha13`` (0.25, the rule that
   ends the tension branch: a fold point moves with rounding, a stated α13 does not), the
   force ``phi90_max_force_pN`` or the first state that fails a check (reported).
6. ``phi90_displacement`` — displacement control on both sides of the zero-force state:
   compression in steps of ``phi90_compression_step_um`` until the first state that fails a
   check, and ``phi90_tension_offsets_um`` above it.
7. ``analysis`` — free energies relative to rest in μR0², the energy-vs-work check along
   every protocol path, effective forces ∂F/∂α13, the fits, the comparison with the fixed
   fits.

**Free energy.** F = bond + bending + local area (spec 2.2), relative to the rest state,
in units μR0² with R0 = √(S/4π) (S = ``area``) and μ = ``shear_modulus``. The global
area/volume penalties, the tracer restraints and the −f·d work are excluded and reported.

**Work conjugate.** At an equilibrium the internal energy E_int (F + global penalties +
tracer restraints) is stationary under the load: dE_int = f dd, where d is the separation
of the pulled patches' centroids along x1 and f the force on them (force control: the
applied force; displacement control: the spring's k (d_target − d)). Along a path of
equilibria parametrised by α13 the effective force is therefore

    ∂F/∂α13 = f · dd/dα13  (+ d(penalties)/dα13, reported, ~10⁻⁵ μR0²)

(dd/dα13 from the path's own states, second-order finite differences), and
F(end) − F(start) = ∫ f dd along any continuous path: the *energy-vs-integrated-force
check*, evaluated per path with the trapezoid rule and with a cubic spline of f(d). A
snap-through between branches dissipates energy and shows up as a step whose ΔE_int and
work disagree; such a step splits the path into segments.

**What is fitted.** Only states that pass every check of spec 2.4 (thin axis on x2 or a
round x1–x2 section, pulled patches at the x1 extremes, no fold, residual below
tolerance, material phase intact) and that are not metastable (a state is metastable when
another continuous segment of the same family passes the same α13 at a free energy lower
by more than ``metastable_tol`` μR0²).

- F1 (powers 2, 3, 4) to F(α13, 0), with relative residuals (weights 1/(F + 0.05)²,
  ``F1_relative_floor``): F spans 10⁻³ … 7 μR0² and an absolute fit is set by the largest
  energies alone;
- F2: the F2 data are F(α13, π/2) − F(α13, 0), F(α13, 0) a monotone cubic through the
  φ = 0 *data* (:func:`phi0_energy_interpolant`; beyond them the fitted F1, joined
  continuously, at most ``f1_extrapolation`` outside). They are not straight (they rise to
  a peak near α13 ≈ 0.04 and fall beyond), so *which* line is F2 is a choice
  (``F2_construction``, spec 2.5, :func:`F2_lines`): ``tangent`` (default,
  :func:`tangent_F2`) — the line that makes F1 + F2 stationary at the zero-force
  quarter-turn state with its own energy; ``window`` — least squares over ``F2_window``
  (default −0.11 … 0.05, near zero force); ``full`` — least squares over every state. All
  three are stored in the summary (``F2_constructions``);
- α12 (0..3) to the φ = 0 shapes;
- f2, f3 (0, 1, 2, 4) to the ellipsoid factors of the ellipsoid with a2/a1 from the
  fitted α12(α13) and a3/a1 = (1 − α13)/(1 + α13), on a uniform grid over the φ = 0 range
  (spec 2.5); the direct factors of the mesh's L1, L2, L3 are stored and compared.

Every data fit weighs each state by the α13 interval it stands for
(:func:`spacing_weights`), so the protocols' sampling density does not steer it. Degrees
(powers) are options; :func:`refit` redoes the fits from stored equilibria without mesh
work. Every fit is compared with the fixed fits (spec 1.3) as curves over its own α13
range (F1 also over 0.05–0.3).
"""
from __future__ import annotations

import math
import sys
import time
from contextlib import contextmanager

import numpy as np

from pipeline.fits import DEFAULT_POWERS, UNITS, PolynomialFit, fit_polynomial, max_curve_difference
from pipeline.potentials_file import Calibration, default_provenance
from reduced_model.coefficients import FIXED_FITS

PN_UM_TO_J = 1e-18
FAMILIES = ("phi0", "phi90")
#: the quarter-turn branches (mesh_sim.quarter_turn.PHI90_BRANCHES; not imported here so
#: that the option check needs no numba)
PHI90_BRANCHES = ("symmetric", "free")
#: the tangent construction's state counts as "at zero force" below this residual (pN);
#: measured zero-force states: 0 pN (force control) … 0.2 pN (displacement brackets)
ZERO_FORCE_TOL_PN = 0.2
#: the straight lines F2 can be (spec 2.5, "Which straight line is F2"): ``tangent`` at the
#: zero-force quarter-turn state (the default, see :func:`tangent_F2`), ``window`` the
#: least-squares line over ``F2_window``, ``full`` over every π/2 state
F2_CONSTRUCTIONS = ("tangent", "window", "full")
MODE_CODES = {"force": 0, "displacement": 1}
THIN_AXIS_CODES = {"x2": 0, "round": 1, "x1": 2, "tilted": 3}

#: options of :func:`calibrate` and their defaults (units in the names)
DEFAULT_OPTIONS = dict(
    seed=0,
    n_relaxations=2,
    local_area=True,
    k_local=None,
    contact_diameter_um=2.0,
    tracer_stiffness=5.0e3,
    phi90_branch="symmetric",
    mirror_stiffness=None,
    hold_x3_rim=None,
    both_branches=False,
    mirror_softening=True,
    force_tol_pN=1e-3,
    round_anisotropy=0.1,
    phi0_forces_pN=(0.0, 1.0, 2.5, 5.0, 7.5, 10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0, 70.0,
                    80.0, 100.0, 120.0, 140.0, 160.0, 180.0),
    phi0_compression_step_um=0.25,
    phi0_max_compression_um=4.5,
    phi0_min_alpha13=-0.3,
    phi90_descent_step_pN=1.0,
    phi90_force_step_pN=2.5,
    phi90_max_force_pN=200.0,
    phi90_max_alpha13=0.25,
    phi90_compression_step_um=0.1,
    phi90_max_compression_um=2.5,
    phi90_tension_offsets_um=(0.1, 0.2, 0.35, 0.5),
    f1_extrapolation=0.05,
    F2_construction="tangent",
    F2_window=(-0.11, 0.05),
    weighting="spacing",
    F1_relative_floor=0.05,
    metastable_tol=0.005,
    jump_tol=0.005,
    powers=None,
    f_grid_points=41,
    command="",
    scene="",
)
#: units of the equilibrium columns stored in the potentials file
COLUMN_UNITS = {
    "alpha13": "1", "alpha12": "1", "L1_um": "um", "L2_um": "um", "L3_um": "um",
    "force_pN": "pN", "separation_um": "um", "target_separation_um": "um",
    "energy_J": "J", "energy_muR0sq": "mu*R0^2", "free_energy_pNum": "pN*um",
    "bond_energy_pNum": "pN*um", "bending_energy_pNum": "pN*um", "local_area_energy_pNum": "pN*um",
    "global_area_penalty_pNum": "pN*um", "volume_penalty_pNum": "pN*um",
    "tracer_energy_pNum": "pN*um", "internal_energy_muR0sq": "mu*R0^2",
    "area_rel_dev": "1", "volume_rel_dev": "1", "max_holding_force_pN": "pN",
    "max_residual_force_pN": "pN", "min_angle_deg": "deg", "n_folded_edges": "1",
    "n_sharp_edges": "1", "converged": "bool", "valid": "bool", "fitted": "bool",
    "metastable": "bool", "mode": "0 force control, 1 displacement control",
    "path": "index into parameters.summary.paths", "thin_axis": "0 x2, 1 round, 2 x1 (flipped), 3 tilted",
    "section_anisotropy": "1", "thin_axis_angle_deg": "deg", "material_phase_rad": "rad",
    "asymmetry": "1 (x2 offset of the face patches' midpoint / L2)", "cup": "bool",
    "pulled_extreme_fraction_plus": "1", "pulled_extreme_fraction_minus": "1",
    "pulled_gap_plus_um": "um", "pulled_gap_minus_um": "um",
    "n_evaluations": "1", "dF_dalpha13_work_muR0sq": "mu*R0^2", "F2_data_muR0sq": "mu*R0^2", "f2_direct": "1", "f3_direct": "1",
    "reasons": "text",
}


#: the source that computes a calibration (relative to the project root): the mesh modules
#: a calibration runs (not the Mills validation, the NumPy reference energy or the φ-grid
#: study) and the calibration's own modules. Its hash goes into every potentials file's
#: provenance (``code_sha256``); a test refuses a shipped file made by other code.
CALIBRATION_CODE = tuple(f"mesh_sim/{m}.py" for m in ("constraints", "energy", "mesh", "minimize",
                                                      "presets", "quarter_turn", "rest_state", "stretch")) + \
    ("pipeline/calibration.py", "pipeline/fits.py", "reduced_model/shape_factors.py")


def calibration_code_files() -> list:
    """The source files of :data:`CALIBRATION_CODE` (Paths, sorted)."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    files = []
    for item in CALIBRATION_CODE:
        p = root / item
        files += sorted(p.glob("*.py")) if p.is_dir() else [p]
    return sorted(files, key=lambda f: f.relative_to(root).as_posix())


def calibration_code_sha256() -> str:
    """SHA-256 over the calibration code (:data:`CALIBRATION_CODE`): each file's path
    relative to the project root and its bytes, line ends normalised to LF."""
    import hashlib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for f in calibration_code_files():
        h.update(f.relative_to(root).as_posix().encode() + b"\0")
        h.update(f.read_bytes().replace(b"\r\n", b"\n") + b"\0")
    return h.hexdigest()


def energy_unit_pNum(shear_modulus=6.0, area=135.0):
    """μR0² in pN·μm: μ (pN/μm) × S/(4π) (μm²). 64.46 pN·μm = 6.446e-17 J for spec 0."""
    return float(shear_modulus) * float(area) / (4.0 * math.pi)


# ----------------------------------------------------------------------------------
# validation, progress, timing
# ----------------------------------------------------------------------------------
def _check_number(name, value, lo=None, hi=None, lo_open=False, unit=""):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: a number{(' in ' + unit) if unit else ''} is required") from None
    ok = math.isfinite(v)
    if ok and lo is not None:
        ok = v > lo if lo_open else v >= lo
    if ok and hi is not None:
        ok = v <= hi
    if not ok:
        lo_s = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
        hi_s = "" if hi is None else f"<= {hi:g}"
        rng = " and ".join(s for s in (lo_s, hi_s) if s)
        raise ValueError(f"{name}={value!r}: must be a finite number{(' ' + rng) if rng else ''}"
                         f"{(' ' + unit) if unit else ''}")
    return v


def _options(options):
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise ValueError(f"calibrate: unknown option {unknown[0]!r}; accepted: {', '.join(sorted(DEFAULT_OPTIONS))}")
    opts = dict(DEFAULT_OPTIONS)
    opts.update(options)
    powers = dict(DEFAULT_POWERS)
    if opts["powers"]:
        for name, p in dict(opts["powers"]).items():
            if name not in powers:
                raise ValueError(f"powers: unknown function {name!r}; accepted: {', '.join(powers)}")
            p = tuple(int(k) for k in p)
            if not p or min(p) < 0 or max(p) > 8 or len(set(p)) != len(p):
                raise ValueError(f"powers[{name!r}]={p}: distinct integer powers in 0..8 are required")
            powers[name] = tuple(sorted(p))
    opts["powers"] = powers
    if opts.get("F2_construction", "tangent") == "tangent" and tuple(powers["F2"]) != (0, 1):
        raise ValueError(f"powers[F2]={tuple(powers['F2'])}: the tangent construction of F2 (the default) is a "
                         f"straight line (powers 0, 1); a higher degree needs F2_construction 'full' or 'window'")
    for key in ("phi0_compression_step_um", "phi0_max_compression_um", "phi90_descent_step_pN",
                "phi90_force_step_pN", "phi90_compression_step_um", "force_tol_pN", "tracer_stiffness",
                "contact_diameter_um", "metastable_tol", "jump_tol"):
        _check_number(key, opts[key], 0.0, lo_open=True)
    _check_number("phi90_max_compression_um", opts["phi90_max_compression_um"], 0.0)
    _check_number("f1_extrapolation", opts["f1_extrapolation"], 0.0, 0.5)
    win = tuple(opts["F2_window"])
    if len(win) != 2 or not all(math.isfinite(float(v)) for v in win) or not float(win[0]) < float(win[1]):
        raise ValueError(f"F2_window={opts['F2_window']!r}: (lo, hi) with lo < hi is required")
    opts["F2_window"] = (float(win[0]), float(win[1]))
    _check_number("phi90_max_force_pN", opts["phi90_max_force_pN"], 0.0)
    _check_number("phi90_max_alpha13", opts["phi90_max_alpha13"], -0.5, 1.0)
    if opts["F2_construction"] not in F2_CONSTRUCTIONS:
        raise ValueError(f"F2_construction={opts['F2_construction']!r}: accepted {', '.join(F2_CONSTRUCTIONS)}")
    if opts["phi90_branch"] not in PHI90_BRANCHES:
        raise ValueError(f"phi90_branch={opts['phi90_branch']!r}: accepted {', '.join(PHI90_BRANCHES)}")
    if opts["mirror_stiffness"] is not None:
        _check_number("mirror_stiffness", opts["mirror_stiffness"], 0.0, lo_open=True, unit="pN/um")
    _check_number("round_anisotropy", opts["round_anisotropy"], 0.0, 1.0)
    if opts["F1_relative_floor"] is not None:
        _check_number("F1_relative_floor", opts["F1_relative_floor"], 0.0, lo_open=True)
    if opts["weighting"] not in ("spacing", "none"):
        raise ValueError(f"weighting={opts['weighting']!r}: accepted 'spacing' (each state weighs the "
                         f"alpha13 interval it stands for) or 'none'")
    if int(opts["f_grid_points"]) < 8:
        raise ValueError(f"f_grid_points={opts['f_grid_points']}: must be >= 8")
    return opts


class _Progress:
    """Stage progress: a tqdm bar on stderr when it is a terminal (progress=True), a
    callable progress(stage_name, done, total), or nothing."""

    def __init__(self, progress, total):
        self.callback = progress if callable(progress) else None
        self.bar = None
        self.total = total
        self.done = 0
        if progress is True and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, desc="calibrate", file=sys.stderr, leave=False,
                            bar_format="{desc}: {n}/{total} stages |{bar}| {elapsed} {postfix}")

    def start(self, name):
        if self.bar is not None:
            self.bar.set_postfix_str(name)

    def finish(self, name):
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        if self.callback is not None:
            self.callback(name, self.done, self.total)

    def close(self):
        if self.bar is not None:
            self.bar.close()


STAGES = ("rest_state", "phi0_force", "phi0_compression", "phi90_zero_force", "phi90_force",
          "phi90_displacement", "analysis")


class _Timer:
    def __init__(self, progress):
        self.seconds = {}
        self.progress = progress

    @contextmanager
    def __call__(self, name):
        self.progress.start(name)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = self.seconds.get(name, 0.0) + time.perf_counter() - t0
            self.progress.finish(name)


# ----------------------------------------------------------------------------------
# rows
# ----------------------------------------------------------------------------------
_WORK_ITEMS = ("pull", "separation")


def _row(state, family, path, unit, F_rest):
    """A flat record (scalars only) of one checked equilibrium."""
    r = state.record
    c = state.checks
    conv = r.get("convergence", {})
    tracer = sum(it["energy_pNum"] for it in r.get("constraints", []) if it["name"] not in _WORK_ITEMS)
    F = float(r["free_energy_pNum"])
    penalties = float(r["global_area_energy_pNum"]) + float(r["volume_energy_pNum"])
    fr = c["pulled_extreme_fraction"]
    return {
        "family": family, "path": int(path), "mode": MODE_CODES[r["mode"]],
        "force_pN": float(r["force_pN"]), "separation_um": float(r["separation_um"]),
        "target_separation_um": float(r.get("target_separation_um", math.nan)),
        "alpha13": float(r["alpha13"]), "alpha12": float(r["alpha12"]),
        "L1_um": float(r["L1_um"]), "L2_um": float(r["L2_um"]), "L3_um": float(r["L3_um"]),
        "free_energy_pNum": F, "energy_muR0sq": (F - F_rest) / unit,
        "energy_J": (F - F_rest) * PN_UM_TO_J,
        "bond_energy_pNum": float(r["bond_energy_pNum"]),
        "bending_energy_pNum": float(r["bending_energy_pNum"]),
        "local_area_energy_pNum": float(r["local_area_energy_pNum"]),
        "global_area_penalty_pNum": float(r["global_area_energy_pNum"]),
        "volume_penalty_pNum": float(r["volume_energy_pNum"]),
        "tracer_energy_pNum": float(tracer),
        "internal_energy_muR0sq": (F + penalties + tracer - F_rest) / unit,
        "area_rel_dev": float(r["area_rel_dev"]), "volume_rel_dev": float(r["volume_rel_dev"]),
        "max_holding_force_pN": float(r.get("max_holding_force_pN", 0.0)),
        "max_residual_force_pN": float(conv.get("max_residual_force_pN", math.nan)),
        "min_angle_deg": float(conv.get("min_angle_deg", math.nan)),
        "n_folded_edges": int(conv.get("n_folded_edges", -1)),
        "n_sharp_edges": int(conv.get("n_sharp_edges", -1)),
        "converged": bool(r.get("converged", False)), "valid": bool(c["ok"]),
        "thin_axis": THIN_AXIS_CODES[c["thin_axis_class"]],
        "thin_axis_class": c["thin_axis_class"],
        "section_anisotropy": float(c["section_anisotropy"]),
        "thin_axis_angle_deg": float(c["thin_axis_angle_deg"]),
        "material_phase_rad": float(c.get("material_phase_rad", math.nan)),
        "asymmetry": float(c.get("asymmetry", math.nan)), "cup": bool(c.get("cup", False)),
        "pulled_extreme_fraction_plus": float(fr[0]), "pulled_extreme_fraction_minus": float(fr[1]),
        "pulled_gap_plus_um": float(c["pulled_gap_um"][0]), "pulled_gap_minus_um": float(c["pulled_gap_um"][1]),
        "n_evaluations": int(r.get("n_evaluations_total", conv.get("n_evaluations", 0))),
        "reasons": "; ".join(c["reasons"]),
        "metastable": False, "fitted": False,
        "dF_dalpha13_work_muR0sq": math.nan, "f2_direct": math.nan, "f3_direct": math.nan,
        "F2_data_muR0sq": math.nan,
    }


class _Family:
    """The rows of one family and its protocol paths (lists of row indices; a path may
    start at a reference row of another path)."""

    def __init__(self, name):
        self.name = name
        self.rows = []
        self.paths = []   # dicts: name, ref (row index or None), rows [indices]

    def add_path(self, name, states, unit, F_rest, ref=None):
        pid = len(self.paths)
        idx = []
        for s in states:
            self.rows.append(_row(s, self.name, pid, unit, F_rest))
            idx.append(len(self.rows) - 1)
        self.paths.append({"name": name, "ref": ref, "rows": idx})
        return idx

    def sequence(self, pid):
        p = self.paths[pid]
        return ([p["ref"]] if p["ref"] is not None else []) + list(p["rows"])


# ----------------------------------------------------------------------------------
# analysis
# ----------------------------------------------------------------------------------
def _path_segments(fam, pid):
    """The path's states in protocol order (its reference state first), split at every
    state that fails a check into runs of consecutive valid states (lists of row indices)."""
    segments, current = [], []
    for i in fam.sequence(pid):
        if not fam.rows[i]["valid"]:
            if current:
                segments.append(current)
            current = []
            continue
        current.append(i)
    if current:
        segments.append(current)
    return segments


def _integral_check(fam, segment, unit):
    """∫ f dd along one continuous segment (trapezoid and cubic spline of f(d)) against
    F(end) − F(start) and E_int(end) − E_int(start), all in μR0²."""
    from scipy.interpolate import CubicSpline

    rows = [fam.rows[i] for i in segment]
    d = np.array([r["separation_um"] for r in rows])
    f = np.array([r["force_pN"] for r in rows])
    F = np.array([r["energy_muR0sq"] for r in rows])
    E = np.array([r["internal_energy_muR0sq"] for r in rows])
    w_trap = np.concatenate([[0.0], np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(d))]) / unit
    out = dict(n_states=len(rows), alpha13_range=[float(min(r["alpha13"] for r in rows)),
                                                   float(max(r["alpha13"] for r in rows))],
               delta_F=float(F[-1] - F[0]), delta_E_int=float(E[-1] - E[0]),
               work_trapezoid=float(w_trap[-1]))
    order = np.argsort(d)
    ds = d[order]
    if len(rows) >= 4 and np.all(np.diff(ds) > 1e-9) and (np.all(np.diff(d) > 0) or np.all(np.diff(d) < 0)):
        spline = CubicSpline(ds, f[order])
        w = float(spline.integrate(d[0], d[-1])) / unit
        out["work_spline"] = w
    else:
        out["work_spline"] = out["work_trapezoid"]
    out["discrepancy_F"] = out["delta_F"] - out["work_spline"]
    out["discrepancy_E_int"] = out["delta_E_int"] - out["work_spline"]
    out["discrepancy_F_trapezoid"] = out["delta_F"] - out["work_trapezoid"]
    scale = max(float(np.max(np.abs(F - F[0]))), 1e-12)
    out["relative_discrepancy_F"] = out["discrepancy_F"] / scale
    # per-step check (snap detection)
    dE = np.diff(E)
    dW = np.diff(w_trap)
    out["largest_step_mismatch"] = float(np.max(np.abs(dE - dW))) if len(rows) > 1 else 0.0
    return out


def _split_at_snaps(fam, segment, unit, jump_tol):
    """Split a segment where a step's ΔE_int and its trapezoid work differ by more than
    jump_tol + 0.1 |work| (μR0²): energy dissipated in a snap between branches."""
    out = [[segment[0]]]
    snaps = []
    for j, i in zip(segment[:-1], segment[1:]):
        a, b = fam.rows[j], fam.rows[i]
        work = 0.5 * (a["force_pN"] + b["force_pN"]) * (b["separation_um"] - a["separation_um"]) / unit
        dE = b["internal_energy_muR0sq"] - a["internal_energy_muR0sq"]
        if abs(dE - work) > jump_tol + 0.1 * abs(work):
            snaps.append(dict(frm=j, to=i, alpha13=[a["alpha13"], b["alpha13"]],
                              force_pN=[a["force_pN"], b["force_pN"]], delta_E_int=dE, work=work))
            out.append([i])
        else:
            out[-1].append(i)
    return out, snaps


def _effective_forces(fam, segment, unit):
    """∂F/∂α13 = f dd/dα13 (μR0²) at each state of a continuous segment (≥ 3 states,
    α13 strictly monotone along it)."""
    if len(segment) < 3:
        return
    a = np.array([fam.rows[i]["alpha13"] for i in segment])
    d = np.array([fam.rows[i]["separation_um"] for i in segment])
    f = np.array([fam.rows[i]["force_pN"] for i in segment])
    da = np.diff(a)
    if not (np.all(da > 1e-6) or np.all(da < -1e-6)):
        return
    dd_da = np.gradient(d, a, edge_order=2)
    for i, g in zip(segment, f * dd_da / unit):
        if math.isnan(fam.rows[i]["dF_dalpha13_work_muR0sq"]):
            fam.rows[i]["dF_dalpha13_work_muR0sq"] = float(g)


def _mark_metastable(fam, segments, tol, reach=0.01):
    """A valid state is metastable if another segment passes its α13 (between two
    consecutive states, or ends within ``reach`` of it) at a free energy lower by more
    than tol (μR0²)."""
    for si, seg in enumerate(segments):
        for i in seg:
            a_i = fam.rows[i]["alpha13"]
            F_i = fam.rows[i]["energy_muR0sq"]
            for sj, other in enumerate(segments):
                if sj == si or i in other:
                    continue
                for j, k in zip(other[:-1], other[1:]):
                    aj, ak = fam.rows[j]["alpha13"], fam.rows[k]["alpha13"]
                    if min(aj, ak) <= a_i <= max(aj, ak) and aj != ak:
                        t = (a_i - aj) / (ak - aj)
                        F_int = fam.rows[j]["energy_muR0sq"] * (1 - t) + fam.rows[k]["energy_muR0sq"] * t
                        if F_int < F_i - tol:
                            fam.rows[i]["metastable"] = True
                # just beyond the other segment's end (|Δα13| ≤ reach): compare with the end
                for j in (other[0], other[-1]):
                    if abs(fam.rows[j]["alpha13"] - a_i) <= reach and fam.rows[j]["energy_muR0sq"] < F_i - tol:
                        fam.rows[i]["metastable"] = True


def _analyse_family(fam, unit, opts):
    """Segments, snaps, integral checks, effective forces and metastable states."""
    all_segments, snaps, checks = [], [], []
    for pid, path in enumerate(fam.paths):
        for seg in _path_segments(fam, pid):
            pieces, s = _split_at_snaps(fam, seg, unit, opts["jump_tol"])
            snaps += [dict(path=path["name"], **x) for x in s]
            for piece in pieces:
                all_segments.append(piece)
                if len(piece) >= 2:
                    chk = _integral_check(fam, piece, unit)
                    chk["path"] = path["name"]
                    checks.append(chk)
                _effective_forces(fam, piece, unit)
    _mark_metastable(fam, all_segments, opts["metastable_tol"])
    return all_segments, snaps, checks


def _fit_rows(fam):
    rows = []
    seen = set()
    for i, r in enumerate(fam.rows):
        if r["valid"] and not r["metastable"] and i not in seen:
            seen.add(i)
            rows.append(r)
    rows.sort(key=lambda r: r["alpha13"])
    return rows


def _fixed_comparison(fit, fixed, lo, hi, n=401):
    """Curves of a fit and the fixed fit over [lo, hi]: largest absolute difference, where,
    and the largest difference relative to |fixed| where |fixed| is not small."""
    a = np.linspace(lo, hi, n)
    y, z = np.asarray(fit(a), dtype=float), np.asarray(fixed(a), dtype=float)
    diff = y - z
    k = int(np.argmax(np.abs(diff)))
    big = np.abs(z) > 0.05 * np.max(np.abs(z)) if np.any(z != 0) else np.zeros_like(z, bool)
    rel = float(np.max(np.abs(diff[big] / z[big]))) if np.any(big) else math.nan
    return dict(range=[float(lo), float(hi)], max_abs_difference=float(abs(diff[k])),
                at_alpha13=float(a[k]), calibrated_there=float(y[k]), fixed_there=float(z[k]),
                max_rel_difference=rel,
                check=float(max_curve_difference(fit, fixed, lo, hi, n)))


def fixed_fit_barrier(coefficients=FIXED_FITS, lo=-0.3, hi=0.3):
    """(α13, F*) of the minimum of F1 + F2 (the zero-force quarter-turn state a coefficient
    set implies), on [lo, hi] by a fine grid refined with Brent's method."""
    from scipy.optimize import minimize_scalar

    g = lambda a: float(coefficients.F1(a) + coefficients.F2(a))  # noqa: E731
    a = np.linspace(lo, hi, 601)
    k = int(np.argmin([g(v) for v in a]))
    b = (a[max(k - 1, 0)], a[min(k + 1, len(a) - 1)])
    if b[0] == b[1]:
        return float(a[k]), g(a[k])
    res = minimize_scalar(g, bounds=b, method="bounded", options=dict(xatol=1e-10))
    return float(res.x), float(res.fun)


def spacing_weights(x):
    """Least-squares weights that make a fit approximate the continuous L2 fit over the
    α13 range whatever the protocols' sampling density: each point weighs the α13 interval
    it stands for (half the distance to each neighbour in sorted order; the ends their
    half-interval), normalised to mean 1. Points at the same α13 share one interval."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="stable")
    xs = x[order]
    if len(xs) < 2 or xs[-1] == xs[0]:
        return np.ones_like(x)
    edges = np.concatenate([[xs[0]], 0.5 * (xs[1:] + xs[:-1]), [xs[-1]]])
    w_sorted = np.diff(edges)
    w = np.empty_like(x)
    w[order] = w_sorted
    floor = 1e-3 * (xs[-1] - xs[0]) / len(xs)
    w = np.maximum(w, floor)
    return w / w.mean()


def phi0_energy_interpolant(a0, F0, F1_fit):
    """F(α13, 0) (μR0²) at any α13 from the φ = 0 equilibria (a0, F0): a monotone cubic
    (PCHIP) through the data inside their α13 range; outside it the fitted F1, shifted to
    join the interpolant continuously. F2's data are F(α13, π/2) minus this, not minus the
    global quartic fit, whose residual (~0.01–0.05 μR0² near α13 = 0) is comparable to F2."""
    from scipy.interpolate import PchipInterpolator

    a0 = np.asarray(a0, dtype=float)
    F0 = np.asarray(F0, dtype=float)
    order = np.argsort(a0, kind="stable")
    a_s, F_s = a0[order], F0[order]
    keep = np.concatenate([[True], np.diff(a_s) > 1e-9])
    a_s, F_s = a_s[keep], F_s[keep]
    if len(a_s) < 2:
        return lambda a: np.asarray(F1_fit(a), dtype=float)
    inner = PchipInterpolator(a_s, F_s, extrapolate=False)
    lo, hi = a_s[0], a_s[-1]
    shift_lo = float(F_s[0] - F1_fit(lo))
    shift_hi = float(F_s[-1] - F1_fit(hi))

    def F(a):
        a = np.asarray(a, dtype=float)
        out = np.asarray(inner(a), dtype=float)
        out = np.where(a < lo, F1_fit(a) + shift_lo, out)
        out = np.where(a > hi, F1_fit(a) + shift_hi, out)
        return out

    return F


def tangent_F2(F1, a_star, F_star, x_range=None, data=None):
    """The tangent construction of F2 (spec 2.5 (b)) as a fit record: the straight line
    c0 + c1 α13 for which F1 + F2 is stationary at the zero-force quarter-turn state a*
    with the state's own energy, c1 = −F1′(a*), c0 = F(a*, π/2) − F1(a*) − c1 a*.

    F1: the fitted F1 (a PolynomialFit; its covariance is propagated to c0, c1); a_star
    (α13) and F_star (μR0²): the zero-force state; x_range: the α13 range to state (default
    a* alone); data: optional (α13, F2 data) arrays for the RMS residual of the line.
    With the paper's a* = −0.1, F* = 0.138 it gives ≈ 0.17 + 0.76 α13 (its 0.2 + 0.8 α13)."""
    a = float(a_star)
    pw = np.array(F1.powers, dtype=float)
    c1 = -float(F1.derivative(a))
    c0 = float(F_star) - float(F1(a)) - c1 * a
    # dc1/dc_k = −k a^(k−1), dc0/dc_k = (k − 1) a^k
    J = np.stack([(pw - 1.0) * a ** pw, -pw * a ** np.maximum(pw - 1.0, 0.0)])
    cov = J @ np.asarray(F1.covariance) @ J.T
    rms, n = 0.0, 1
    if data is not None and len(data[0]):
        x, y = (np.asarray(v, dtype=float) for v in data)
        rms, n = float(np.sqrt(np.mean((c0 + c1 * x - y) ** 2))), int(len(x))
    rng = (a, a) if x_range is None else (float(x_range[0]), float(x_range[1]))
    return PolynomialFit("F2", (0, 1), np.array([c0, c1]), cov, rms, rng, n, UNITS["F2"])


def F2_lines(rows, F1, zero, opts):
    """All three constructions of F2 (spec 2.5, :data:`F2_CONSTRUCTIONS`) from the π/2 rows
    that carry F2 data (``F2_data_muR0sq``): ``full``, least squares over every row;
    ``window``, over the rows inside ``opts['F2_window']``; ``tangent``
    (:func:`tangent_F2`) at the zero-force state ``zero`` = (α13, F μR0²), its residual
    taken over the window rows. Least squares use ``opts['powers']['F2']``; the tangent is a
    line and refuses other powers. Returns ({name: PolynomialFit}, {name: rows used})."""
    powers = opts["powers"]["F2"]
    if not rows:
        raise ValueError("no valid quarter-turn state lies inside the phi = 0 alpha13 range; F2 cannot be fitted")
    w_lo, w_hi = opts["F2_window"]
    window = [r for r in rows if w_lo <= r["alpha13"] <= w_hi]
    lines, used = {}, {"full": list(rows), "window": window}
    for name, sel in (("full", rows), ("window", window)):
        if len(sel) < len(powers) + 1:
            if name == opts["F2_construction"]:
                raise ValueError(f"only {len(sel)} valid quarter-turn states lie inside the {name} range "
                                 f"(F2 window [{w_lo:g}, {w_hi:g}]); F2 cannot be fitted")
            continue
        a = np.array([r["alpha13"] for r in sel])
        y = np.array([r["F2_data_muR0sq"] for r in sel])
        w = spacing_weights(a) if opts["weighting"] == "spacing" else None
        lines[name] = fit_polynomial("F2", a, y, powers, weights=w, units=UNITS["F2"])
    if tuple(powers) == (0, 1):
        a_all = [r["alpha13"] for r in rows]
        lines["tangent"] = tangent_F2(F1, zero[0], zero[1], (min(a_all), max(a_all)),
                                      ([r["alpha13"] for r in window], [r["F2_data_muR0sq"] for r in window]))
        used["tangent"] = list(rows)
    elif opts["F2_construction"] == "tangent":
        raise ValueError(f"powers[F2]={tuple(powers)}: the tangent construction is a straight line (powers 0, 1); "
                         f"a higher degree needs F2_construction 'full' or 'window'")
    return lines, used


def _fits(phi0_rows, phi90_rows, opts, zero):
    """F1, α12, f2, f3 from the φ = 0 rows; F2 from the π/2 rows by the construction
    ``opts['F2_construction']`` (see the module doc); zero = (α13, F μR0²) of the
    zero-force quarter-turn state (for the tangent construction)."""
    from reduced_model.shape_factors import ellipsoid_factors, ellipsoid_factors_from_alphas

    powers = opts["powers"]
    a0 = np.array([r["alpha13"] for r in phi0_rows])
    w0 = spacing_weights(a0) if opts["weighting"] == "spacing" else None
    fits = {}
    F0 = np.array([r["energy_muR0sq"] for r in phi0_rows])
    wF = np.ones_like(F0) if w0 is None else np.array(w0)
    if opts["F1_relative_floor"] is not None:
        # relative residuals (with a floor): F spans 1e-3 … 7 μR0², and an absolute fit is
        # set by the largest energies alone (at N = 1200 it missed the data near α13 = 0,
        # where the dynamics lives, by a factor of three)
        wF = wF / (np.abs(F0) + float(opts["F1_relative_floor"])) ** 2
        wF = wF / wF.mean()
    fits["F1"] = fit_polynomial("F1", a0, F0, powers["F1"], weights=wF, units=UNITS["F1"])
    fits["alpha12"] = fit_polynomial("alpha12", a0, [r["alpha12"] for r in phi0_rows], powers["alpha12"],
                                     weights=w0, units=UNITS["alpha12"])
    lo, hi = float(a0.min()), float(a0.max())
    grid = np.linspace(lo, hi, int(opts["f_grid_points"]))
    a12 = fits["alpha12"](grid)
    keep = (a12 > 1e-3) & (a12 < 1 - 1e-3)
    if keep.sum() < max(len(powers["f2"]), len(powers["f3"])) + 1:
        raise ValueError("the fitted alpha12(alpha13) leaves (0, 1) on most of the phi = 0 range; "
                         "f2, f3 cannot be derived")
    sf = ellipsoid_factors_from_alphas(a12[keep], grid[keep])
    fits["f2"] = fit_polynomial("f2", grid[keep], sf.f2, powers["f2"], units=UNITS["f2"])
    fits["f3"] = fit_polynomial("f3", grid[keep], sf.f3, powers["f3"], units=UNITS["f3"])
    derived = dict(alpha13=grid[keep], f2=np.asarray(sf.f2), f3=np.asarray(sf.f3))
    # direct ellipsoid factors of the mesh's L1, L2, L3 at the φ = 0 states
    for r in phi0_rows:
        if r["L1_um"] > r["L2_um"]:
            d = ellipsoid_factors(0.5 * r["L1_um"], 0.5 * r["L2_um"], 0.5 * r["L3_um"])
            r["f2_direct"], r["f3_direct"] = float(d.f2), float(d.f3)
    # F2 data = F(α13, π/2) − F(α13, 0) on the π/2 states inside the φ = 0 range, extended by
    # f1_extrapolation on each side (F(α13, 0) there from the fitted F1, joined to the data:
    # it lets the zero-force quarter-turn state in when φ = 0 compression stops short of it)
    ext = float(opts["f1_extrapolation"])
    usable = [r for r in phi90_rows if lo - ext <= r["alpha13"] <= hi + ext]
    F_phi0 = phi0_energy_interpolant(a0, F0, fits["F1"])
    for r in usable:
        r["F2_data_muR0sq"] = float(r["energy_muR0sq"] - F_phi0(r["alpha13"]))
    lines, used = F2_lines(usable, fits["F1"], zero, opts)
    fits["F2"] = lines[opts["F2_construction"]]
    for r in phi0_rows:
        r["fitted"] = True
    for r in used[opts["F2_construction"]]:
        r["fitted"] = True
    return {n: fits[n] for n in ("F1", "F2", "alpha12", "f2", "f3")}, derived, lines


def _direct_factor_comparison(fits, phi0_rows):
    out = {}
    for name in ("f2", "f3"):
        pts = [(r["alpha13"], r[f"{name}_direct"]) for r in phi0_rows if math.isfinite(r[f"{name}_direct"])]
        if not pts:
            continue
        a, v = np.array(pts).T
        diff = v - fits[name](a)
        out[name] = dict(n_points=int(len(a)), max_abs_difference=float(np.max(np.abs(diff))),
                         rms_difference=float(np.sqrt(np.mean(diff ** 2))),
                         max_rel_difference=float(np.max(np.abs(diff / v))))
    return out


def _effective_force_comparison(fits, phi0_rows, phi90_rows):
    """Work-conjugate forces f dd/dα13 against the derivative of the fitted curves."""
    out = {}
    for fam, rows, curve in (("phi0", phi0_rows, fits["F1"].derivative),
                             ("phi90", phi90_rows,
                              lambda a: fits["F1"].derivative(a) + fits["F2"].derivative(a))):
        pts = [(r["alpha13"], r["dF_dalpha13_work_muR0sq"]) for r in rows
               if math.isfinite(r["dF_dalpha13_work_muR0sq"]) and r["fitted"]]
        if len(pts) < 2:
            continue
        a, g = np.array(pts).T
        diff = g - curve(a)
        out[fam] = dict(n_points=int(len(a)), alpha13_range=[float(a.min()), float(a.max())],
                        max_abs_difference=float(np.max(np.abs(diff))),
                        rms_difference=float(np.sqrt(np.mean(diff ** 2))),
                        scale=float(np.max(np.abs(g))))
    return out


def _reach(fam, path_names, direction):
    """How far a protocol went: the last valid state and the first invalid one."""
    out = {}
    for pid, p in enumerate(fam.paths):
        if p["name"] not in path_names:
            continue
        rows = [fam.rows[i] for i in p["rows"]]
        valid = [r for r in rows if r["valid"]]
        bad = [r for r in rows if not r["valid"]]
        rec = {"n_states": len(rows), "n_valid": len(valid)}
        if valid:
            last = min(valid, key=lambda r: r["alpha13"]) if direction == "down" else \
                max(valid, key=lambda r: r["alpha13"])
            rec.update(last_valid_alpha13=last["alpha13"], last_valid_force_pN=last["force_pN"],
                       last_valid_separation_um=last["separation_um"])
        if bad:
            b = bad[0]
            rec.update(first_invalid_alpha13=b["alpha13"], first_invalid_force_pN=b["force_pN"],
                       first_invalid_separation_um=b["separation_um"], first_invalid_reasons=b["reasons"],
                       first_invalid_energy_muR0sq=b["energy_muR0sq"],
                       first_invalid_thin_axis=b["thin_axis_class"])
        out[p["name"]] = rec
    return out


def _zero_crossing(fam, path_names):
    """The zero-force state approached from both sides by displacement control: the valid
    displacement-controlled states of the given paths (their reference state left out),
    sorted by separation; α13, separation and F (μR0²) where their force changes sign,
    by linear interpolation between the two bracketing states (None if it never does)."""
    rows = [fam.rows[i] for p in fam.paths if p["name"] in path_names for i in p["rows"]
            if fam.rows[i]["valid"] and fam.rows[i]["mode"] == MODE_CODES["displacement"]]
    rows.sort(key=lambda r: r["separation_um"])
    for a, b in zip(rows[:-1], rows[1:]):
        if a["force_pN"] * b["force_pN"] <= 0.0 and a["force_pN"] != b["force_pN"]:
            t = a["force_pN"] / (a["force_pN"] - b["force_pN"])
            lerp = lambda key: float(a[key] + t * (b[key] - a[key]))  # noqa: E731
            return dict(alpha13=lerp("alpha13"), separation_um=lerp("separation_um"),
                        energy_muR0sq=lerp("energy_muR0sq"),
                        bracket_forces_pN=[a["force_pN"], b["force_pN"]])
    return None


def _jsonable(v):
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if math.isfinite(v) else None
    return v


_STORED_COLUMNS = [k for k in COLUMN_UNITS]


def _columns(rows):
    out = {}
    for key in _STORED_COLUMNS:
        vals = [r[key] for r in rows]
        if key == "reasons":
            out[key] = np.array([v.encode("utf-8") for v in vals], dtype="S") if vals else np.zeros(0, "S1")
        elif key in ("converged", "valid", "fitted", "metastable", "cup"):
            out[key] = np.array(vals, dtype=bool)
        elif key in ("mode", "path", "thin_axis", "n_folded_edges", "n_sharp_edges", "n_evaluations"):
            out[key] = np.array(vals, dtype=np.int64)
        else:
            out[key] = np.array(vals, dtype=np.float64)
    return out


def _fit_summary(fits, rows0, rows90, lines, construction):
    """Everything in the summary that depends on the fits: the comparison with the fixed
    fits (curves over each fit's range; F1 also over 0.05–0.3), the minimum of F1 + F2
    the calibrated set implies, the direct ellipsoid factors, the effective forces, and
    every F2 construction (``F2_constructions``: each line, and which one the set uses)."""
    from reduced_model.coefficients import CoefficientSet

    vs_fixed = {name: _fixed_comparison(fits[name], FIXED_FITS.functions()[name], *fits[name].x_range)
                for name in fits}
    lo1 = max(0.05, fits["F1"].x_range[0])
    hi1 = min(0.3, fits["F1"].x_range[1])
    vs_fixed["F1_0.05_0.3"] = _fixed_comparison(fits["F1"], FIXED_FITS.F1, lo1, hi1)
    cal_set = CoefficientSet("calibrated", *(fits[k].polynomial() for k in ("F1", "F2", "alpha12", "f2", "f3")))
    cal_a, cal_F = fixed_fit_barrier(cal_set)
    lo, hi = fits["F1"].x_range
    return {
        "fits": {k: v.as_dict() for k, v in fits.items()},
        "vs_fixed_fits": vs_fixed,
        "calibrated_min_F1_plus_F2": dict(alpha13=cal_a, energy_muR0sq=cal_F),
        "direct_ellipsoid_factors": _direct_factor_comparison(fits, rows0),
        "effective_forces": _effective_force_comparison(fits, rows0, rows90),
        "F2_points_with_extrapolated_F1": int(sum(1 for r in rows90 if r["fitted"] and not lo <= r["alpha13"] <= hi)),
        "n_fitted": {"phi0": int(sum(r["fitted"] for r in rows0)), "phi90": int(sum(r["fitted"] for r in rows90))},
        "F2_construction": construction,
        "F2_constructions": {name: dict(fit.as_dict(), **_min_with_F2(fits, fit)) for name, fit in lines.items()},
    }


def _min_with_F2(fits, F2):
    """The minimum of F1 + F2 (α13, μR0²) for another F2 line with the set's other fits."""
    from reduced_model.coefficients import CoefficientSet

    cs = CoefficientSet("calibrated", fits["F1"].polynomial(), F2.polynomial(),
                        *(fits[k].polynomial() for k in ("alpha12", "f2", "f3")))
    a, F = fixed_fit_barrier(cs)
    return dict(min_F1_plus_F2=dict(alpha13=a, energy_muR0sq=F))


def _opts_from(calibration, overrides):
    stored = dict(calibration.parameters.get("options", {}) or {})
    base = {k: v for k, v in stored.items() if k in DEFAULT_OPTIONS}
    base.update(overrides)
    if "powers" not in overrides:
        base["powers"] = calibration.parameters.get("powers")
    for key in ("phi0_forces_pN", "phi90_tension_offsets_um", "F2_window"):
        if key in base and isinstance(base[key], list):
            base[key] = tuple(base[key])
    return _options(base)


def refit(calibration: Calibration, **options) -> Calibration:
    """The fits again from the equilibria stored in a calibration (or a potentials file
    read back), without mesh work: other powers (``powers={'F2': (0, 1, 2)}``),
    ``weighting``, ``F2_window``, ``f1_extrapolation``, ``f_grid_points``. Returns a new
    Calibration with the new fits, the 'fitted' and 'F2_data_muR0sq' columns and the
    fit-dependent summary updated, and the options recorded."""
    import copy

    allowed = {"powers", "weighting", "F2_window", "F2_construction", "f1_extrapolation", "f_grid_points",
               "F1_relative_floor", "command", "scene"}
    bad = sorted(set(options) - allowed)
    if bad:
        raise ValueError(f"refit: option {bad[0]!r} needs new equilibria (run calibrate); refit accepts "
                         f"{', '.join(sorted(allowed))}")
    opts = _opts_from(calibration, options)
    eq = {fam: {k: np.array(v) for k, v in t.items()} for fam, t in calibration.equilibria.items()}
    rows = {}
    for fam in FAMILIES:
        t = eq[fam]
        n = len(t["alpha13"])
        fam_rows = []
        for i in range(n):
            r = {k: (t[k][i].item() if hasattr(t[k][i], "item") else t[k][i]) for k in t}
            r["fitted"] = False
            r["F2_data_muR0sq"] = math.nan
            r["f2_direct"] = r["f3_direct"] = math.nan
            fam_rows.append(r)
        rows[fam] = fam_rows
    pick = lambda fam: sorted((r for r in rows[fam] if r["valid"] and not r["metastable"]),  # noqa: E731
                              key=lambda r: r["alpha13"])
    rows0, rows90 = pick("phi0"), pick("phi90")
    z = (calibration.parameters.get("summary", {}) or {}).get("quarter_turn_zero_force", {}) or {}
    fits, derived, lines = _fits(rows0, rows90, opts, (z.get("alpha13"), z.get("energy_muR0sq")))
    for fam in FAMILIES:
        for key in ("fitted", "F2_data_muR0sq", "f2_direct", "f3_direct"):
            dtype = eq[fam][key].dtype if key in eq[fam] else (bool if key == "fitted" else np.float64)
            eq[fam][key] = np.array([r[key] for r in rows[fam]], dtype=dtype)
    params = copy.deepcopy(calibration.parameters)
    summary = dict(params.get("summary", {}) or {})
    summary.update(_jsonable(_fit_summary(fits, rows0, rows90, lines, opts["F2_construction"])))
    zero = dict(summary.get("quarter_turn_zero_force", {}) or {})
    zero["calibrated_min_F1_plus_F2"] = summary["calibrated_min_F1_plus_F2"]
    summary["quarter_turn_zero_force"] = zero
    summary["derived_factors_grid"] = {k: [float(v) for v in vals] for k, vals in derived.items()}
    summary["refit"] = _jsonable({k: v for k, v in options.items() if k not in ("command", "scene")})
    params["summary"] = summary
    params["options"] = _jsonable({k: v for k, v in opts.items() if k not in ("command", "scene")})
    params["powers"] = {k: list(v) for k, v in opts["powers"].items()}
    prov = default_provenance(command=options.get("command") or
                              f"pipeline.calibration.refit({calibration.source or 'calibration'}, {options})",
                              scene=options.get("scene", ""))
    prov["refit_of"] = dict(calibration.provenance or {})
    prov["code_sha256"] = calibration_code_sha256()
    prov["code_files"] = list(CALIBRATION_CODE)
    return Calibration(fits=fits, alpha13_max=calibration.alpha13_max, equilibria=eq,
                       equilibria_units=copy.deepcopy(calibration.equilibria_units), mesh=calibration.mesh,
                       parameters=params, provenance=_jsonable(prov), source=calibration.source)


# ----------------------------------------------------------------------------------
# the whole calibration
# ----------------------------------------------------------------------------------
def preset_arguments(preset=None, n_vertices=None, options=None):
    """(n_vertices, options) of :func:`calibrate` for an accuracy preset of
    :mod:`mesh_sim.presets` ('fast', 'standard', 'precise' or None): the preset's values
    (N, minimizer tolerance, bead contact, stretch points) wherever the caller gave none;
    explicit arguments win. Without a preset: N = 578 and the given options."""
    options = dict(options or {})
    if preset is None:
        return (578 if n_vertices is None else n_vertices), options
    from mesh_sim.presets import preset as _preset

    values = _preset(preset)
    n = values.pop("n_vertices")
    for key, value in values.items():
        options.setdefault(key, value)
    return (n if n_vertices is None else n_vertices), options


def calibrate(n_vertices=None, shear_modulus=6.0, bending_rigidity=0.2, area=135.0, volume=94.0,
              progress=True, preset=None, **options) -> Calibration:
    """Regenerate F1, F2, α12, f2, f3 from the membrane mesh (spec 2.4–2.5).

    n_vertices: mesh resolution (100 … 200 000; default 578, or the preset's);
    shear_modulus μ (pN/μm, > 0); bending_rigidity κ (pN·μm, ≥ 0); area S (μm², > 0) and
    volume V (μm³, 0 < V < 4πR0³/3); progress: True (tqdm bar on stderr if it is a
    terminal), False, or a callable progress(stage, done, total). preset: None or an
    accuracy preset of :mod:`mesh_sim.presets` ('fast', 'standard' = the defaults,
    'precise'), which sets N, the minimizer tolerance and the stretch points; explicit
    arguments override it, and the preset is recorded in the summary and the provenance.
    options: see :data:`DEFAULT_OPTIONS` (protocols, fit powers, tolerances, the command
    line for the provenance).

    Returns a Calibration whose ``parameters['summary']`` holds the quarter-turn
    zero-force state, the reach of every protocol, the energy-vs-work checks, the
    comparison with the fixed fits and the timings by stage (s).
    """
    from mesh_sim.mesh import MAX_VERTICES, MIN_VERTICES
    from mesh_sim.quarter_turn import mirror_softening, phi0_setup
    from mesh_sim.rest_state import build_rest_state

    given = set(options) | ({"n_vertices"} if n_vertices is not None else set())
    n_vertices, options = preset_arguments(preset, n_vertices, options)
    n = int(_check_number("n_vertices", n_vertices, MIN_VERTICES, MAX_VERTICES))
    if n != n_vertices:
        raise ValueError(f"n_vertices={n_vertices!r}: must be an integer between {MIN_VERTICES} and {MAX_VERTICES}")
    mu = _check_number("shear_modulus", shear_modulus, 0.0, lo_open=True, unit="pN/um")
    kappa = _check_number("bending_rigidity", bending_rigidity, 0.0, unit="pN*um")
    S = _check_number("area", area, 0.0, lo_open=True, unit="um^2")
    R0 = math.sqrt(S / (4.0 * math.pi))
    v_max = 4.0 * math.pi * R0 ** 3 / 3.0
    V = _check_number("volume", volume, 0.0, v_max * 0.999, lo_open=True, unit="um^3 (below the sphere's)")
    opts = _options(options)
    unit = energy_unit_pNum(mu, S)
    t_all = time.perf_counter()
    prog = _Progress(progress, len(STAGES))
    timer = _Timer(prog)
    model_params = dict(mu=mu, kappa=kappa, local_area=bool(opts["local_area"]))
    if opts["k_local"] is not None:
        model_params["k_local"] = _check_number("k_local", opts["k_local"], 0.0, unit="pN/um")
    common = dict(contact_diameter_um=opts["contact_diameter_um"], tracer_stiffness=opts["tracer_stiffness"],
                  force_tol_pN=opts["force_tol_pN"], round_anisotropy=opts["round_anisotropy"])
    try:
        with timer("rest_state"):
            rest = build_rest_state(n, seed=int(opts["seed"]), area_target=S, volume_target=V,
                                    n_relaxations=int(opts["n_relaxations"]),
                                    force_tol_pN=float(opts["force_tol_pN"]), **model_params)
            F_rest = rest.model.terms(rest.vertices)["free_energy"]
        phi0, phi90 = _Family("phi0"), _Family("phi90")

        # ---- φ = 0 --------------------------------------------------------------------
        p0 = phi0_setup(rest, **common)
        with timer("phi0_force"):
            forces = sorted(float(f) for f in opts["phi0_forces_pN"])
            if not forces or forces[0] != 0.0:
                forces = [0.0] + [f for f in forces if f > 0]
            states = p0.force(forces, stop_when_invalid=True)
            idx = phi0.add_path("phi0_force", states, unit, F_rest)
            zero0 = states[0]
        with timer("phi0_compression"):
            d_rest = p0.separation(zero0.x)
            step = float(opts["phi0_compression_step_um"])
            states, x = [], zero0.x
            for k in range(1, int(opts["phi0_max_compression_um"] / step + 1e-9) + 1):
                s = p0.displacement([d_rest - k * step], x)[0]
                states.append(s)
                if not s.ok or s.record["alpha13"] < opts["phi0_min_alpha13"]:
                    break
                x = s.x
            phi0.add_path("phi0_compression", states, unit, F_rest, ref=idx[0])

        # ---- φ = π/2 ------------------------------------------------------------------
        with timer("phi90_zero_force"):
            branch = opts["phi90_branch"]
            p90, descent = phi90_zero_force_state(rest, opts, common, branch)
            idx90 = phi90.add_path("phi90_descent", descent, unit, F_rest)
            held, zero = descent[0], descent[-1]
            branches = {branch: zero_force_record(p90, zero, F_rest, unit)}
            if opts["mirror_softening"] and branch == "symmetric" and zero.ok:
                branches[branch]["mirror_softening"] = mirror_softening(p90, zero, unit_pNum=unit)
            if opts["both_branches"]:
                other = PHI90_BRANCHES[1 - PHI90_BRANCHES.index(branch)]
                p_o, d_o = phi90_zero_force_state(rest, opts, common, other)
                branches[other] = zero_force_record(p_o, d_o[-1], F_rest, unit)
        with timer("phi90_force"):
            # from the (settled) zero-force state, so that the force-control branch is the
            # lowest one even where the descent ran on a metastable branch (N = 2500)
            f_zero = float(zero.record["force_pN"])
            fstep = float(opts["phi90_force_step_pN"])
            first = math.floor(max(f_zero, 0.0) / fstep + 1.0) * fstep
            # finer steps first: the body is soft near zero force (d grows by ~1.3 μm over the
            # first 2.5 pN at N = 578), and the work integral needs them
            fine = [f for f in np.arange(0.5, first - 1e-9, 0.5) if f > f_zero]
            forces = fine + list(np.arange(first, float(opts["phi90_max_force_pN"]) + 1e-9, fstep))
            # the tension branch ends where the protocol says (a stated α13), not where a
            # fold happens to come: a fold point moves with the last bits of a sum
            states = p90.force(forces, zero.x, f_zero, max_substep_pN=fstep, stop_when_invalid=True,
                               max_alpha13=float(opts["phi90_max_alpha13"])) if forces else []
            phi90.add_path("phi90_force", states, unit, F_rest, ref=idx90[-1])
        with timer("phi90_displacement"):
            d0 = p90.separation(zero.x)
            cstep = float(opts["phi90_compression_step_um"])
            ncomp = int(float(opts["phi90_max_compression_um"]) / cstep + 1e-9)
            comp = p90.displacement([d0 - k * cstep for k in range(1, ncomp + 1)], zero.x,
                                    max_substep_um=cstep, stop_when_invalid=True) if ncomp else []
            phi90.add_path("phi90_compression", comp, unit, F_rest, ref=idx90[-1])
            offs = sorted(float(o) for o in opts["phi90_tension_offsets_um"] if o > 0)
            tens = p90.displacement([d0 + o for o in offs], zero.x, max_substep_um=0.1,
                                    stop_when_invalid=True) if offs else []
            phi90.add_path("phi90_tension", tens, unit, F_rest, ref=idx90[-1])

        # ---- analysis -----------------------------------------------------------------
        with timer("analysis"):
            seg0, snaps0, int0 = _analyse_family(phi0, unit, opts)
            seg90, snaps90, int90 = _analyse_family(phi90, unit, opts)
            rows0, rows90 = _fit_rows(phi0), _fit_rows(phi90)
            zrow = phi90.rows[idx90[-1]]
            fits, derived, lines = _fits(rows0, rows90, opts, (zrow["alpha13"], zrow["energy_muR0sq"]))
            fsum = _fit_summary(fits, rows0, rows90, lines, opts["F2_construction"])
            if "tangent" in fsum["F2_constructions"]:
                # the tangent construction assumes ∂F(α13, π/2)/∂α13 = 0 at its state: say so
                # when the protocol could not bring the force to zero (it keeps the state)
                f_res = abs(float(zrow["force_pN"]))
                fsum["F2_constructions"]["tangent"].update(
                    zero_force_residual_pN=f_res, at_zero_force=f_res <= ZERO_FORCE_TOL_PN)
            fixed_a, fixed_F = fixed_fit_barrier(FIXED_FITS)
            hold = [r["max_holding_force_pN"] for r in phi90.rows if r["valid"]]
            summary = {
                "energy_unit_pNum": unit, "energy_unit_J": unit * PN_UM_TO_J, "R0_um": R0,
                "rest": dict(free_energy_pNum=F_rest, **{k: _jsonable(v) for k, v in rest.quality().items()
                                                         if isinstance(v, (int, float, bool, np.floating, np.integer))}),
                "quarter_turn_start": p90.start.summary(),
                "patches": dict(phi0_pulled=[int(len(p)) for p in p0.pulled], **p90.patches.sizes()),
                "quarter_turn_held": dict(separation_um=held.record["separation_um"],
                                          force_pN=held.record["force_pN"], alpha13=held.record["alpha13"],
                                          energy_muR0sq=phi90.rows[idx90[0]]["energy_muR0sq"]),
                "quarter_turn_zero_force": dict(
                    alpha13=zrow["alpha13"], alpha12=zrow["alpha12"], energy_J=zrow["energy_J"],
                    energy_muR0sq=zrow["energy_muR0sq"], energy_pNum=zrow["energy_muR0sq"] * unit,
                    L1_um=zrow["L1_um"], L2_um=zrow["L2_um"], L3_um=zrow["L3_um"],
                    separation_um=zrow["separation_um"], valid=zrow["valid"], reasons=zrow["reasons"],
                    thin_axis=zrow["thin_axis_class"], section_anisotropy=zrow["section_anisotropy"],
                    material_phase_rad=zrow["material_phase_rad"],
                    max_holding_force_pN=zrow["max_holding_force_pN"],
                    force_pN=zrow["force_pN"],
                    method=zero.record.get("zero_force_method", ""),
                    failed_attempt=zero.record.get("zero_force_failed_attempt"),
                    held_fraction=held.record.get("held_fraction"),
                    holding_forces=[{k: it[k] for k in ("name", "holding_force_norm_pN", "residual_um")}
                                    for it in zero.record["constraints"] if "holding_force_norm_pN" in it],
                    fixed_fits_min_F1_plus_F2=dict(alpha13=fixed_a, energy_muR0sq=fixed_F),
                    calibrated_min_F1_plus_F2=fsum["calibrated_min_F1_plus_F2"],
                    ratio_to_fixed_fits=zrow["energy_muR0sq"] / fixed_F,
                    asymmetry=zrow["asymmetry"], cup=zrow["cup"], branch=branch),
                "phi90_branch": branch,
                "phi90_branches": branches,
                "phi90_tension_stop": dict(rule=(states[-1].record.get("stopped_by") if states else None),
                                           max_alpha13=float(opts["phi90_max_alpha13"]),
                                           max_force_pN=float(opts["phi90_max_force_pN"])),
                "displacement_zero_crossing": _zero_crossing(phi90, ("phi90_compression", "phi90_tension")),
                "holding_forces_pN": dict(max=float(max(hold)) if hold else math.nan,
                                          median=float(np.median(hold)) if hold else math.nan),
                "reach": {"phi0": _reach(phi0, ("phi0_force",), "up") | _reach(phi0, ("phi0_compression",), "down"),
                          "phi90": _reach(phi90, ("phi90_force", "phi90_tension"), "up")
                          | _reach(phi90, ("phi90_compression", "phi90_descent"), "down")},
                "snaps": {"phi0": snaps0, "phi90": snaps90},
                "integral_checks": {"phi0": int0, "phi90": int90},
                "n_states": {"phi0": len(phi0.rows), "phi90": len(phi90.rows)},
                "n_metastable": {"phi0": int(sum(r["metastable"] for r in phi0.rows)),
                                 "phi90": int(sum(r["metastable"] for r in phi90.rows))},
                "paths": {"phi0": [p["name"] for p in phi0.paths], "phi90": [p["name"] for p in phi90.paths]},
                "local_area_term": bool(opts["local_area"]),
                "preset": _preset_record(preset, given),
            }
            summary.update(fsum)
            # the largest discrepancy of the energy-vs-work check over all continuous paths
            allchk = int0 + int90
            if allchk:
                worst = max(allchk, key=lambda c: abs(c["discrepancy_F"]))
                summary["integral_check_worst"] = dict(path=worst["path"], discrepancy_F=worst["discrepancy_F"],
                                                       relative=worst["relative_discrepancy_F"],
                                                       discrepancy_E_int=worst["discrepancy_E_int"])
    finally:
        prog.close()
    timings = dict(timer.seconds)
    timings["total"] = time.perf_counter() - t_all
    summary["timings_s"] = timings
    summary["derived_factors_grid"] = {k: [float(v) for v in vals] for k, vals in derived.items()}

    generator = dict(rest.generator)
    generator.update(function="mesh_sim.rest_state.build_rest_state", area_target=S, volume_target=V,
                     **{k: v for k, v in model_params.items()})
    mesh = dict(vertices=np.array(rest.vertices), faces=np.array(rest.faces, dtype=np.int64),
                r0=np.array(rest.model.r0), generator=_jsonable(generator))
    parameters = dict(
        n_vertices=n, shear_modulus_pN_per_um=mu, bending_rigidity_pNum=kappa, area_um2=S, volume_um3=V,
        reduced_volume=V / v_max, model=_jsonable(rest.model.parameters()),
        options=_jsonable({k: v for k, v in opts.items() if k not in ("command", "scene")}),
        powers={k: list(v) for k, v in opts["powers"].items()},
        alpha13_max=FIXED_FITS.alpha13_max,
        summary=_jsonable(summary),
    )
    units = {fam: dict(COLUMN_UNITS) for fam in FAMILIES}
    equilibria = {"phi0": _columns(phi0.rows), "phi90": _columns(phi90.rows)}
    command = opts["command"] or (f"pipeline.calibration.calibrate(n_vertices={n}, shear_modulus={mu:g}, "
                                  f"bending_rigidity={kappa:g}, area={S:g}, volume={V:g}"
                                  + (f", preset={preset!r})" if preset else ")"))
    provenance = default_provenance(command=command, scene=opts["scene"])
    provenance["preset"] = preset or ""
    provenance["code_sha256"] = calibration_code_sha256()
    provenance["code_files"] = list(CALIBRATION_CODE)
    return Calibration(fits=fits, alpha13_max=FIXED_FITS.alpha13_max, equilibria=equilibria,
                       equilibria_units=units, mesh=mesh, parameters=parameters,
                       provenance=provenance, source=f"calibration N={n}")


def phi90_zero_force_state(rest, opts, common, branch):
    """The quarter-turn setup of one branch ('symmetric' or 'free', spec 2.4) and the path
    to its zero-force state (:func:`mesh_sim.quarter_turn.quarter_turn_zero_force`; the
    last state is the zero-force one)."""
    from mesh_sim.quarter_turn import quarter_turn_setup, quarter_turn_zero_force

    p90 = quarter_turn_setup(rest, hold_x3_rim=opts["hold_x3_rim"], branch=branch,
                             mirror_stiffness=opts["mirror_stiffness"], **common)
    return p90, quarter_turn_zero_force(p90, opts["phi90_descent_step_pN"])


def zero_force_record(setup, state, F_rest, unit):
    """What a user needs of a branch's zero-force state: α13, F (μR0², J), L1–L3 (μm), the
    up-down asymmetry and whether it is a cup, the checks, and the holding force of every
    restraint (pN)."""
    r = state.record
    F = (float(r["free_energy_pNum"]) - F_rest) / unit
    return dict(branch=setup.branch, alpha13=float(r["alpha13"]), energy_muR0sq=F, energy_J=F * unit * PN_UM_TO_J,
                L1_um=float(r["L1_um"]), L2_um=float(r["L2_um"]), L3_um=float(r["L3_um"]),
                asymmetry=float(state.checks.get("asymmetry", math.nan)), cup=bool(state.checks.get("cup", False)),
                valid=bool(state.ok), reasons=list(state.checks["reasons"]), force_pN=float(r["force_pN"]),
                holding_forces=[{k: it[k] for k in ("name", "holding_force_norm_pN", "residual_um")}
                                for it in r.get("constraints", []) if "holding_force_norm_pN" in it])


def _preset_record(preset, given):
    """What the summary records of the preset: its name (None without one) and which of its
    values the caller overrode."""
    if preset is None:
        return dict(name=None, overridden=[])
    from mesh_sim.presets import preset as _preset

    return dict(name=preset, overridden=sorted(k for k in _preset(preset) if k in given))


def summary_of(calibration: Calibration) -> dict:
    """The summary dict stored by :func:`calibrate` (empty for files without one)."""
    return dict(calibration.parameters.get("summary", {}) or {})
