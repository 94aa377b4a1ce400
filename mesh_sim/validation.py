"""Comparison of the stretched mesh with the optical-tweezers data of Mills et al. (2004).

Two digitisations of the same experiment ship in ``data/`` (spec 2.3, issue 3):
``mills2004_optical_tweezers.csv`` (primary: the bounds the model is validated against)
and ``mills2004_alt_digitisation.csv``; their column orders differ, so both are read by
header. D_A = L1 and D_T = L3 of the model (μm, unscaled) are compared at each data force:
deviation, whether inside [lo, hi], and the RMS deviation per diameter and per file.
"""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

#: the Mills 2004 data: copied into the package by the build (mesh_sim/_data), else the
#: source tree's data/ (an editable install)
DATA_DIR = (Path(__file__).resolve().parent / "_data" if (Path(__file__).resolve().parent / "_data").is_dir()
            else Path(__file__).resolve().parents[1] / "data")
MILLS_FILES = {
    "primary": "mills2004_optical_tweezers.csv",
    "alt": "mills2004_alt_digitisation.csv",
}
COLUMNS = ("force_pN", "DA_um", "DA_lo_um", "DA_hi_um", "DT_um", "DT_lo_um", "DT_hi_um")


def read_mills_csv(path):
    """One digitisation as a dict column name → float array (NaN where empty), read by
    header ('#' lines are comments). Raises ValueError if a column is missing."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"Mills data file {str(path)!r}: no such file")
    with open(path, newline="") as fh:
        lines = [ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#")]
    reader = csv.DictReader(lines)
    missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
    if missing:
        raise ValueError(f"Mills data file {str(path)!r}: missing columns {missing}; expected {list(COLUMNS)}")
    rows = list(reader)
    out = {}
    for c in COLUMNS:
        out[c] = np.array([float(r[c]) if r[c].strip() else math.nan for r in rows])
    order = np.argsort(out["force_pN"], kind="stable")
    return {c: v[order] for c, v in out.items()}


def mills_datasets(data_dir=None):
    """{'primary': ..., 'alt': ...} as read by :func:`read_mills_csv`."""
    d = Path(data_dir) if data_dir is not None else DATA_DIR
    return {name: read_mills_csv(d / fname) for name, fname in MILLS_FILES.items()}


def validation_forces(datasets=None, f_max=200.0):
    """Sorted union of the data forces (pN) of all datasets up to f_max."""
    datasets = datasets or mills_datasets()
    f = np.concatenate([ds["force_pN"] for ds in datasets.values()])
    f = np.unique(np.round(f[f <= f_max], 6))
    return f


def model_at(forces_model, values_model, forces):
    """Model values at the requested forces: exact where computed, otherwise PCHIP
    interpolation of the model curve (used only if a data force was not simulated)."""
    from scipy.interpolate import PchipInterpolator

    fm = np.asarray(forces_model, dtype=float)
    vm = np.asarray(values_model, dtype=float)
    order = np.argsort(fm)
    fm, vm = fm[order], vm[order]
    out = np.empty(len(forces))
    interp = PchipInterpolator(fm, vm, extrapolate=False) if len(fm) > 1 else None
    for i, f in enumerate(forces):
        hit = np.flatnonzero(np.isclose(fm, f, rtol=0, atol=1e-9))
        if len(hit):
            out[i] = vm[hit[0]]
        else:
            out[i] = float(interp(f)) if interp is not None else math.nan
    return out


def compare_with_mills(forces_model, DA_model, DT_model, datasets=None):
    """Per dataset: per-point model/data/bounds/inside flags for D_A and D_T, the RMS
    deviations (μm) and whether every point with bounds lies inside them."""
    datasets = datasets or mills_datasets()
    report = {}
    for name, ds in datasets.items():
        f = ds["force_pN"]
        rec = {"forces_pN": f.tolist()}
        for key, model_vals in (("DA", DA_model), ("DT", DT_model)):
            m = model_at(forces_model, model_vals, f)
            data, lo, hi = ds[f"{key}_um"], ds[f"{key}_lo_um"], ds[f"{key}_hi_um"]
            has = np.isfinite(data) & np.isfinite(m)
            dev = m - data
            inside = (m >= lo) & (m <= hi)
            bounded = np.isfinite(lo) & np.isfinite(hi) & np.isfinite(m)
            excess = np.where(m > hi, m - hi, np.where(m < lo, lo - m, 0.0))
            rec[key] = {
                "model_um": m.tolist(),
                "data_um": data.tolist(),
                "lo_um": lo.tolist(),
                "hi_um": hi.tolist(),
                "deviation_um": dev.tolist(),
                "inside": [bool(v) if b else None for v, b in zip(inside, bounded)],
                "rms_deviation_um": float(np.sqrt(np.mean(dev[has] ** 2))) if has.any() else math.nan,
                "n_points": int(has.sum()),
                "all_inside": bool(np.all(inside[bounded])),
                "n_outside": int(np.sum(~inside[bounded])),
                "max_excess_um": float(np.max(excess[bounded])) if bounded.any() else 0.0,
            }
        report[name] = rec
    return report


def run_mills_validation(rest, datasets=None, f_max=200.0, **stretch_kw):
    """Force-controlled stretch of ``rest`` at every data force up to f_max, compared with
    both digitisations. Returns (curve, report)."""
    # lazy: reading and comparing the Mills data needs no minimizer (stretch imports the
    # compiled energy and L-BFGS kernels)
    from .stretch import stretch_force_control

    datasets = datasets or mills_datasets()
    forces = validation_forces(datasets, f_max)
    curve = stretch_force_control(rest, forces, **stretch_kw)
    report = compare_with_mills(curve.column("force_pN"), curve.column("L1_um"), curve.column("L3_um"),
                                datasets)
    report["all_converged"] = curve.all_converged
    return curve, report


def plot_mills_comparison(forces_model, DA_model, DT_model, out_base, datasets=None, title=None,
                          metadata=None):
    """Figure of D_A and D_T against force: the model curve and both digitisations with
    their bounds. Writes out_base + '.png' and '.pdf' atomically; returns their paths."""
    # matplotlib's object API: a Figure pyplot does not manage, so the caller's backend is
    # neither chosen nor switched (savefig picks the writer of each file's format)
    from matplotlib.figure import Figure

    datasets = datasets or mills_datasets()
    fig = Figure(figsize=(6.0, 4.5), layout="constrained")
    ax = fig.subplots()
    styles = {"primary": dict(marker="o", color="k", label="Mills 2004 (korali table)"),
              "alt": dict(marker="s", color="0.55", label="Mills 2004 (HemoCell bounds)")}
    shift = {"primary": -0.8, "alt": 0.8}
    for name, ds in datasets.items():
        st = styles.get(name, dict(marker="^", color="b", label=name))
        for key in ("DA", "DT"):
            v, lo, hi = ds[f"{key}_um"], ds[f"{key}_lo_um"], ds[f"{key}_hi_um"]
            ok = np.isfinite(v)
            ax.errorbar(ds["force_pN"][ok] + shift.get(name, 0), v[ok],
                        yerr=[v[ok] - lo[ok], hi[ok] - v[ok]], fmt=st["marker"], color=st["color"],
                        mfc="white" if key == "DT" else st["color"], ms=4, capsize=2, lw=0.8,
                        label=st["label"] if key == "DA" else None)
    fm = np.asarray(forces_model)
    order = np.argsort(fm)
    ax.plot(fm[order], np.asarray(DA_model)[order], "-", color="C3", lw=1.8, label="mesh model D_A = L1")
    ax.plot(fm[order], np.asarray(DT_model)[order], "--", color="C0", lw=1.8, label="mesh model D_T = L3")
    ax.set_xlabel("stretching force (pN)")
    ax.set_ylabel("diameter (μm)")
    ax.set_title(title or "Optical-tweezers stretching: mesh model vs Mills et al. 2004")
    ax.legend(fontsize=7, loc="center right")
    ax.grid(alpha=0.3)
    paths = []
    meta = {"Title": title or "Mills comparison"}
    meta.update(metadata or {})
    for ext in ("png", "pdf"):
        path = f"{out_base}.{ext}"
        directory = os.path.dirname(os.path.abspath(path))
        os.makedirs(directory, exist_ok=True)
        tmp = os.path.join(directory, f".tmp-{os.getpid()}-{os.path.basename(path)}")
        try:
            fig.savefig(tmp, format=ext, dpi=150, metadata=_figure_metadata(meta, ext))
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        paths.append(path)
    return paths


def _figure_metadata(meta, ext):
    if ext == "png":
        return {k: str(v) for k, v in meta.items()}
    allowed = {"Title", "Author", "Subject", "Keywords", "Creator", "Producer"}
    out = {k: str(v) for k, v in meta.items() if k in allowed}
    extra = {k: v for k, v in meta.items() if k not in allowed}
    if extra:
        out["Subject"] = "; ".join(f"{k}={v}" for k, v in extra.items())
    return out


__all__ = ["DATA_DIR", "read_mills_csv", "mills_datasets", "validation_forces", "model_at",
           "compare_with_mills", "run_mills_validation", "plot_mills_comparison"]
