"""Writing results: atomic files and figures with provenance in their metadata."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from pipeline import __version__


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temps(path) -> list[Path]:
    """Remove the temporary files of earlier writes of ``path`` whose writer is gone (a
    killed run cannot clean up after itself): ``.NAME.<pid>.*.tmp<suffix>`` beside it with
    a pid that no longer runs. Returns the files removed."""
    path = Path(path)
    removed = []
    if not path.parent.is_dir():
        return removed
    for f in path.parent.glob(f".{path.name}.*.tmp{path.suffix}"):
        parts = f.name[len(path.name) + 2:].split(".", 1)
        if parts and parts[0].isdigit() and not _pid_alive(int(parts[0])):
            with contextlib.suppress(OSError):
                f.unlink()
                removed.append(f)
    return removed


def check_output_file(path, flag: str) -> Path:
    """Refuse (ValueError naming ``flag``) an output file that cannot be written — a
    directory in its place, or a file where one of its folders should be — *before* any
    work, instead of after it."""
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{flag} {str(path)!r}: is a directory; give a file name")
    _check_parents(path.parent, flag, path)
    return path


def check_output_dir(path, flag: str) -> Path:
    """Refuse (ValueError naming ``flag``) an output folder that is a file or lies below a
    file, before any work."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ValueError(f"{flag} {str(path)!r}: is a file, not a folder")
    _check_parents(path.parent, flag, path)
    return path


def _check_parents(folder: Path, flag: str, target: Path) -> None:
    """The nearest folder of ``target`` that exists, however many levels up, must be a
    folder and writable (the missing ones below it are made there)."""
    for p in [folder, *folder.parents]:
        if p.exists():
            if not p.is_dir():
                raise ValueError(f"{flag} {str(target)!r}: {str(p)!r} is a file, so nothing can be written below it")
            if not os.access(p, os.W_OK | os.X_OK):
                what = "the folder" if p == folder else "its nearest existing folder"
                raise ValueError(f"{flag} {str(target)!r}: {what} {str(p)!r} is not writable")
            return


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically,
    on error it is removed and ``path`` is left as it was (nothing half-written). The
    temporary name carries the writer's pid, so stale ones of killed writers are removed
    (:func:`remove_stale_temps`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp" + path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp makes the file private (0600); give it the permissions of an ordinary file
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def figure_metadata(scene: str) -> dict:
    """Metadata stamped into every figure: the scene (or command) and the package version."""
    return {"Title": scene, "Creator": f"rbcshear {__version__}",
            "Subject": f"rbcshear {__version__}; scene: {scene}"}


def save_figure(fig, stem, scene: str, formats=("png", "pdf")) -> list[Path]:
    """Save ``fig`` as STEM.png and STEM.pdf atomically with provenance metadata."""
    stem = Path(stem)
    written = []
    meta = figure_metadata(scene)
    for fmt in formats:
        # appended, not with_suffix: a stem such as population_eta0_23.9mPas keeps its ".9mPas"
        target = stem.with_name(f"{stem.name}.{fmt}")
        # each writer's own keys: PNG text chunks, SVG Dublin Core, PDF info (an SVG refused
        # "Subject", so a scene asking for svg figures failed)
        md = {"png": {"Title": meta["Title"], "Software": meta["Creator"], "Description": meta["Subject"]},
              "svg": {"Title": meta["Title"], "Creator": meta["Creator"], "Description": meta["Subject"]}
              }.get(fmt, {"Title": meta["Title"], "Creator": meta["Creator"], "Subject": meta["Subject"]})
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, metadata=md, dpi=150, bbox_inches="tight")
        written.append(target)
    return written


#: keyword arguments of ``subplots`` that belong to the Figure, not to its grid of axes
_FIGURE_KW = ("figsize", "dpi", "facecolor", "edgecolor", "frameon", "layout", "constrained_layout",
              "tight_layout")


def new_figure(nrows: int = 1, ncols: int = 1, **kw):
    """``(fig, axes)`` as ``matplotlib.pyplot.subplots`` returns them, on matplotlib's object
    API: a ``matplotlib.figure.Figure`` that pyplot does not manage, so that drawing a figure
    neither chooses nor switches the caller's backend (a notebook keeps its inline or svg
    backend) and nothing is left open to close; ``savefig`` picks the writer of the file's
    format. Figure keywords (figsize in inches, dpi, layout, …) go to the Figure, the others
    (sharex, squeeze, gridspec_kw, …) to ``Figure.subplots``."""
    from matplotlib.figure import Figure

    fig = Figure(**{k: kw.pop(k) for k in _FIGURE_KW if k in kw})
    return fig, fig.subplots(nrows, ncols, **kw)


def write_pvd(path, datasets: list, time_label: str = "") -> Path:
    """A ParaView collection (``.pvd``) of VTU files: ``datasets`` is [(time, file name
    relative to the .pvd)]; ParaView opens the series with ``time`` as its time axis
    (``time_label`` says in a comment what it is, e.g. "force (pN)"). Written atomically."""
    path = Path(path)
    rows = "\n".join(f'    <DataSet timestep="{float(t):.10g}" group="" part="0" file="{name}"/>'
                      for t, name in datasets)
    note = f"  <!-- timestep: {time_label} -->\n" if time_label else ""
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
            f"{note}  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text)
    return path


__all__ = ["new_figure", "remove_stale_temps", "check_output_file", "check_output_dir", "atomic_path",
           "figure_metadata", "save_figure", "write_pvd"]
