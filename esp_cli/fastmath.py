"""Small compiled helpers shared by the plant and the ESP (one definition of each)."""

from __future__ import annotations

import math

from .jit import hot


@hot
def sign(x: float) -> float:
    """sign(x) in {−1, 0, +1} (0 for x = 0)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@hot
def finite(x: float) -> bool:
    """x is neither NaN nor ±inf. Compiled code must use this, not ``math.isfinite``: under the
    project's fast-math flags numba reduces ``isfinite(x)`` to ``x - x == 0``, which the
    re-association flag folds to true, so NaN and inf passed (measured: ``_valid(nan, ...)`` was
    True). A comparison with inf is false for NaN and inf alike and is not folded."""
    return abs(x) < math.inf
