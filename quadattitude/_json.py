"""Records as strict JSON: numpy scalars and arrays as Python numbers and lists, and every
non-finite float as null (JSON has no NaN or Infinity)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def jsonable(obj: Any) -> Any:
    """``obj`` with dict keys as strings, tuples and arrays as lists, numpy numbers as Python
    ones and NaN or infinite floats as None: ``json.dumps(..., allow_nan=False)`` takes it."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    return obj
