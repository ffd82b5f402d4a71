"""vtvl: co-design and validation of small jet-propelled VTVL vehicles.

The numerics live in the C++ core (`vtvl._core`); this package is the Python
API over it, the CLI (`vtvl ...`), the study runner, the store and reports.
"""
from vtvl import _core
from vtvl._core import InputError
from vtvl.files import load_controller, load_scenario, load_vehicle, load_vehicle_dict
from vtvl.model import hover_trim, mass_properties, simulate_open_loop, state_names
from vtvl.qp import qp_solve
from vtvl.env import gravity_ecef, wind_series
from vtvl.plant import run_plant
from vtvl.simulate import simulate
from vtvl.nmpc import Nmpc, nmpc_solve

__version__ = _core.__version__

__all__ = [
    "InputError", "__version__", "load_vehicle", "load_vehicle_dict", "load_controller", "load_scenario",
    "mass_properties", "hover_trim", "simulate_open_loop", "state_names", "qp_solve", "gravity_ecef",
    "wind_series", "run_plant", "simulate", "Nmpc", "nmpc_solve",
]
