"""rbcshear pipeline: the only package that knows both the membrane mesh and the
reduced model: scenes, calibration fits, the HDF5 store, figures, the command line."""

from pipeline._version import __version__
