"""A regular (non-editable) install finds its scenes and data (issue 13, item 2): build a
wheel, install it into a fresh virtual environment outside the source tree, and run the
commands a new user runs first. The fresh environment borrows the test environment's
dependencies (a .pth file) so that nothing is downloaded."""
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    # build from a copy of the tracked files, as a clean clone would (no build/ left behind)
    files = subprocess.run(["git", "ls-files", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True, text=True).stdout.split()
    src = tmp / "src"
    for name in files:
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q",
                    "-w", str(tmp / "dist"), str(src)], check=True, capture_output=True, text=True)
    wheel = next((tmp / "dist").glob("rbcshear-*.whl"))
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    py = env_dir / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    # the dependencies of this environment, but not its (editable) rbcshear
    (Path(site) / "borrowed_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(py), "-m", "pip", "install", "--no-deps", "-q", str(wheel)], check=True,
                   capture_output=True, text=True)
    work = tmp / "elsewhere"
    work.mkdir()
    return env_dir / "bin" / "rbcshear", work


def run(installed, *args):
    exe, work = installed
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}   # the installed package, not a checkout
    env["RBCSHEAR_CACHE"] = str(work / "cache")
    return subprocess.run([str(exe), *args], cwd=work, env=env, capture_output=True, text=True, timeout=600)


def test_the_installed_package_is_not_the_source_tree(installed):
    exe, work = installed
    out = subprocess.run([str(exe.parent / "python"), "-c", "import pipeline, mesh_sim; print(pipeline.__file__)"],
                         cwd=work, capture_output=True, text=True, check=True).stdout
    assert str(ROOT) not in out and "site-packages" in out


def test_installed_scenes_are_listed(installed):
    r = run(installed, "scenes", "--json")
    assert r.returncode == 0, r.stderr
    names = {s["name"] for s in json.loads(r.stdout)}
    assert {"main", "staircase_F0", "experiments_tank_treading"} <= names
    assert names == {p.stem for p in (ROOT / "scenes").glob("*.toml")}


def test_installed_main_scene_plans_with_the_shipped_file(installed):
    r = run(installed, "run", "main", "--dry-run", "--json")
    assert r.returncode == 0, r.stderr
    plan = json.loads(r.stdout)
    assert plan["coefficients"] == "shipped" and "site-packages" in plan["coefficients_source"]
    assert "does not exist" not in json.dumps(plan)


def test_installed_compare_reads_the_shipped_file(installed):
    r = run(installed, "compare", "--no-figures", "--shear-rates", "0.1", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert "site-packages" in json.dumps(out)


def test_installed_mills_data_are_found(installed):
    exe, work = installed
    r = subprocess.run([str(exe.parent / "python"), "-c",
                        "from mesh_sim.validation import mills_datasets; print(len(mills_datasets()))"],
                       cwd=work, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
