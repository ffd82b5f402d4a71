"""vtvl: co-design and validation of small jet-propelled VTVL vehicles.

The numerics live in the C++ core (`vtvl._core`); this package is the Python
API over it, the CLI (`vtvl ...`), the study runner, the store and reports.
"""
from vtvl import _core
from vtvl._core import InputError

__version__ = _core.__version__

__all__ = ["InputError", "__version__"]
