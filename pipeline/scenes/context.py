"""What the stage runners of one run share: the plan, the cache, earlier stages' results,
where sweep points run, and the options of the run."""
from __future__ import annotations

from pipeline.results import coefficient_set_from_tree
from pipeline.sweeps.executors import make_executor
from reduced_model.coefficients import FIXED_FITS


# --- the run context ------------------------------------------------------------------
class Context:
    """What the runners share: the plan, the cache, earlier results, options."""

    def __init__(self, plan, cache, progress=True, workers=None, log=None, scheduler=None):
        self.plan = plan
        self.scene = plan.scene
        self.cache = cache
        self.progress = progress
        self.workers = workers if workers is not None else plan.scene.sweep_options.get("workers")
        #: a Dask scheduler address (command line first, then the scene); None: local
        self.scheduler = scheduler or plan.scene.sweep_options.get("scheduler")
        self._executor = None
        self.results: dict[str, dict] = {}
        self.entries: dict = {}
        self.log = log or (lambda text: None)

    def executor(self):
        """Where sweep points run (pipeline.sweeps.executors), made once per run."""
        if self._executor is None:
            opts = self.scene.sweep_options
            self._executor = make_executor(self.scheduler, self.workers,
                                           opts.get("chunk_size") or None,
                                           opts.get("batch_size") or 256)
        return self._executor

    def close(self) -> None:
        if self._executor is not None and hasattr(self._executor, "close"):
            self._executor.close()
        self._executor = None

    def coefficient_set(self, stage):
        """The coefficient set a stage's inputs supply (the fixed fits when none)."""
        for name in stage.inputs:
            tree = self.results.get(name, {})
            if "coefficient_set" in tree:
                return coefficient_set_from_tree(tree["coefficient_set"])
        return FIXED_FITS


__all__ = ["Context"]
