"""Which coefficient set a prediction uses, named as a user names it: ``fixed`` (the fixed
fits of spec 1.3), ``shipped`` (the calibration shipped in ``data/calibration_N578.h5``) or
the path of a potentials file written by ``rbcshear calibrate``.

:func:`coefficient_set_named` turns the name into the set, a label for tables and figure
legends, and its source (for the JSON record); a name it cannot use is refused in one
line naming the flag, the value and what is accepted.
"""
from __future__ import annotations

from pathlib import Path

from pipeline.calibration.potentials_file import PotentialsFileError, read_potentials
from pipeline.resources import shipped_calibration_file
from reduced_model.coefficients import FIXED_FITS, CoefficientSet

#: the calibration shipped with the package (the file pipeline.scenes.vocabulary names too)
SHIPPED_CALIBRATION = shipped_calibration_file()
#: the names that are not files (``fixed_fits`` is the scenes' spelling of ``fixed``)
COEFFICIENT_CHOICES = ("fixed", "fixed_fits", "shipped")
_ACCEPTED = "fixed, shipped, or the path of a potentials file (.h5) written by rbcshear calibrate"


def coefficient_set_named(text, flag: str = "--coefficients") -> tuple[CoefficientSet, str, str]:
    """(coefficient set, label, source) of ``text``: fixed | fixed_fits | shipped | FILE.h5.

    ValueError (one line, naming ``flag``) for an empty name, a file that does not exist,
    or a file that is not a usable potentials file (the reader says why)."""
    name = str(text).strip()
    if not name:
        raise ValueError(f"{flag}: empty; accepted: {_ACCEPTED}")
    if name in ("fixed", "fixed_fits"):
        return FIXED_FITS, "fixed fits (spec 1.3)", "spec 1.3 fixed-fit table"
    if name == "shipped":
        path, label = SHIPPED_CALIBRATION, "shipped calibration"
    else:
        path = Path(name)
        label = f"calibration {path.name}"
    if not path.is_file():
        what = "the shipped calibration file is missing" if name == "shipped" else "no such file"
        raise ValueError(f"{flag} {name!r}: {what} ({path}); accepted: {_ACCEPTED}")
    try:
        cs = read_potentials(path).coefficient_set(name=f"{label} ({path.name})")
    except PotentialsFileError as exc:
        raise ValueError(f"{flag} {name!r}: {str(exc).splitlines()[0]}") from None
    except OSError as exc:
        raise ValueError(f"{flag} {name!r}: cannot read it ({exc})") from None
    return cs, label, str(path)


__all__ = ["coefficient_set_named", "SHIPPED_CALIBRATION", "COEFFICIENT_CHOICES"]
