"""Small compiled helpers shared by the plant and the ESP (one definition of each)."""

from __future__ import annotations

from .jit import hot


@hot
def sign(x: float) -> float:
    """sign(x) in {−1, 0, +1} (0 for x = 0)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)
