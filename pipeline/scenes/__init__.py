"""Scenes: what a user wants computed and with what, planned into cached stages and run.

The files follow the data flow of a scene:

    vocabulary   the words a scene may use (compute kinds, model kinds, choices, paths)
    schema       what a scene file may say: the TOML checker, axes, accuracy, sweep, output
    model_choice the smallest model that answers (closed form, fixed shape, deformable, mesh)
    tasks        the compute kind's own table
    scene        load_scene: the validated Scene
    plan         the stages, their cache keys, cached or not and why (--dry-run)
    models       from a scene's model and a grid point to the reduced model that runs it
    stages       what each kind of stage does (the runners)
    run          execute: a plan, stage by stage, through the cache
    report       the key numbers and the Markdown report
    figures      the figures, drawn from the stages' results
    demo_figure  the figure of ``rbcshear demo`` (the command only parses, calls and prints)
    output_folder  the results HDF5, figures, exports and report of a scene
    replot       the figures again from a results file (``rbcshear plot``), nothing computed

Each module imports only those above it. The public names are exported here and imported
on first use (:mod:`pipeline.exports`).
"""
from pipeline.exports import lazy_exports

_EXPORTS = {
    "vocabulary": ("SHIPPED_CALIBRATION", "BUNDLED_SCENES_DIR", "ACCURACY_PRESETS", "COMPUTE_KINDS"),
    "schema": ("SceneError", "Axis", "find_line"),
    "model_choice": ("ModelSpec", "choose_model"),
    "scene": ("Scene", "load_scene", "bundled_scenes", "find_scene"),
    "plan": ("Plan", "StageSpec", "make_plan", "build_stages", "units_used", "CODE_MODULES"),
    "run": ("execute", "preflight", "validate_inputs"),
    "report": ("key_numbers", "report_text"),
    "figures": ("draw_figures",),
    "output_folder": ("write_outputs",),
    "replot": ("plot_results", "scene_of_results"),
}
__all__, __getattr__ = lazy_exports(__name__, _EXPORTS)
