"""``rbcshear run``, ``rbcshear scenes`` and ``rbcshear cache``: scenes (docs/scenes.md).

- ``rbcshear run SCENE.toml [--dry-run] [--force STAGE] [--json]``: validate the scene,
  plan its stages and run those not cached. SCENE may also name a bundled scene
  (``rbcshear run main``). ``--dry-run`` prints the plan (model, coefficients, stages
  with cached and why) and does nothing else; ``--force STAGE`` recomputes that stage and
  what depends on it (repeatable); ``--all`` runs every bundled scene (the calibration
  only with ``--include-calibration``); ``--resolution full`` uses the larger grids.
- ``rbcshear plot RESULTS.h5 [--out DIR] [--formats png,pdf,svg] [--json]``: redraw the
  figures of a scene from its results file (``NAME_results.h5``) without computing
  anything (:func:`pipeline.scenes.replot.plot_results`); into the file's folder unless
  ``--out`` is given, in the scene's formats unless ``--formats`` is.
- ``rbcshear scenes [--json]``: the bundled scenes, one line each ({name, path, figure,
  summary}: ``figure`` the paper's figure the scene reproduces, "none" for a scene of the
  package's own).
- ``rbcshear cache list [--json]`` / ``rbcshear cache clean [--stage NAME] [--json]``:
  the content-keyed stage cache ($RBCSHEAR_CACHE or .rbcshear-cache/).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from pipeline.commands import CommaList
from pipeline.commands.printing import print_json, print_table
from pipeline.progress import progress_line


# Lazy imports: the heavy modules (reduced_model's kernels, mesh_sim, matplotlib) are
# imported inside the handlers. Every command module is imported to build the parser, and
# importing them all would make `rbcshear --help` take ≈ 1.9 s instead of ≈ 0.1 s
# (measured with `python -c`, docs/performance.md).


def _log(text: str) -> None:
    """A progress line on stderr (none with --quiet)."""
    progress_line(text)


def all_scenes(include_calibration: bool = False, resolution=None) -> list:
    """The bundled scenes ``run --all`` runs, in order: [(path, scene)] (the slow mesh-work
    scenes only with include_calibration)."""
    from pipeline.scenes.scene import bundled_scenes, load_scene
    from pipeline.scenes.vocabulary import SLOW_COMPUTES

    out = []
    for path in bundled_scenes():
        scene = load_scene(path, resolution=resolution)
        if scene.compute not in SLOW_COMPUTES or include_calibration:
            out.append((path, scene))
    return out


def scene_counter(k: int, n: int, name: str) -> str:
    """The line ``run --all`` prints before each scene."""
    return f"scene {k} of {n}: {name}"


def _display_path(path) -> str:
    rel = os.path.relpath(path)
    return rel if not rel.startswith("..") else str(path)


def run_scene(path, *, dry_run=False, force=(), resolution=None, progress=True,
              cache=None, log=_log, scheduler=None) -> dict:
    """Load, plan and (unless dry_run) execute one scene; returns the result dict."""
    from pipeline.cache import Cache
    from pipeline.scenes.plan import make_plan
    from pipeline.scenes.run import execute, preflight, validate_inputs
    from pipeline.scenes.scene import find_scene, load_scene

    scene = load_scene(find_scene(str(path)), resolution=resolution)
    cache = cache or Cache()
    plan = make_plan(scene, cache, force=force)
    out = plan.as_dict()
    out["path"] = _display_path(scene.path)
    out["cache"] = str(cache.root)
    if dry_run:
        # a dry run refuses what the run would refuse: a damaged input file, an output folder
        # or a cache that cannot be written (checked, nothing created)
        preflight(plan)
        cache.check_usable()
        out["dry_run"] = True
        return out
    cache.check_usable()
    preflight(plan)  # what the plan needs from outside, before any work or output
    if log:
        log(f"scene {scene.name}: model {plan.model} ({scene.model.detail}); "
            f"coefficients {plan.coefficients}")
    run = execute(plan, cache, progress=progress, log=log, scheduler=scheduler)
    out["dry_run"] = False
    out["stages"] = run["stages"]
    out["outputs"] = [_display_path(p) for p in run["outputs"]]
    out["summary_numbers"] = run["summary"]
    out["seconds"] = run["seconds"]
    return out


def print_run(result: dict) -> None:
    if "scenes" in result:
        for item in result["scenes"]:
            status = "ok" if item.get("ok") else f"FAILED: {item.get('error')}"
            print(f"{item['scene']:<28s} {item.get('seconds', 0):8.1f} s  {status}")
        print(f"{'total':<28s} {result['seconds']:8.1f} s")
        return
    head = "plan (dry run: nothing computed)" if result.get("dry_run") else "run"
    print(f"{head} of scene {result['scene']} ({result['path']})")
    print(f"  model         {result['model']}: {result['model_detail']} [{result['model_why']}]")
    print(f"  coefficients  {result['coefficients']}"
          + (f" ({result['coefficients_source']})" if result.get("coefficients_source") else ""))
    print(f"  accuracy      {result['accuracy']}")
    print(f"  units         {result['units']['input']}")
    for k, v in result["units"].items():
        if k not in ("input", "time", "frequencies"):
            print(f"                {k}: {v}")
    print("  stages:")
    for s in result["stages"]:
        if result.get("dry_run"):
            mark = "cached " if s["cached"] else "to run "
            note = f"  ({s['cache_note']})" if s.get("cache_note") else ""
            print(f"    [{mark}] {s['name']:<16s} {s['why']}{note}")
        else:
            print(f"    {s['name']:<16s} {s['seconds']:8.2f} s  {s['status']}")
    if not result.get("dry_run"):
        print(f"  outputs in {result['output_folder']}:")
        for f in result["outputs"]:
            print(f"    {f}")
        print("  key numbers:")
        print_table(result["summary_numbers"], indent="    ")
        print(f"  total {result['seconds']:.2f} s")


def run_handler(args) -> dict | None:
    force = tuple(args.force or ())
    if args.all:
        if args.scene is not None:
            raise ValueError("--all runs every bundled scene: give no SCENE")
        if args.dry_run and force:
            raise ValueError("--force applies to one scene, not --all")
        t0 = time.perf_counter()
        items = []
        selected = all_scenes(args.include_calibration, args.resolution)
        for k, (path, scene) in enumerate(selected, 1):
            _log(scene_counter(k, len(selected), scene.name))
            t1 = time.perf_counter()
            try:
                res = run_scene(path, dry_run=args.dry_run, resolution=args.resolution,
                                progress=not args.no_progress, scheduler=args.scheduler)
                items.append({"scene": scene.name, "ok": True, "seconds": round(time.perf_counter() - t1, 2),
                              "model": res["model"], "stages": res["stages"],
                              "outputs": res.get("outputs", [])})
            except (ValueError, OSError) as exc:
                items.append({"scene": scene.name, "ok": False, "seconds": round(time.perf_counter() - t1, 2),
                              "error": str(exc).splitlines()[0]})
                sys.stderr.write(f"scene {scene.name}: error: {items[-1]['error']}\n")
        result = {"scenes": items, "seconds": round(time.perf_counter() - t0, 2)}
        failed = [i["scene"] for i in items if not i["ok"]]
        if args.json:
            print_json(result)
        else:
            print_run(result)
        if failed:
            raise ValueError(f"{len(failed)} of {len(items)} scenes failed: {', '.join(failed)}")
        return None
    if args.scene is None:
        raise ValueError("give a SCENE (a .toml file or a bundled scene's name) or --all")
    if args.include_calibration:
        raise ValueError("--include-calibration goes with --all")
    return run_scene(args.scene, dry_run=args.dry_run, force=force, resolution=args.resolution,
                     progress=not args.no_progress, log=None if args.json else _log,
                     scheduler=args.scheduler)


def plot_handler(args) -> dict:
    from pipeline.scenes.replot import plot_results
    files = plot_results(args.results, out=args.out, formats=args.formats)
    return {"results": _display_path(args.results), "outputs": [_display_path(f) for f in files]}


def print_plot(result) -> None:
    print(f"figures of {result['results']} (redrawn from the file, nothing computed):")
    for f in result["outputs"]:
        print(f"  {f}")


def scenes_handler(args):
    from pipeline.scenes.scene import bundled_scenes, load_scene
    out = []
    for path in bundled_scenes():
        scene = load_scene(path)
        out.append({"name": scene.name, "path": _display_path(path), "figure": scene.figure,
                    "summary": scene.summary})
    return out


def print_scenes(result) -> None:
    """One line a scene: its name, the paper's figure it reproduces ("(number unknown)" where
    the project's sources do not give it, – for a scene of the package's own) and its summary."""
    for s in result:
        figure = {"": "–", "none": "–", "unidentified": "(number unknown)"}.get(s["figure"], s["figure"])
        print(f"{s['name']:<26s} {figure:<20s} {s['summary']}")


def cache_list_handler(args) -> dict:
    from pipeline.cache import Cache
    cache = Cache()
    entries = cache.entries()
    temps = cache.temporaries()
    return {"root": str(cache.root), "entries": entries, "temporaries": temps,
            "total_bytes": sum(e["size"] for e in entries) + sum(t["size"] for t in temps)}


def print_cache_list(result) -> None:
    from pipeline.cache import human_size
    print(f"cache {result['root']}: {len(result['entries'])} entries, {human_size(result['total_bytes'])}")
    for e in result["entries"]:
        flag = "" if e["valid"] else f"  INVALID: {e['problem']}"
        print(f"  {e['created']:<26s} {e['key'][:12]}  {human_size(e['size']):>9s}  "
              f"{e['stage']:<24s} {e['scene']}{flag}")
    temps = result.get("temporaries", [])
    if temps:
        gone = sum(1 for t in temps if t["ours"] and t["gone"])
        foreign = sum(1 for t in temps if not t["ours"])
        print(f"  temporaries: {len(temps)} ({human_size(sum(t['size'] for t in temps))}); {gone} left by "
              f"stores that were killed (removed by the next store or `cache clean`)"
              + (f"; {foreign} not rbcshear's (left alone)" if foreign else ""))


#: the stage names a plan gives (pipeline.scenes.build_stages), and so the names entries carry
STAGE_NAMES = ("band_calibrated", "band_fixed_fits", "calibration", "comparison", "family", "flow_checks", "flow_mesh", "flow_reduced", "ks_closed_form", "lock_window", "outputs", "population",
               "population_calibrated", "population_fixed_fits", "potentials",
               "return_map", "sensitivity", "snapshot", "sweep", "sweep_calibrated", "sweep_down", "sweep_fixed_fits",
               "sweep_up", "tank_treading", "tank_treading_calibrated", "tank_treading_fixed_fits",
               "thresholds", "thresholds_calibrated", "thresholds_fixed_fits", "trajectory", "trajectory_calibrated",
               "trajectory_fixed_fits", "transitions")


def cache_clean_handler(args) -> dict:
    if args.stage is not None and args.stage not in STAGE_NAMES:
        raise ValueError(f"--stage {args.stage!r}: not a stage name; accepted: {', '.join(STAGE_NAMES)}")
    from pipeline.cache import Cache
    return Cache().clean(stage=args.stage, force=args.force)


def print_cache_clean(result) -> None:
    from pipeline.cache import human_size
    print(f"removed {result['removed']} entries ({human_size(result['bytes'])}) from {result['root']}")
    for s in result.get("skipped", []):
        print(f"  kept {s['what']}: {s['why']}")
    if result.get("foreign"):
        print(f"  left alone (not written by rbcshear): {', '.join(result['foreign'])}")


def register(sub) -> None:
    p = sub.add_parser("run", help="run a scene: compute only what it needs, reuse the cache",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", nargs="?", metavar="SCENE.toml",
                   help="a scene file, or the name of a bundled scene (see `rbcshear scenes`)")
    p.add_argument("--dry-run", action="store_true", help="print the plan and do nothing else")
    p.add_argument("--force", action="append", metavar="STAGE",
                   help="recompute STAGE and what depends on it (repeatable)")
    p.add_argument("--all", action="store_true",
                   help="run every bundled scene (except the calibration and the other mesh-work scenes)")
    p.add_argument("--include-calibration", action="store_true",
                   help="with --all: also the calibration and the other mesh-work scenes (minutes each)")
    p.add_argument("--resolution", choices=["default", "full"], default=None,
                   help="override sweep.resolution (full: the larger grids)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the sweep points on the Dask cluster of this scheduler "
                        "(e.g. tcp://host:8786; needs the 'distributed' extra); overrides "
                        "the scene's sweep.scheduler. Results are identical to a local run")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run_handler, printer=print_run)

    p = sub.add_parser("plot", help="redraw a scene's figures from its results file (nothing computed)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("results", metavar="RESULTS.h5", help="a scene's results file (NAME_results.h5)")
    p.add_argument("--out", default=None, metavar="DIR", help="folder of the figures (default: the file's)")
    p.add_argument("--formats", action=CommaList, item=str, default=None, metavar="png,pdf,svg",
                   help="figure formats, comma-separated (default: the scene's output.formats)")
    p.add_argument("--json", action="store_true", help="print one JSON object {results, outputs}")
    p.set_defaults(handler=plot_handler, printer=print_plot)

    p = sub.add_parser("scenes", help="list the bundled scenes")
    p.add_argument("--json", action="store_true", help="print a JSON list of {name, path, figure, summary}")
    p.set_defaults(handler=scenes_handler, printer=print_scenes)

    p = sub.add_parser("cache", help="the stage cache: list or clean")
    csub = p.add_subparsers(dest="cache_command", metavar="ACTION", parser_class=type(p))
    csub.required = True
    q = csub.add_parser("list", help="entries with their stage, scene, size and date")
    q.add_argument("--json", action="store_true")
    q.set_defaults(handler=cache_list_handler, printer=print_cache_list)
    q = csub.add_parser("clean", help="remove cache entries (all, or of one stage)")
    q.add_argument("--stage", default=None, help="remove only the entries of this stage")
    q.add_argument("--force", action="store_true",
                   help="clean a folder that does not carry the cache's marker (an older cache): still "
                        "only what rbcshear recognises as its own")
    q.add_argument("--json", action="store_true")
    q.set_defaults(handler=cache_clean_handler, printer=print_cache_clean)


__all__ = ["all_scenes", "scene_counter", "run_scene", "print_run", "run_handler", "plot_handler", "print_plot",
           "scenes_handler", "print_scenes",
           "cache_list_handler", "print_cache_list", "cache_clean_handler",
           "print_cache_clean", "register", "STAGE_NAMES"]
