"""rbcshear pipeline: the only package that knows both the membrane mesh and the
reduced model: scenes, calibration fits, the HDF5 store, figures, the command line."""

from importlib.metadata import PackageNotFoundError, version as _version

try:
    __version__ = _version("rbcshear")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"
