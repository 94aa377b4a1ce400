"""Writing results: atomic files and figures with provenance in their metadata."""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically,
    on error it is removed and ``path`` is left as it was (nothing half-written)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp" + path.suffix, dir=path.parent)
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
    from pipeline import __version__
    return {"Title": scene, "Creator": f"rbcshear {__version__}",
            "Subject": f"rbcshear {__version__}; scene: {scene}"}


def save_figure(fig, stem, scene: str, formats=("png", "pdf")) -> list[Path]:
    """Save ``fig`` as STEM.png and STEM.pdf atomically with provenance metadata."""
    stem = Path(stem)
    written = []
    meta = figure_metadata(scene)
    for fmt in formats:
        target = stem.with_suffix("." + fmt)
        md = {"Title": meta["Title"], "Software": meta["Creator"], "Description": meta["Subject"]} \
            if fmt == "png" else {"Title": meta["Title"], "Creator": meta["Creator"], "Subject": meta["Subject"]}
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=fmt, metadata=md, dpi=150, bbox_inches="tight")
        written.append(target)
    return written
