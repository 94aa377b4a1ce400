"""Build step beyond pyproject.toml: the bundled scenes (scenes/) and the shipped data
(data/) stay at the top of the source tree, where users look for them, and are copied into
the built packages so that an installed wheel finds them with importlib.resources:
scenes and data into ``pipeline/_bundled/``, the Mills 2004 data also into
``mesh_sim/_data/`` (mesh_sim knows nothing of pipeline). An editable install reads them
from the source tree (pipeline.resources, mesh_sim.validation)."""
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

ROOT = Path(__file__).resolve().parent
BUNDLES = (("scenes", "pipeline/_bundled/scenes", ("*.toml", "*.md")),
           ("data", "pipeline/_bundled/data", ("*.csv", "*.h5", "*.md")),
           ("data", "mesh_sim/_data", ("mills2004_*.csv",)))


class build_py_with_bundles(build_py):
    def run(self):
        super().run()
        for source, target, patterns in BUNDLES:
            out = Path(self.build_lib) / target
            out.mkdir(parents=True, exist_ok=True)
            for pattern in patterns:
                for f in sorted((ROOT / source).glob(pattern)):
                    shutil.copy2(f, out / f.name)


setup(cmdclass={"build_py": build_py_with_bundles})
