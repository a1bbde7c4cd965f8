"""Steering: steering-wheel angle to road-wheel toe angles.

The mean road-wheel angle is delta = delta_SW / i_L (i_L the overall steering ratio).
Ackermann geometry with a factor k_A (0 parallel steer, 1 full Ackermann) turns the
inner wheel more than the outer one:

    tan delta_L = l tan delta / (l - k_A (T_F / 2) tan delta)
    tan delta_R = l tan delta / (l + k_A (T_F / 2) tan delta)

so cot delta_R - cot delta_L = k_A T_F / l (full Ackermann for k_A = 1); it is odd in
delta, so delta_L(-delta) = -delta_R(delta) and a mirrored input steers mirrored. Rear
toe is zero. Angles in rad, lengths in m. The plant works with the tangents (its toe
rotation needs cos and sin, 1/sqrt(1 + tan^2) and tan/sqrt(1 + tan^2), not the angle);
the angle atan(tan delta) is only published.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from ..jit import hot


class ToeTangents(NamedTuple):
    """Result of :func:`toe_tangents`."""

    left: float  # tan delta_FL
    right: float  # tan delta_FR


@hot
def toe_tangents(swa: float, ratio: float, ackermann: float, wheelbase: float, track_front: float) -> ToeTangents:
    """(tan delta_FL, tan delta_FR) for a steering-wheel angle ``swa`` in rad."""
    t = math.tan(swa / ratio)
    half = 0.5 * ackermann * track_front * t
    return ToeTangents(wheelbase * t / (wheelbase - half), wheelbase * t / (wheelbase + half))
