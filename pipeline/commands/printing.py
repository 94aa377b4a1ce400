"""How a command prints its result: exactly one JSON object with ``--json`` (NaN and inf
as null), else a key/value table for humans."""
from __future__ import annotations

import json
import math
import sys


def json_safe(value):
    """NaN/inf become null; numpy scalars and arrays become Python values."""
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if hasattr(value, "tolist"):
        return json_safe(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def print_json(result: dict) -> None:
    sys.stdout.write(json.dumps(json_safe(result), indent=2, ensure_ascii=False) + "\n")


def print_table(result: dict, indent: str = "") -> None:
    """Flat key/value rendering of a result dict for humans."""
    for key, value in result.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            print_table(value, indent + "  ")
        elif isinstance(value, float):
            print(f"{indent}{key:<24s} {value:.10g}")
        else:
            print(f"{indent}{key:<24s} {value}")


__all__ = ["json_safe", "print_json", "print_table"]
