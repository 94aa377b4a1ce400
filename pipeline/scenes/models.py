"""From a scene's model and one point of its grid to the reduced model that runs it: the
point's parameters in reduced units, the model object (fixed shape, deformable cell), the
integration and section-map settings, frequencies in revolutions per second where γ̇ is known.
"""
from __future__ import annotations

import math

import numpy as np

from pipeline import units as U
from reduced_model.coefficients import FIXED_FITS
from reduced_model.models import DeformableModel, FixedShapeModel, KSModel
from reduced_model.cycle_functions import MapSettings
from reduced_model.shape_factors import ellipsoid_factors
from reduced_model.simulate import Accuracy


# --- points and models ----------------------------------------------------------------
def grid_points(axes: list) -> tuple[tuple, list]:
    """(shape, points) of the product grid of ``axes`` ([{parameter, units, values}]),
    points flat in C order, each {parameter: (value, units)}."""
    shape = tuple(len(a["values"]) for a in axes)
    points = []
    for idx in np.ndindex(*shape) if shape else [()]:
        points.append({a["parameter"]: (float(a["values"][i]), a["units"]) for a, i in zip(axes, idx)})
    return shape, points


def point_params(model: dict, point: dict) -> dict:
    """Reduced parameters of one point: the scene's base model (``ModelSpec.key_params``)
    with the swept/varied values of ``point`` ({parameter: (value, units)}) converted
    from physical units where needed. Adds shear_rate_per_s and outer_viscosity (mPa·s)
    where they are known (for frequencies in revolutions per second)."""
    kind = model["kind"]
    inner = model["inner_viscosity"]
    p = {"kind": kind, "potential": model["potential"]}

    def get(name):
        return point[name][0] if name in point else None

    if kind in ("fixed", "ks"):
        axes = tuple(model["axes"])
        if "aspect" in point:
            axes = (1.0, get("aspect"), axes[2] / axes[0])
        eta = get("eta_eff") if "eta_eff" in point else model["eta_eff"]
        if eta == "critical":
            eta = float(ellipsoid_factors(*axes).eta_c)
        p.update(axes=axes, eta_eff=float(eta))
        outer = model["outer_viscosity"]
        rate = None
        if "shear_rate" in point:
            value, units = point["shear_rate"]
            rate = float(U.reduced_shear_rate(value, outer)) if units == "1/s" else value
        elif model["shear_rate"] is not None:
            rate = model["shear_rate"]
        if "U_e" in point:
            p["U_e"] = get("U_e")
        elif rate is not None:
            p["shear_rate"], p["E0"] = rate, model["E0"]
        else:
            p["U_e"] = model["U_e"] or 0.0
        if rate is not None and outer is not None:
            p["shear_rate_per_s"] = float(U.shear_rate_per_s(rate, outer))
            p["outer_viscosity"] = outer
        return p
    # deformable
    if "eta_in" in point:
        eta_in = get("eta_in")
        outer = float(U.outer_viscosity_mpas(eta_in, inner))
    elif "outer_viscosity" in point:
        outer = get("outer_viscosity")
        eta_in = float(U.reduced_inner_viscosity(outer, inner))
    else:
        eta_in, outer = model["eta_in"], model["outer_viscosity"]
    if "shear_rate" in point:
        value, units = point["shear_rate"]
        rate = float(U.reduced_shear_rate(value, outer)) if units == "1/s" else value
    elif model["shear_rate"] is not None:
        rate = model["shear_rate"]
    elif model["physical_shear_rate"] is not None:
        rate = float(U.reduced_shear_rate(model["physical_shear_rate"], outer))
    else:
        rate = None
    p.update(eta_in=eta_in, eta_mb=model["eta_mb"], shear_rate=rate, outer_viscosity=outer,
             fa_shape_term=model["fa_shape_term"])
    if rate is not None:
        p["shear_rate_per_s"] = float(U.shear_rate_per_s(rate, outer))
    return p


class ModelFactory:
    """Builds reduced_model models from point parameters, reusing the shape factors of
    a fixed shape across points that differ only in U_e."""

    def __init__(self, coefficients=None):
        self.coefficients = coefficients or FIXED_FITS
        self._bases = {}

    def __call__(self, p: dict):
        kind = p["kind"]
        if kind == "ks":
            return KSModel(tuple(p["axes"]), p["eta_eff"])
        if kind == "fixed":
            if "U_e" in p:
                key = (tuple(p["axes"]), p["eta_eff"], p["potential"])
                base = self._bases.get(key)
                if base is None:
                    base = self._bases[key] = FixedShapeModel(key[0], 0.0, key[2], key[1])
                return base.with_U_e(p["U_e"])
            return FixedShapeModel.from_shear_rate(tuple(p["axes"]), p["shear_rate"], p["E0"],
                                                   p["potential"], p["eta_eff"])
        if p.get("shear_rate") is None:
            raise ValueError("the deformable model needs a shear rate here")
        return DeformableModel(p["shear_rate"], p["eta_in"], p["eta_mb"], p["potential"],
                               self.coefficients, bool(p["fa_shape_term"]))


def make_accuracy(d: dict):
    """The :class:`reduced_model.simulate.Accuracy` of a scene's resolved integration settings
    ``d``."""
    return Accuracy(**d)


def make_map_settings(d: dict):
    """The :class:`reduced_model.cycle_functions.MapSettings` of a scene's resolved section-map
    settings ``d``."""
    return MapSettings(**d)


def physical_frequencies(points_params: list, f: np.ndarray) -> np.ndarray:
    """f (half-turns per unit γ̇t, flat) as revolutions per second (s⁻¹, f γ̇/2) where a
    point's γ̇ in s⁻¹ is known (else NaN)."""
    rate = np.array([pp.get("shear_rate_per_s", math.nan) for pp in points_params], dtype=float)
    return U.revolutions_per_second(np.asarray(f, dtype=float).ravel(), rate)


__all__ = ["grid_points", "point_params", "ModelFactory", "make_accuracy",
           "make_map_settings", "physical_frequencies"]
