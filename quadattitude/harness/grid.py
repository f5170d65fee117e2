"""Parsing and validating sweep axes: comma lists and ``start:stop:step`` ranges."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .. import _validate
from ..model import PAPER_INERTIA

__all__ = ["parse_numbers", "parse_inertia_scales", "parse_initial", "parse_gain_pair", "parse_set", "check_scales"]


def _number(text: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"{name}: {_validate.show(text)} is not a number") from None
    if not math.isfinite(value):
        raise ValueError(f"{name}: {_validate.show(text)} is not finite")
    return value


def _range(text: str, name: str) -> list[float]:
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"{name}: range {_validate.show(text)} must be start:stop:step")
    start, stop, step = (_number(p, name) for p in parts)
    if step <= 0:
        raise ValueError(f"{name}: range {_validate.show(text)} needs a positive step")
    if stop < start:
        raise ValueError(f"{name}: range {_validate.show(text)} has stop < start")
    span = (stop - start) / step
    if not math.isfinite(span) or span > 100_000:
        raise ValueError(f"{name}: range {_validate.show(text)} has more than 100000 values")
    count = int(math.floor(span + 1e-9)) + 1
    if count > 100_000:
        raise ValueError(f"{name}: range {_validate.show(text)} has {count} values; at most 100000")
    # round to 12 significant digits so 0.7:1.3:0.1 gives 0.8, not 0.7999999999999999
    return [float(f"{start + i * step:.12g}") for i in range(count)]


def parse_numbers(text: str, name: str) -> list[float]:
    """Numbers from a comma list whose items are numbers or inclusive ``start:stop:step`` ranges.

    >>> parse_numbers("0.05:0.15:0.05,0.3", "--delays")
    [0.05, 0.1, 0.15, 0.3]
    """
    items = [s.strip() for s in str(text).split(",")]
    if not any(items):
        raise ValueError(f"{name} is empty")
    values: list[float] = []
    for item in items:
        if not item:
            raise ValueError(f"{name}: empty item in {_validate.show(text)}")
        values.extend(_range(item, name) if ":" in item else [_number(item, name)])
    if len(set(values)) != len(values):
        raise ValueError(f"{name}: repeated values in {_validate.show(text)}")
    return values


def parse_inertia_scales(text: str, name: str = "--inertia-scales") -> list[tuple[float, float, float]]:
    """Inertia scales: items are a number (all axes) or ``sx/sy/sz`` (per axis); ranges allowed.

    >>> parse_inertia_scales("0.9,1.2/1/0.8")
    [(0.9, 0.9, 0.9), (1.2, 1.0, 0.8)]
    """
    out: list[tuple[float, float, float]] = []
    for item in [s.strip() for s in str(text).split(",")]:
        if "/" in item:
            parts = item.split("/")
            if len(parts) != 3:
                raise ValueError(f"{name}: per-axis scale {_validate.show(item)} must be sx/sy/sz")
            sx, sy, sz = (_number(p, name) for p in parts)
            out.append((sx, sy, sz))
        else:
            out.extend((v, v, v) for v in parse_numbers(item, name))
    check_scales(out, name)
    if len(set(out)) != len(out):
        raise ValueError(f"{name}: repeated values in {_validate.show(text)}")
    return out


def check_scales(scales: list[tuple[float, float, float]], name: str = "inertia scale", base: Any = PAPER_INERTIA) -> None:
    """Each scale positive, and the scaled ``base`` inertia a physical body (triangle inequality)."""
    for s in scales:
        if min(s) <= 0:
            raise ValueError(f"{name}: scale {'/'.join(f'{v:g}' for v in s)} must be > 0")
        _validate.inertia(np.asarray(s) * np.asarray(base), f"{name} {'/'.join(f'{v:g}' for v in s)} gives plant inertia")


def parse_initial(text: str) -> tuple[str, int]:
    """``paper`` -> ("paper", 1); ``random:N`` -> ("random", N)."""
    if text == "paper":
        return "paper", 1
    if text.startswith("random:"):
        try:
            n = int(text.split(":", 1)[1])
        except ValueError:
            n = 0
        if n > _validate.MAX_INITIAL:
            raise ValueError(f"--initial {_validate.show(text)}: at most random:{_validate.MAX_INITIAL} initial conditions")
        if n >= 1:
            return "random", n
        raise ValueError(f"--initial: {_validate.show(text)} needs a positive integer count, e.g. random:20")
    raise ValueError(f"--initial must be 'paper' or 'random:N', got {_validate.show(text)}")


def parse_gain_pair(text: str, option: str = "--gains") -> tuple[float, float]:
    """``"k_R,k_Omega"`` -> (k_R, k_Omega), both positive and finite (``option``, ``--gains``)."""
    parts = [p.strip() for p in str(text).split(",")]
    if len(parts) != 2:
        raise ValueError(f"{option} takes k_R,k_Omega pairs, e.g. 2,1.5; got {_validate.show(text)}")
    values = []
    for p, name in zip(parts, ("k_R", "k_Omega")):
        try:
            values.append(float(p))
        except ValueError:
            raise ValueError(f"{option} {_validate.show(text)}: {name} {p!r} is not a number") from None
    return _validate.gain(values[0], f"k_R of {option} {text}"), _validate.gain(values[1], f"k_Omega of {option} {text}")


def parse_set(items: Sequence[str], controllers: Sequence[str] | None = None, what: str = "--controllers") -> dict[str, dict[str, Any]]:
    """``--set CONTROLLER.OPTION=VALUE`` items -> ``{controller: {option: value}}``.

    Values are checked and converted by the controller's declared option (its type and
    valid range); an unknown controller or option, or a controller not in
    ``controllers`` (when given), is a ``ValueError`` naming it and the valid choices.

    >>> parse_set(["lee.k_R=1", "lee.k_Omega=0.5"])
    {'lee': {'k_R': 1.0, 'k_Omega': 0.5}}
    """
    from ..controllers import controller_spec

    out: dict[str, dict[str, Any]] = {}
    for item in items:
        head, eq, value = str(item).partition("=")
        name, dot, option = head.strip().partition(".")
        if not (eq and dot and name and option.strip()):
            raise ValueError(f"--set takes CONTROLLER.OPTION=VALUE, e.g. lee.k_R=1; got {_short(item)!r}")
        option = option.strip()
        if controllers is not None and name not in controllers:
            raise ValueError(f"--set {_short(item)}: controller {name!r} is not in {what} ({', '.join(controllers)})")
        spec = controller_spec(name)
        if option in out.get(name, {}):
            raise ValueError(f"--set {_short(item)}: {name}.{option} is set twice")
        if not spec.has_option(option):
            if not spec.accepts_any:
                spec.option(option)  # raises, naming the controller's options
            parsed_value: Any = _literal(value.strip())
        else:
            parsed_value = spec.option(option).parse(value.strip(), spec.name)
        out.setdefault(name, {})[option] = parsed_value
    return out


def _literal(text: str) -> Any:
    """An undeclared option's value (a ``**options`` factory): true/false, an int, a finite
    float, or else the text itself: what a number looks like arrives as a number."""
    if text in ("true", "false"):
        return text == "true"
    try:
        return int(text)
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        return text
    return v if math.isfinite(v) else text


def _short(text: object, limit: int = 80) -> str:
    s = str(text)
    return s if len(s) <= limit else s[: limit - 3] + "..."
