"""Powertrain: engine map, stepped gearbox, final drive, clutch and open differential.

Engine: net torque T_e = theta T_full(omega_e) - (1 - theta) T_drag(omega_e) for a
throttle theta in [0, 1], linear interpolation in the full-load and drag tables. An
active engine-torque limit T_lim (the ESP's, below 1e5 N m) gives
T_e = min(max(T_e, 0), T_lim): the drive is capped and the engine's drag covered by a
small throttle, so a limit of 0 means zero net torque, not engine braking (DESIGN §4.5).
Above the maximum engine speed the engine delivers only its drag (rev limiter).

Driveline: overall ratio i = i_gear i_final, efficiency eta on drive torque (drag
passes unchanged). Clutch engaged and omega_e = i omega_axle >= idle: the engine is
locked to the axle, torque i eta T_e, and its inertia J_e i^2 adds to the mean spin
mode of the driven wheels. Engaged below idle: the clutch slips at idle speed and
passes only drive torque (a launch). Neutral: no torque.

Open differential: both driven wheels get half the axle torque; the differential's
own inertia is neglected. Gears shift up above ``upshift_speed`` and down below
``downshift_speed`` (engine speed), instantly.

The compiled plant holds the engine maps and the gear ratios as fixed-size tuples
(:func:`fixed_table`, :func:`fixed_gears`), not arrays: an array in the plant tuple is
reference counted each step (numba cannot prune the counts across the step's control
flow), and these atomic operations cost about 7 % of a step. The functions here take
either form: a table of (x, y) rows, the last row repeated as padding (interpolation
holds the last value there anyway), and gear ratios with 0.0 past the top gear.
"""

from __future__ import annotations

from typing import NamedTuple

from ..config.vehicle import MAX_GEARS, MAX_MAP_ROWS
from ..jit import hot

LIMIT_ACTIVE = 1e5  # N m: a torque limit below this is an active ESP limit


class Drive(NamedTuple):
    """Result of :func:`driveline`."""

    axle_torque: float  # to the driven axle (both wheels together), N m
    engine_inertia: float  # J_e i^2 reflected to the axle while locked, else 0, kg m^2
    engine_torque: float  # net engine torque, N m
    engine_speed: float  # rad/s


def fixed_table(rows) -> tuple:
    """An engine map as ``MAX_MAP_ROWS`` (x, y) rows, the last row repeated."""
    rows = [(float(x), float(y)) for x, y in rows]
    if not 1 <= len(rows) <= MAX_MAP_ROWS:
        raise ValueError(f"an engine map needs 1 to {MAX_MAP_ROWS} rows, got {len(rows)}")
    return tuple(rows + [rows[-1]] * (MAX_MAP_ROWS - len(rows)))


def fixed_gears(ratios) -> tuple:
    """Gear ratios as ``MAX_GEARS`` floats, 0.0 past the top gear."""
    ratios = [float(r) for r in ratios]
    if not 1 <= len(ratios) <= MAX_GEARS:
        raise ValueError(f"a gearbox needs 1 to {MAX_GEARS} gears, got {len(ratios)}")
    return tuple(ratios + [0.0] * (MAX_GEARS - len(ratios)))


# inline (all step functions here): the maps and ratios are tuples, which a call would copy
@hot(inline=True)
def interpolate(table, x: float) -> float:
    """Linear interpolation in a table of (x, y) rows, held constant beyond its ends."""
    n = len(table)
    if x <= table[0][0]:
        return table[0][1]
    if x >= table[n - 1][0]:
        return table[n - 1][1]
    k = 0
    while table[k + 1][0] < x:
        k += 1
    w = (x - table[k][0]) / (table[k + 1][0] - table[k][0])
    return table[k][1] + w * (table[k + 1][1] - table[k][1])


@hot(inline=True)
def select_gear(gear: int, omega_axle: float, gears, final_drive: float, upshift: float, downshift: float) -> int:
    """Gear after the shift rules for the current axle speed (rad/s)."""
    omega_e = omega_axle * gears[gear - 1] * final_drive
    if omega_e > upshift and gear < len(gears) and gears[gear] > 0.0:
        return gear + 1
    if omega_e < downshift and gear > 1:
        return gear - 1
    return gear


def initial_gear(
    speed: float, rolling_radius: float, gears, final_drive: float, upshift: float, downshift: float
) -> int:
    """Highest gear whose engine speed at ``speed`` (m/s) lies in the upper part of the shift band."""
    omega_axle = speed / rolling_radius
    target = downshift + 0.4 * (upshift - downshift)
    for k in range(len(gears), 0, -1):  # a 0.0 ratio (padding) never reaches the target
        if omega_axle * gears[k - 1] * final_drive >= target:
            return k
    return 1


@hot(inline=True)
def engine_torque(throttle: float, omega_e: float, limit: float, full_load, drag, max_speed: float) -> float:
    """Net engine torque (N m) at ``omega_e`` (rad/s)."""
    drag_torque = interpolate(drag, omega_e)
    if omega_e >= max_speed:
        return -drag_torque
    theta = min(max(throttle, 0.0), 1.0)
    torque = theta * interpolate(full_load, omega_e) - (1.0 - theta) * drag_torque
    if limit < LIMIT_ACTIVE:  # the ESP limits: it also covers the drag (net torque >= 0)
        return min(max(torque, 0.0), limit)
    return torque


@hot(inline=True)
def driveline(
    throttle: float,
    clutch: float,
    limit: float,
    omega_axle: float,
    gear: int,
    gears,
    final_drive: float,
    efficiency: float,
    idle: float,
    max_speed: float,
    engine_inertia: float,
    full_load,
    drag,
) -> Drive:
    """Axle torque, reflected engine inertia, net engine torque and engine speed (:class:`Drive`)."""
    ratio = gears[gear - 1] * final_drive
    omega_e = omega_axle * ratio
    if clutch < 0.5:
        return Drive(0.0, 0.0, 0.0, idle)
    locked = omega_e >= idle
    # one call site: each inlined copy of the maps' interpolation costs compile time
    t_e = engine_torque(throttle, omega_e if locked else idle, limit, full_load, drag, max_speed)
    if locked:
        t_axle = t_e * ratio * (efficiency if t_e > 0.0 else 1.0)
        return Drive(t_axle, engine_inertia * ratio * ratio, t_e, omega_e)
    # slipping clutch at idle: drive torque only, no drag, no inertia coupling
    t_e = max(t_e, 0.0)
    return Drive(t_e * ratio * efficiency, 0.0, t_e, idle)
