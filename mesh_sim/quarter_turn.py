"""The quarter-turn state φ = π/2 (spec 2.4): start on the rest surface, tracer patches,
the zero-force state, stretching in force and displacement control, and the checks every
equilibrium must pass.

The membrane tank-treads about x3. A quarter turn carries the material of the rim on the
x1 axis to the dimple centres (on the x2 axis) and the dimple material out to the rim; the
shape stays the same kind of body (thin axis x2), only the material has moved.

**Start on the surface** (:func:`quarter_turn_start`). Every rest vertex is moved *along
the rest surface*: in its slice x3 = const its ellipse-scaled angle
ψ = atan2((a1/a2) x2, x1) is turned to ψ + π/2 and the vertex is placed where the ray
(cos ψ', (a2/a1) sin ψ') from the slice centre (0, 0, x3) meets the rest surface, by
bisection on an implicit rest-shape function Φ(x) (< 0 inside). a1/a2 = L1/L2 of the rest
mesh. The rest surface is the Evans–Fung form (spec 2.1) *fitted to the relaxed rest
vertices* (:func:`fit_rest_profile`; four parameters, RMS distance ~10 nm at N = 578),
because the relaxed shape is not the analytic one scaled (its rim is ~2 % wider).

**Hold the phase, not the shape.** r0 and A_t0 stay those of the rest shape. Only the
centroids of small tracer patches are held (stiff springs, :data:`TRACER_STIFFNESS`): the
two former dimple-centre patches on the x1 axis (they are also the pulled patches), the
two former x1-rim patches on the x2 axis (optionally the x3-rim patches on the x3 axis).
Patches are bead-contact sized, as in spec 2.3: the vertices within 1 μm of the point
(dimple patches: the vertices of that face within a distance 1 μm of the symmetry axis;
the two faces are only 0.86 μm apart at the centre, so a ball would catch both).

**Checks** (:func:`equilibrium_checks`), at every equilibrium of either family: the thin
axis lies along x2 — from the second moments of the vertex cloud in the x1–x2 plane: a
section of anisotropy ≤ :data:`ROUND_ANISOTROPY` is "round" and passes (the zero-force
quarter turn is round), otherwise its minor axis must be within 30° of x2; within 30° of
x1 it has *flipped* —; the pulled patches sit at the x1 extremes (centroid beyond 0.6 of
the half-extent, no vertex more than 0.1 μm beyond the patch); no folded triangle,
smallest angle ≥ 5°, residual force below tolerance (the minimizer's checks); the
holding forces of the tracers are reported; and the material phase (circular mean over
the vertices of the change of their ellipse-scaled angle from rest) is still that of the
family (no rotation back to φ = 0). Below the zero-force α13 the compressed quarter-turn
body flips its thin axis to x1 (and further on snaps to the rest cell turned by 90° about
x3, which meets the same centroid constraints at zero energy); such states are reported
and never fitted.

**Protocols.** :class:`PhaseSetup` (built by :func:`quarter_turn_setup` or
:func:`phi0_setup`) runs force control (:meth:`PhaseSetup.force`) and displacement control
(:meth:`PhaseSetup.displacement`) on the stretching machinery of :mod:`mesh_sim.stretch`
with the family's patches and tracers, and checks every state. The zero-force state:
:func:`quarter_turn_zero_force` (the start relaxed at a held separation, the force
lowered to zero, the result settled against a lower branch).

Units: μm, pN, pN·μm. Mesh physics only (no HDF5, no ODEs).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np
from scipy.optimize import least_squares

from .constraints import CentroidOnAxis, MidpointOnPlane
from .mesh import EVANS_FUNG, extents, surface_area, triangle_angles_deg
from .minimize import DEFAULT_FORCE_TOL_PN
from .stretch import (DEFAULT_CONTACT_DIAMETER_UM, end_patches, stretch_displacement_control,
                      stretch_force_control)

E1 = np.array([1.0, 0.0, 0.0])
E2 = np.array([0.0, 1.0, 0.0])
E3 = np.array([0.0, 0.0, 1.0])
#: stiffness of the tracer-centroid springs (pN/μm): 1 pN of holding force = 0.2 nm offset
TRACER_STIFFNESS = 5.0e3
#: the thin axis counts as "on x2" when the angle between them is below this (deg)
THIN_AXIS_TOLERANCE_DEG = 30.0
#: an x1–x2 section whose second-moment anisotropy is below this is "round" (no thin axis
#: in the flow plane; axis ratio below ~1.1): accepted, like a thin axis on x2
ROUND_ANISOTROPY = 0.1
#: a pulled patch sits "at the x1 extreme" when its centroid lies beyond this fraction of
#: the extent of the body on its side (the body flipped to the turned rest disc has its
#: former dimples at ~0.4) ...
EXTREME_FRACTION = 0.6
#: ... and the outermost vertex along x1 lies at most this far beyond the patch (μm): a
#: patch pushed into the body (an indentation instead of a compression, seen at φ = 0
#: below α13 ≈ −0.07) fails, because L1 is then no longer set by the separation
EXTREME_GAP_UM = 0.1
#: the material phase of a quarter-turn state must lie within this of +π/2 (rad)
PHASE_TOLERANCE = math.pi / 4
#: the two named branches of the quarter-turn state (spec 2.4): ``symmetric`` holds the
#: midpoint of the two face patches' centroids in the plane x2 = 0 (the mirror hold) and the
#: x3-rim patches on the x3 axis; ``free`` holds the tracer centroids alone and relaxes into
#: a cup (one face pushed through the other)
PHI90_BRANCHES = ("symmetric", "free")
#: a state whose up-down asymmetry (:func:`up_down_asymmetry`) exceeds this is a *cup*.
#: Measured at N = 578: 0.003 on the symmetric branch, 0.27 on the free one, ≤ 0.01 for
#: every φ = 0 state; 0.05 sits far from both
CUP_THRESHOLD = 0.05


# ----------------------------------------------------------------------------------
# the rest surface as an implicit function
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class RestProfile:
    """Evans–Fung surface of revolution about x2 (spec 2.1) with fitted parameters:
    |x2| = D √(1 − 4u) (b0 + b1 u + b2 u²), u = ρ²/D², ρ² = x1² + x3²; D in μm.

    rms_distance_um: RMS (first-order) distance of the fitted vertices from the surface."""

    D: float
    b0: float
    b1: float
    b2: float
    rms_distance_um: float = 0.0
    max_distance_um: float = 0.0

    def params(self):
        return np.array([self.D, self.b0, self.b1, self.b2])

    def implicit(self, x):
        """Φ(x) (μm²): < 0 inside the rest surface, 0 on it, > 0 outside."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        out = np.empty(len(x))
        for i in range(len(x)):
            out[i] = _implicit(self.params(), x[i, 0], x[i, 1], x[i, 2])
        return out

    def as_dict(self):
        return dict(D_um=self.D, b0=self.b0, b1=self.b1, b2=self.b2,
                    rms_distance_um=self.rms_distance_um, max_distance_um=self.max_distance_um)


@numba.njit(cache=True)
def _implicit(p, x1, x2, x3):
    """Φ = x2² − D²(1 − 4u) G(u)², G = b0 + b1 u + b2 u², u = ρ²/D² (μm²)."""
    D = p[0]
    u = (x1 * x1 + x3 * x3) / (D * D)
    g = p[1] + p[2] * u + p[3] * u * u
    return x2 * x2 - D * D * (1.0 - 4.0 * u) * g * g


def _profile_residuals(q, rho2, x2):
    D, b0, b1, b2 = q
    u = rho2 / (D * D)
    g = b0 + b1 * u + b2 * u * u
    dg = b1 + 2.0 * b2 * u
    phi = x2 * x2 - D * D * (1.0 - 4.0 * u) * g * g
    # |∇Φ| in the meridian plane: ∂Φ/∂ρ = D²[8ρ/D² g² − (1 − 4u) 2 g dg 2ρ/D²]
    rho = np.sqrt(rho2)
    dphi_drho = 8.0 * rho * g * g - (1.0 - 4.0 * u) * 4.0 * rho * g * dg
    return phi / np.sqrt(dphi_drho ** 2 + 4.0 * x2 * x2 + 1e-30)


def fit_rest_profile(x) -> RestProfile:
    """Least-squares fit of the Evans–Fung form to the vertices x (N,3) μm of a rest
    shape (symmetry axis x2), on the first-order normal distance Φ/|∇Φ|."""
    x = np.asarray(x, dtype=np.float64)
    x = x - x.mean(axis=0)
    rho2 = x[:, 0] ** 2 + x[:, 2] ** 2
    scale = 2.0 * math.sqrt(rho2.max()) / EVANS_FUNG["D0"]
    q0 = np.array([EVANS_FUNG["D0"] * scale, EVANS_FUNG["a0"], EVANS_FUNG["a1"], EVANS_FUNG["a2"]])
    sol = least_squares(_profile_residuals, q0, args=(rho2, x[:, 1]), method="lm", xtol=1e-14,
                        ftol=1e-14)
    r = _profile_residuals(sol.x, rho2, x[:, 1])
    D, b0, b1, b2 = (float(v) for v in sol.x)
    return RestProfile(D, b0, b1, b2, float(np.sqrt(np.mean(r ** 2))), float(np.max(np.abs(r))))


@numba.njit(cache=True)
def _turn_along_surface(x, p, ratio, turn, out, moved, n_scan):
    """Kernel of :func:`quarter_turn_start`: for each vertex, ψ = atan2(ratio x2, x1) in
    its slice x3 = const, ψ' = ψ + turn, and the outermost crossing of Φ = 0 along the ray
    (cos ψ', sin ψ'/ratio) from (0, 0, x3), by a scan of n_scan steps and bisection to
    1e-13 μm. A vertex whose slice centre is outside the surface (the very tip of the x3
    rim) is left where it is (moved[i] = 0)."""
    D = p[0]
    for i in range(x.shape[0]):
        c = x[i, 2]
        out[i, 0] = x[i, 0]
        out[i, 1] = x[i, 1]
        out[i, 2] = c
        moved[i] = 0
        if _implicit(p, 0.0, 0.0, c) >= 0.0:
            continue
        psi = math.atan2(ratio * x[i, 1], x[i, 0]) + turn
        d1 = math.cos(psi)
        d2 = math.sin(psi) / ratio
        norm = math.sqrt(d1 * d1 + d2 * d2)
        d1 /= norm
        d2 /= norm
        r_max = D  # beyond the whole body
        lo = -1.0
        prev = _implicit(p, 0.0, 0.0, c)
        for k in range(1, n_scan + 1):
            r = r_max * k / n_scan
            v = _implicit(p, r * d1, r * d2, c)
            if prev < 0.0 and v >= 0.0:
                lo = r_max * (k - 1) / n_scan  # keep the outermost crossing
            prev = v
        if lo < 0.0:
            continue
        hi = lo + r_max / n_scan
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if _implicit(p, mid * d1, mid * d2, c) < 0.0:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-13:
                break
        r = 0.5 * (lo + hi)
        out[i, 0] = r * d1
        out[i, 1] = r * d2
        moved[i] = 1


def ellipse_scaled_angle(x, ratio):
    """ψ = atan2(ratio·x2, x1) (rad) of each vertex in its slice x3 = const."""
    x = np.asarray(x)
    return np.arctan2(ratio * x[:, 1], x[:, 0])


@dataclass
class QuarterTurnStart:
    """The starting configuration x (N,3) μm on the rest surface, turned by ``turn`` rad.

    ratio = a1/a2 = L1/L2 of the rest mesh; profile: the fitted rest surface; n_unmoved:
    vertices at the x3-rim tips left in place; area/volume relative to the rest mesh's;
    min_angle_deg: the smallest triangle angle of the start."""

    x: np.ndarray
    turn: float
    ratio: float
    profile: RestProfile
    n_unmoved: int
    area_rel_dev: float
    volume_rel_dev: float
    min_angle_deg: float
    max_angle_deg: float

    def summary(self):
        return dict(turn_rad=self.turn, a1_over_a2=self.ratio, rest_surface=self.profile.as_dict(),
                    n_unmoved=self.n_unmoved, area_rel_dev=self.area_rel_dev,
                    volume_rel_dev=self.volume_rel_dev, min_angle_deg=self.min_angle_deg,
                    max_angle_deg=self.max_angle_deg)


def quarter_turn_start(rest, turn=0.5 * math.pi, ratio=None, n_scan=400) -> QuarterTurnStart:
    """The φ = π/2 start configuration (spec 2.4): every rest vertex moved along the rest
    surface by a turn of its ellipse-scaled angle (rad, default +π/2) in its slice
    x3 = const. ratio: a1/a2 (default L1/L2 of the rest mesh). The rest mesh must be
    centred with its symmetry axis along x2 (as built by build_rest_state)."""
    from .energy import enclosed_volume

    x = np.ascontiguousarray(rest.vertices, dtype=np.float64)
    turn = float(turn)
    if not math.isfinite(turn):
        raise ValueError(f"turn={turn}: a finite angle in rad is required")
    if ratio is None:
        L1, L2, _ = extents(x)
        ratio = L1 / L2
    ratio = float(ratio)
    if not (ratio > 0 and math.isfinite(ratio)):
        raise ValueError(f"ratio={ratio}: a1/a2 must be a finite number > 0")
    profile = fit_rest_profile(x)
    out = np.empty_like(x)
    moved = np.zeros(len(x), dtype=np.int64)
    _turn_along_surface(x, profile.params(), ratio, turn, out, moved, int(n_scan))
    faces = rest.faces
    a_rest = float(surface_area(x, faces))
    v_rest = float(enclosed_volume(x, faces))
    ang = triangle_angles_deg(out, faces)
    return QuarterTurnStart(
        x=out, turn=turn, ratio=ratio, profile=profile, n_unmoved=int(np.sum(moved == 0)),
        area_rel_dev=float(surface_area(out, faces)) / a_rest - 1.0,
        volume_rel_dev=float(enclosed_volume(out, faces)) / v_rest - 1.0,
        min_angle_deg=float(ang.min()), max_angle_deg=float(ang.max()))


def linear_ks_start(rest, ratio=None):
    """The linear Keller–Skalak map x1' = −(a1/a2) x2, x2' = (a2/a1) x1 (exact only for an
    ellipsoid; on the biconcave shape it inflates the area, spec 2.4) — for comparison."""
    x = np.asarray(rest.vertices, dtype=np.float64)
    if ratio is None:
        L1, L2, _ = extents(x)
        ratio = L1 / L2
    out = x.copy()
    out[:, 0] = -ratio * x[:, 1]
    out[:, 1] = x[:, 0] / ratio
    return out


# ----------------------------------------------------------------------------------
# tracer patches
# ----------------------------------------------------------------------------------
@dataclass
class TracerPatches:
    """Vertex patches of the rest mesh (material labels, index arrays).

    dimple_plus / dimple_minus: the dimple centres of the +x2 / −x2 face; rim_plus /
    rim_minus: the rim ends on the +x1 / −x1 axis; x3_rim_plus / x3_rim_minus: the rim
    ends on the ±x3 axis. After a turn of +π/2 the −x2 dimple is at +x1 (pulled "plus")
    and the +x2 dimple at −x1; the +x1 rim at the +x2 dimple centre."""

    dimple_plus: np.ndarray
    dimple_minus: np.ndarray
    rim_plus: np.ndarray
    rim_minus: np.ndarray
    x3_rim_plus: np.ndarray
    x3_rim_minus: np.ndarray
    contact_diameter_um: float = DEFAULT_CONTACT_DIAMETER_UM

    def pulled(self, turn=0.5 * math.pi):
        """(patch at +x1, patch at −x1) after the turn (the former dimple centres)."""
        if math.sin(turn) >= 0:
            return self.dimple_minus, self.dimple_plus
        return self.dimple_plus, self.dimple_minus

    def held_on_x2(self, turn=0.5 * math.pi):
        """The former x1-rim patches (at the dimple centres after the turn)."""
        return self.rim_plus, self.rim_minus

    def faces(self, turn=0.5 * math.pi):
        """The two patches that sit on the faces (the x2 axis) after the turn: the dimple
        centres at φ = 0, the former x1-rim patches at φ = ±π/2 — the pair whose centroids'
        midpoint measures the up-down asymmetry (:func:`up_down_asymmetry`)."""
        if abs(math.cos(turn)) >= abs(math.sin(turn)):
            return self.dimple_plus, self.dimple_minus
        return self.held_on_x2(turn)

    def sizes(self):
        return {k: int(len(getattr(self, k))) for k in
                ("dimple_plus", "dimple_minus", "rim_plus", "rim_minus", "x3_rim_plus", "x3_rim_minus")}


def tracer_patches(x, contact_diameter_um=DEFAULT_CONTACT_DIAMETER_UM) -> TracerPatches:
    """Bead-contact-sized tracer patches of the rest mesh x (N,3) μm (see module doc):
    rims: the vertices within contact_diameter/2 of the extreme points on the x1 and x3
    axes (:func:`~mesh_sim.stretch.end_patches`); dimples: the vertices of each face
    (sign of x2) within contact_diameter/2 of the x2 axis."""
    x = np.asarray(x, dtype=np.float64)
    d = float(contact_diameter_um)
    if not (d > 0 and math.isfinite(d)):
        raise ValueError(f"contact_diameter_um={contact_diameter_um}: must be a finite number > 0")
    c = x.mean(axis=0)
    y = x - c
    rim_p, rim_m = end_patches(x, d, None, axis=0)
    x3_p, x3_m = end_patches(x, d, None, axis=2)
    rho = np.hypot(y[:, 0], y[:, 2])
    dimples = []
    for sign in (1.0, -1.0):
        face = sign * y[:, 1] > 0
        patch = np.flatnonzero(face & (rho <= 0.5 * d))
        if len(patch) == 0:
            patch = np.array([int(np.flatnonzero(face)[np.argmin(rho[face])])])
        dimples.append(patch)
    return TracerPatches(dimples[0], dimples[1], rim_p, rim_m, x3_p, x3_m, d)


def tracer_constraints(patches: TracerPatches, turn=0.5 * math.pi, stiffness=TRACER_STIFFNESS,
                       hold_x3_rim=False, mirror_stiffness=None):
    """The tracer restraints of spec 2.4 *besides* the pulled patches (whose centroids the
    stretching protocols hold on the x1 axis): the former x1-rim patches on the x2 axis,
    optionally the x3-rim patches on the x3 axis and, with ``mirror_stiffness`` (pN/μm),
    the mirror hold: the midpoint of the two face patches' centroids in the plane x2 = 0."""
    a, b = patches.held_on_x2(turn)
    out = [CentroidOnAxis(a, E2, np.zeros(3), stiffness, name="former_rim_plus_on_x2"),
           CentroidOnAxis(b, E2, np.zeros(3), stiffness, name="former_rim_minus_on_x2")]
    if mirror_stiffness is not None:
        fa, fb = patches.faces(turn)
        out.append(MidpointOnPlane(fa, fb, E2, np.zeros(3), mirror_stiffness, name=MIRROR_HOLD))
    if hold_x3_rim:
        out += [CentroidOnAxis(patches.x3_rim_plus, E3, np.zeros(3), stiffness, name="x3_rim_plus_on_x3"),
                CentroidOnAxis(patches.x3_rim_minus, E3, np.zeros(3), stiffness, name="x3_rim_minus_on_x3")]
    return out


#: name of the mirror-hold restraint (softened by :func:`mirror_softening`)
MIRROR_HOLD = "mirror_faces_midpoint_in_x2_plane"


# ----------------------------------------------------------------------------------
# checks
# ----------------------------------------------------------------------------------
def up_down_asymmetry(x, faces):
    """Up-down asymmetry of a state (spec 2.4): the x2 offset of the midpoint of the two
    face patches' centroids from the vertex centroid, relative to L2 (signed,
    dimensionless). 0 for a body mirror-symmetric about its mid-plane x2 = const; a cup,
    one face pushed through the other, has |value| ≈ 0.27 at N = 578.
    x (N,3) μm; faces: the two patches (index arrays) on the faces (:meth:`TracerPatches.faces`)."""
    x = np.asarray(x)
    mid = 0.5 * (x[faces[0], 1].mean() + x[faces[1], 1].mean())
    L2 = float(x[:, 1].max() - x[:, 1].min())
    return float((mid - x[:, 1].mean()) / L2) if L2 > 0 else math.nan


def is_cup(asymmetry, threshold=CUP_THRESHOLD):
    """True when a state's up-down asymmetry makes it a cup (|asymmetry| > threshold)."""
    return bool(abs(asymmetry) > threshold)


def thin_axis(x):
    """Unit vector of the principal axis of smallest second moment of the vertex cloud
    and its angle to x2 (deg)."""
    y = np.asarray(x) - np.asarray(x).mean(axis=0)
    w, v = np.linalg.eigh(y.T @ y)
    axis = v[:, 0]
    angle = math.degrees(math.acos(min(1.0, abs(float(axis[1])))))
    return axis, angle


def section_shape(x):
    """Shape of the x1–x2 section (the flow plane of the tank-treading), from the second
    moments M = <y yᵀ> of the vertex cloud projected on x1, x2: anisotropy
    e = (λmax − λmin)/(λmax + λmin) (0 for a round section; ≈ (r² − 1)/(r² + 1) for an
    ellipse of axis ratio r) and the angle (deg) of its thin (minor) axis from x2."""
    y = np.asarray(x)[:, :2] - np.asarray(x)[:, :2].mean(axis=0)
    w, v = np.linalg.eigh(y.T @ y / len(y))
    e = float((w[1] - w[0]) / (w[1] + w[0]))
    angle = math.degrees(math.acos(min(1.0, abs(float(v[1, 0])))))
    return e, angle


def thin_axis_class(x, round_anisotropy=ROUND_ANISOTROPY,
                    tolerance_deg=THIN_AXIS_TOLERANCE_DEG):
    """'x2' (thin axis on x2), 'round' (section anisotropy ≤ round_anisotropy: no thin
    axis in the x1–x2 plane), 'x1' (flipped: thin axis on x1) or 'tilted', with the
    anisotropy and the minor-axis angle from x2 (deg)."""
    e, angle = section_shape(x)
    if e <= round_anisotropy:
        cls = "round"
    elif angle <= tolerance_deg:
        cls = "x2"
    elif angle >= 90.0 - tolerance_deg:
        cls = "x1"
    else:
        cls = "tilted"
    return cls, e, angle


def material_phase(x, x_rest, ratio_now=None, ratio_rest=None):
    """Circular mean (rad, in (−π, π]) of the change of the ellipse-scaled angle ψ of the
    vertices from the rest mesh x_rest to x (vertices within 0.5 μm of the x3 rim tips,
    whose angle is undefined, are left out). ≈ 0 at φ = 0, ≈ +π/2 after a quarter turn."""
    x = np.asarray(x)
    x_rest = np.asarray(x_rest)
    if ratio_now is None:
        L1, L2, _ = extents(x)
        ratio_now = L1 / L2
    if ratio_rest is None:
        L1, L2, _ = extents(x_rest)
        ratio_rest = L1 / L2
    xc = x - x.mean(axis=0)
    rc = x_rest - x_rest.mean(axis=0)
    keep = np.hypot(ratio_rest * rc[:, 1], rc[:, 0]) > 0.5
    dpsi = ellipse_scaled_angle(xc, ratio_now) - ellipse_scaled_angle(rc, ratio_rest)
    return float(np.angle(np.mean(np.exp(1j * dpsi[keep]))))


def equilibrium_checks(x, pulled, record=None, x_rest=None, expected_phase=None,
                       phase_tolerance=PHASE_TOLERANCE, round_anisotropy=ROUND_ANISOTROPY,
                       faces=None, require_symmetric=False, cup_threshold=CUP_THRESHOLD):
    """The spec 2.4 checks of one equilibrium x (N,3) μm; pulled = (patch at +x1, patch at
    −x1). record: the protocol's measure_state record (convergence, holding forces).
    expected_phase (rad): check the material phase against it (needs x_rest).

    Returns a dict: thin_axis_class ('x2', 'round', 'x1' = flipped, 'tilted'; x2 and round
    pass), section_anisotropy, thin_axis_angle_deg (of the x1–x2 section's minor axis from
    x2), principal_thin_axis (3D, for reference), pulled_at_extremes (and the two centroid
    fractions of the half-extents), no_fold (the minimizer's checks: residual below
    tolerance, no folded edge, smallest angle ≥ 5°), max_holding_force_pN,
    material_phase_rad and phase_ok, flipped, ok (all checks) and reasons (failed
    checks, one string each). With ``faces`` (the two face patches): ``asymmetry``
    (:func:`up_down_asymmetry`) and ``cup``; with ``require_symmetric`` a cup fails (it has
    left the symmetric branch)."""
    x = np.asarray(x)
    cls, e, angle = thin_axis_class(x, round_anisotropy)
    axis, _ = thin_axis(x)
    c = x.mean(axis=0)
    xmax = float(x[:, 0].max() - c[0])
    xmin = float(x[:, 0].min() - c[0])
    cp = float(x[pulled[0], 0].mean() - c[0])
    cm = float(x[pulled[1], 0].mean() - c[0])
    frac_p = cp / xmax if xmax > 0 else -math.inf
    frac_m = cm / xmin if xmin < 0 else -math.inf
    gap_p = float(x[:, 0].max() - x[pulled[0], 0].max())
    gap_m = float(x[pulled[1], 0].min() - x[:, 0].min())
    at_ext = (frac_p >= EXTREME_FRACTION and frac_m >= EXTREME_FRACTION
              and max(gap_p, gap_m) <= EXTREME_GAP_UM)
    out = dict(pulled_gap_um=[gap_p, gap_m], thin_axis_class=cls, section_anisotropy=e, thin_axis_angle_deg=angle,
               principal_thin_axis=[float(v) for v in axis], flipped=cls == "x1",
               pulled_extreme_fraction=[frac_p, frac_m], pulled_at_extremes=bool(at_ext))
    reasons = []
    if cls == "x1":
        reasons.append(f"flipped: thin axis on x1 (section anisotropy {e:.3f})")
    elif cls == "tilted":
        reasons.append(f"thin axis tilted {angle:.0f} deg from x2 (section anisotropy {e:.3f})")
    if not at_ext:
        reasons.append(f"pulled patches not at the x1 extremes (centroids at {frac_p:.2f}, {frac_m:.2f} "
                       f"of the half-extents; outermost vertex {gap_p:.2f}, {gap_m:.2f} um beyond the patches)")
    if faces is not None:
        asym = up_down_asymmetry(x, faces)
        out["asymmetry"] = asym
        out["cup"] = is_cup(asym, cup_threshold)
        if require_symmetric and out["cup"]:
            reasons.append(f"cup: up-down asymmetry {asym:+.3f} beyond {cup_threshold:g} (left the symmetric branch)")
    if record is not None:
        out["no_fold"] = bool(record.get("converged", False))
        out["max_holding_force_pN"] = float(record.get("max_holding_force_pN", 0.0))
        if not out["no_fold"]:
            reasons.append(record.get("convergence", {}).get("status", "not converged"))
    if expected_phase is not None and x_rest is not None:
        ph = material_phase(x, x_rest)
        dev = abs(math.remainder(ph - expected_phase, 2 * math.pi))
        out["material_phase_rad"] = ph
        out["phase_ok"] = dev <= phase_tolerance
        if not out["phase_ok"]:
            reasons.append(f"material phase {ph:.2f} rad, expected {expected_phase:.2f}")
    out["reasons"] = reasons
    out["ok"] = not reasons
    return out


# ----------------------------------------------------------------------------------
# protocols
# ----------------------------------------------------------------------------------
@dataclass(eq=False)
class PhaseState:
    """One checked equilibrium of a family: x (N,3) μm, the protocol's record
    (measure_state + force_pN, mode, separation_um, ...; record['checks'] = checks), the
    checks of :func:`equilibrium_checks` and the restraints and load it is in equilibrium
    with (a :class:`~mesh_sim.constraints.ConstraintSet`, or None)."""

    x: np.ndarray
    record: dict
    checks: dict
    constraints: object = None

    @property
    def ok(self):
        return bool(self.checks["ok"])


#: backwards-friendly name
QuarterTurnState = PhaseState


@dataclass
class PhaseSetup:
    """Everything the protocols of one family share.

    turn = 0: the φ = 0 family of spec 2.3 (pulled patches: the x1-rim bead contacts, the
    +x3-rim centroid held in the plane x2 = 0 against the free rotation about x1);
    turn = π/2: the quarter-turn family of spec 2.4 (pulled: the former dimple centres;
    tracers: the former x1-rim patches on the x2 axis). The pulled patches' centroids are
    held on the x1 axis in both. start: the configuration the first protocol starts from
    (the rest state, or the turned start on the rest surface)."""

    rest: object
    turn: float
    start_x: np.ndarray
    pulled: tuple
    extra: list
    hold_rotation: bool
    patches: TracerPatches = None
    start: QuarterTurnStart = None
    tracer_stiffness: float = TRACER_STIFFNESS
    force_tol_pN: float = DEFAULT_FORCE_TOL_PN
    round_anisotropy: float = ROUND_ANISOTROPY
    minimize_kw: dict = field(default_factory=dict)
    branch: str = "symmetric"

    @property
    def expected_phase(self):
        return self.turn

    @property
    def faces(self):
        """The two face patches of this family (for the up-down asymmetry)."""
        return None if self.patches is None else self.patches.faces(self.turn)

    def check(self, x, record):
        """:func:`equilibrium_checks` of one state of this family (on the symmetric branch
        a cup fails; on the free branch it is reported)."""
        return equilibrium_checks(x, self.pulled, record, self.rest.vertices, self.expected_phase,
                                  round_anisotropy=self.round_anisotropy, faces=self.faces,
                                  require_symmetric=self.branch == "symmetric")

    def with_mirror_stiffness(self, stiffness):
        """A copy of this setup whose mirror hold has the given stiffness (pN/μm; 0 or None
        removes it); the other restraints are shared."""
        import copy

        extra = [c for c in self.extra if c.name != MIRROR_HOLD]
        mirror = [c for c in self.extra if c.name == MIRROR_HOLD]
        if stiffness and mirror:
            m = mirror[0]
            extra.append(MidpointOnPlane(m.patch_a, m.patch_b, m.normal, m.point, float(stiffness), name=MIRROR_HOLD))
        out = copy.copy(self)
        out.extra = extra
        return out

    def _wrap(self, curve):
        out = []
        for st in curve.states:
            checks = self.check(st.x, st.record)
            st.record["checks"] = checks
            out.append(PhaseState(st.x, st.record, checks, st.constraints))
        return out

    def force(self, forces_pN, x_start=None, start_force_pN=0.0, max_substep_pN=10.0,
              stop_when_invalid=False, max_alpha13=None):
        """Force control (±f pN on the pulled patches along x1), each force warm-started
        from the previous equilibrium, sub-steps ≤ max_substep_pN. x_start (default: the
        family's start) is in equilibrium with start_force_pN. With stop_when_invalid the
        run ends after the first state that fails a check (returned, marked); with
        max_alpha13 after the first state whose α13 reaches it (record['stopped_by'] of the
        last state says which rule ended the run: 'check', 'alpha13 limit' or 'forces')."""
        out = []
        x = self.start_x if x_start is None else x_start
        f0 = float(start_force_pN)
        for f in np.atleast_1d(forces_pN):
            curve = stretch_force_control(self.rest, [float(f)], patches=self.pulled, x_start=x,
                                          start_force_pN=f0, hold_rotation=self.hold_rotation,
                                          extra_constraints=self.extra,
                                          axis_stiffness=self.tracer_stiffness,
                                          max_substep_pN=max_substep_pN, force_tol_pN=self.force_tol_pN,
                                          **self.minimize_kw)
            state = self._wrap(curve)[0]
            out.append(state)
            if stop_when_invalid and not state.ok:
                state.record["stopped_by"] = "check"
                break
            if max_alpha13 is not None and state.record["alpha13"] >= max_alpha13:
                state.record["stopped_by"] = "alpha13 limit"
                break
            x, f0 = state.x, float(f)
        else:
            if out:
                out[-1].record["stopped_by"] = "forces"
        return out

    def displacement(self, separations_um, x_start=None, max_substep_um=0.25,
                     stop_when_invalid=False):
        """Displacement control: the pulled patches' centroid separation (μm) held by a
        stiff spring at each value in turn, warm starts from x_start (default the family's
        start). With stop_when_invalid the run ends after the first state that fails a
        check (e.g. the flip of the thin axis under compression; returned, marked)."""
        out = []
        x = self.start_x if x_start is None else x_start
        for d in np.atleast_1d(separations_um):
            curve = stretch_displacement_control(self.rest, [float(d)], patches=self.pulled, x_start=x,
                                                 hold_rotation=self.hold_rotation,
                                                 extra_constraints=self.extra,
                                                 axis_stiffness=self.tracer_stiffness,
                                                 max_substep_um=max_substep_um,
                                                 force_tol_pN=self.force_tol_pN, **self.minimize_kw)
            state = self._wrap(curve)[0]
            out.append(state)
            if stop_when_invalid and not state.ok:
                break
            x = state.x
        return out

    def separation(self, x):
        """Centroid separation of the pulled patches along x1 (μm)."""
        x = np.asarray(x)
        return float(x[self.pulled[0], 0].mean() - x[self.pulled[1], 0].mean())


def phi0_setup(rest, contact_diameter_um=DEFAULT_CONTACT_DIAMETER_UM, tracer_stiffness=TRACER_STIFFNESS,
               force_tol_pN=DEFAULT_FORCE_TOL_PN, round_anisotropy=ROUND_ANISOTROPY,
               **minimize_kw) -> PhaseSetup:
    """The φ = 0 family (spec 2.3): start at rest, pull the x1-rim bead contacts."""
    pulled = end_patches(rest.vertices, contact_diameter_um)
    return PhaseSetup(rest, 0.0, np.array(rest.vertices), pulled, [], True,
                      tracer_patches(rest.vertices, contact_diameter_um), None,
                      float(tracer_stiffness), float(force_tol_pN), float(round_anisotropy),
                      minimize_kw)


def check_branch(branch):
    """The branch name, checked: one of :data:`PHI90_BRANCHES`."""
    if branch not in PHI90_BRANCHES:
        raise ValueError(f"phi90_branch={branch!r}: accepted {', '.join(PHI90_BRANCHES)}")
    return branch


def quarter_turn_setup(rest, turn=0.5 * math.pi, contact_diameter_um=DEFAULT_CONTACT_DIAMETER_UM,
                       tracer_stiffness=TRACER_STIFFNESS, hold_x3_rim=None,
                       force_tol_pN=DEFAULT_FORCE_TOL_PN, round_anisotropy=ROUND_ANISOTROPY,
                       branch="symmetric", mirror_stiffness=None, **minimize_kw) -> PhaseSetup:
    """The φ = π/2 family (spec 2.4): the turned start on the rest surface, the tracer
    patches and restraints; the pulled patches are the former dimple centres.

    branch: ``symmetric`` (default) adds the mirror hold (the midpoint of the two face
    patches' centroids in x2 = 0, stiffness ``mirror_stiffness``, default the tracers')
    and holds the x3-rim patches on the x3 axis; ``free`` holds the tracer centroids alone
    (x3 rims only with ``hold_x3_rim=True``) and relaxes into a cup. Both start from the
    same along-surface configuration."""
    check_branch(branch)
    symmetric = branch == "symmetric"
    if hold_x3_rim is None:
        hold_x3_rim = symmetric
    mirror = (float(tracer_stiffness) if mirror_stiffness is None else float(mirror_stiffness)) if symmetric else None
    start = quarter_turn_start(rest, turn)
    patches = tracer_patches(rest.vertices, contact_diameter_um)
    tracers = tracer_constraints(patches, turn, tracer_stiffness, bool(hold_x3_rim), mirror)
    minimize_kw.setdefault("max_evaluations", 60000)
    return PhaseSetup(rest, float(turn), start.x, patches.pulled(turn), tracers, False, patches, start,
                      float(tracer_stiffness), float(force_tol_pN), float(round_anisotropy),
                      minimize_kw, branch)


#: the turned start is first relaxed with the pulled patches' separation held at these
#: fractions of its start value (the first whose equilibrium passes the checks is used)
HELD_FRACTIONS = (0.85, 0.75, 0.65)


def _descend_to_zero(setup: PhaseSetup, state: PhaseState, step):
    """Lower the force from a checked equilibrium ``state`` to zero in steps ≤ step (pN),
    warm-started. If the last step snaps out of the basin (at some resolutions the valley
    around the zero-force state is very flat: N = 400 flipped between 1 pN and 0) it is
    retried from the last valid state in steps of a tenth; failing that, displacement
    control (stable where force control is not) steps the separation down to the sign
    change of the force and the state of smallest |f| is taken. Returns the new states
    (the last one the zero-force state, with record['zero_force_method'])."""
    f0 = float(state.record["force_pN"])
    n = max(1, int(math.ceil(abs(f0) / step - 1e-9)))
    forces = [f0 * (1.0 - k / n) for k in range(1, n + 1)]
    forces[-1] = 0.0
    path = setup.force(forces, state.x, f0, max_substep_pN=step)
    if path[-1].ok:
        path[-1].record["zero_force_method"] = "force control"
        return path
    failed = dict(alpha13=float(path[-1].record["alpha13"]), force_pN=float(path[-1].record["force_pN"]),
                  reasons=list(path[-1].checks["reasons"]))
    valid = [s for s in path if s.ok]
    last = valid[-1] if valid else state
    f_last = float(last.record["force_pN"])
    retry = setup.force([0.0], last.x, f_last, max_substep_pN=step / 10.0)[0]
    if retry.ok:
        retry.record["zero_force_method"] = "force control, refined steps"
        retry.record["zero_force_failed_attempt"] = failed
        return valid + [retry]
    sep = setup.separation(last.x)
    dstep = 0.05 if f_last >= 0 else -0.05
    states = setup.displacement([sep - k * dstep for k in range(1, 41)], last.x, max_substep_um=abs(dstep),
                                stop_when_invalid=True)
    good = []
    for s in states:
        if not s.ok:
            break
        good.append(s)
        if s.record["force_pN"] * f_last <= 0.0:
            break
    if good:
        k0 = min(range(len(good)), key=lambda k: abs(good[k].record["force_pN"]))
        zero = good[k0]
        zero.record["zero_force_method"] = (f"displacement control (force control at 0 pN failed); "
                                            f"residual force {zero.record['force_pN']:.3g} pN")
        zero.record["zero_force_failed_attempt"] = failed
        return valid + good[:k0 + 1]
    path[-1].record["zero_force_method"] = "failed: no valid state near zero force"
    return path


def _free(state):
    return float(state.record["free_energy_pNum"])


def quarter_turn_zero_force(setup: PhaseSetup, descent_step_pN=1.0, held_fractions=HELD_FRACTIONS,
                            probe_um=0.1, settle_tol_pNum=0.2, max_settle=3, direct_first=None):
    """The zero-force quarter-turn state (spec 2.4) and the path that reaches it.

    On the symmetric branch (``direct_first``, default: ``setup.branch == "symmetric"``)
    the turned start is first relaxed *directly* at zero force: the mirror and x3-rim holds
    keep the minimizer in the quarter-turn basin at N = 300, 578 and 1200 (there the held
    descent below snapped at 3.8 pN onto a slightly asymmetric branch that never reaches
    zero force), not at N = 2500, where the direct relaxation falls into the turned rest
    disc; a direct state that fails a check is dropped and the held descent below runs.

    Relaxing the turned start directly (forces free) lets the minimizer's first, large
    steps carry the body over the barrier into the global minimum that meets the same
    centroid constraints at zero energy: the rest cell turned by 90° about x3 (measured at
    N = 578: α13 = −0.52, thin axis on x1). So the start is first relaxed with the pulled
    patches' separation held (the shape along x1 held, the material free to slide along
    the surface), at 0.85 of its start value: held at the full start value the body pulls
    with ~20 pN, and below N ≈ 450 that tension folds two triangles next to the pulled
    patches. If that held state fails a check the next fraction of ``held_fractions`` is
    tried. The force the held state needs is then lowered to zero in steps of
    descent_step_pN with warm starts (:func:`_descend_to_zero`).

    The landscape near zero force is flat and can hold a metastable branch (seen at
    N = 2500: the descent ended at F = 0.186 μR0² while a state 0.09 μR0² lower exists at
    the same α13). So the zero-force state is *settled*: it is probed by displacement
    control ±probe_um; if a probe snaps to a state whose free energy is lower by more than
    settle_tol_pNum + |f|·probe_um, the force is lowered to zero again from there, and the
    lower zero-force state replaces the first (at most max_settle times; the replaced
    state is recorded under 'metastable_zero_force_replaced').

    Returns the list of states along the whole path (each checked); the last is the
    zero-force state."""
    step = float(descent_step_pN)
    if not (step > 0 and math.isfinite(step)):
        raise ValueError(f"descent_step_pN={descent_step_pN}: must be a finite number > 0")
    fractions = [float(f) for f in held_fractions]
    if not fractions or any(not (0.0 < f <= 1.5) for f in fractions):
        raise ValueError(f"held_fractions={held_fractions!r}: numbers in (0, 1.5] are required")
    if direct_first is None:
        direct_first = setup.branch == "symmetric"
    out = None
    if direct_first:
        direct = setup.force([0.0], setup.start_x, 0.0)[0]
        if direct.ok:
            direct.record["zero_force_method"] = "direct relaxation at zero force (symmetric holds)"
            out = [direct]
    if out is None:
        out = _held_descent(setup, fractions, step)
    return _settle(setup, out, step, probe_um, settle_tol_pNum, max_settle)


def _held_descent(setup, fractions, step):
    """The start relaxed with the pulled patches' separation held (the first fraction of
    the start separation whose state passes the checks), then the force lowered to zero."""
    d_start = setup.separation(setup.start_x)
    for fr in fractions:
        held = setup.displacement([fr * d_start], setup.start_x, max_substep_um=10.0 * d_start)[0]
        held.record["held_fraction"] = fr
        if held.ok:
            break
    return [held] + _descend_to_zero(setup, held, step)


def _settle(setup, out, step, probe_um, settle_tol_pNum, max_settle):
    """Probe the zero-force state (the last of ``out``) by ±probe_um of displacement control
    and restart the descent from a probe that snapped lower (see quarter_turn_zero_force)."""
    for _ in range(int(max_settle)):
        zero = out[-1]
        if not zero.ok or probe_um <= 0:
            break
        d0 = setup.separation(zero.x)
        probes = [setup.displacement([d0 + s], zero.x, max_substep_um=probe_um)[0] for s in (probe_um, -probe_um)]
        lower = [p for p in probes if p.ok and _free(p) < _free(zero) - settle_tol_pNum
                 - abs(float(p.record["force_pN"])) * probe_um]
        if not lower:
            break
        best = min(lower, key=_free)
        new = _descend_to_zero(setup, best, step)
        if not (new and new[-1].ok and _free(new[-1]) < _free(zero) - settle_tol_pNum):
            break
        new[-1].record["metastable_zero_force_replaced"] = dict(
            alpha13=float(zero.record["alpha13"]), free_energy_pNum=_free(zero),
            force_pN=float(zero.record["force_pN"]))
        out = out + [best] + new
    return out


#: mirror-hold stiffnesses (pN/μm) of the softening ramp, stiffest first (the default hold
#: is TRACER_STIFFNESS = 5e3)
SOFTENING_STIFFNESSES = (5.0e3, 1.0e3, 3.0e2, 1.0e2, 3.0e1, 1.0e1, 3.0, 1.0, 0.3, 0.1, 0.0)


def mirror_softening(setup: PhaseSetup, zero: PhaseState, stiffnesses=SOFTENING_STIFFNESSES,
                     energy_tol_pNum=0.2, unit_pNum=1.0):
    """How far the mirror hold can be softened before the zero-force state leaves the
    symmetric branch (spec 2.4: the symmetric state is a constrained one).

    From the zero-force state ``zero`` of a symmetric ``setup``, the state is relaxed at
    zero force with the mirror stiffness lowered step by step (``stiffnesses``, pN/μm,
    descending; 0 removes the hold), warm-started. A step *leaves the branch* when the
    state becomes a cup (:data:`CUP_THRESHOLD`), fails another check, or its free energy
    drops by more than energy_tol_pNum below the stiff state's (a snap). Returns a dict:
    ``steps`` (stiffness_pN_per_um, asymmetry, energy above the stiff state in units of
    unit_pNum, mirror holding force pN, on_branch), ``softest_on_branch_pN_per_um`` and
    ``leaves_branch_at_pN_per_um`` (None if it never leaves)."""
    if setup.branch != "symmetric":
        raise ValueError("mirror_softening: needs the symmetric branch (the free one has no mirror hold)")
    F_ref = _free(zero)
    x = zero.x
    steps, softest, leaves = [], None, None
    for k in stiffnesses:
        s = setup.with_mirror_stiffness(k)
        s.branch = "free"       # report a cup instead of refusing the state
        st = s.force([0.0], x, 0.0)[0]
        asym = float(st.checks.get("asymmetry", math.nan))
        dF = _free(st) - F_ref
        hold = [c for c in st.record.get("constraints", []) if c["name"] == MIRROR_HOLD]
        on = bool(st.ok and not is_cup(asym) and dF > -energy_tol_pNum)
        steps.append(dict(stiffness_pN_per_um=float(k), asymmetry=asym, energy_change=dF / unit_pNum,
                          alpha13=float(st.record["alpha13"]),
                          mirror_holding_force_pN=float(hold[0]["holding_force_norm_pN"]) if hold else 0.0,
                          on_branch=on, reasons=list(st.checks["reasons"])))
        if not on:
            leaves = float(k)
            break
        softest = float(k)
        x = st.x
    return dict(steps=steps, softest_on_branch_pN_per_um=softest, leaves_branch_at_pN_per_um=leaves,
                cup_threshold=CUP_THRESHOLD, energy_tol_pNum=float(energy_tol_pNum))


__all__ = ["TRACER_STIFFNESS", "THIN_AXIS_TOLERANCE_DEG", "ROUND_ANISOTROPY",
           "EXTREME_FRACTION", "EXTREME_GAP_UM", "PHASE_TOLERANCE", "PHI90_BRANCHES",
           "CUP_THRESHOLD", "RestProfile", "fit_rest_profile", "ellipse_scaled_angle",
           "QuarterTurnStart", "quarter_turn_start", "linear_ks_start", "TracerPatches",
           "tracer_patches", "tracer_constraints", "MIRROR_HOLD", "up_down_asymmetry",
           "is_cup", "thin_axis", "section_shape", "thin_axis_class", "material_phase",
           "equilibrium_checks", "PhaseState", "PhaseSetup", "phi0_setup", "check_branch",
           "quarter_turn_setup", "HELD_FRACTIONS", "quarter_turn_zero_force",
           "SOFTENING_STIFFNESSES", "mirror_softening"]
