"""The smallest model that answers a scene: the Keller–Skalak closed form where it is exact,
two variables (θ, φ) for a fixed shape, three (θ, φ, α13) for a deformable cell, the
membrane mesh for a calibration.

:func:`choose_model` reads a scene's ``[model]`` and ``[physical]`` tables (with the
compute kind, the sweep axes and the task's ``vary``) and returns a :class:`ModelSpec`
whose ``why`` says in words how the choice was made; docs/scenes.md "Which model" lists
the rules. This is the heart of "a run computes only what its scene requires".
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

from pipeline import units as U
from pipeline.scenes.schema import Checker, check_axis_range, show_value
from pipeline.scenes.vocabulary import (COEFFICIENT_KINDS, DEFAULT_AXES, EXPERIMENT_COMPUTES, FLOW_COMPUTES,
                                        MESH_COMPUTES,
                                        MESH_DATA_COMPUTES, MODEL_KINDS, POTENTIALS, SHIPPED_CALIBRATION,
                                        SWEEP_PARAMETERS)


@dataclass
class ModelSpec:
    """The model a scene resolved to, with its base parameters in reduced units.

    kind : ks | fixed | deformable | mesh (calibration only); closed_form : the KS closed
    form answers (no integration); shear_rate γ̇* and eta_in η_in* are after conversion
    from physical inputs (outer_viscosity η0 and inner_viscosity η_in in mPa·s,
    physical_shear_rate γ̇ in s⁻¹, when given or derived).
    """

    kind: str
    requested: str = "auto"
    closed_form: bool = False
    potential: str = "F0"
    axes: tuple | None = None
    eta_eff: float | str | None = None
    U_e: float | None = None
    E0: float | None = None
    shear_rate: float | None = None
    eta_in: float | None = None
    eta_mb: float | None = None
    fa_shape_term: bool = False
    initial: tuple | None = None
    coefficients: str = "none"
    coefficients_file: str | None = None
    outer_viscosity: float | None = None
    inner_viscosity: float = U.INNER_VISCOSITY_MPAS
    physical_shear_rate: float | None = None
    why: str = ""
    units: dict = field(default_factory=dict)

    def key_params(self) -> dict:
        d = asdict(self)
        # the coefficient file enters through the potentials stage's key (its SHA-256),
        # so a moved but identical file still hits the cache
        for k in ("why", "units", "requested", "coefficients_file"):
            d.pop(k)
        return d

    @property
    def detail(self) -> str:
        if self.kind == "mesh":
            if "Stokes flow" in self.why:
                return ("membrane mesh in Stokes flow (boundary integrals, docs/flow.md)"
                        + ("; beside the deformable reduced model of its potentials file" if self.coefficients_file else ""))
            if self.coefficients_file:
                return "membrane mesh: its force–length data from a potentials file (no dynamics)"
            return "membrane mesh (calibration; no dynamics)"
        if self.closed_form:
            return "Keller–Skalak closed form (fixed shape, no barrier): exact, no integration"
        if self.kind == "ks":
            return "Keller–Skalak, fixed shape without barrier: θ integrated, φ drifts"
        if self.kind == "fixed":
            return "fixed shape with elastic barrier: 2 variables (θ, φ)"
        return "deformable cell: 3 variables (θ, φ, α13)"


_FIXED_KEYS = ("axes", "U_e", "eta_eff", "E0")


_DEFORMABLE_KEYS = ("eta_in", "eta_mb", "fa_shape_term", "coefficients", "coefficients_file")


_MODEL_KEYS = ("kind", "potential", "axes", "eta_eff", "U_e", "E0", "shear_rate", "eta_in",
               "eta_mb", "coefficients", "coefficients_file", "fa_shape_term", "initial")


def choose_model(c: Checker, raw: dict, compute: str, axes: list) -> ModelSpec:
    """The smallest model that answers the scene, from its ``[model]`` and ``[physical]``
    tables, its compute kind and its sweep ``axes``; SceneError for a model table that does
    not fit the choice.

    - a calibration (or its sensitivity study) is mesh work only: kind "mesh";
    - ``kind = "auto"`` picks "fixed" when the scene names a fixed shape (axes, U_e, eta_eff,
      E0, a sweep or ``vary`` over U_e, eta_eff or aspect, a lock window) and "deformable"
      when it names a deformable cell (eta_in, eta_mb, coefficients, an eta_in or η0 sweep,
      transitions, a comparison) or only a shear rate; both at once is an error;
    - a fixed shape without barrier is pure Keller–Skalak: its staircase or regime map
      is the closed form (no integration), its trajectory the KS model.

    ``ModelSpec.why`` records which rule chose the model, in words (``--dry-run`` prints it).
    """
    m = c.table(raw, "model") or {}
    ph = c.table(raw, "physical") or {}
    c.keys(m, "model", _MODEL_KEYS)
    c.keys(ph, "physical", ("shear_rate", "outer_viscosity", "inner_viscosity"))
    requested = c.string(m, "kind", "model", "auto", choices=MODEL_KINDS)
    swept = {a.parameter for a in axes}

    if compute in MESH_COMPUTES or compute == "mesh_flow_checks":
        return _mesh_model(c, m, ph, compute, requested)
    if compute in MESH_DATA_COMPUTES or compute in FLOW_COMPUTES:
        return _mesh_data_model(c, m, ph, compute, requested)
    vary = task_vary(raw, compute)
    kind, why = _choose_kind(c, m, ph, compute, axes, requested, vary)
    spec = _common_parameters(c, m, ph, kind, requested, why, axes, compute, vary)
    if kind in ("ks", "fixed"):
        rate = _fixed_shape_parameters(c, m, ph, spec, axes, vary)
        return _fixed_shape_barrier(c, spec, compute, swept, vary, rate)
    return _deformable_parameters(c, m, spec, compute, swept, vary)


def _mesh_model(c: Checker, m: dict, ph: dict, compute: str, requested: str) -> ModelSpec:
    """A calibration runs the membrane mesh only: no model parameters."""
    for key in m:
        if key != "kind":
            c.fail(f"model.{key}", f"compute = \"{compute}\" runs the membrane mesh only; "
                                   f"it takes no model parameters (see [{compute}])")
    if ph:
        c.fail("physical", f"compute = \"{compute}\" takes no [physical] inputs")
    if requested != "auto":
        c.fail("model.kind", f"compute = \"{compute}\" uses the membrane mesh; leave kind = \"auto\"")
    why = ("the membrane mesh in Stokes flow against closed forms" if compute in FLOW_COMPUTES
           else "the membrane mesh regenerates the coefficients")
    return ModelSpec(kind="mesh", requested=requested, why=f"compute = \"{compute}\": {why}")


def _mesh_data_model(c: Checker, m: dict, ph: dict, compute: str, requested: str) -> ModelSpec:
    """The effective force reads the mesh's force–length data of a potentials file (the
    shipped calibration, or ``coefficients = "file"``): kind "mesh", no dynamics."""
    for key in m:
        if key not in ("kind", "coefficients", "coefficients_file"):
            c.fail(f"model.{key}", f"compute = \"{compute}\" reads the mesh's data from a potentials file; "
                                   f"[model] takes coefficients (shipped or file) and coefficients_file only")
    if ph:
        c.fail("physical", f"compute = \"{compute}\" takes no [physical] inputs")
    if requested != "auto":
        c.fail("model.kind", f"compute = \"{compute}\" reads the membrane mesh's data; leave kind = \"auto\"")
    coeff = c.string(m, "coefficients", "model", "shipped", choices=("shipped", "file"))
    if coeff == "file":
        p = Path(c.string(m, "coefficients_file", "model", required=True))
        p = p if p.is_absolute() else (c.path.parent / p).resolve()
        if not p.is_file():
            c.fail("model.coefficients_file", f"no such file: {p}")
        path = str(p)
    elif "coefficients_file" in m:
        c.fail("model.coefficients_file", "goes with coefficients = \"file\"")
    else:
        path = str(SHIPPED_CALIBRATION)
    why = ("the membrane mesh in Stokes flow beside the deformable reduced model calibrated from it "
           "(the potentials file)" if compute in FLOW_COMPUTES
           else "the mesh's force–length data stored in the potentials file (no dynamics)")
    return ModelSpec(kind="mesh", requested=requested, coefficients=coeff, coefficients_file=path,
                     why=f"compute = \"{compute}\": {why}")


def task_vary(raw: dict, compute: str) -> str | None:
    """The parameter a trajectory or return map varies (``[compute].vary``), if any."""
    vary = None
    task_t = raw.get(compute) if isinstance(raw.get(compute), dict) else {}
    if compute in ("trajectory", "return_map") and isinstance(task_t.get("vary"), str):
        vary = task_t["vary"]
    return vary


def _choose_kind(c: Checker, m: dict, ph: dict, compute: str, axes: list, requested: str,
                 vary: str | None) -> tuple[str, str]:
    """(kind, why): the requested kind, or for "auto" the one the scene's keys point to."""
    swept = {a.parameter for a in axes}
    fixed_signals = [k for k in _FIXED_KEYS if k in m] + \
        [f"sweep.{a.name}.parameter = \"{a.parameter}\"" for a in axes if a.parameter in ("U_e", "eta_eff", "aspect")] + \
        ([f"{compute}.vary = \"{vary}\""] if vary in ("U_e", "eta_eff", "aspect") else []) + \
        (["compute = \"lock_window\""] if compute == "lock_window" else [])
    deform_signals = [k for k in _DEFORMABLE_KEYS if k in m] + \
        [f"sweep.{a.name}.parameter = \"{a.parameter}\"" for a in axes if a.parameter in ("eta_in", "outer_viscosity")] + \
        ([f"{compute}.vary = \"{vary}\""] if vary in ("eta_in",) else []) + \
        ([f"compute = \"{compute}\""] if compute in ("transitions", "comparison", "phase_lag") + EXPERIMENT_COMPUTES
         else []) + \
        (["physical.outer_viscosity"] if "outer_viscosity" in ph and not [k for k in _FIXED_KEYS if k in m] else [])
    kind = requested
    why = ""
    if requested == "auto":
        if fixed_signals and deform_signals:
            c.fail("model.kind", f"\"auto\" cannot choose: fixed-shape keys ({', '.join(fixed_signals)}) "
                                 f"and deformable keys ({', '.join(deform_signals)}); set kind = "
                                 f"\"fixed\" or \"deformable\"")
        if fixed_signals:
            kind = "fixed"
            why = f"auto: a fixed shape ({', '.join(fixed_signals)})"
        elif deform_signals or "shear_rate" in m or "shear_rate" in swept or "shear_rate" in ph \
                or vary == "shear_rate":
            kind = "deformable"
            why = "auto: a deformable cell (" + ", ".join(deform_signals or ["a shear rate without a fixed shape"]) + ")"
        else:
            c.fail("model.kind", "\"auto\" cannot tell the model: give model.axes or model.U_e "
                                 "(a fixed shape) or model.eta_in / model.shear_rate (a deformable cell), "
                                 "or set kind = \"ks\", \"fixed\" or \"deformable\"")
    else:
        why = f"model.kind = \"{requested}\" (given)"

    return kind, why


def _common_parameters(c: Checker, m: dict, ph: dict, kind: str, requested: str, why: str,
                       axes: list, compute: str, vary: str | None) -> ModelSpec:
    """The spec with what every dynamics model takes: potential, initial state and the
    physical inputs (η_in, η0, γ̇), each given once only."""
    swept = {a.parameter for a in axes}
    for a in axes:  # a swept parameter the model does not have: say so first
        if a.parameter not in SWEEP_PARAMETERS[kind]:
            c.fail(f"sweep.{a.name}.parameter", f"{show_value(a.parameter)} cannot be swept with the "
                                                f"{kind} model; accepted: {', '.join(SWEEP_PARAMETERS[kind])}")
    potential = c.string(m, "potential", "model", "F0", choices=POTENTIALS)
    initial = c.numbers(m, "initial", "model", None, length=(2, 3))
    spec = ModelSpec(kind=kind, requested=requested, potential=potential,
                     initial=tuple(initial) if initial is not None else None, why=why)
    inner = c.number(ph, "inner_viscosity", "physical", U.INNER_VISCOSITY_MPAS, gt=0.0)
    outer = c.number(ph, "outer_viscosity", "physical", None, gt=0.0)
    phys_rate = c.number(ph, "shear_rate", "physical", None, gt=0.0)
    spec.inner_viscosity = inner
    spec.outer_viscosity = outer
    spec.physical_shear_rate = phys_rate
    if compute in EXPERIMENT_COMPUTES:
        for key in ("outer_viscosity", "shear_rate"):
            if key in ph:
                c.fail(f"physical.{key}", f"compute = \"{compute}\" takes its outer viscosities (and "
                                          f"shear rates) from [{compute}] (or its data files)")
        for key in ("eta_in", "eta_mb", "shear_rate"):
            if key in m:
                c.fail(f"model.{key}", f"compute = \"{compute}\" works in physical units: give "
                                       f"physical.inner_viscosity (mPa·s) and the outer viscosities in "
                                       f"[{compute}]; the membrane viscosity as "
                                       f"{compute}.membrane_viscosity_ratio")
    elif "inner_viscosity" in ph and outer is None and "outer_viscosity" not in swept:
        c.fail("physical.inner_viscosity", "goes with physical.outer_viscosity (η_in* = η_in/η0)"
                                           " or a sweep over outer_viscosity")
    if phys_rate is not None and "shear_rate" in m:
        c.fail("physical.shear_rate", "given twice: also model.shear_rate (γ̇*); keep one")
    if phys_rate is not None and "shear_rate" in swept:
        c.fail("physical.shear_rate", "shear_rate is swept by [sweep]: remove physical.shear_rate")
    for key in m:
        if key != "kind" and key in swept:
            c.fail(f"model.{key}", f"is also swept by [sweep] ({key}): remove one")
        if vary is not None and key == vary:
            c.fail(f"model.{key}", f"is also varied by {compute}.vary: remove one")

    return spec


def _fixed_shape_parameters(c: Checker, m: dict, ph: dict, spec: ModelSpec, axes: list,
                            vary: str | None):
    """A fixed ellipsoid's axes, η_eff*, U_e, E0 and shear rate (γ̇* from a physical γ̇);
    returns the reduced shear rate (or None)."""
    kind = spec.kind
    swept = {a.parameter for a in axes}
    outer, phys_rate = spec.outer_viscosity, spec.physical_shear_rate
    for key in _DEFORMABLE_KEYS:
        if key in m:
            c.fail(f"model.{key}", f"does not apply to the {kind} model (a fixed ellipsoid); "
                                   f"it takes axes, eta_eff, U_e (or shear_rate with E0), potential, initial")
    if "outer_viscosity" in swept:
        c.fail("sweep.x.parameter", "outer_viscosity applies to the deformable model")
    axes_v = c.numbers(m, "axes", "model", None, length=3, gt=0.0)
    if axes_v is not None and not axes_v[0] > axes_v[1]:
        c.fail("model.axes", f"needs a1 > a2 (a1 the long axis in the flow plane), got {axes_v}")
    spec.axes = tuple(axes_v) if axes_v is not None else DEFAULT_AXES
    if axes_v is None:
        spec.units["axes"] = "default 1 : 0.25 : 1"
    if "eta_eff" in m and isinstance(m["eta_eff"], str):
        if m["eta_eff"] != "critical":
            c.fail("model.eta_eff", f"must be a number > 0 or \"critical\" (η_c* of the shape), got {show_value(m['eta_eff'])}")
        spec.eta_eff = "critical"
    else:
        spec.eta_eff = c.number(m, "eta_eff", "model", 1.0, gt=0.0)
    spec.U_e = c.number(m, "U_e", "model", None, ge=0.0)
    spec.E0 = c.number(m, "E0", "model", None, ge=0.0)
    rate = c.number(m, "shear_rate", "model", None, gt=0.0)
    if spec.U_e is not None and (rate is not None or phys_rate is not None or "shear_rate" in swept):
        c.fail("model.U_e", "give either U_e or a shear rate (with E0), not both")
    if spec.E0 is not None and rate is None and phys_rate is None and "shear_rate" not in swept \
            and vary != "shear_rate":
        c.fail("model.E0", "goes with a shear rate (model.shear_rate, physical.shear_rate or a "
                           "shear_rate sweep): U_e = E0* c0/(γ̇* V*)")
    if phys_rate is not None:
        if outer is None:
            c.fail("physical.shear_rate", "needs physical.outer_viscosity (mPa·s) to give γ̇* = γ̇ η0 R0/μ")
        rate = float(U.reduced_shear_rate(phys_rate, outer))
        spec.units["shear_rate"] = U.describe_shear_rate(phys_rate, outer)
    elif "outer_viscosity" in ph and not any(a.units == "1/s" for a in axes):
        c.fail("physical.outer_viscosity", f"the {kind} model uses it only to convert a "
                                           f"physical shear rate (physical.shear_rate or a "
                                           f"shear_rate sweep in 1/s)")
    spec.shear_rate = rate
    return rate


def _fixed_shape_barrier(c: Checker, spec: ModelSpec, compute: str, swept: set,
                         vary: str | None, rate) -> ModelSpec:
    """The barrier of a fixed shape (U_e, or E0 with a shear rate) and the smallest model:
    without a barrier a staircase or map is the KS closed form, a trajectory pure KS."""
    kind, requested = spec.kind, spec.requested
    barrier_from_rate = rate is not None or "shear_rate" in swept or vary == "shear_rate"
    if barrier_from_rate and spec.E0 is None:
        spec.E0 = 0.2
        spec.units["E0"] = "default E0* = 0.2 μR0²"
    no_barrier = compute != "lock_window" and (
                  ("U_e" not in swept and vary != "U_e" and not barrier_from_rate
                   and (spec.U_e is None or spec.U_e == 0.0))
                  or (barrier_from_rate and spec.E0 == 0.0))
    if kind == "ks":
        if not no_barrier:
            c.fail("model.U_e" if spec.U_e else "model.kind",
                   "kind = \"ks\" has no barrier: U_e (or E0) must be 0 or absent")
        spec.U_e = 0.0
    if kind == "fixed" and spec.U_e is None and not barrier_from_rate and "U_e" not in swept \
            and vary != "U_e" and compute != "lock_window":
        if requested == "auto":
            spec.U_e = 0.0
            spec.units["U_e"] = "no U_e given: no barrier"
        else:
            c.fail("model.U_e", "required for the fixed model (or model.shear_rate with E0, "
                                "or sweep over U_e)")
    if no_barrier and compute in ("staircase", "phase_diagram") and requested in ("auto", "ks"):
        spec.closed_form = True
        spec.kind = "ks"
        spec.why = (spec.why + "; " if spec.why else "") + \
            "no barrier (U_e = 0 or E0 = 0): the KS closed form is exact"
    elif no_barrier and requested == "auto" and compute == "trajectory":
        spec.kind = "ks"
        spec.why += "; no barrier: pure Keller–Skalak"
    elif no_barrier and requested == "fixed" and compute in ("staircase", "phase_diagram"):
        spec.why += " (no barrier: kind = \"auto\" would use the exact KS closed form)"
    if compute == "lock_window" and spec.kind != "fixed":
        c.fail("model.kind", "compute = \"lock_window\" needs the fixed model (locking "
                             "windows in U_e of a fixed shape)")
    return spec


def _deformable_parameters(c: Checker, m: dict, spec: ModelSpec, compute: str, swept: set,
                           vary: str | None) -> ModelSpec:
    """A deformable cell's coefficient set, η_in* (given or from η0), η_mb*, shear rate."""
    potential = spec.potential
    inner, outer, phys_rate = spec.inner_viscosity, spec.outer_viscosity, spec.physical_shear_rate
    for key in _FIXED_KEYS:
        if key in m:
            c.fail(f"model.{key}", "does not apply to the deformable model (its shape follows "
                                   "α13); it takes shear_rate, eta_in, eta_mb, potential, "
                                   "coefficients, fa_shape_term, initial")
    if potential not in ("F0", "Fa"):
        c.fail("model.potential", f"the deformable model takes F0 or Fa, got {show_value(potential)}")
    spec.fa_shape_term = c.boolean(m, "fa_shape_term", "model", False)
    if spec.fa_shape_term and potential != "Fa":
        c.fail("model.fa_shape_term", "applies only to potential = \"Fa\"")
    coeff = c.string(m, "coefficients", "model", "fixed_fits", choices=COEFFICIENT_KINDS)
    spec.coefficients = coeff
    if coeff == "file":
        f = c.string(m, "coefficients_file", "model", required=True)
        p = Path(f)
        if not p.is_absolute():
            p = (c.path.parent / p).resolve()
        if not p.is_file():
            c.fail("model.coefficients_file", f"no such file: {p}")
        spec.coefficients_file = str(p)
    elif "coefficients_file" in m:
        c.fail("model.coefficients_file", "goes with coefficients = \"file\"")
    elif coeff == "shipped":
        spec.coefficients_file = str(SHIPPED_CALIBRATION)
    if compute == "phase_lag" and "shear_rate" in m:
        c.fail("model.shear_rate", "compute = \"phase_lag\" sweeps the shear rate ([sweep.x]) and draws its "
                                   "time series at phase_lag.shear_rates")
    if compute == "comparison" and coeff == "fixed_fits":
        c.fail("model.coefficients", "compute = \"comparison\" compares a calibrated set with the "
                                     "fixed fits: use \"shipped\", \"file\" or \"calibrate\"")
    if spec.initial is not None and len(spec.initial) == 3:
        if not abs(spec.initial[2]) < 0.7:
            c.fail("model.initial", f"alpha13 must lie in (-0.7, 0.7), got {spec.initial[2]:g}")
    eta_in = c.number(m, "eta_in", "model", None, gt=0.0)
    if eta_in is not None and outer is not None:
        c.fail("physical.outer_viscosity", "given with model.eta_in: η_in* = η_in/η0 is "
                                           "either given or derived; keep one")
    if eta_in is None and outer is not None:
        eta_in = float(U.reduced_inner_viscosity(outer, inner))
        spec.units["eta_in"] = U.describe_inner_viscosity(outer, inner)
    if eta_in is None and "eta_in" not in swept and "outer_viscosity" not in swept \
            and compute not in EXPERIMENT_COMPUTES:
        c.fail("model.eta_in", "required for the deformable model (η_in*), or give "
                               "physical.outer_viscosity in mPa·s, or sweep eta_in")
    spec.eta_in = eta_in
    if eta_in is not None and outer is None:
        spec.outer_viscosity = float(U.outer_viscosity_mpas(eta_in, inner))
        spec.units.setdefault("outer_viscosity", f"η0 = η_in/η_in* = {spec.outer_viscosity:.6g} mPa·s "
                                                 f"(η_in = {inner:g} mPa·s)")
    spec.eta_mb = c.number(m, "eta_mb", "model", None, ge=0.0)
    rate = c.number(m, "shear_rate", "model", None, gt=0.0)
    if phys_rate is not None:
        if spec.outer_viscosity is not None:
            rate = float(U.reduced_shear_rate(phys_rate, spec.outer_viscosity))
            spec.units["shear_rate"] = U.describe_shear_rate(phys_rate, spec.outer_viscosity)
        else:  # the outer viscosity is swept: converted point by point
            spec.units["shear_rate"] = (f"γ̇ = {phys_rate:g} s⁻¹, converted at each swept η0 "
                                        f"with γ̇* = γ̇ η0 R0/μ")
    spec.shear_rate = rate
    if rate is None and phys_rate is None and "shear_rate" not in swept and vary != "shear_rate" and \
            compute not in ("transitions", "comparison", "phase_lag") + EXPERIMENT_COMPUTES:
        c.fail("model.shear_rate", "required for the deformable model (γ̇*), or give "
                                   "physical.shear_rate in 1/s, or sweep shear_rate")
    if compute == "lock_window":
        c.fail("model.kind", "compute = \"lock_window\" needs the fixed model")
    return spec


def check_physical_axes(c: Checker, model: ModelSpec, axes: list) -> None:
    """Refuse (through the checker ``c``) sweep axes in physical units that the model cannot
    convert: a shear rate in 1/s without an outer viscosity, an outer viscosity swept
    together with η_in*."""
    params = {a.parameter for a in axes}
    for a in axes:
        if a.parameter == "shear_rate" and a.units == "1/s":
            has_outer = model.outer_viscosity is not None or "outer_viscosity" in params or \
                (model.kind == "deformable" and "eta_in" in params)
            if not has_outer:
                c.fail(f"sweep.{a.name}.units", "a shear rate in 1/s needs an outer viscosity: "
                                                "physical.outer_viscosity (mPa·s) or model.eta_in")
        if a.parameter == "outer_viscosity" and ("eta_in" in params):
            c.fail(f"sweep.{a.name}.parameter", "outer_viscosity and eta_in both set η_in*: sweep one")


def check_swept_axes(c: Checker, compute: str, model: ModelSpec, axes: list) -> None:
    """Each sweep axis against the chosen model: a parameter the model has, in units it
    takes (the first accepted unit when none is given), within its range; the physical
    conversions each axis needs."""
    for ax in axes:
        prefix = f"sweep.{ax.name}"
        if model.kind == "mesh":
            c.fail(prefix, f"compute = \"{compute}\" takes no sweep")
        allowed = SWEEP_PARAMETERS[model.kind]
        if ax.parameter not in allowed:
            c.fail(f"{prefix}.parameter", f"{show_value(ax.parameter)} cannot be swept with the "
                                          f"{model.kind} model; accepted: {', '.join(allowed)}")
        if not ax.units:
            ax.units = allowed[ax.parameter][0]
        if ax.units not in allowed[ax.parameter]:
            c.fail(f"{prefix}.units", f"{ax.parameter} takes units {', '.join(allowed[ax.parameter])}, "
                                      f"got {show_value(ax.units)}")
        check_axis_range(c, prefix, ax.parameter, ax.values)
    if len(axes) == 2 and axes[0].parameter == axes[1].parameter:
        c.fail("sweep.y.parameter", f"sweeps the same parameter as sweep.x ({axes[0].parameter})")
    check_physical_axes(c, model, axes)


__all__ = ["ModelSpec", "choose_model", "task_vary", "check_physical_axes",
           "check_swept_axes"]
