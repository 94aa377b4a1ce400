"""``python -m rbcshear``: the name users type. The package's code lives in ``mesh_sim``,
``reduced_model`` and ``pipeline``; this module only gives the command line its own name."""
from pipeline import __version__

__all__ = ["__version__"]
