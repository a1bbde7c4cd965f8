"""ISO 7401 step-steer characteristic values of the bundled cars at 80 km/h and 4 m/s^2.

Two tables, every value from the plant through :func:`esp_cli.metrics.step_steer_metrics`
(ISO 7401 step input, STANDARDS.md §3: t = 0 at t50, the instant SWA reaches half its final
value; T_R = t(0.9 y_ss) - t50; T_P = t(y_max) - t50; overshoot (y_max - y_ss) / y_ss;
TB = T_P * beta_ss; steady values the mean of the record's last second):

1. **bundled maneuver** — ``maneuvers/step_steer_iso7401.yaml`` as ``esp run`` runs it (into
   a temporary store, 100 Hz records): the SWA that gives 4 m/s^2 on the *linear*
   single-track model, the speed controller engaged at t = 0 from an empty integral, the step
   at 1 s.
2. **ISO conditions** — the same 0.15 s ramp with the speed settled first (20 s of the speed
   controller at 80 km/h before the step, so v stays within a few 0.1 km/h of 80) and the
   SWA trimmed until the *plant's* steady a_y is 4.00 m/s^2 (ISO 7401 sets the level by the
   steady lateral acceleration), 1 kHz records.

The columns also give the speed at t50 and over the steady window and the steady a_y, which
is where the two tables differ. TB is printed in s·deg (the unit of the literature) and the
store's s·rad. Run: ``python bench/iso7401_characteristics.py`` (about 20 s).
"""

from __future__ import annotations

import math
import os
import platform
import tempfile
import time

import numpy as np
import pandas as pd

from esp_cli import api
from esp_cli.bundled import resolve_vehicle
from esp_cli.characteristics import single_track
from esp_cli.maneuvers.signals import ramp_step
from esp_cli.metrics import step_steer_metrics
from esp_cli.simulate import STATUS_OK, actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle

VEHICLES = ("bmw_530i_e60", "ford_escort", "vw_vanagon")
SPEED = 80 / 3.6  # m/s [ISO 7401 test speed, 80 km/h usual]
AY_TARGET = 4.0  # m/s^2 [ISO 7401 steady level, STANDARDS §3]
RAMP = 0.15  # s, the bundled maneuver's ramp (STANDARDS: ramp <= 0.15 s)
SETTLE = 20.0  # s of speed control before the step: the PI hold settles to ~0.02 km/h by then
AFTER = 6.0  # s recorded after the step start, as the bundled maneuver
DT = 1e-3  # s
TRIM_ITERATIONS = 4  # SWA *= 4 / a_y,ss: a_y is nearly proportional to SWA here, 4 passes reach < 0.1 %


def _row(name: str, m: dict, ts: pd.DataFrame) -> dict:
    """One table row: the metrics, and the speed and a_y the run actually had."""
    t = ts["t"].to_numpy()
    swa = np.abs(ts["delta_sw"].to_numpy())
    steady = t >= t[-1] - 1.0
    t50 = float(t[np.argmax(swa >= 0.5 * swa[steady].mean())])
    v = ts["v"].to_numpy() * 3.6
    return {
        "vehicle": name,
        "SWA deg": math.degrees(float(swa[steady].mean())),
        "v(t50) km/h": float(np.interp(t50, t, v)),
        "v_ss km/h": float(v[steady].mean()),
        "a_y,ss": float(np.abs(ts["ay"].to_numpy()[steady]).mean()),
        "T_R yaw s": m["t_response_s"],
        "T_P yaw s": m["t_peak_s"],
        "overshoot %": 100.0 * m["overshoot"],
        "T_R a_y s": m["ay_t_response_s"],
        "TB s·deg": math.degrees(m["tb_factor"]),
        "TB s·rad": m["tb_factor"],
    }


def bundled_maneuver(store: str) -> list[dict]:
    """Table 1: the bundled maneuver as ``esp run step_steer_iso7401 --vehicle V`` runs it."""
    rows = []
    for name in VEHICLES:
        runs = api.run("step_steer_iso7401", vehicle=name, store=store)
        run = runs.iloc[0]
        ts = api.read_store(store).timeseries(run["run_id"])
        metrics = {k: float(run[k]) for k in ("t_response_s", "t_peak_s", "overshoot", "ay_t_response_s", "tb_factor")}
        rows.append(_row(name, metrics, ts))
    return rows


def iso_run(plant, swa_final: float) -> pd.DataFrame:
    """SETTLE s of speed control at SPEED, then the ramp to ``swa_final`` (rad); records from 1 s before the step."""
    n = int(round((SETTLE + AFTER) / DT))
    t = np.arange(n) * DT
    act = actuation_array(n)
    act[:, s.SWA] = ramp_step(t, swa_final, SETTLE, RAMP)
    rec, _, status = simulate(plant, initial_state(plant, SPEED), act, DT, target_speed=SPEED)
    if status != STATUS_OK:
        raise RuntimeError("step steer diverged")
    keep = t >= SETTLE - 1.0
    cols = {"t": t, "delta_sw": act[:, s.SWA], "yaw_rate": rec[:, s.S_R], "ay": rec[:, s.S_AY]}
    cols.update(beta=rec[:, s.S_BETA], v=rec[:, s.S_V])
    return pd.DataFrame({k: c[keep] for k, c in cols.items()})


def iso_conditions() -> list[dict]:
    """Table 2: speed settled before the step, SWA trimmed to a steady a_y of 4.00 m/s^2 on the plant."""
    rows = []
    for name in VEHICLES:
        vehicle, plant = load_vehicle(resolve_vehicle(name))
        st = single_track(vehicle, plant)
        swa = AY_TARGET / (SPEED * st.yaw_rate_gain(SPEED)) * plant.p.steer_ratio
        for _ in range(TRIM_ITERATIONS):
            ts = iso_run(plant, swa)
            ay_ss = float(ts["ay"].to_numpy()[ts["t"].to_numpy() >= ts["t"].iloc[-1] - 1.0].mean())
            swa *= AY_TARGET / ay_ss
        ts = iso_run(plant, swa)
        rows.append(_row(name, step_steer_metrics(ts), ts))
    return rows


_DIGITS = {"SWA deg": "{:.2f}", "v(t50) km/h": "{:.2f}", "v_ss km/h": "{:.2f}"}
_DIGITS.update({"overshoot %": "{:.1f}", "TB s·rad": "{:.4f}"})  # the rest to 3 decimals


def _print(title: str, rows: list[dict]) -> None:
    print(title)
    frame = pd.DataFrame(rows).set_index("vehicle")
    print(frame.to_string(formatters={c: _DIGITS.get(c, "{:.3f}").format for c in frame.columns}))
    print()


def main() -> None:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as store:
        bundled = bundled_maneuver(store)
    iso = iso_conditions()
    print(
        f"machine: {platform.machine()} {os.cpu_count()} cores, python {platform.python_version()}, "
        f"load average {os.getloadavg()[0]:.1f}"
    )
    print("ISO 7401 step steer, 80 km/h, a 0.15 s SWA ramp; times from t50 (50 % SWA)\n")
    _print("1. bundled maneuver (esp run step_steer_iso7401): SWA from the linear model's gain", bundled)
    _print("2. ISO conditions: speed settled 20 s before the step, SWA trimmed to a_y,ss = 4.00 m/s^2", iso)
    print(f"wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
