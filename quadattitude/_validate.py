"""Argument checks at the package boundary. Deep code trusts what passes these."""

from __future__ import annotations

import math
from numbers import Real
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

# A delay counts as a whole number of control periods when D / dt is within this many
# periods of an integer: it absorbs decimal round-off (0.3 / 0.001 = 299.99999999999994)
# and nothing a user would mean as a fractional delay.
_WHOLE_PERIOD_TOL = 1e-6

# Bounds on every input that sets a size (memory or work), checked before anything is
# allocated or written. They are far outside the benchmark's range (D <= 0.3 s, 10 s
# episodes, 32 starts) and keep one batch of 64 episodes within a few hundred MB.
#: Longest delay D or model delay D_hat, s: 5,000 control periods at 1 ms (the paper's
#: largest is 0.3 s; a predictor's buffers grow linearly with D_hat).
MAX_DELAY_S: float = 5.0
#: Longest episode, s: 120,000 control steps at 1 ms (the paper's are 10 s); a batch keeps
#: three float64 series of this length per episode.
MAX_HORIZON_S: float = 120.0
#: Most episodes in one sweep or bench run (2 x 10^9 physics steps at 10 s each, hours on
#: a few cores); larger studies are several runs (or a cluster).
MAX_EPISODES: int = 200_000
#: Most random initial conditions in one run.
MAX_INITIAL: int = 100_000
#: Longest value echoed in an error message, characters.
_SHOW_MAX = 60


def show(value: object) -> str:
    """``repr``-like text of a bad value for an error message, shortened when long."""
    text = value if isinstance(value, str) else repr(value)
    if len(text) > _SHOW_MAX:
        text = f"{text[: _SHOW_MAX - 20]}...{text[-10:]} ({len(text)} characters)"
    return repr(text) if isinstance(value, str) else text


def _is_number(value: object) -> bool:
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (Real, np.floating, np.integer))


def _is_integer(value: object) -> bool:
    return not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, np.integer))


def number(value: object, name: str, *, low: float | None = None, high: float | None = None,
           low_open: bool = False, high_open: bool = False, unit: str = "", why: str = "") -> float:
    """A finite real number (not a bool) in the interval given by ``low`` / ``high``.

    ``low_open`` / ``high_open`` exclude the end points. The message names ``name``, the
    interval, the unit and, when given, ``why`` the bound exists.
    """
    if not _is_number(value):
        raise ValueError(f"{name} must be a number{' of ' + unit if unit else ''}, got {value!r}")
    v = float(value)  # type: ignore[arg-type]
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    below = low is not None and (v <= low if low_open else v < low)
    above = high is not None and (v >= high if high_open else v > high)
    if below or above:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        interval = f"{'(' if low_open or low is None else '['}{lo}, {hi}{')' if high_open or high is None else ']'}"
        reason = f" ({why})" if why else ""
        raise ValueError(f"{name} must be in {interval}{' ' + unit if unit else ''}{reason}, got {v!r}")
    return v


def nonnegative(value: object, name: str, **kw: object) -> float:
    """A finite number >= 0 (optionally bounded above with ``high=``)."""
    if not _is_number(value) or not (math.isfinite(float(value)) and float(value) >= 0):  # type: ignore[arg-type]
        raise ValueError(f"{name} must be a non-negative finite number, got {value!r}")
    return number(value, name, low=0.0, **kw)  # type: ignore[arg-type]


#: RK4's stability bound on the negative real axis: |R(-z)| <= 1 for 0 <= z <= this, the real
#: root of z^3 - 4 z^2 + 12 z - 24 (R the RK4 amplification factor 1 - z + z^2/2 - z^3/6 + z^4/24).
RK4_REAL_STABILITY: float = 2.785293563405282


def lag_time_constant(value: object, name: str, dt: float = 0.001) -> float:
    """A first-order lag's time constant, s: 0 (no lag) or one that RK4 at step ``dt``
    integrates stably, ``tau >= dt / 2.785`` (0.359 ms at 1 ms); shorter ones would make the
    integrated lag grow without bound, which the results would blame on the controller."""
    tau = nonnegative(value, name)
    bound = dt / RK4_REAL_STABILITY
    if 0.0 < tau < bound:
        raise ValueError(f"{name} = {tau!r} s is below {bound:.4g} s, the shortest lag RK4 integrates stably at "
                         f"dt = {dt:g} s (dt / tau <= {RK4_REAL_STABILITY:.4g}); use 0 for no lag")
    return tau


def integer(value: object, name: str, *, low: int | None = None, high: int | None = None) -> int:
    """An int (not a bool) in [low, high]."""
    if not _is_integer(value):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    n = int(value)  # type: ignore[arg-type]
    if (low is not None and n < low) or (high is not None and n > high):
        lo = "-inf" if low is None else str(low)
        hi = "inf" if high is None else str(high)
        raise ValueError(f"{name} must be an integer in [{lo}, {hi}], got {n}")
    return n


def positive_int(value: object, name: str) -> int:
    """An int >= 1 (not a bool)."""
    if not _is_integer(value) or int(value) < 1:  # type: ignore[call-overload]
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)  # type: ignore[call-overload]


def flag(value: object, name: str) -> bool:
    """True or False (Python or numpy bool)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def horizon_steps(horizon_s: object, control_dt: float, name: str = "horizon") -> int:
    """Number of control steps in a horizon of ``horizon_s`` s.

    A valid horizon is a whole number (>= 1) of control periods, at most
    :data:`MAX_HORIZON_S`.
    """
    if not _is_number(horizon_s) or not (math.isfinite(float(horizon_s)) and float(horizon_s) > 0):  # type: ignore[arg-type]
        raise ValueError(f"{name} must be a positive finite number of seconds, got {show(horizon_s)}")
    h = float(horizon_s)  # type: ignore[arg-type]
    if h > MAX_HORIZON_S:
        raise ValueError(f"{name} = {h:g} s is longer than the {MAX_HORIZON_S:g} s an episode may last")
    ratio = h / control_dt
    n = round(ratio)
    if n < 1 or abs(ratio - n) > _WHOLE_PERIOD_TOL:
        lo, hi = max(1, math.floor(ratio)) * control_dt, max(1, math.ceil(ratio)) * control_dt
        raise ValueError(
            f"{name} = {h!r} s is not a whole number of control periods {control_dt:g} s; "
            f"nearest valid horizons: {lo:.10g} s" + (f" and {hi:.10g} s" if hi != lo else "")
        )
    return int(n)


def delay_steps(delay_s: object, control_dt: float, name: str = "delay") -> int:
    """Number of control periods N in a delay ``delay_s`` (s); ``ValueError`` if it is not one.

    A valid delay is finite, non-negative and a whole multiple of ``control_dt``.
    """
    if isinstance(delay_s, bool) or not isinstance(delay_s, (Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number of seconds, got {delay_s!r}")
    d = float(delay_s)
    if not math.isfinite(d):
        raise ValueError(f"{name} must be finite, got {d!r}; valid delays are whole multiples of the control period {control_dt:g} s, e.g. 0, {control_dt:g}, {2 * control_dt:g} s")
    if d < 0:
        raise ValueError(f"{name} must be >= 0 s, got {d!r}; nearest valid delay: 0 s")
    if d > MAX_DELAY_S:
        raise ValueError(f"{name} = {d:g} s is longer than the longest delay {MAX_DELAY_S:g} s")
    ratio = d / control_dt
    n = round(ratio)
    if abs(ratio - n) > _WHOLE_PERIOD_TOL:
        lo = math.floor(ratio) * control_dt
        hi = math.ceil(ratio) * control_dt
        raise ValueError(
            f"{name} = {d!r} s is not a whole multiple of the control period {control_dt:g} s; "
            f"nearest valid delays: {lo:.10g} s and {hi:.10g} s"
        )
    return int(n)


def control_period(control_dt: object) -> float:
    """A positive, finite control period in s."""
    if isinstance(control_dt, bool) or not isinstance(control_dt, (Real, np.floating, np.integer)):
        raise ValueError(f"control_dt must be a number of seconds, got {control_dt!r}")
    dt = float(control_dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"control_dt must be a positive finite number of seconds, got {dt!r}")
    return dt


def hold_period(value: object, name: str = "control_period_s") -> float:
    """How long the env holds one action, s: positive, finite and at most :data:`MAX_HORIZON_S`
    (one action held past the longest horizon would be one ``step()`` call that never ends)."""
    return number(value, name, low=0.0, low_open=True, high=MAX_HORIZON_S, unit="s")


#: The largest gain accepted (k_R in N m / rad, k_Omega in N m s / rad): 10^6 is 10^5 times
#: the largest tuned one, and keeps every product the analysis forms finite.
MAX_GAIN: float = 1e6


def gain(value: object, name: str, high: float = MAX_GAIN) -> float:
    """A positive, finite scalar gain, at most ``high`` (:data:`MAX_GAIN`; inf for a scale
    that may exceed it, such as the env's torque per unit action)."""
    if isinstance(value, bool) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if v > high:
        raise ValueError(f"{name} must be at most {high:g}, got {v!r}")
    return v


def inertia(value: ArrayLike, name: str = "inertia") -> NDArray[np.float64]:
    """Principal moments of inertia (kg m^2), shape (3,), about the body axes.

    Accepts three principal moments or a diagonal 3x3 matrix. Each moment must be positive
    and finite, and the three must satisfy the triangle inequality I_i <= I_j + I_k that
    every physical rigid body obeys.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be three principal moments in kg m^2, got {value!r}") from None
    if arr.shape == (3, 3):
        off = arr - np.diag(np.diag(arr))
        if np.any(off != 0):
            raise ValueError(f"{name} must be diagonal in the body frame (principal axes), got off-diagonal entries {arr.tolist()}")
        arr = np.diag(arr).copy()
    if arr.shape != (3,):
        raise ValueError(f"{name} must be three principal moments in kg m^2 (shape (3,) or a diagonal (3, 3)), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"{name} moments must be positive and finite, got {arr.tolist()}")
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        # relative slack of 1e-12 so that a flat body (I_z = I_x + I_y) is accepted
        # Python floats: a sum past the float limit is inf, without numpy's overflow warning
        if float(arr[i]) - float(arr[j]) - float(arr[k]) > 1e-12 * (float(arr[j]) + float(arr[k])):
            raise ValueError(
                f"{name} = {arr.tolist()} breaks the triangle inequality: I[{i}] = {arr[i]:g} > "
                f"I[{j}] + I[{k}] = {float(arr[j]) + float(arr[k]):g}, which no rigid body has"
            )
    return arr


def finite_vector(value: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    """A finite float array of exactly ``shape``."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array of shape {shape}, got {value!r}") from None
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    # a few entries (an action: the env checks one per step) are checked faster in Python
    finite = all(map(math.isfinite, arr.ravel().tolist())) if arr.size <= 16 else bool(np.isfinite(arr).all())
    if not finite:
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def rotation(value: ArrayLike, name: str = "R0") -> NDArray[np.float64]:
    """A rotation matrix (3, 3): orthonormal to 1e-6 with determinant +1."""
    R = finite_vector(value, (3, 3), name)
    err = np.abs(R.T @ R - np.eye(3)).max()
    if err > 1e-6 or np.linalg.det(R) < 0:
        raise ValueError(f"{name} must be a rotation matrix (R^T R = I, det R = +1); |R^T R - I| = {err:.3g}, det = {np.linalg.det(R):.6g}")
    return R


def writable_dir(path: Path, option: str = "--out") -> Path:
    """Create directory ``path`` if needed and prove it writable; ``ValueError`` otherwise.

    A probe file is written and removed, so a read-only mount or a missing permission is
    reported before any real output is produced.
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ValueError(f"{option} {path} is not writable: {exc.strerror or exc}") from None
    return path


def confidence(value: object, name: str = "confidence") -> float:
    """A confidence level strictly between 0 and 1."""
    return number(value, name, low=0.0, high=1.0, low_open=True, high_open=True)


def float_dtype(value: object, name: str = "dtype") -> np.dtype:  # type: ignore[type-arg]
    """``numpy.dtype`` float32 or float64 (a name or a type)."""
    try:
        dt = np.dtype(value)  # type: ignore[call-overload]
    except TypeError:
        raise ValueError(f"{name} must be float32 or float64, got {value!r}") from None
    if dt not in (np.float32, np.float64):
        raise ValueError(f"{name} must be float32 or float64, got {value!r}")
    return dt
