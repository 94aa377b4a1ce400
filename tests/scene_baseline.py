"""The behaviour of every bundled scene, as a user sees it: its dry-run plan and, after a
run, its key numbers (``summary_numbers``).

Captured once before the pipeline's restructuring (issue 15) into
``tests/data/scene_baseline.json``; ``tests/unit/test_behaviour_unchanged.py`` compares
the current code against it. This is a refactoring guard, not a physics test: the
physics of each number is asserted elsewhere. Only the command line is used, so the
guard does not depend on the module layout it guards.

Recapture (only when a change of behaviour is intended, and say so in the commit):

    python tests/scene_baseline.py            # every scene, about 3 minutes
    python tests/scene_baseline.py --plans-only   # plans again, numbers kept (seconds)
    python tests/scene_baseline.py NAME ...       # only these scenes (a new one), the others kept
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BASELINE = REPO / "tests" / "data" / "scene_baseline.json"
#: plan fields that depend on the machine, the cache state or the code's hash, not on
#: what the scene asks for (cache keys are content hashes over the source files, so any
#: edit of a module a stage depends on changes them by design; what they hash stays)
VOLATILE_PLAN_KEYS = ("cache", "dry_run", "coefficients_source", "path")
VOLATILE_STAGE_KEYS = ("key", "cached", "status", "seconds")
#: scenes whose run is long (mesh work); their plans are compared, their numbers only
#: with --full
LONG_SCENES = ("calibration_sensitivity", "mesh_flow_vs_reduced", "mesh_flow_transition")


def rbcshear(*args, cwd, cache) -> dict:
    """Run ``rbcshear ARGS --json`` in ``cwd`` with its own cache; the parsed JSON."""
    env = dict(os.environ, RBCSHEAR_CACHE=str(cache))
    exe = Path(sys.executable).with_name("rbcshear")
    out = subprocess.run([str(exe), *args, "--json"], cwd=cwd, env=env, check=True,
                         capture_output=True, text=True)
    return json.loads(out.stdout)


def plan_fingerprint(plan: dict) -> dict:
    """A dry-run (or run) JSON without its volatile fields; the checkout's own path, where a
    text names a file in it, is written <repo> (a clone elsewhere plans the same)."""
    plan = json.loads(json.dumps(plan).replace(json.dumps(str(REPO))[1:-1], "<repo>"))
    fp = {k: v for k, v in plan.items()
          if k not in VOLATILE_PLAN_KEYS and k not in ("outputs", "summary_numbers", "seconds")}
    fp["stages"] = [{k: v for k, v in s.items() if k not in VOLATILE_STAGE_KEYS}
                    for s in plan["stages"]]
    return fp


def bundled_scene_names(cwd, cache) -> list[str]:
    return [s["name"] for s in rbcshear("scenes", cwd=cwd, cache=cache)]


def scene_path(name: str) -> str:
    return str(REPO / "scenes" / f"{name}.toml")


def close(a, b, rtol: float, path: str = "") -> list[str]:
    """Differences between two JSON values (floats to ``rtol``); empty when equal."""
    if isinstance(a, dict) and isinstance(b, dict):
        diffs = [f"{path}: keys {sorted(set(a) ^ set(b))}"] if set(a) != set(b) else []
        for k in sorted(set(a) & set(b)):
            diffs += close(a[k], b[k], rtol, f"{path}.{k}")
        return diffs
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} != {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in close(x, y, rtol, f"{path}[{i}]")]
    if isinstance(a, float) or isinstance(b, float):
        if a is None or b is None or isinstance(a, (str, bool)) or isinstance(b, (str, bool)):
            return [f"{path}: {a!r} != {b!r}"]
        if math.isnan(a) and math.isnan(b):
            return []
        if not math.isclose(a, b, rel_tol=rtol, abs_tol=1e-12):
            return [f"{path}: {a!r} != {b!r}"]
        return []
    return [] if a == b else [f"{path}: {a!r} != {b!r}"]


def capture(names=None) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        names = names or bundled_scene_names(tmp, cache)
        out = {}
        for name in names:
            print(f"{name} ...", file=sys.stderr, flush=True)
            plan = rbcshear("run", scene_path(name), "--dry-run", cwd=tmp, cache=cache)
            entry = {"plan": plan_fingerprint(plan)}
            if name not in LONG_SCENES or "--full" in sys.argv:
                run = rbcshear("run", scene_path(name), "--no-progress", cwd=tmp, cache=cache)
                entry["summary_numbers"] = run["summary_numbers"]
            out[name] = entry
        return out


def capture_plans() -> dict:
    """The stored baseline with every scene's plan taken again (numbers kept): for a change
    that is meant to alter plans only (a default output format)."""
    data = json.loads(BASELINE.read_text())
    with tempfile.TemporaryDirectory() as tmp:
        cache = Path(tmp) / "cache"
        for name in data:
            data[name]["plan"] = plan_fingerprint(rbcshear("run", scene_path(name), "--dry-run",
                                                           cwd=tmp, cache=cache))
    return data


if __name__ == "__main__":
    only = [a for a in sys.argv[1:] if not a.startswith("--")]
    if only:        # a new scene's entry, every other entry left as it was
        data = {**json.loads(BASELINE.read_text()), **capture(only)}
    else:
        data = capture_plans() if "--plans-only" in sys.argv else capture()
    BASELINE.write_text(json.dumps(data, indent=1, sort_keys=True, ensure_ascii=False) + "\n")
    print(f"wrote {BASELINE}", file=sys.stderr)
