"""The potentials (calibration) file: one HDF5 file per calibration (architecture "Files").

Layout (schema ``rbcshear.potentials``, version 3; versions 1 and 2 are still read):

    /                 attrs: schema, schema_version, payload_sha256, alpha13_max
    /fits/<name>      name in F1, F2, alpha12, f2, f3; datasets powers (int), coefficients,
                      covariance; attrs units, basis, alpha13_range, rms_residual, n_points
    /equilibria/<family>   family "phi0" (φ = 0) and "phi90" (φ = π/2): one dataset per
                      measured quantity (alpha13, energy_J, energy_muR0sq, force_pN, ...),
                      attrs units (a JSON dict quantity → unit)
    /mesh             datasets vertices (N, 3) μm, faces (M, 3), r0 (bonds) μm;
                      attrs sha256, generator (JSON of the generator's arguments)
    /parameters       attrs: every material and protocol parameter (JSON values)
    /provenance       attrs: package_version, dependencies (JSON), created_utc, command, scene

Every numeric dataset carries ``units`` (the spelling of the results files: a unit UDUNITS
and pint both parse, ``1`` with ``model_unit = "mu R0^2"`` for the model's energy unit)
and a ``long_name`` (version 3; the equilibria group's JSON ``units`` stays, in the
calibration's words). Every dataset is chunked with the Fletcher-32 checksum, and the root
carries a SHA-256 of the fits and equilibria, so a corrupted or truncated file is refused,
not misread. The checksums cover the numbers and what steers them, not the labels.
Writes go to a temporary file that replaces the target only when complete.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import importlib.metadata as md
import json
import math
import platform
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from pipeline import __version__
from pipeline.calibration.polynomial import DEFAULT_POWERS, UNITS, PolynomialFit
from pipeline.outputs import atomic_path
from pipeline.quantities import canonical_unit, describe, file_units
from pipeline.results import MAX_FILE_BYTES, HostileFile, checked_read, plain_children
from reduced_model.coefficients import FUNCTION_NAMES, CoefficientSet

__all__ = ["Calibration", "PotentialsFileError", "read_potentials", "write_potentials", "column_label",
           "coefficient_set_from_file", "default_provenance", "dependency_versions", "mesh_sha256",
           "DEFAULT_POWERS", "UNITS", "SCHEMA", "SCHEMA_VERSION", "READABLE_VERSIONS"]

SCHEMA = "rbcshear.potentials"
SCHEMA_VERSION = 3
#: versions this reader reads (1: the fits and equilibria under the checksum; 2: every steering
#: byte; 3: a ``units`` and ``long_name`` on every numeric dataset, the spelling of the results files)
READABLE_VERSIONS = (1, 2, 3)
FAMILIES = ("phi0", "phi90")


class PotentialsFileError(ValueError):
    """A potentials file that cannot be interpreted (the message says why)."""


@dataclass
class Calibration:
    """Everything a potentials file holds (see the module docstring)."""

    fits: dict[str, PolynomialFit]
    alpha13_max: float = 0.7
    equilibria: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    equilibria_units: dict[str, dict[str, str]] = field(default_factory=dict)
    mesh: dict | None = None          # vertices, faces, r0 arrays; generator dict
    parameters: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    source: str = ""
    #: the equilibria's shapes (:class:`~pipeline.calibration.analysis.EquilibriumShapes`)
    #: when the calibration was asked to keep them; never written to or read from a file
    shapes: object = field(default=None, repr=False, compare=False)

    def coefficient_set(self, name: str | None = None) -> CoefficientSet:
        """The calibrated functions as a coefficient set for the reduced model."""
        missing = [n for n in FUNCTION_NAMES if n not in self.fits]
        if missing:
            raise PotentialsFileError(f"calibration lacks the fits {', '.join(missing)}")
        lo = max(self.fits["F1"].x_range[0], self.fits["F2"].x_range[0])
        hi = min(self.fits["F1"].x_range[1], self.fits["F2"].x_range[1])
        return CoefficientSet(name or f"calibrated ({self.source or 'in memory'})",
                              *(self.fits[n].polynomial() for n in FUNCTION_NAMES),
                              alpha13_max=float(self.alpha13_max), alpha13_range=(lo, hi),
                              meta={"source": self.source})


def mesh_sha256(vertices, faces, r0=None) -> str:
    """Hex SHA-256 of a mesh's vertex and face arrays (and rest lengths ``r0``, if given),
    dtypes and shapes included: identifies the mesh a potentials file was fitted on."""
    h = hashlib.sha256()
    for arr in (vertices, faces) + ((r0,) if r0 is not None else ()):
        a = np.ascontiguousarray(arr)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _payload_sha256(fits: dict[str, PolynomialFit], equilibria: dict) -> str:
    """SHA-256 of the fits' arrays and the equilibria (schema version 1's checksum; still
    part of version 2's, see :func:`_steering_sha256`)."""
    h = hashlib.sha256()
    for name in sorted(fits):
        f = fits[name]
        h.update(name.encode())
        h.update(np.asarray(f.powers, dtype=np.int64).tobytes())
        h.update(np.asarray(f.coefficients, dtype=np.float64).tobytes())
        h.update(np.asarray(f.covariance, dtype=np.float64).tobytes())
    for fam in sorted(equilibria):
        for key in sorted(equilibria[fam]):
            h.update(f"{fam}/{key}".encode())
            h.update(np.ascontiguousarray(equilibria[fam][key]).tobytes())
    return h.hexdigest()


def _steering_sha256(fits: dict[str, PolynomialFit], equilibria: dict, alpha13_max: float, parameters: dict) -> str:
    """SHA-256 of every byte that steers a result read from the file (schema version 2):
    the payload of :func:`_payload_sha256`, each fit's attributes (α13 range, residual,
    point count, units), α13_max and the parameters (as stored, JSON)."""
    h = hashlib.sha256(_payload_sha256(fits, equilibria).encode())
    for name in sorted(fits):
        f = fits[name]
        h.update(json.dumps([name, [float(v) for v in f.x_range], float(f.rms_residual), int(f.n_points),
                             str(f.units)]).encode())
    h.update(np.float64(alpha13_max).tobytes())
    h.update(json.dumps({k: parameters[k] for k in sorted(parameters)}, sort_keys=True).encode())
    return h.hexdigest()


def dependency_versions() -> dict:
    """The versions of Python and of the packages a calibration depends on."""
    out = {"python": platform.python_version()}
    for name in ("numpy", "scipy", "numba", "h5py", "trimesh", "meshio", "matplotlib"):
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = "not installed"
    return out


def default_provenance(command: str = "", scene: str = "") -> dict:
    """The provenance of a file made now: package and dependency versions, time (UTC),
    command line, scene."""
    return {"package_version": __version__, "dependencies": dependency_versions(),
            "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "command": command, "scene": scene}


#: equilibrium columns whose COLUMN_UNITS entry is a description of codes, not a unit
_CODED = ("mode", "path", "thin_axis")


def column_label(key: str, unit_word: str | None, family: str = "") -> tuple[str, str | None, str | None]:
    """(``units``, ``model_unit``, ``long_name``) of an equilibrium column from its word in
    :data:`~pipeline.calibration.options.COLUMN_UNITS` (``mu*R0^2`` → ``1`` and
    ``mu R0^2``; a description of codes → ``1`` and that description) and the vocabulary."""
    unit_word = str(unit_word or describe(key, ("equilibria", family))[0] or "1")
    long_name = describe(key, ("equilibria", family))[1]
    if unit_word.startswith("1 (") and unit_word.endswith(")"):      # a ratio, said what of
        return "1", None, unit_word[3:-1]
    if key in _CODED or canonical_unit(unit_word) not in _KNOWN_UNITS:
        return "1", None, (long_name or key.replace("_", " ")) + (f" ({unit_word})" if unit_word != "1" else "")
    units, model_unit = file_units(unit_word)
    return units, model_unit, long_name


_KNOWN_UNITS = {"1", "um", "pN", "J", "pN um", "degree", "rad", "mu R0^2", "(mu R0^2)^2", "um^2", "um^3",
                "pN/um", "s"}


def _label(ds, units: str, model_unit: str | None = None, long_name: str | None = None) -> None:
    ds.attrs["units"] = units
    if model_unit:
        ds.attrs["model_unit"] = model_unit
    if long_name:
        ds.attrs["long_name"] = long_name


def _dataset(group, name, data, label=None):
    """A dataset (checksummed when it is an array) with its ``units``, ``model_unit`` and
    ``long_name`` (``label``) when it holds numbers."""
    data = np.asarray(data)
    if data.dtype.kind in "OU":
        data = np.asarray(data, dtype="S")
    kwargs = {}
    if data.size > 0 and data.dtype.kind in "fiub":
        kwargs = dict(chunks=True if data.ndim else None, fletcher32=data.ndim > 0)
    if data.ndim == 0:
        kwargs = {}
    ds = group.create_dataset(name, data=data, **kwargs)
    if label is not None and data.dtype.kind in "iuf":
        _label(ds, *label)


def write_potentials(path, calibration: Calibration) -> Path:
    """Write ``calibration`` to ``path`` atomically (the old file survives a crash)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as fh:
            fh.attrs["schema"] = SCHEMA
            fh.attrs["schema_version"] = SCHEMA_VERSION
            fh.attrs["alpha13_max"] = float(calibration.alpha13_max)
            fh.attrs["payload_sha256"] = _payload_sha256(calibration.fits, calibration.equilibria)
            params = json.loads(json.dumps(calibration.parameters))   # what the file will hold
            fh.attrs["steering_sha256"] = _steering_sha256(calibration.fits, calibration.equilibria,
                                                           float(calibration.alpha13_max), params)
            g = fh.create_group("fits")
            for name, fit in calibration.fits.items():
                fg = g.create_group(name)
                unit = canonical_unit(fit.units)
                square = "1" if unit == "1" else f"({unit})^2"
                _dataset(fg, "powers", np.asarray(fit.powers, dtype=np.int64),
                         ("1", None, f"powers of alpha13 of the terms of {name}"))
                _dataset(fg, "coefficients", np.asarray(fit.coefficients, dtype=np.float64),
                         (*file_units(unit), f"coefficients of {name} (alpha13 dimensionless), lowest power first"))
                _dataset(fg, "covariance", np.asarray(fit.covariance, dtype=np.float64),
                         (*file_units(square), f"covariance of the coefficients of {name}"))
                fg.attrs["units"] = fit.units
                fg.attrs["basis"] = "monomials alpha13**power, coefficients lowest power first"
                fg.attrs["alpha13_range"] = np.asarray(fit.x_range, dtype=np.float64)
                fg.attrs["rms_residual"] = float(fit.rms_residual)
                fg.attrs["n_points"] = int(fit.n_points)
                if fit.data_range is not None:
                    # the range above is where the fit holds (within range_tolerance of its
                    # data); this is the span of the data it saw
                    fg.attrs["data_alpha13_range"] = np.asarray(fit.data_range, dtype=np.float64)
                    fg.attrs["range_tolerance"] = float(fit.range_tolerance)
                    fg.attrs["range_rule"] = fit.range_rule
            eg = fh.create_group("equilibria")
            for fam, table in calibration.equilibria.items():
                tg = eg.create_group(fam)
                words = calibration.equilibria_units.get(fam, {})
                for key, arr in table.items():
                    _dataset(tg, key, arr, column_label(key, words.get(key), fam))
                tg.attrs["units"] = json.dumps(calibration.equilibria_units.get(fam, {}))
            if calibration.mesh is not None:
                mg = fh.create_group("mesh")
                labels = {"vertices": ("um", None, "mesh vertex positions"),
                          "faces": ("1", None, "vertex indices of each triangle"),
                          "r0": ("um", None, "rest length of each bond")}
                for key in ("vertices", "faces", "r0"):
                    if key in calibration.mesh and calibration.mesh[key] is not None:
                        _dataset(mg, key, calibration.mesh[key], labels[key])
                mg.attrs["sha256"] = mesh_sha256(calibration.mesh["vertices"], calibration.mesh["faces"],
                                                 calibration.mesh.get("r0"))
                mg.attrs["generator"] = json.dumps(calibration.mesh.get("generator", {}))
            pg = fh.create_group("parameters")
            for key, value in calibration.parameters.items():
                pg.attrs[key] = json.dumps(value)
            vg = fh.create_group("provenance")
            for key, value in (calibration.provenance or default_provenance()).items():
                vg.attrs[key] = json.dumps(value) if not isinstance(value, str) else value
    return path


def _fail(path, why):
    raise PotentialsFileError(f"{path}: not a usable potentials file: {why}")


def _read(group, name, budget=None):
    """A member dataset by hard link only, its size checked before it is read."""
    if not isinstance(group.get(name, getlink=True), h5py.HardLink):
        raise HostileFile(f"{group.name}/{name} is a link; links are not followed")
    return checked_read(group[name], f"{group.name}/{name}", budget)


def _refuse_links(path, fh) -> None:
    """A potentials file holds no soft or external link (one could point outside the file or
    make a cycle): the groups and fits reached by one are refused, never followed."""
    groups = [(fh, top) for top in ("fits", "equilibria", "mesh", "parameters", "provenance") if top in fh.keys()]
    if "fits" in fh.keys() and isinstance(fh.get("fits", getlink=True), h5py.HardLink):
        groups += [(fh["fits"], n) for n in FUNCTION_NAMES if n in fh["fits"].keys()]
    for group, name in groups:
        if not isinstance(group.get(name, getlink=True), h5py.HardLink):
            _fail(path, f"{group.name.rstrip('/')}/{name} is a link; links are not followed")


def _read_fit(path, g, name) -> PolynomialFit:
    """The fit ``name`` of the open file's group ``g``, validated (a refusal naming the fit)."""
    try:
        powers = tuple(int(k) for k in _read(g, "powers"))
        coef = np.asarray(_read(g, "coefficients"), dtype=float)
        cov = np.asarray(_read(g, "covariance"), dtype=float)
    except (KeyError, OSError) as exc:
        _fail(path, f"fit {name!r} is damaged ({exc})")
    if coef.shape != (len(powers),) or cov.shape != (len(powers), len(powers)):
        _fail(path, f"fit {name!r} has inconsistent shapes")
    if not (np.all(np.isfinite(coef)) and np.all(np.isfinite(cov))):
        _fail(path, f"fit {name!r} holds non-finite numbers")
    rng = tuple(float(v) for v in np.ravel(g.attrs["alpha13_range"]))
    rms, npts = float(g.attrs["rms_residual"]), int(g.attrs["n_points"])
    if len(rng) != 2 or not (math.isfinite(rng[0]) and math.isfinite(rng[1]) and -1 < rng[0] < rng[1] < 1):
        _fail(path, f"fit {name!r} has an alpha13 range {rng} (finite lo < hi within (-1, 1) required)")
    if not (math.isfinite(rms) and rms >= 0) or npts < 0 or len(set(powers)) != len(powers) \
            or min(powers, default=0) < 0 or max(powers, default=0) > 8:
        _fail(path, f"fit {name!r} has impossible attributes (residual {rms}, points {npts}, powers {powers})")
    extra = {}
    if "data_alpha13_range" in g.attrs:     # files before the honest ranges (issue 20) lack them
        data_rng = tuple(float(v) for v in np.ravel(g.attrs["data_alpha13_range"]))
        tol = float(g.attrs.get("range_tolerance", math.nan))
        if len(data_rng) != 2 or not all(math.isfinite(v) for v in data_rng) or not math.isfinite(tol):
            _fail(path, f"fit {name!r} has a data range {data_rng} or range tolerance {tol} that is not finite")
        rule = g.attrs.get("range_rule", "")
        extra = dict(data_range=data_rng, range_tolerance=tol,
                     range_rule=rule.decode() if isinstance(rule, bytes) else str(rule))
    return PolynomialFit(name, powers, coef, cov, rms, rng, npts, str(g.attrs["units"]), **extra)


def read_potentials(path) -> Calibration:
    """Read and validate a potentials file; PotentialsFileError saying why it is refused."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such potentials file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        _fail(path, f"HDF5 cannot open it ({str(exc).splitlines()[0]}); truncated or not HDF5")
    try:
        with fh:
            schema = fh.attrs.get("schema")
            if isinstance(schema, bytes):
                schema = schema.decode()
            if schema != SCHEMA:
                _fail(path, f"schema is {schema!r}, expected {SCHEMA!r}")
            version = int(fh.attrs.get("schema_version", -1))
            if version not in READABLE_VERSIONS:
                _fail(path, f"schema_version {version} is not supported (this reader reads "
                            f"{', '.join(map(str, READABLE_VERSIONS))})")
            # the stated version cannot switch a checksum off: a file that carries version 2's
            # steering_sha256 is checked by it whatever it states, and one that states an older
            # version while carrying it has been edited (a version-1 writer never wrote it)
            has_steering = "steering_sha256" in fh.attrs
            if has_steering and version < 2:
                _fail(path, f"it states schema_version {version} but carries the steering_sha256 of version 2 "
                            "(edited: a version-1 file has none); refused")
            if "fits" not in fh:
                _fail(path, "it has no /fits group")
            budget = [MAX_FILE_BYTES]
            _refuse_links(path, fh)
            fits = {}
            for name in FUNCTION_NAMES:
                if name not in fh["fits"]:
                    _fail(path, f"fit {name!r} is missing")
                fits[name] = _read_fit(path, fh["fits"][name], name)
            equilibria, units = {}, {}
            if "equilibria" in fh:
                for fam, tg in plain_children(fh["equilibria"], "equilibria"):
                    try:
                        equilibria[fam] = {k: np.asarray(checked_read(d, f"equilibria/{fam}/{k}", budget))
                                           for k, d in plain_children(tg, f"equilibria/{fam}")}
                    except OSError as exc:
                        _fail(path, f"equilibria/{fam} is damaged ({exc})")
                    units[fam] = json.loads(tg.attrs.get("units", "{}"))
            stored = fh.attrs.get("payload_sha256")
            if stored != _payload_sha256(fits, equilibria):
                _fail(path, "its content does not match its checksum (corrupted)")
            alpha13_max = float(fh.attrs["alpha13_max"])
            if not (math.isfinite(alpha13_max) and 0.0 < alpha13_max < 1.0):
                _fail(path, f"alpha13_max = {alpha13_max} (0 < alpha13_max < 1 required)")
            mesh = None
            if "mesh" in fh:
                mg = fh["mesh"]
                mesh = {k: np.asarray(_read(mg, k, budget)) for k in ("vertices", "faces", "r0") if k in mg}
                mesh["generator"] = json.loads(mg.attrs.get("generator", "{}"))
                mesh["sha256"] = str(mg.attrs.get("sha256", ""))
                if mesh_sha256(mesh["vertices"], mesh["faces"], mesh.get("r0")) != mesh["sha256"]:
                    _fail(path, "its mesh does not match its hash (corrupted)")
            params = {k: json.loads(v) for k, v in fh["parameters"].attrs.items()} if "parameters" in fh else {}
            if (version >= 2 or has_steering) and fh.attrs.get("steering_sha256") != _steering_sha256(
                    fits, equilibria, alpha13_max, params):
                _fail(path, "its fit attributes, alpha13_max or parameters do not match its checksum "
                            "(altered or corrupted)")
            prov = {}
            if "provenance" in fh:
                for k, v in fh["provenance"].attrs.items():
                    try:
                        prov[k] = json.loads(v)
                    except (TypeError, json.JSONDecodeError):
                        prov[k] = v
            return Calibration(fits=fits, alpha13_max=alpha13_max,
                               equilibria=equilibria, equilibria_units=units, mesh=mesh,
                               parameters=params, provenance=prov, source=str(path))
    except PotentialsFileError:
        raise
    except HostileFile as exc:
        _fail(path, str(exc))
    except (RecursionError, MemoryError) as exc:
        _fail(path, f"it is hostile or damaged ({type(exc).__name__})")
    except (OSError, KeyError, ValueError, TypeError, AttributeError, IndexError, UnicodeDecodeError,
            OverflowError, RuntimeError) as exc:
        # whatever a damaged byte makes of a value, the answer is a refusal, never a traceback
        _fail(path, f"it is damaged ({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})")


def coefficient_set_from_file(path) -> CoefficientSet:
    """Read ``path`` and return its coefficient set (what the dynamics needs)."""
    return read_potentials(path).coefficient_set()
