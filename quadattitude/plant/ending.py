"""Why a row of the plant stopped: :class:`EndKind`, and the words of the ``reason`` column."""

from __future__ import annotations

import enum

import mujoco

from . import _kernels

__all__ = ["EndKind", "describe"]


class EndKind(enum.Enum):
    """Why a row stopped (:meth:`BatchPlant.end_kind`); :meth:`BatchPlant.reason` gives it in
    words, with its details (the rate bound, MuJoCo's warnings or error, who stopped it)."""

    #: still running
    RUNNING = "running"
    #: ``|Omega|`` beyond the plant's divergence bound
    RATE_BOUND = "rate bound"
    #: a non-finite state or applied torque
    NON_FINITE = "non-finite"
    #: MuJoCo raised a warning (a state it could not integrate); the step was rejected
    MUJOCO_WARNING = "MuJoCo warning"
    #: MuJoCo's batch stepping reported an error for the row
    MUJOCO_ERROR = "MuJoCo error"
    #: stopped by its driver (:meth:`BatchPlant.stop`): a controller that raised or returned
    #: a malformed command, a non-finite action, a reset
    STOPPED = "stopped"


_WARNING_NAMES = [name for name, w in sorted(mujoco.mjtWarning.__members__.items(), key=lambda kv: int(kv[1])) if name != "mjNWARNING"]
_CODE_TEXT = {
    _kernels.NONFINITE_STATE: "non-finite state",
    _kernels.NONFINITE_TORQUE: "non-finite torque",
}


def describe(kind: EndKind, detail: str) -> str:
    """The reason in words (a sweep's ``reason`` column): ``|Omega| > 100 rad/s``,
    ``MuJoCo warning mjWARN_BADQACC``, ``MuJoCo error: ...``, or the detail itself."""
    if kind is EndKind.RUNNING:
        return ""
    if kind is EndKind.RATE_BOUND:
        return f"|Omega| > {detail}"
    if kind is EndKind.MUJOCO_WARNING:
        return f"MuJoCo warning {detail}"
    if kind is EndKind.MUJOCO_ERROR:
        return f"MuJoCo error: {detail}"
    return detail
