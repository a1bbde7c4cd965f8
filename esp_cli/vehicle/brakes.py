"""Brake hydraulics and a slip-based ABS, per wheel.

Hydraulics: the wheel pressure p follows its target p* with a first-order lag tau and
rate limits, dp/dt = clip((p* - p) / tau, -release_rate, build_rate), 0 <= p <= p_max.
The target is max(driver pressure at that wheel, ESP request), capped by the ABS
ceiling while the ABS regulates. Brake torque T_B = k_i p (k_i in N m/bar).

ABS (per wheel, idealised): it regulates the wheel's braking slip
s = (v_ref - omega R_e) / v_ref around the tyre's own peak slip s_pk (from the tyre
model at the current load and road friction), with v_ref the wheel centre's speed
over ground (a perfect reference-speed estimate). Phases:

* off (0): the ceiling follows the command; s > dump_ratio * s_pk starts a dump;
* dump (1): the ceiling drops to (1 - dump_fraction) times the wheel pressure (the
  outlet valve opens; the release rate of the hydraulics limits how fast) and stays
  there until the slip falls back below the dump level or falls fast (ds/dt < -5 /s),
  then hold; a wheel that still does not recover once its pressure is down gets the
  next dump, and one past slip 0.5 is released fully (an over-braked, unloaded wheel);
* hold (2): ceiling held; s < reapply_ratio * s_pk starts reapply, s above the dump
  level dumps again;
* reapply (3): the ceiling rises at reapply_rate; reaching the command ends the
  cycle, the dump level dumps again.

Below min_speed the ABS is off and the wheels may lock. Units: bar, bar/s, m/s.
Holding the wheel near its peak slip instead of a fixed slip makes the ABS work on
any mu: the MF peak slip shrinks with mu because the slip stiffness does not scale.
"""

from __future__ import annotations

from typing import NamedTuple

from ..jit import hot

ABS_OFF = 0.0
ABS_DUMP = 1.0
ABS_HOLD = 2.0
ABS_REAPPLY = 3.0
DEEP_SLIP = 0.5  # a wheel this far towards locking that does not recover is released fully
RECOVERY_RATE = 5.0  # 1/s: a locked wheel spinning up from slip 1 to 0 in 0.2 s


class AbsStep(NamedTuple):
    """Result of :func:`abs_update`."""

    mode: float  # ABS_OFF, ABS_DUMP, ABS_HOLD or ABS_REAPPLY
    ceiling: float  # pressure ceiling, bar


@hot
def abs_update(
    mode: float,
    ceiling: float,
    p_command: float,
    p_wheel: float,
    slip: float,
    slip_rate: float,
    slip_peak: float,
    v_ref: float,
    enabled: float,
    min_speed: float,
    dump_ratio: float,
    reapply_ratio: float,
    dump_fraction: float,
    reapply_rate: float,
    dt: float,
) -> AbsStep:
    """One ABS step: the new phase and ceiling. ``slip_rate`` is ds/dt in 1/s."""
    if enabled < 0.5 or v_ref < min_speed or p_command <= 0.0:
        return AbsStep(ABS_OFF, p_command)
    dump_level = dump_ratio * slip_peak
    dumped = (1.0 - dump_fraction) * p_wheel
    if mode == ABS_OFF:
        if slip > dump_level:
            return AbsStep(ABS_DUMP, dumped)
        return AbsStep(ABS_OFF, p_command)
    if mode == ABS_DUMP:
        # back below the dump level, or recovering fast enough (slip falling by more than
        # RECOVERY_RATE per second): stop releasing
        if slip_rate < 0.0 and (slip < dump_level or slip_rate < -RECOVERY_RATE):
            return AbsStep(ABS_HOLD, ceiling)
        if p_wheel <= ceiling + 0.5:  # released as far as asked and still not recovering
            return AbsStep(ABS_DUMP, 0.0 if slip > DEEP_SLIP else dumped)
        return AbsStep(ABS_DUMP, ceiling)
    if mode == ABS_HOLD:
        if slip > dump_level and slip_rate > 0.0:
            return AbsStep(ABS_DUMP, min(ceiling, dumped))
        if slip < reapply_ratio * slip_peak:
            return AbsStep(ABS_REAPPLY, ceiling)
        return AbsStep(ABS_HOLD, ceiling)
    # reapply
    if slip > dump_level:
        return AbsStep(ABS_DUMP, min(ceiling, dumped))
    ceiling += reapply_rate * dt
    if ceiling >= p_command:
        return AbsStep(ABS_OFF, p_command)
    return AbsStep(ABS_REAPPLY, ceiling)


@hot
def hydraulics_update(
    p: float, target: float, tau: float, build_rate: float, release_rate: float, p_max: float, dt: float
) -> float:
    """Wheel pressure after one step of the lagged, rate-limited hydraulics (bar)."""
    target = min(max(target, 0.0), p_max)
    rate = (target - p) / max(tau, dt)
    rate = min(max(rate, -release_rate), build_rate)
    p_new = p + rate * dt
    # never overshoot the target within a step
    if (p_new - target) * (p - target) < 0.0:
        p_new = target
    return min(max(p_new, 0.0), p_max)
