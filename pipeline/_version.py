"""The package version, from git tags (issue 24 item 7). setuptools-scm computes it when
the package is built or installed (``pip install``, ``pip install -e .``, ``pip wheel``)
and writes it to ``pipeline/_build_version.py`` (not in git); this module reads that
file, without ``importlib.metadata`` at start-up (issue 14).

- a tagged commit (``v0.2.0``): ``0.2.0``
- commits after a tag: ``0.2.1.devN+gHASH`` (N commits after the tag, HASH the commit;
  ``.dYYYYMMDD`` added for uncommitted changes)
- a git clone without tags: ``0.1.devN+gHASH`` (setuptools-scm counts from 0.0)
- a source tree without git metadata (an archive) or never built: ``0+unknown``

An editable install keeps the version of the commit it was installed at; reinstall
(``pip install -e .``) to refresh it. ``rbcshear --version`` prints it."""
try:
    # not lazy but optional: the file exists only once the package was built or installed
    from pipeline._build_version import version as __version__
except ImportError:        # a source tree never built or installed: the version is unknown
    __version__ = "0+unknown"

__all__ = ["__version__"]
