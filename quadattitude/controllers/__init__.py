"""Controllers behind one interface, and their registry by name."""

from __future__ import annotations

from typing import Any

from ..model import CONTROL_DT
from .base import (
    DEFAULT_K_OMEGA,
    DEFAULT_K_R,
    Controller,
    ControllerFactory,
    available_controllers,
    make_controller,
    register,
    uses_delay_model,
)
from .lee import Lee
from .predictor import Predictor, PredictorOmega

__all__ = [
    "Controller",
    "ControllerFactory",
    "Lee",
    "Predictor",
    "PredictorOmega",
    "register",
    "make_controller",
    "available_controllers",
    "uses_delay_model",
    "DEFAULT_K_R",
    "DEFAULT_K_OMEGA",
]


def _lee(*, delay: float = 0.0, control_dt: float = CONTROL_DT, **options: Any) -> Lee:
    return Lee(**options)


def _predictor(cls: type[Predictor]) -> ControllerFactory:
    def factory(*, delay: float, control_dt: float = CONTROL_DT, delay_model: float | None = None, **options: Any) -> Predictor:
        return cls(delay_model=delay if delay_model is None else delay_model, control_dt=control_dt, **options)

    factory.__doc__ = f"{cls.__name__} compensating ``delay_model`` (default: the true ``delay``)."
    return factory


register("lee", _lee)
register("predictor", _predictor(Predictor))
register("predictor-omega", _predictor(PredictorOmega))
