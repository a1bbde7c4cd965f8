"""Our plant against the CommonRoad multi-body model on one open-loop 10 s maneuver.

Both models, in one process, drive the Ford Escort (CommonRoad parameter set 1; our
``vehicles/ford_escort.yaml`` is built from it) through the same open-loop input: 20 m/s,
1 s straight, a 0.5 Hz sine of 2 deg road-wheel angle for 8 s, faded in and out over 1 s
at each end, then 1 s straight. Printed: the median wall time of each over several runs,
ours after a warm-up call so compilation is excluded, and the ratio; each model's accuracy
against a fine-step reference of itself; and the two trajectories' figures side by side.
They are different models: the side-by-side figures show both and do not claim they agree.
Ours runs the bundled file as it is, on ``pac2002_chrono_sedan.tir`` (CommonRoad's tyre WITH its
load terms), while CommonRoad's tyre is load-linear; ``bench/commonroad_crosscheck.py`` compares
them like for like (the same load-linear tyre in both) on both CommonRoad cars, and prints the
bundled car's difference too.

CommonRoad (PyPI ``commonroad-vehicle-models``): ``vehicle_dynamics_mb`` with
``parameters_vehicle1`` and ``init_mb``, integrated with ``scipy.integrate.solve_ivp``.
Run: ``python bench/commonroad_compare.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import os
import platform
import statistics
import time

import numpy as np
import scipy
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from vehiclemodels.init_mb import init_mb
from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

from esp_cli.bundled import resolve_vehicle
from esp_cli.simulate import STATUS_OK, actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle

SPEED = 20.0  # m/s (72 km/h): a moderate road speed, well inside both models' range
DURATION = 10.0  # s, the maneuver asked for
AMPLITUDE = math.radians(2.0)  # road-wheel angle: about 0.3-0.6 g on the two models, below the tyre limit
FREQUENCY = 0.5  # Hz, the frequency of the usual sine-steer tests, near the yaw-response peak
STEER_START, STEER_END = 1.0, 9.0  # s: 1 s straight lets both initial states settle; 4 full periods
FADE = 1.0  # s of sin^2 fade at each end, so the steering rate is continuous (no kink for adaptive steps)
DT = 1e-3  # s, our plant's working step (DESIGN.md section 3)
DT_REF = 1e-4  # s, our reference: 10 x finer; a first-order method's error is then ~1/10 of DT's
DT_CHECK = 5e-5  # s, checks that our reference itself has converged
RECORD = 0.01  # s, both trajectories are compared on this grid (100 Hz, as the store keeps)
HOLD_TIME = 3.0  # s of straight running over which our constant throttle holds SPEED
# solve_ivp settings timed: scipy's default (RK45 at its default tolerances), LSODA (odeint's
# method, which the package's README example uses) and BDF (implicit, for the stiff tyre and
# suspension modes), all at scipy's default rtol 1e-3 / atol 1e-6
SETTINGS = (("RK45", 1e-3, 1e-6), ("LSODA", 1e-3, 1e-6), ("BDF", 1e-3, 1e-6))
REFERENCE = ("DOP853", 1e-10, 1e-10)  # 8th-order explicit at tight tolerances: CommonRoad's reference
REFERENCE_CHECK = ("Radau", 1e-10, 1e-10)  # an independent implicit method, to show the reference converged
TARGET_RATIO = 25.0  # the target: ours at least 25 x faster


def steer(t: float) -> tuple[float, float]:
    """Road-wheel angle (rad) and its rate (rad/s) at time ``t`` (s): the common input."""
    if t <= STEER_START or t >= STEER_END:
        return 0.0, 0.0
    w = 2.0 * math.pi * FREQUENCY
    tau = t - STEER_START
    edge = min(tau, STEER_END - t)
    if edge < FADE:
        env = math.sin(0.5 * math.pi * edge / FADE) ** 2
        env_rate = 0.5 * math.pi / FADE * math.sin(math.pi * edge / FADE) * (1.0 if tau < FADE else -1.0)
    else:
        env, env_rate = 1.0, 0.0
    return AMPLITUDE * math.sin(w * tau) * env, AMPLITUDE * (w * math.cos(w * tau) * env + math.sin(w * tau) * env_rate)


def _median_wall(fn, runs: int) -> tuple[float, float, float, object]:
    walls, out = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), min(walls), max(walls), out


# --- ours ------------------------------------------------------------------


class Ours:
    """Our plant on the Ford Escort with a constant throttle and the prescribed steering."""

    def __init__(self) -> None:
        _, self.plant = load_vehicle(resolve_vehicle("ford_escort"))
        self.x0 = initial_state(self.plant, SPEED)
        self.throttle = self._holding_throttle()

    def actuation(self, dt: float, duration: float = DURATION, steering: bool = True) -> np.ndarray:
        """One actuation row per plant step: throttle constant, steering-wheel angle = ratio x road-wheel angle."""
        n = int(round(duration / dt))
        act = actuation_array(n)
        act[:, s.THROTTLE] = self.throttle
        if steering:
            act[:, s.SWA] = self.plant.p.steer_ratio * np.array([steer(k * dt)[0] for k in range(n)])
        return act

    def _holding_throttle(self) -> float:
        """The constant throttle at which the car, straight, is back at SPEED after HOLD_TIME."""
        self.throttle = 0.0

        def speed_error(throttle: float) -> float:
            self.throttle = throttle
            _, state, _ = simulate(
                self.plant, self.x0, self.actuation(DT, HOLD_TIME, steering=False), DT, out_every=1000
            )
            return state[s.VX] - SPEED

        return brentq(speed_error, 0.0, 1.0, xtol=1e-6)  # 1e-6 of full throttle: far below any visible effect

    def run(self, act: np.ndarray, dt: float):
        """Records on the RECORD grid (t = 0 .. 10 s) as columns t, x, y, r, a_y, v; and the status."""
        every = int(round(RECORD / dt))
        rec, final, status = simulate(self.plant, self.x0, act, dt, out_every=every)
        last = np.array(
            [[final[s.TIME], final[s.X], final[s.Y], final[s.R], np.nan, math.hypot(final[s.VX], final[s.VY])]]
        )
        cols = rec[:, [s.S_T, s.S_X, s.S_Y, s.S_R, s.S_AY, s.S_V]]
        return np.vstack([cols, last]), status


# --- CommonRoad ------------------------------------------------------------


class CommonRoad:
    """CommonRoad's multi-body model, parameter set 1 (Ford Escort), integrated by solve_ivp."""

    def __init__(self) -> None:
        self.p = parameters_vehicle1()
        # position (0, 0), steering angle 0, speed SPEED, yaw 0, yaw rate 0, slip angle 0
        self.x0 = init_mb([0.0, 0.0, 0.0, SPEED, 0.0, 0.0, 0.0], self.p)
        self.t_eval = np.arange(int(round(DURATION / RECORD)) + 1) * RECORD

    def rhs(self, t: float, x: np.ndarray) -> list[float]:
        # inputs: steering-angle rate (the steering angle is their state x3) and zero
        # acceleration (no engine or brake torque: their model has no drag or rolling
        # resistance, so it coasts at SPEED apart from the tyres' cornering drag).
        # x.tolist(): Python floats run their pure-Python RHS twice as fast as numpy scalars,
        # and it keeps their in-place clamp of negative wheel speeds off the solver's array.
        return vehicle_dynamics_mb(x.tolist(), [steer(t)[1], 0.0], self.p)

    def solve(self, method: str, rtol: float, atol: float):
        return solve_ivp(self.rhs, (0.0, DURATION), self.x0, method=method, rtol=rtol, atol=atol, t_eval=self.t_eval)

    def table(self, sol) -> np.ndarray:
        """Columns t, x, y, r, a_y, v as for ours; a_y is the sprung mass's dv_y/dt + r v_x (body frame)."""
        y = sol.y
        ay = np.array([self.rhs(t, y[:, k])[10] + y[5, k] * y[3, k] for k, t in enumerate(sol.t)])
        return np.column_stack([sol.t, y[0], y[1], y[5], ay, np.hypot(y[3], y[10])])


# --- comparison ------------------------------------------------------------


def errors(a: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    """Max position error (m) and max yaw-rate error (deg/s) over the 10 s."""
    assert np.allclose(a[:, 0], ref[:, 0], atol=1e-6), "trajectories on different time grids"
    pos = np.hypot(a[:, 1] - ref[:, 1], a[:, 2] - ref[:, 2])
    return float(pos.max()), math.degrees(float(np.abs(a[:, 3] - ref[:, 3]).max()))


def figures(tab: np.ndarray) -> dict[str, float]:
    return {
        "final x (m)": tab[-1, 1],
        "final y (m)": tab[-1, 2],
        "final speed (m/s)": tab[-1, 5],
        "peak |yaw rate| (deg/s)": math.degrees(np.abs(tab[:, 3]).max()),
        "peak |a_y| (m/s^2)": float(np.nanmax(np.abs(tab[:, 4]))),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=7, help="timed runs of ours (median quoted)")
    parser.add_argument("--cr-runs", type=int, default=5, help="timed runs of each CommonRoad setting")
    args = parser.parse_args()

    print(
        f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"commonroad-vehicle-models {importlib.metadata.version('commonroad-vehicle-models')}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print(
        f"maneuver: {SPEED:.0f} m/s, {DURATION:.0f} s open loop; road-wheel angle {math.degrees(AMPLITUDE):.0f} deg "
        f"x sin(2 pi {FREQUENCY} Hz (t - {STEER_START:.0f} s)) from {STEER_START:.0f} to {STEER_END:.0f} s, "
        f"{FADE:.0f} s sin^2 fade at each end"
    )

    t0 = time.perf_counter()
    ours = Ours()
    act = ours.actuation(DT)
    ours.run(act, DT)  # warm-up: compilation or cache load
    warm = time.perf_counter() - t0
    print(
        f"ours: bundled ford_escort.yaml, semi-implicit Euler at {DT * 1e3:g} ms, steering-wheel angle = "
        f"{ours.plant.p.steer_ratio:g} x road-wheel angle; constant throttle {ours.throttle:.4f} (holds "
        f"{SPEED:.0f} m/s straight over {HOLD_TIME:.0f} s); warm-up incl. compilation or cache load {warm:.2f} s"
    )
    print(
        "CommonRoad: vehicle_dynamics_mb, parameters_vehicle1 (Ford Escort), init_mb; inputs steering-angle rate "
        "(analytic) and acceleration 0"
    )

    med, lo, hi, (tab_ours, status) = _median_wall(lambda: ours.run(act, DT), args.runs)
    assert status == STATUS_OK, "our plant diverged"
    print()
    print("wall time of the 10 s maneuver (median of runs; ours after the warm-up, compilation excluded)")
    print(
        f"  ours, {DT * 1e3:g} ms step, {args.runs} runs: {med * 1e3:8.2f} ms  (min {lo * 1e3:.2f}, max {hi * 1e3:.2f})"
    )

    cr = CommonRoad()
    cr_tabs, cr_walls = {}, {}
    for method, rtol, atol in SETTINGS:
        cmed, clo, chi, sol = _median_wall(lambda m=method, r=rtol, a=atol: cr.solve(m, r, a), args.cr_runs)
        assert sol.success, f"CommonRoad with {method} failed: {sol.message}"
        cr_tabs[method], cr_walls[method] = cr.table(sol), cmed
        print(
            f"  CommonRoad, solve_ivp {method:<5} rtol {rtol:g} atol {atol:g}, {args.cr_runs} runs: "
            f"{cmed * 1e3:8.1f} ms  (min {clo * 1e3:.1f}, max {chi * 1e3:.1f}; {sol.nfev} RHS calls)   "
            f"CommonRoad / ours = {cmed / med:.0f}x"
        )
    fastest = min(cr_walls, key=cr_walls.get)
    ratio = cr_walls[fastest] / med
    print(
        f"  speed ratio against the fastest CommonRoad setting ({fastest}): ours is {ratio:.0f}x faster  "
        f"[target >= {TARGET_RATIO:.0f}x: {'met' if ratio >= TARGET_RATIO else 'NOT met'}]"
    )

    # accuracy: each model against a fine-step reference of itself
    t0 = time.perf_counter()
    ref_ours, st1 = ours.run(ours.actuation(DT_REF), DT_REF)
    chk_ours, st2 = ours.run(ours.actuation(DT_CHECK), DT_CHECK)
    assert st1 == st2 == STATUS_OK, "our plant diverged at a fine step"
    ref_sol = cr.solve(*REFERENCE)
    chk_sol = cr.solve(*REFERENCE_CHECK)
    assert ref_sol.success and chk_sol.success, "CommonRoad reference failed"
    ref_cr, chk_cr = cr.table(ref_sol), cr.table(chk_sol)
    print()
    print(f"accuracy against a fine-step reference of itself, max over the 10 s ({time.perf_counter() - t0:.1f} s)")
    print(f"  {'':<58}{'position (m)':>14}{'yaw rate (deg/s)':>18}")
    e_pos, e_r = errors(tab_ours, ref_ours)
    print(f"  {f'ours {DT * 1e3:g} ms vs ours {DT_REF * 1e3:g} ms':<58}{e_pos:>14.2e}{e_r:>18.2e}")
    cr_err = {}
    for method, rtol, atol in SETTINGS:
        cr_err[method] = errors(cr_tabs[method], ref_cr)
        name = f"CommonRoad {method} {rtol:g}/{atol:g} vs {REFERENCE[0]} {REFERENCE[1]:g}/{REFERENCE[2]:g}"
        print(f"  {name:<58}{cr_err[method][0]:>14.2e}{cr_err[method][1]:>18.2e}")
    c_pos, c_r = errors(ref_ours, chk_ours)
    print(f"  {f'check: ours {DT_REF * 1e3:g} ms vs {DT_CHECK * 1e3:g} ms':<58}{c_pos:>14.2e}{c_r:>18.2e}")
    c_pos, c_r = errors(ref_cr, chk_cr)
    name = f"check: CommonRoad {REFERENCE[0]} vs {REFERENCE_CHECK[0]} {REFERENCE_CHECK[1]:g}/{REFERENCE_CHECK[2]:g}"
    print(f"  {name:<58}{c_pos:>14.2e}{c_r:>18.2e}")

    # the two trajectories side by side (different models: shown, not claimed to agree)
    print()
    print(
        f"trajectories, each at its reference ({DT_REF * 1e3:g} ms; {REFERENCE[0]}): different models, "
        "shown side by side, not expected to agree"
    )
    f_ours, f_cr = figures(ref_ours), figures(ref_cr)
    print(f"  {'':<26}{'ours':>10}{'CommonRoad MB':>16}")
    for key in f_ours:
        print(f"  {key:<26}{f_ours[key]:>10.2f}{f_cr[key]:>16.2f}")

    print()
    print("summary")
    print(
        f"  wall time, 10 s maneuver (medians): ours {med * 1e3:.1f} ms at {DT * 1e3:g} ms; CommonRoad MB "
        + ", ".join(f"{m} ({r:g}/{a:g}) {cr_walls[m]:.2f} s" for m, r, a in SETTINGS)
    )
    print(f"  ours is {ratio:.0f}x faster than the fastest ({fastest}) [target >= {TARGET_RATIO:.0f}x]")
    print(f"  ours at {DT * 1e3:g} ms: max position error {e_pos:.3f} m, max yaw-rate error {e_r:.3f} deg/s")
    for method, _, _ in SETTINGS:
        print(
            f"  CommonRoad {method}: max position error {cr_err[method][0]:.3f} m, "
            f"max yaw-rate error {cr_err[method][1]:.3f} deg/s"
        )


if __name__ == "__main__":
    main()
