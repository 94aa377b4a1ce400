"""The version (issue 24 item 7): it comes from git tags (setuptools-scm writes
pipeline/_build_version.py at build and install time), it is a PEP 440 version, and
``rbcshear --version`` and ``python -m rbcshear --version`` print it — the installed
distribution's version when the imported package is the installed one."""
import importlib.metadata
import json
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

import pipeline
from pipeline.cli import main

ROOT = Path(pipeline.__file__).resolve().parent.parent

#: PEP 440's own regular expression (its appendix B), for a canonical or normalizable version
PEP440 = re.compile(r"""
    v?(?:(?:(?P<epoch>[0-9]+)!)?(?P<release>[0-9]+(?:\.[0-9]+)*)
    (?P<pre>[-_\.]?(?P<pre_l>(a|b|c|rc|alpha|beta|pre|preview))[-_\.]?(?P<pre_n>[0-9]+)?)?
    (?P<post>(?:-(?P<post_n1>[0-9]+))|(?:[-_\.]?(?P<post_l>post|rev|r)[-_\.]?(?P<post_n2>[0-9]+)?))?
    (?P<dev>[-_\.]?(?P<dev_l>dev)[-_\.]?(?P<dev_n>[0-9]+)?)?)
    (?:\+(?P<local>[a-z0-9]+(?:[-_\.][a-z0-9]+)*))?""", re.VERBOSE | re.IGNORECASE)


def _installed_from_this_tree():
    """The installed rbcshear distribution if the imported pipeline is its code (a regular
    or an editable install of this tree), else None (e.g. a checkout on PYTHONPATH beside an
    install of another checkout)."""
    try:
        dist = importlib.metadata.distribution("rbcshear")
    except importlib.metadata.PackageNotFoundError:
        return None
    direct = dist.read_text("direct_url.json")
    if direct:
        info = json.loads(direct)
        if info.get("dir_info", {}).get("editable"):
            url = urlparse(info.get("url", ""))
            if url.scheme == "file" and Path(unquote(url.path)).resolve() == ROOT:
                return dist
            return None
    located = Path(dist.locate_file("pipeline/__init__.py")).resolve()
    return dist if located == Path(pipeline.__file__).resolve() else None


def test_the_version_is_pep440():
    assert PEP440.fullmatch(pipeline.__version__), pipeline.__version__


def test_rbcshear_version_prints_it(capsys):
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"rbcshear {pipeline.__version__}"


def test_python_m_rbcshear_prints_it():
    out = subprocess.run([sys.executable, "-m", "rbcshear", "--version"], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout.strip()
    assert out == f"rbcshear {pipeline.__version__}"


def test_the_installed_distribution_has_the_same_version():
    dist = _installed_from_this_tree()
    if dist is None:
        pytest.skip("the imported pipeline is not the installed rbcshear's code (a checkout on PYTHONPATH)")
    assert PEP440.fullmatch(dist.version), dist.version
    assert dist.version == pipeline.__version__, \
        "pipeline/_build_version.py differs from the installed metadata (a wheel built here since the install?): " \
        "pip install -e . again"
    assert (ROOT / "pipeline" / "_build_version.py").is_file() or "site-packages" in pipeline.__file__


def test_the_build_takes_the_version_from_git_tags():
    """pyproject.toml has setuptools-scm write the file pipeline/_version.py reads, with a
    PEP 440 fallback for a tree without git metadata; no version is written by hand."""
    pyproject = ROOT / "pyproject.toml"
    if not pyproject.is_file():
        pytest.skip("an installed wheel: no pyproject.toml")
    conf = tomllib.loads(pyproject.read_text())
    assert "version" in conf["project"]["dynamic"] and "version" not in conf["project"]
    assert any(r.startswith("setuptools-scm") for r in conf["build-system"]["requires"])
    scm = conf["tool"]["setuptools_scm"]
    assert scm["version_file"] == "pipeline/_build_version.py"
    assert PEP440.fullmatch(scm["fallback_version"])
    assert "from pipeline._build_version import version" in (ROOT / "pipeline" / "_version.py").read_text()
    assert "/pipeline/_build_version.py" in (ROOT / ".gitignore").read_text().splitlines()

