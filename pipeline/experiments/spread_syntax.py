"""The ``--spread NAME=SD,NAME=SD,...`` syntax of the populations (fixed-set and family):
one parser, so that both refuse bad input with the same one-line messages."""
from __future__ import annotations

import math

__all__ = ["parse_named_sds"]


def parse_named_sds(text, accepted, refused=None, unit: str = "SD", meaning: str = "a standard deviation") -> dict:
    """'NAME=SD,NAME=SD,...' → {name: sd} for names in ``accepted``; a name in ``refused``
    raises its message. ValueError (one line) for an unknown or repeated name, an item
    without '=', or a value that is not a finite number >= 0 (``meaning`` says what it is)."""
    names = ", ".join(accepted)
    out = {}
    for item in [s.strip() for s in str(text).split(",") if s.strip()]:
        name, sep, value = (p.strip() for p in item.partition("="))
        if name in (refused or {}):
            raise ValueError(refused[name])
        if name not in accepted:
            raise ValueError(f"--spread {name!r}: unknown parameter; accepted: {names} (NAME={unit})")
        if not sep:
            raise ValueError(f"--spread {item!r}: give NAME={unit}, e.g. {name}=0.2")
        if name in out:
            raise ValueError(f"--spread {name}: given twice")
        try:
            sd = float(value)
        except ValueError:
            sd = math.nan
        if not (math.isfinite(sd) and sd >= 0):
            raise ValueError(f"--spread {name}={value}: must be a finite number >= 0 ({meaning})")
        out[name] = sd
    return out
