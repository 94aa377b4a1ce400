"""Test-suite options.

The default run (CI) is a representative subset; ``python -m pytest --full``
also runs the long physics studies marked ``@pytest.mark.slow``.
"""
import pytest


def pytest_addoption(parser):
    parser.addoption("--full", action="store_true", default=False,
                     help="also run the slow physics studies (marked 'slow')")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--full"):
        return
    skip_slow = pytest.mark.skip(reason="slow physics study: run with --full")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip_slow)
