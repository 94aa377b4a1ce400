"""The membrane held at any material phase φ (spec 2.5, "Beyond the two phases").

The reduced model assumes F(α13, φ) = F1(α13) + F2(α13) s(φ) with s = sin²φ (F0); the
paper also runs sin⁴φ (F4) and sin²ϑ (Fa). The quarter turn of spec 2.4 generalises: the
membrane material is turned by φ along the rest surface (ψ → ψ + φ, ψ the ellipse-scaled
angle in each slice x3 = const; :func:`mesh_sim.quarter_turn.quarter_turn_start`), held
there, relaxed, and its free energy read off — at zero force or at a given α13
(:func:`relax_at_phase`); :func:`free_energy_on_phase_grid` does a φ grid.

**The hold** (:func:`phase_hold`, :meth:`PhaseHold.constraint_set`). Material labels are
the bead-contact tracer patches of the rest mesh
(:func:`mesh_sim.quarter_turn.tracer_patches`): rim_plus (rest angle ψ_p = 0),
dimple_plus (π/2), rim_minus (π), dimple_minus (−π/2) and the two x3-rim patches.
For a turn φ (stiff springs, :data:`TRACER_STIFFNESS` pN/μm unless stated):

1. *tracer lines*: each of the four patches, carried to ψ' = ψ_p + φ, has its centroid
   held on the line through the origin in the x1–x2 plane along
   d(ψ') = (cos ψ', sin ψ'/r, 0)/|…| — the direction at ellipse-scaled angle ψ' on a
   section of axis ratio r = a1/a2 (:class:`~mesh_sim.constraints.CentroidOnAxis`);
2. *point symmetry*: for each opposite pair the midpoint of the two centroids is held at
   the origin along its line (:class:`~mesh_sim.constraints.MidpointOnPlane` with
   normal d(ψ'); the normal component is already held by 1). The rotation by π about x3
   maps the turned material onto itself for every φ. At φ = π/2 the rim pair's condition
   is exactly the mirror hold of spec 2.4;
3. the x3-rim patches on the x3 axis (the turn about x3 does not move that material);
4. the *orientation hold*: the off-diagonal second moment of the vertex cloud in the x1–x2
   plane held at 0 (:class:`HeldConstraintSet`, :data:`ORIENTATION_STIFFNESS`): the
   body's section axes stay along x1 and x2, its shape is free;
5. the *phase hold*: the circular mean over all vertices of the change of their
   ellipse-scaled angle (with the same r) held at φ (:class:`HeldConstraintSet`,
   :data:`PHASE_STIFFNESS`) — the measure of :func:`mesh_sim.quarter_turn.material_phase`;
6. the line ratio r (``ratio="min"``, default) is the one that minimises the relaxed
   free energy, searched per φ (:func:`_best_ratio`: a scan of r from 1 to the rest
   mesh's L1/L2 ≈ 3.3, then golden-section steps). r is a parameter of the *hold*, not of
   the body: the hold family "tracers at ellipse-scaled angle ψ_p + φ on some ellipse
   a1/a2 = r ≥ 1" is searched for its least-constrained member. ``"rest"`` (r = L1/L2 of
   the rest mesh, the ratio of the along-surface start) or a number fix it instead. At
   φ ≡ 0 mod π/2 the lines are the axes whatever r, and r is not searched.

The *pulled pair* (for α13 control and the checks) is the material the turn carries to the
x1 extremes (rest angles −φ and π − φ, :func:`pulled_patches`; at φ ≡ 0 mod π/2 the
cardinal pair there: the quarter turn's former dimples at π/2, the rims at 0). It is not
held on the x1 axis (``hold_pulled_on_axis``) so that the hold is the same at every φ. At
a given α13 the body is always pulled, never pushed (pushed bead contacts indent the body,
spec 2.3): the pulled pair apart along x1 to raise α13 above its zero-force value at that
φ, the x3-rim patches apart along x3 to lower it (:func:`_search_alpha13`).

**Why this hold** (N = 578, zero force; docs/barrier_draft.md has all numbers). (a) At
φ = π/2 items 1–3 are the spec 2.4 symmetric-branch hold plus the dimple pair's midpoint
at x1 = 0, which that state already meets: without items 4–5 the relaxed state *is*
:func:`mesh_sim.quarter_turn.quarter_turn_zero_force`'s (0.14019 μR0², α13 = −0.097, to
1e-6 μR0²); with them 0.1410 (they hold straight the mesh's own 2° tilt). At φ = 0 the
rest state meets every condition up to the mesh's asymmetry: F = 0.0014 μR0². (b) Tracer
lines alone hold no phase at intermediate φ: with r = 1 (true angles) the four lines are
90° apart and the *rest cell turned rigidly by φ* meets all of them (the minimizer finds
it: F = 0.0005 μR0² at 22.5° and 45°, the body turned by φ); with the rest ratio the body
still turns partly (13° at 45°, holding forces 12 pN) and on a sweep down from π/2 the
bulk of the material slips between the tracers (its mean phase 66° at nominal 45°).
Item 4 removes the rotation — the reduced model's φ is the phase *relative to the body*
(turning body and material together costs nothing) — and item 5 holds the bulk material.
(c) With r fixed at the rest ratio the lines contradict the rounder relaxed bodies
(holding forces 10–15 pN, F(45°) = 0.29 μR0², twice F(π/2)); iterating r to the state's
own L1/L2 is unstable (at 45° the map r → L1/L2 is flat and drifts to r < 1, then the
body flips); the energy-minimising r is well defined, agrees with the state's L1/L2 where
the body is flat (r = 2.29 vs 2.43 at 22.5°), keeps the holding forces below 4 pN and the
material's mean phase within 0.2° of φ. The phase hold's torque then balances the
elastic torque −∂F/∂φ on the material (13.6 pN·μm at 22.5°; ∂F/∂φ ≈ 15 pN·μm).

**Checks.** Every state gets :func:`mesh_sim.quarter_turn.equilibrium_checks` (thin axis on
x2 or a round section — a flip to x1 fails; the pulled patches at the x1 extremes; no
fold, residual force below tolerance; holding forces; up-down asymmetry) with the
material phase against φ within :data:`PHASE_TOLERANCE`, and an energy check: a state
more than :data:`SNAP_ENERGY_TOL_MURO2` below the rest state has left the held phase.
When the direct zero-force relaxation of the turned start fails a check, the start is
relaxed with the pulled pair's separation held at :data:`HELD_FRACTIONS` of its start
value first and the force lowered to zero from there (the quarter turn's remedy against
first steps that carry the body over the barrier).

Units: μm, pN, pN·μm; angles rad; energies above rest in units of ``unit_pNum``
(default μR0² = μS/(4π) of the model). Orchestration only (no compiled kernels: the two
global holds are O(N) NumPy).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .constraints import (CentroidOnAxis, ConstraintSet, MidpointOnPlane, PullingForce,
                          SeparationRestraint)
from .mesh import extents
from .minimize import DEFAULT_FORCE_TOL_PN, minimize
from .quarter_turn import (ROUND_ANISOTROPY, TRACER_STIFFNESS, equilibrium_checks, material_phase,
                           quarter_turn_start, tracer_patches)
from .stretch import (DEFAULT_CONTACT_DIAMETER_UM, DEFAULT_SEPARATION_STIFFNESS, StretchState,
                      measure_state)

E1 = np.array([1.0, 0.0, 0.0])
E2 = np.array([0.0, 1.0, 0.0])
E3 = np.array([0.0, 0.0, 1.0])

#: the four in-plane tracer patches of :func:`mesh_sim.quarter_turn.tracer_patches` and
#: their rest ellipse-scaled angles ψ_p (rad)
CARDINAL_PATCHES = (("rim_plus", 0.0), ("dimple_plus", 0.5 * math.pi),
                    ("rim_minus", math.pi), ("dimple_minus", -0.5 * math.pi))
#: opposite pairs whose centroids' midpoint is held at the origin (point symmetry)
OPPOSITE_PAIRS = (("rim_plus", "rim_minus"), ("dimple_plus", "dimple_minus"))
#: a state's material phase must lie within this of φ (rad); tighter than the quarter
#: turn's π/4, the grid points being π/8 apart
PHASE_TOLERANCE = math.pi / 8
#: a state more than this below the rest state (μR0²) has left the held phase
SNAP_ENERGY_TOL_MURO2 = 1e-3
#: separations (fractions of the start's) at which the start is first relaxed when the
#: direct zero-force relaxation fails a check (as in mesh_sim.quarter_turn)
HELD_FRACTIONS = (0.85, 0.75)
#: ``ratio`` by name: "min" = the line ratio that minimises F (:func:`_best_ratio`);
#: "rest" = L1/L2 of the rest mesh (fixed)
RATIO_CHOICES = ("min", "rest")
#: stiffness of the orientation hold (pN/μm³, :class:`HeldConstraintSet`): a torque of
#: 20 pN·μm leaves a tilt of ~1e-4 rad on the φ = 22.5° body
ORIENTATION_STIFFNESS = 1.0e4
#: stiffness of the phase hold (pN·μm/rad², :class:`HeldConstraintSet`): a torque of
#: 15 pN·μm leaves 0.01° of phase
PHASE_STIFFNESS = 1.0e5
#: α13 tolerance of the displacement control at given α13
ALPHA13_TOL = 1e-3
#: names of the global holds' records in the constraint reports
ORIENTATION_HOLD = "section_axes_on_x1_x2"
PHASE_HOLD = "mean_material_phase"


# ----------------------------------------------------------------------------------
# geometry helpers
# ----------------------------------------------------------------------------------
def hold_direction(angle, ratio):
    """Unit vector (3,) of the line through the origin at ellipse-scaled angle ``angle``
    (rad) on a section of axis ratio ``ratio`` = a1/a2: (cos ψ, sin ψ/r, 0) normalised."""
    r = float(ratio)
    if not (r > 0 and math.isfinite(r)):
        raise ValueError(f"ratio={ratio}: a1/a2 must be a finite number > 0")
    d = np.array([math.cos(angle), math.sin(angle) / r, 0.0])
    return d / np.linalg.norm(d)


def _angle_name(a):
    return f"{math.degrees(math.remainder(a, 2 * math.pi)):+.1f}deg"


def surface_point(profile, angle, ratio, x3=0.0, r_max=None, n_scan=400):
    """The outermost point (3,) μm of the rest surface ``profile``
    (:class:`mesh_sim.quarter_turn.RestProfile`) on the ray from (0, 0, x3) along
    :func:`hold_direction` (angle, ratio): a scan and bisection on its implicit function."""
    d = hold_direction(angle, ratio)
    r_max = float(profile.D if r_max is None else r_max)
    c = np.array([0.0, 0.0, float(x3)])
    rs = np.linspace(0.0, r_max, n_scan + 1)
    vals = profile.implicit(c + rs[:, None] * d)
    cross = np.flatnonzero((vals[:-1] < 0.0) & (vals[1:] >= 0.0))
    if len(cross) == 0:
        raise ValueError(f"angle={angle}: the ray from the slice centre does not cross the rest surface")
    lo, hi = rs[cross[-1]], rs[cross[-1] + 1]
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        if profile.implicit(c + mid * d)[0] < 0.0:
            lo = mid
        else:
            hi = mid
    return c + 0.5 * (lo + hi) * d


def material_patch(x_rest, profile, angle, ratio, contact_diameter_um=DEFAULT_CONTACT_DIAMETER_UM):
    """Index array of the rest-mesh vertices (x_rest (N,3) μm, centred) within
    contact_diameter/2 of the rest-surface point at ellipse-scaled angle ``angle`` (rad)
    in the slice x3 = 0, on its side of the body (ellipse-scaled angle within π/2 of
    ``angle``: near the dimples the two faces are closer than the contact radius). At
    N = 578 it reproduces the rim patches exactly and the dimple patches to 17 of 18."""
    x = np.asarray(x_rest, dtype=np.float64)
    p = surface_point(profile, angle, ratio)
    psi = np.arctan2(ratio * x[:, 1], x[:, 0])
    near = np.linalg.norm(x - p, axis=1) <= 0.5 * float(contact_diameter_um)
    patch = np.flatnonzero(near & (np.cos(psi - angle) > 0.0))
    if len(patch) == 0:
        patch = np.array([int(np.argmin(np.linalg.norm(x - p, axis=1)))])
    return patch


def pulled_patches(rest, patches, phi, profile, contact_diameter_um=DEFAULT_CONTACT_DIAMETER_UM):
    """(patch at +x1, patch at −x1) after a turn φ (rad): the material of rest angle −φ and
    π − φ, which the turn carries to the x1 axis. At φ ≡ 0 mod π/2 (within 1e-9 rad) the
    cardinal tracer pair there (at π/2 the quarter turn's pulled patches); otherwise
    :func:`material_patch` at those rest angles (same size rule). profile: the fitted rest
    surface (``QuarterTurnStart.profile``)."""
    k = phi / (0.5 * math.pi)
    if abs(k - round(k)) * 0.5 * math.pi < 1e-9:
        m = int(round(k)) % 4
        return {0: (patches.rim_plus, patches.rim_minus), 1: (patches.dimple_minus, patches.dimple_plus),
                2: (patches.rim_minus, patches.rim_plus), 3: (patches.dimple_plus, patches.dimple_minus)}[m]
    L1, L2, _ = extents(rest.vertices)
    r = L1 / L2
    return (material_patch(rest.vertices, profile, -phi, r, contact_diameter_um),
            material_patch(rest.vertices, profile, math.pi - phi, r, contact_diameter_um))


def section_tilt(x):
    """Signed angle (rad, in (−π/2, π/2]) of the major axis of the x1–x2 section (second
    moments of the vertex cloud x (N,3)) from x1, counter-clockwise about x3; 0 for a body
    whose thin axis is x2 (ill-defined for a round section, reported anyway)."""
    y = np.asarray(x)[:, :2] - np.asarray(x)[:, :2].mean(axis=0)
    w, v = np.linalg.eigh(y.T @ y)
    a = math.remainder(math.atan2(float(v[1, 1]), float(v[0, 1])), math.pi)
    return a if a > -0.5 * math.pi else a + math.pi


def body_frame_phase(x, x_rest, tilt=None):
    """Material phase (rad) in the body's own frame: x (N,3) μm rotated about x3 by
    −tilt (:func:`section_tilt`) and passed to :func:`mesh_sim.quarter_turn.material_phase`
    (which uses the rotated state's own L1/L2). Equal to the lab-frame phase when the body
    is not tilted (as under the orientation hold)."""
    x = np.asarray(x, dtype=np.float64)
    t = section_tilt(x) if tilt is None else float(tilt)
    c, s = math.cos(t), math.sin(t)
    y = x - x.mean(axis=0)
    rot = np.column_stack([c * y[:, 0] + s * y[:, 1], -s * y[:, 0] + c * y[:, 1], y[:, 2]])
    return material_phase(rot, x_rest)


# ----------------------------------------------------------------------------------
# the global holds
# ----------------------------------------------------------------------------------
class HeldConstraintSet(ConstraintSet):
    """A :class:`~mesh_sim.constraints.ConstraintSet` plus two global holds, evaluated in
    NumPy (O(N)) after the compiled restraints:

    - the *orientation hold* (stiffness ``orientation_stiffness`` k_o, pN/μm³; 0 = off):
      (k_o/2) m², m = (1/N) Σ_i y_i1 y_i2 (μm²), y = x − x̄: the off-diagonal second moment
      of the vertex cloud in the x1–x2 plane, zero when the section's principal axes lie
      along x1 and x2. It holds the body's orientation about x3, not its shape; the torque
      it exerts about x3 is τ = −k_o m (M11 − M22)/N (pN·μm, M = Σ y yᵀ).
    - the *phase hold* (stiffness ``phase_stiffness`` k_p, pN·μm/rad²; 0 = off):
      (k_p/2) (Φ − φ)², Φ = arg Σ_i w_i exp(i(ψ_i − ψ_i^rest)) the circular mean of the
      change of the vertices' ellipse-scaled angle ψ = atan2(r y2, y1) (r = ``phase_ratio``)
      from the rest mesh x_rest (the measure of :func:`mesh_sim.quarter_turn.material_phase`
      with a fixed ratio); w_i = 0 for the vertices within 0.5 μm (ellipse radius, at rest)
      of the x3-rim tips, where ψ is undefined, else 1. k_p (φ − Φ) is the torque it
      exerts on the material phase (pN·μm).
    """

    def __init__(self, items=(), orientation_stiffness=0.0, phase_stiffness=0.0, phase_target=0.0,
                 phase_ratio=1.0, x_rest=None):
        super().__init__(items)
        self.orientation_stiffness = float(orientation_stiffness)
        self.phase_stiffness = float(phase_stiffness)
        self.phase_target = float(phase_target)
        self.phase_ratio = float(phase_ratio)
        if self.phase_stiffness > 0.0:
            if x_rest is None:
                raise ValueError("x_rest: the rest vertices are required by the phase hold")
            rc = np.asarray(x_rest, dtype=np.float64) - np.asarray(x_rest).mean(axis=0)
            self._psi_rest = np.arctan2(self.phase_ratio * rc[:, 1], rc[:, 0])
            self._w = (np.hypot(self.phase_ratio * rc[:, 1], rc[:, 0]) > 0.5).astype(np.float64)

    @staticmethod
    def _moments(x):
        y = np.asarray(x)[:, :2] - np.asarray(x)[:, :2].mean(axis=0)
        n = len(y)
        return y, float(y[:, 0] @ y[:, 1]) / n, float(y[:, 0] @ y[:, 0] - y[:, 1] @ y[:, 1]) / n

    def phase(self, x):
        """(Φ (rad), y (N,2) the centred x1, x2, Δψ (N,), the complex sum S)."""
        y = np.asarray(x)[:, :2] - np.asarray(x)[:, :2].mean(axis=0)
        dpsi = np.arctan2(self.phase_ratio * y[:, 1], y[:, 0]) - self._psi_rest
        S = np.sum(self._w * np.exp(1j * dpsi))
        return float(np.angle(S)), y, dpsi, S

    def has_python_terms(self):
        """The global holds are NumPy terms: with either on, the minimizer is scipy's."""
        return self.orientation_stiffness > 0.0 or self.phase_stiffness > 0.0

    def energy_gradient(self, x, grad_out):
        """Restraint energy (pN·μm); adds its gradient (pN) into grad_out (N,3)."""
        e = super().energy_gradient(x, grad_out) if self.items else 0.0
        k = self.orientation_stiffness
        if k > 0.0:
            y, m, _ = self._moments(x)
            f = k * m / len(y)
            grad_out[:, 0] += f * y[:, 1]
            grad_out[:, 1] += f * y[:, 0]
            e += 0.5 * k * m * m
        kp = self.phase_stiffness
        if kp > 0.0:
            r = self.phase_ratio
            ph, y, dpsi, S = self.phase(x)
            dev = math.remainder(ph - self.phase_target, 2.0 * math.pi)
            c = self._w * np.real(np.conj(S) * np.exp(1j * dpsi)) / (abs(S) ** 2)   # ∂Φ/∂ψ_i
            den = np.maximum(y[:, 0] ** 2 + r * r * y[:, 1] ** 2, 1e-12)
            g1 = c * (-r * y[:, 1] / den)
            g2 = c * (r * y[:, 0] / den)
            f = kp * dev
            grad_out[:, 0] += f * (g1 - g1.mean())     # the centroid subtraction
            grad_out[:, 1] += f * (g2 - g2.mean())
            e += 0.5 * kp * dev * dev
        return e

    def report(self, x):
        """:meth:`ConstraintSet.report` plus one record per global hold (energy_pNum,
        holding_torque_pNum, residual)."""
        out = super().report(x) if self.items else []
        if self.orientation_stiffness > 0.0:
            _, m, d = self._moments(x)
            k = self.orientation_stiffness
            out.append(dict(name=ORIENTATION_HOLD, energy_pNum=0.5 * k * m * m, residual_um2=abs(m),
                            holding_torque_pNum=float(-k * m * d),
                            residual_tilt_deg=math.degrees(section_tilt(x))))
        if self.phase_stiffness > 0.0:
            ph = self.phase(x)[0]
            dev = math.remainder(ph - self.phase_target, 2.0 * math.pi)
            out.append(dict(name=PHASE_HOLD, energy_pNum=0.5 * self.phase_stiffness * dev * dev,
                            phase_rad=ph, residual_rad=dev,
                            holding_torque_pNum=float(-self.phase_stiffness * dev)))
        return out


# ----------------------------------------------------------------------------------
# the hold
# ----------------------------------------------------------------------------------
@dataclass
class PhaseHold:
    """The membrane turned by φ and the restraints that hold it there (module doc).

    phi: the turn (rad); ratio: the a1/a2 of the tracer lines and the phase hold (the
    rest mesh's L1/L2 for ratio_mode "min" and "rest": :func:`relax_at_phase` searches
    the ratio in "min" mode); start: the along-surface start
    (:class:`mesh_sim.quarter_turn.QuarterTurnStart`, start.x (N,3) μm); patches:
    :class:`mesh_sim.quarter_turn.TracerPatches`; pulled: (patch at +x1, patch at −x1)
    index arrays (:func:`pulled_patches`); faces: the cardinal pair nearer the x2 axis (for
    the up-down asymmetry); stiffness pN/μm; orientation_stiffness pN/μm³ and
    phase_stiffness pN·μm/rad² (0 switches a global hold off)."""

    rest: object
    phi: float
    ratio: float
    ratio_mode: str
    start: object
    patches: object
    pulled: tuple
    faces: tuple
    stiffness: float = TRACER_STIFFNESS
    point_symmetry: bool = True
    hold_x3_rim: bool = True
    tracer_lines: bool = True
    orientation_stiffness: float = ORIENTATION_STIFFNESS
    phase_stiffness: float = PHASE_STIFFNESS
    hold_pulled_on_axis: bool = False
    force_tol_pN: float = DEFAULT_FORCE_TOL_PN
    round_anisotropy: float = ROUND_ANISOTROPY
    minimize_kw: dict = field(default_factory=dict)

    def constraints(self, ratio=None):
        """The patch restraints (items 1–3 of the module doc) for the line ratio ``ratio``
        (default self.ratio), a list of :mod:`mesh_sim.constraints` items."""
        r = self.ratio if ratio is None else float(ratio)
        out, dirs = [], {}
        for name, psi in CARDINAL_PATCHES:
            a = psi + self.phi
            dirs[name] = hold_direction(a, r)
            if self.tracer_lines:
                out.append(CentroidOnAxis(getattr(self.patches, name), dirs[name], np.zeros(3), self.stiffness,
                                          name=f"{name}_on_line_{_angle_name(a)}"))
        if self.point_symmetry:
            for a_name, b_name in OPPOSITE_PAIRS:
                pair = f"{a_name.split('_')[0]}_pair_midpoint"
                pa, pb = getattr(self.patches, a_name), getattr(self.patches, b_name)
                if self.tracer_lines:   # the component normal to the line is held by the lines
                    out.append(MidpointOnPlane(pa, pb, dirs[a_name], np.zeros(3), self.stiffness,
                                               name=f"{pair}_at_origin"))
                else:
                    out += [MidpointOnPlane(pa, pb, E1, np.zeros(3), self.stiffness, name=f"{pair}_x1_zero"),
                            MidpointOnPlane(pa, pb, E2, np.zeros(3), self.stiffness, name=f"{pair}_x2_zero")]
        if self.hold_x3_rim:
            out += [CentroidOnAxis(self.patches.x3_rim_plus, E3, np.zeros(3), self.stiffness,
                                   name="x3_rim_plus_on_x3"),
                    CentroidOnAxis(self.patches.x3_rim_minus, E3, np.zeros(3), self.stiffness,
                                   name="x3_rim_minus_on_x3")]
        return out

    def constraint_set(self, ratio=None, control=None):
        """A :class:`HeldConstraintSet`: :meth:`constraints`, optionally the pulled pair on
        the x1 axis, the pulled pair's control (``("force", f_pN)``: ±f along x1;
        ``("separation", d_um)``: a stiff spring on its x1 separation; ``("separation_x3",
        d_um)``: on the x3 separation of the x3-rim patches; None: none) and the
        two global holds (line ratio ``ratio``, default self.ratio)."""
        r = self.ratio if ratio is None else float(ratio)
        items = self.constraints(r)
        a, b = self.pulled
        if self.hold_pulled_on_axis:
            items += [CentroidOnAxis(a, E1, np.zeros(3), self.stiffness, name="pulled_plus_on_x1"),
                      CentroidOnAxis(b, E1, np.zeros(3), self.stiffness, name="pulled_minus_on_x1")]
        if control is not None:
            kind, value = control
            if kind == "force":
                items.append(PullingForce(a, b, E1, float(value), name="pull"))
            elif kind == "separation":
                items.append(SeparationRestraint(a, b, E1, float(value), DEFAULT_SEPARATION_STIFFNESS,
                                                 name="separation"))
            elif kind == "separation_x3":
                items.append(SeparationRestraint(self.patches.x3_rim_plus, self.patches.x3_rim_minus, E3,
                                                 float(value), DEFAULT_SEPARATION_STIFFNESS, name="separation"))
            else:
                raise ValueError(f"control={control!r}: ('force', pN), ('separation', um) or "
                                 f"('separation_x3', um) expected")
        return HeldConstraintSet(items, self.orientation_stiffness, self.phase_stiffness, self.phi, r,
                                 self.rest.vertices)

    def separation(self, x, axis=0):
        """Centroid separation (μm) of the pulled pair along x1 (axis=0) or of the x3-rim
        patches along x3 (axis=2)."""
        x = np.asarray(x)
        a, b = self.pulled if axis == 0 else (self.patches.x3_rim_plus, self.patches.x3_rim_minus)
        return float(x[a, axis].mean() - x[b, axis].mean())

    def check(self, x, record, F_above_rest=None):
        """:func:`mesh_sim.quarter_turn.equilibrium_checks` with the material phase checked
        against φ (:data:`PHASE_TOLERANCE`), plus the energy check (F_above_rest in μR0²)."""
        c = equilibrium_checks(x, self.pulled, record, self.rest.vertices, self.phi,
                               phase_tolerance=PHASE_TOLERANCE, round_anisotropy=self.round_anisotropy,
                               faces=self.faces, require_symmetric=False)
        if F_above_rest is not None and F_above_rest < -SNAP_ENERGY_TOL_MURO2:
            c["reasons"].append(f"free energy {F_above_rest:.4f} muR0^2 below the rest state: left the held phase")
            c["ok"] = False
        return c

    def _solve(self, x_start, controls, ratio, mode):
        """Equilibria along the control values (each warm-started, the last to
        force_tol_pN, the others to 20× that). Returns a
        :class:`~mesh_sim.stretch.StretchState` of the last: measure_state's record plus
        force_pN, mode, the global holds' torques."""
        model = self.rest.model
        x = np.array(x_start, dtype=np.float64)
        n_eval = 0
        res = cs = None
        for i, c in enumerate(controls):
            cs = self.constraint_set(ratio, c)
            tol = self.force_tol_pN if i == len(controls) - 1 else 20.0 * self.force_tol_pN
            res = minimize(model, x, cs, force_tol_pN=tol, adjacency=self.rest.adjacency, **self.minimize_kw)
            n_eval += res.n_evaluations
            x = res.x
        rec = measure_state(model, x, cs, res, self.pulled)
        kind, value = controls[-1]
        if kind == "force":
            rec["force_pN"] = float(value)
        else:
            sep = [r for r in rec["constraints"] if r["name"] == "separation"][0]
            rec["force_pN"] = float(sep["force_pN"])
            rec["target_separation_um"] = float(value)
            rec["separation_residual_um"] = float(sep["residual_um"])
        for key, name in (("orientation_torque_pNum", ORIENTATION_HOLD), ("phase_torque_pNum", PHASE_HOLD)):
            hit = [r for r in rec.get("constraints", []) if r["name"] == name]
            rec[key] = float(hit[0]["holding_torque_pNum"]) if hit else 0.0
        rec["mode"] = mode
        rec["n_evaluations_total"] = n_eval
        return StretchState(x.copy(), rec, res)

    def force(self, force_pN, x_start, start_force_pN=0.0, ratio=None, max_substep_pN=10.0):
        """Force control: ±force_pN (pN) on the pulled pair along x1, reached from x_start
        (in equilibrium with start_force_pN) in sub-steps ≤ max_substep_pN."""
        f1, f0 = float(force_pN), float(start_force_pN)
        n = max(1, int(math.ceil(abs(f1 - f0) / float(max_substep_pN) - 1e-12)))
        return self._solve(x_start, [("force", f0 + (f1 - f0) * k / n) for k in range(1, n + 1)], ratio, "force")

    def displacement(self, separation_um, x_start, ratio=None, max_substep_um=0.25, axis=0):
        """Displacement control: the pulled pair's x1 separation (axis=0) or the x3-rim
        patches' x3 separation (axis=2) held at separation_um (μm) by a stiff spring
        (:data:`mesh_sim.stretch.DEFAULT_SEPARATION_STIFFNESS`), reached from x_start in
        sub-steps ≤ max_substep_um; record['force_pN'] is the force the spring transmits
        (> 0 in tension), record['control_axis'] the axis."""
        d1, d0 = float(separation_um), self.separation(x_start, axis)
        kind = "separation" if axis == 0 else "separation_x3"
        n = max(1, int(math.ceil(abs(d1 - d0) / float(max_substep_um) - 1e-12)))
        st = self._solve(x_start, [(kind, d0 + (d1 - d0) * k / n) for k in range(1, n + 1)], ratio, "displacement")
        st.record["control_axis"] = "x1" if axis == 0 else "x3"
        return st


def _check_phi(phi):
    phi = float(phi)
    if not math.isfinite(phi):
        raise ValueError(f"phi={phi}: a finite angle in rad is required")
    return phi


def _resolve_ratio(rest, ratio):
    if isinstance(ratio, str):
        if ratio not in RATIO_CHOICES:
            raise ValueError(f"ratio={ratio!r}: accepted {', '.join(RATIO_CHOICES)} or a number > 0")
        L1, L2, _ = extents(rest.vertices)
        return float(L1 / L2), ratio
    r = float(ratio)
    if not (r > 0 and math.isfinite(r)):
        raise ValueError(f"ratio={ratio}: a1/a2 must be a finite number > 0")
    return r, "fixed"


def phase_hold(rest, phi, ratio="min", contact_diameter_um=DEFAULT_CONTACT_DIAMETER_UM,
               stiffness=TRACER_STIFFNESS, orientation_stiffness=ORIENTATION_STIFFNESS,
               phase_stiffness=PHASE_STIFFNESS, point_symmetry=True, hold_x3_rim=True, tracer_lines=True,
               hold_pulled_on_axis=False, force_tol_pN=DEFAULT_FORCE_TOL_PN,
               round_anisotropy=ROUND_ANISOTROPY, **minimize_kw) -> PhaseHold:
    """The start turned by φ (rad) along the rest surface and the hold of the module doc.

    rest: a :class:`mesh_sim.rest_state.RestState` (centred, symmetry axis x2). ratio: a1/a2
    of the tracer lines and the phase hold: "min" (default: the r ≥ 1 that minimises the
    relaxed F, searched by :func:`relax_at_phase`), "rest" (L1/L2 of the rest mesh, fixed)
    or a number > 0 (fixed). contact_diameter_um: tracer patch
    size (μm); stiffness: of the patch restraints (pN/μm); orientation_stiffness (pN/μm³)
    and phase_stiffness (pN·μm/rad²): the global holds (0 = off); point_symmetry,
    hold_x3_rim, tracer_lines: items 2, 3, 1 of the module doc; hold_pulled_on_axis: hold
    the pulled pair's centroids on the x1 axis too. minimize_kw: to
    :func:`mesh_sim.minimize.minimize` (default max_evaluations 60000)."""
    phi = _check_phi(phi)
    r, mode = _resolve_ratio(rest, ratio)
    for name, v, lo in (("stiffness", stiffness, 0.0), ("orientation_stiffness", orientation_stiffness, None),
                        ("phase_stiffness", phase_stiffness, None)):
        v = float(v)
        if not math.isfinite(v) or v < 0 or (lo is not None and v <= lo):
            raise ValueError(f"{name}={v}: must be a finite number {'> 0' if lo is not None else '>= 0'}")
    start = quarter_turn_start(rest, turn=phi)
    patches = tracer_patches(rest.vertices, contact_diameter_um)
    pulled = pulled_patches(rest, patches, phi, start.profile, contact_diameter_um)
    faces = ((patches.dimple_plus, patches.dimple_minus) if abs(math.cos(phi)) >= abs(math.sin(phi))
             else (patches.rim_plus, patches.rim_minus))
    minimize_kw.setdefault("max_evaluations", 60000)
    return PhaseHold(rest, phi, r, mode, start, patches, pulled, faces, float(stiffness), bool(point_symmetry),
                     bool(hold_x3_rim), bool(tracer_lines), float(orientation_stiffness), float(phase_stiffness),
                     bool(hold_pulled_on_axis), float(force_tol_pN), float(round_anisotropy), dict(minimize_kw))


# ----------------------------------------------------------------------------------
# relaxed states
# ----------------------------------------------------------------------------------
@dataclass
class PhasePoint:
    """One relaxed state at phase φ (rad): x (N,3) μm; record (measure_state + force_pN,
    torques, ...); checks; energy_muR0sq (F above the rest state, in the unit used); ratio
    (the hold's final line ratio); method; history (one dict per ratio iteration)."""

    phi: float
    x: np.ndarray
    record: dict
    checks: dict
    energy_muR0sq: float
    ratio: float
    method: str
    history: list = field(default_factory=list)
    wall_time_s: float = 0.0
    rest_vertices: np.ndarray = None
    ratio_converged: bool = True

    @property
    def ok(self):
        return bool(self.checks["ok"])

    def summary(self):
        """JSON-friendly dict: phi_rad, phi_deg, energy_muR0sq, free_energy_pNum, alpha13,
        alpha12, L1_um, L2_um, L3_um, force_pN, separation_um, material_phase_rad/_deg
        (lab frame, :func:`mesh_sim.quarter_turn.material_phase`), body_frame_phase_rad/_deg,
        section_tilt_deg, hold_ratio, state_ratio (L1/L2), ratio_converged,
        thin_axis_class, section_anisotropy, asymmetry, holding_forces_pN (per patch
        restraint), max_holding_force_pN, orientation_torque_pNum, phase_torque_pNum,
        area_rel_dev, volume_rel_dev, ok, reasons, method, history, wall_time_s."""
        r, c = self.record, self.checks
        holds = {h["name"]: float(h["holding_force_norm_pN"]) for h in r.get("constraints", [])
                 if "holding_force_norm_pN" in h}
        ph = float(c.get("material_phase_rad", math.nan))
        tilt = section_tilt(self.x)
        phb = body_frame_phase(self.x, self.rest_vertices, tilt) if self.rest_vertices is not None else math.nan
        return dict(phi_rad=self.phi, phi_deg=math.degrees(self.phi), energy_muR0sq=self.energy_muR0sq,
                    free_energy_pNum=float(r["free_energy_pNum"]), alpha13=float(r["alpha13"]),
                    alpha12=float(r["alpha12"]), L1_um=float(r["L1_um"]), L2_um=float(r["L2_um"]),
                    L3_um=float(r["L3_um"]), force_pN=float(r.get("force_pN", 0.0)),
                    separation_um=float(r.get("separation_um", math.nan)),
                    material_phase_rad=ph, material_phase_deg=math.degrees(ph),
                    body_frame_phase_rad=phb, body_frame_phase_deg=math.degrees(phb),
                    section_tilt_deg=math.degrees(tilt), hold_ratio=self.ratio,
                    state_ratio=float(r["L1_um"] / r["L2_um"]), ratio_converged=bool(self.ratio_converged),
                    thin_axis_class=c.get("thin_axis_class"), section_anisotropy=c.get("section_anisotropy"),
                    asymmetry=c.get("asymmetry"), holding_forces_pN=holds,
                    max_holding_force_pN=float(r.get("max_holding_force_pN", 0.0)),
                    orientation_torque_pNum=float(r.get("orientation_torque_pNum", 0.0)),
                    phase_torque_pNum=float(r.get("phase_torque_pNum", 0.0)),
                    area_rel_dev=float(r.get("area_rel_dev", math.nan)),
                    volume_rel_dev=float(r.get("volume_rel_dev", math.nan)),
                    ok=self.ok, reasons=list(c["reasons"]), method=self.method,
                    history=list(self.history), wall_time_s=self.wall_time_s)


def _unit_of(rest, unit_pNum):
    if unit_pNum is not None:
        u = float(unit_pNum)
        if not (u > 0 and math.isfinite(u)):
            raise ValueError(f"unit_pNum={unit_pNum}: must be a finite number > 0")
        return u
    return float(rest.model.mu) * float(rest.model.area_target) / (4.0 * math.pi)


def _rest_free_energy(rest):
    return float(rest.model.terms(rest.vertices)["free_energy"])


def _zero_force(hold, x_start, ratio, F_rest, unit):
    """Zero-force equilibrium at line ratio ``ratio`` from x_start: directly, or via a held
    separation when the direct relaxation fails a check. Returns (state, method, checks)."""
    st = hold.force(0.0, x_start, ratio=ratio)
    dF = (float(st.record["free_energy_pNum"]) - F_rest) / unit
    checks = hold.check(st.x, st.record, dF)
    if checks["ok"]:
        return st, "direct", checks
    first = dict(energy_muR0sq=dF, alpha13=float(st.record["alpha13"]), reasons=list(checks["reasons"]))
    d0 = hold.separation(x_start)
    for fr in HELD_FRACTIONS:
        held = hold.displacement(fr * d0, x_start, ratio=ratio, max_substep_um=10.0 * d0)
        f0 = float(held.record["force_pN"])
        st2 = hold.force(0.0, held.x, start_force_pN=f0, ratio=ratio, max_substep_pN=1.0)
        dF2 = (float(st2.record["free_energy_pNum"]) - F_rest) / unit
        c2 = hold.check(st2.x, st2.record, dF2)
        if c2["ok"]:
            st2.record["direct_attempt"] = first
            return st2, f"held separation {fr:g}, force lowered to 0", c2
    st.record["direct_attempt"] = first
    return st, "direct (failed; the held separations failed too)", checks


def _is_cardinal(phi):
    k = phi / (0.5 * math.pi)
    return abs(k - round(k)) * 0.5 * math.pi < 1e-9


def _best_ratio(evaluate, candidates, refine_steps):
    """The line ratio r (ratio_mode 'min') that minimises the relaxed free energy:
    evaluate(r) → (state, method, F_above_rest, ok) at each r of ``candidates`` (sorted),
    then golden-section steps (in log r) in the bracket around the best valid one
    (``refine_steps`` evaluations). Invalid states compete only when none is valid.
    Returns (state, r, method, history, converged) — history: one row per r evaluated,
    sorted by r; converged: the minimum is bracketed (not at the upper end of the range;
    r = 1, a round section, is an allowed minimum)."""
    seen = {}

    def run(r):
        r = float(r)
        if r not in seen:
            seen[r] = evaluate(r)
        return seen[r]

    def key(r):
        st, _, F, ok = seen[r]
        return (not ok, F)

    for r in candidates:
        run(r)
    rs = sorted(seen)
    k = rs.index(min(rs, key=key))
    lo, hi = rs[max(k - 1, 0)], rs[min(k + 1, len(rs) - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = math.log(lo), math.log(hi)
    for _ in range(int(refine_steps)):
        if b - a < 1e-3:
            break
        c1, c2 = b - g * (b - a), a + g * (b - a)
        run(math.exp(c1))
        run(math.exp(c2))
        if key(math.exp(c1)) <= key(math.exp(c2)):
            b = c2
        else:
            a = c1
    best = min(seen, key=key)
    st, method, F, ok = seen[best]
    history = [dict(hold_ratio=r, state_ratio=float(seen[r][0].record["L1_um"] / seen[r][0].record["L2_um"]),
                    energy_muR0sq=float(seen[r][2]), alpha13=float(seen[r][0].record["alpha13"]), ok=bool(seen[r][3]))
               for r in sorted(seen)]
    converged = best < max(candidates) - 1e-12
    return st, best, method, history, converged


#: line ratios tried first (ratio_mode 'min'), as fractions of the way (in log r) from 1 to
#: the rest mesh's L1/L2
RATIO_SCAN = (0.0, 0.25, 0.5, 0.75, 1.0)
#: golden-section evaluations after the scan
RATIO_REFINE = 2


def _ratio_candidates(hold):
    r_rest = float(hold.ratio)
    return sorted({float(math.exp(f * math.log(r_rest))) for f in RATIO_SCAN})


def _search_alpha13(hold, x_zero, target, ratio, tol, max_iterations):
    """Displacement control from the zero-force state x_zero until α13 = target ± tol,
    always *in tension* (bead contacts pushed into the body indent it instead of
    compressing it, spec 2.3): above the zero-force α13 the pulled pair is pulled apart
    along x1, below it the x3-rim patches along x3 (the same material at every φ). A first
    step moves the pulled extent (L1 or L3) to its value at the target with the other
    fixed, then secant steps (≤ 0.5 μm), warm-started. Returns (state, steps, points)."""
    x = x_zero
    L = extents(x)
    a0 = (L[0] - L[2]) / (L[0] + L[2])
    axis = 0 if target >= a0 else 2
    d = hold.separation(x, axis)
    pts = [(d, a0)]
    if axis == 0:
        slope0 = 2.0 * L[2] / (L[0] + L[2]) ** 2      # dα13/dL1 at fixed L3
        d_new = d + (L[2] * (1.0 + target) / (1.0 - target) - L[0])
    else:
        slope0 = -2.0 * L[0] / (L[0] + L[2]) ** 2     # dα13/dL3 at fixed L1
        d_new = d + (L[0] * (1.0 - target) / (1.0 + target) - L[2])
    st = None
    for it in range(int(max_iterations)):
        st = hold.displacement(d_new, x, ratio=ratio, max_substep_um=0.25, axis=axis)
        a_new = float(st.record["alpha13"])
        pts.append((d_new, a_new))
        x = st.x
        if abs(a_new - target) <= tol:
            return st, it + 1, pts
        (d1, a1), (d2, a2) = pts[-2], pts[-1]
        slope = (a2 - a1) / (d2 - d1) if d2 != d1 else 0.0
        if not slope / slope0 > 0.1:
            slope = slope0
        d_new = d2 + max(-0.5, min(0.5, (target - a2) / slope))
    return st, int(max_iterations), pts


def relax_at_phase(hold: PhaseHold, alpha13=None, x_start=None, zero=None, unit_pNum=None,
                   alpha13_tol=ALPHA13_TOL, max_alpha13_iterations=12, ratio_refine=RATIO_REFINE) -> PhasePoint:
    """The relaxed state at phase hold.phi: at zero force (alpha13=None) or at the given
    α13 (displacement control from the zero-force state, in tension: the pulled pair along
    x1 or the x3 rims along x3, :func:`_search_alpha13`; secant steps until
    |α13 − target| ≤ alpha13_tol).

    x_start (N,3) μm: start configuration (default the along-surface turned start; every
    ratio tried starts from it); zero: the zero-force :class:`PhasePoint` at this φ, if
    already computed (the α13 search starts from it); unit_pNum: energy unit (default μR0²
    of the model). With hold.ratio_mode == 'min' (and φ not a multiple of π/2, where the
    lines are the axes whatever r) the line ratio minimising F is searched
    (:func:`_best_ratio`): at zero force over :data:`RATIO_SCAN` and ratio_refine
    golden-section steps; at given α13 over r = 1 and ×/÷ 1.25 around the zero-force
    state's ratio, with ratio_refine − 1 golden-section steps. Returns a
    :class:`PhasePoint` (history: the ratios tried, their energies and checks).
    Each ratio costs one relaxation (zero force) or one α13 search (3–7 relaxations)."""
    t0 = time.perf_counter()
    unit = _unit_of(hold.rest, unit_pNum)
    F_rest = _rest_free_energy(hold.rest)
    optimise = hold.ratio_mode == "min" and not _is_cardinal(hold.phi)

    def point(st, r, method, history, converged):
        dF = (float(st.record["free_energy_pNum"]) - F_rest) / unit
        checks = hold.check(st.x, st.record, dF)
        return PhasePoint(hold.phi, st.x, st.record, checks, dF, float(r), method, history,
                          time.perf_counter() - t0, hold.rest.vertices, converged)

    def scored(st, method):
        dF = (float(st.record["free_energy_pNum"]) - F_rest) / unit
        return st, method, dF, bool(hold.check(st.x, st.record, dF)["ok"])

    if alpha13 is None:
        x0 = hold.start.x if x_start is None else x_start

        def evaluate(r):
            st, method, _ = _zero_force(hold, x0, r, F_rest, unit)
            return scored(st, method)

        if not optimise:
            st, method, _, _ = evaluate(hold.ratio)
            return point(st, hold.ratio, method, [], True)
        st, r, method, history, conv = _best_ratio(evaluate, _ratio_candidates(hold), ratio_refine)
        return point(st, r, method, history, conv)
    target = float(alpha13)
    if not (math.isfinite(target) and -0.7 < target < 0.7):
        raise ValueError(f"alpha13={alpha13}: a finite number in (-0.7, 0.7) is required")
    if zero is None:
        zero = relax_at_phase(hold, None, x_start, unit_pNum=unit, ratio_refine=ratio_refine)
    searches = {}

    def evaluate(r):
        st, n, pts = _search_alpha13(hold, zero.x, target, r, alpha13_tol, max_alpha13_iterations)
        searches[float(r)] = (n, pts)
        out = scored(st, "displacement control")
        ok = out[3] and abs(float(st.record["alpha13"]) - target) <= alpha13_tol
        return out[0], out[1], out[2], ok

    if not optimise:
        st, method, _, _ = evaluate(zero.ratio)
        r, history, conv = zero.ratio, [], True
    else:
        r0 = zero.ratio
        cands = sorted({1.0, max(1.0, r0 / 1.25), r0, r0 * 1.25})
        st, r, method, history, conv = _best_ratio(evaluate, cands, max(0, ratio_refine - 1))
        conv = True
    n, pts = searches.get(float(r), (0, []))
    p = point(st, r, f"{method} ({n} separations)", history, conv)
    if abs(float(st.record["alpha13"]) - target) > alpha13_tol:
        p.checks["reasons"].append(f"alpha13 {st.record['alpha13']:.4f} not within {alpha13_tol:g} of {target:g}")
        p.checks["ok"] = False
    p.record["target_alpha13"] = target
    p.record["separation_search"] = [dict(separation_um=float(d), alpha13=float(a)) for d, a in pts]
    p.method += f", pulled along {st.record.get('control_axis', '?')}"
    return p


def free_energy_on_phase_grid(rest, phis, alpha13=None, ratio="min", unit_pNum=None, progress=None,
                              **hold_kw):
    """F(φ) on a grid of phases ``phis`` (rad; each φ relaxed from its own turned start).

    alpha13: None (zero force only) or a sequence of α13 values: each φ is then also held
    at each α13 (displacement control from that φ's zero-force state). ratio: see
    :func:`phase_hold`. progress: callable(str), called after each state. hold_kw: to
    :func:`phase_hold`.

    Returns a dict: ``phi_rad`` (n,) and ``phi_deg`` (n,) arrays; ``zero_force``: list of n
    :meth:`PhasePoint.summary` dicts; ``at_alpha13``: {α13: list of n summaries} (empty
    without alpha13); ``points``: the :class:`PhasePoint` objects ({'zero_force': [...],
    α13: [...]}); ``rest_free_energy_pNum``; ``unit_pNum``; ``ratio_mode``;
    ``wall_time_s``."""
    t0 = time.perf_counter()
    phis = [_check_phi(p) for p in np.atleast_1d(np.asarray(phis, dtype=float))]
    if not phis:
        raise ValueError("phis: at least one phase (rad) is required")
    alphas = [] if alpha13 is None else [float(a) for a in np.atleast_1d(alpha13)]
    unit = _unit_of(rest, unit_pNum)
    zero, at = [], {a: [] for a in alphas}
    for phi in phis:
        hold = phase_hold(rest, phi, ratio=ratio, **hold_kw)
        z = relax_at_phase(hold, None, unit_pNum=unit)
        zero.append(z)
        if progress is not None:
            progress(f"phi {math.degrees(phi):g} deg, zero force")
        for a in alphas:
            at[a].append(relax_at_phase(hold, a, zero=z, unit_pNum=unit))
            if progress is not None:
                progress(f"phi {math.degrees(phi):g} deg, alpha13 {a:g}")
    return dict(phi_rad=np.array(phis), phi_deg=np.degrees(phis),
                zero_force=[p.summary() for p in zero],
                at_alpha13={a: [p.summary() for p in at[a]] for a in alphas},
                points={"zero_force": zero, **at}, rest_free_energy_pNum=_rest_free_energy(rest),
                unit_pNum=unit, ratio_mode=ratio if isinstance(ratio, str) else "fixed",
                wall_time_s=time.perf_counter() - t0)


__all__ = ["CARDINAL_PATCHES", "OPPOSITE_PAIRS", "PHASE_TOLERANCE", "SNAP_ENERGY_TOL_MURO2",
           "HELD_FRACTIONS", "RATIO_CHOICES", "ORIENTATION_STIFFNESS", "PHASE_STIFFNESS",
           "ALPHA13_TOL", "ORIENTATION_HOLD", "hold_direction", "surface_point",
           "material_patch", "pulled_patches", "section_tilt", "body_frame_phase",
           "HeldConstraintSet", "PhaseHold", "phase_hold", "PhasePoint", "RATIO_SCAN",
           "RATIO_REFINE", "relax_at_phase", "free_energy_on_phase_grid"]
