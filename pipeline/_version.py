"""The package version, in one place: pyproject.toml reads it (``[tool.setuptools.dynamic]``)
and :mod:`pipeline` exports it, without ``importlib.metadata`` at start-up (issue 14)."""
__version__ = "0.1.0"

__all__ = ["__version__"]
