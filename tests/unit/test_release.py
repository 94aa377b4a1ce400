"""A release a user can cite (issue 24 item 7): the licence file the wheel ships, a
changelog, and the command line under its own name (`python -m rbcshear`)."""
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_licence_and_changelog_exist_and_say_what_they_cover():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "SciPy" in text and "BSD" in text
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["license"] == "MIT" and "LICENSE" in meta["license-files"]
    assert (ROOT / "CHANGELOG.md").read_text().startswith("# Changelog")


def test_python_dash_m_rbcshear_runs_the_command_line():
    out = subprocess.run([sys.executable, "-m", "rbcshear", "--help"], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.startswith("usage: rbcshear")


def test_the_wheel_metadata_names_authors_keywords_and_classifiers():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert meta["authors"] and meta["keywords"] and meta["classifiers"]
    assert "Intended Audience :: Science/Research" in meta["classifiers"]
    assert f"Programming Language :: Python :: {meta['requires-python'].lstrip('>=')}" in meta["classifiers"]
