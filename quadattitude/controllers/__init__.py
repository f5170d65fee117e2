"""Controllers behind one interface, and their registry by name.

Each controller module registers itself with its declared options (``lee.py`` with
``lee-i``, ``pd.py`` with ``pd-i``, ``predictor.py``, ``predictor_lag.py``, ``px4.py``,
``predictor_dob.py``); a new controller is one new module plus its import here.
"""

from __future__ import annotations

from .base import DEFAULT_K_OMEGA, DEFAULT_K_R, ENTRY_POINT_GROUP, Controller, ControllerFactory, ControllerSpec, Option
from .registry import available_controllers, controller_spec, load_plugin, make_controller, register
from .lee import Lee
from .pd import PD
from .predictor import Predictor, PredictorOmega
from .predictor_lag import PredictorLag
from .px4 import PX4
from .predictor_dob import PredictorDOB
from ._kernels import LANES as PREDICTOR_LANES
from .registry import _freeze_builtins, register_prefix
from .sb3 import PREFIX as _SB3_PREFIX
from .sb3 import sb3_spec

_freeze_builtins()  # the names above are built-ins: replacing one takes shadow_builtin=True
register_prefix(_SB3_PREFIX, sb3_spec)  # sb3:DIR, a trained policy loaded from its directory (data only)


def warm_up_kernels(names: object = ()) -> None:
    """Compile (or load from cache) the kernels of the built-in laws: always Lee's and the
    predictor's, ``predictor-lag``'s and ``predictor-dob``'s when ``names`` has them."""
    from . import _kernels

    _kernels.warm_up()
    wanted = set(names)  # type: ignore[call-overload]
    if "predictor-lag" in wanted:
        from . import _lag_kernels

        _lag_kernels.warm_up()
    if "predictor-dob" in wanted:
        from . import _dob_kernels

        _dob_kernels.warm_up()

__all__ = [
    "Controller",
    "ControllerFactory",
    "ControllerSpec",
    "Option",
    "ENTRY_POINT_GROUP",
    "Lee",
    "PD",
    "Predictor",
    "PredictorOmega",
    "PredictorLag",
    "PX4",
    "PredictorDOB",
    "register",
    "make_controller",
    "controller_spec",
    "available_controllers",
    "load_plugin",
    "register_prefix",
    "DEFAULT_K_R",
    "DEFAULT_K_OMEGA",
    "warm_up_kernels",
]
