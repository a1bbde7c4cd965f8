"""Time-stepping loops around the plant.

``run_loop`` drives the plant with an actuation history (one row per plant step),
optionally with the speed controller on the pedals and the preview driver on the
steering wheel, and records the sensor record every ``out_every`` steps. It stops early
when the state diverges (NaN/inf or a runaway speed) and reports that in its status,
so a diverging run is recorded, never silently written (the criterion is the plant's
:func:`~esp_cli.vehicle.plant.is_diverged`, re-exported here).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .constants import NO_TORQUE_LIMIT_NM, PLANT_STEP_S
from .contract import N_CHANNELS, N_MEAS
from .driver.path import DriverParams, preview_steer
from .driver.speed import speed_control
from .esp.controller import LIMIT_OFF, N_CTRL_OUT, ControllerParams, controller_step, new_state, new_work
from .esp.estimation import EstimatorParams, new_estimator_state
from .jit import hot
from .sensors import HOLD, N_FAULT_COLUMNS, N_PARAMS, measure, new_sensor_state, noise_array
from .vehicle import signals as s
from .vehicle.plant import is_diverged, plant_step

STATUS_OK = 0
STATUS_DIVERGED = 1
STEER_PRESCRIBED = 0
STEER_PATH = 1
_NO_PATH = (np.array([0.0, 1.0]), np.zeros(2))
_NO_DRIVER = DriverParams(1.0, 1.0, 0.0, 1.0, 1.0, 1.0)


@hot
def run_loop(
    state,
    actuation,
    target_speed,
    steer_mode,
    path_x,
    path_y,
    driver,
    plant,
    mu_default,
    patches,
    dt,
    out_every,
    records,
    stop_ay,
    esp,
):
    """Step ``actuation.shape[0]`` times; returns (rows recorded, status).

    Each step starts from the actuation row; where ``target_speed[k] >= 0`` (m/s) the
    speed controller sets throttle and driver pressure, and with ``steer_mode == 1``
    the preview driver steers along the path (path_x, path_y) with ``driver``'s
    parameters. ``esp`` is an :class:`EspLoop` (``every = 0``: no ESP): every ``every``
    plant steps the controller reads the latest sensor record and its ESP pressures,
    torque limit and yaw moment are held until its next sample (zero-order hold). Every
    ``out_every``-th sensor record is kept (with the controller's outputs in
    ``esp.records``). With ``estimated`` signals the controller reads the measured record the
    sensor models (:func:`esp_cli.sensors.measure`) make of the sensor record at each of its
    samples, never the record itself. The run ends early when |a_y| reaches ``stop_ay`` (m/s^2).
    """
    sensor = np.zeros(s.N_SENSOR)
    act = np.empty(s.N_ACT)
    esp_act = np.zeros(s.N_ACT)
    esp_act[s.TORQUE_LIMIT] = LIMIT_OFF
    esp_out = np.full(N_CTRL_OUT, np.nan)
    integral = 0.0
    swa = actuation[0, s.SWA]
    n_out = 0
    # the controller's arrays taken out of the tuple once: each attribute access of an array
    # is reference counted (two atomic operations) and numba does not prune them in the loop
    esp_state, esp_work, esp_records = esp.state, esp.work, esp.records
    speeds, swas, r_table, beta_table = esp.speeds, esp.swas, esp.r_table, esp.beta_table
    est_state, meas, view = esp.est_state, esp.meas, esp.est_view
    sensor_params, noise, faults = esp.sensor_params, esp.noise, esp.faults
    history, held, onset = esp.history, esp.held, esp.onset
    estimated = esp.every > 0 and esp.params.signals > 0.5
    n_sample = np.int64(0)  # not the literal 0: numba would compile measure() for Literal[int](0) as well
    # countdowns instead of k % every and k % out_every: an integer division each, every step
    to_sample = esp.every  # plant steps to the controller's next sample
    to_record = 0  # plant steps to the next kept record
    for k in range(actuation.shape[0]):
        for j in range(s.N_ACT):  # element copy: a row view would be reference counted too
            act[j] = actuation[k, j]
        v = math.sqrt(state[s.VX] ** 2 + state[s.VY] ** 2)
        if target_speed[k] >= 0.0:
            act[s.THROTTLE], act[s.P_DRIVER], integral = speed_control(target_speed[k], v, integral, dt)
        if steer_mode == STEER_PATH:
            swa = preview_steer(state[s.X], state[s.Y], state[s.PSI], v, swa, path_x, path_y, driver, dt)
            act[s.SWA] = swa
        if esp.every > 0:
            for i in range(4):
                act[s.P_ESP + i] = esp_act[s.P_ESP + i]
            act[s.TORQUE_LIMIT] = min(act[s.TORQUE_LIMIT], esp_act[s.TORQUE_LIMIT])
            act[s.M_EXT] = act[s.M_EXT] + esp_act[s.M_EXT]
        to_sample -= 1
        sample = esp.every > 0 and to_sample == 0  # (k + 1) % every == 0
        record = to_record == 0  # k % out_every == 0
        plant_step(state, act, plant, mu_default, patches, dt, sensor, sample or record)
        if sample:
            to_sample = esp.every
            if estimated:  # the car's sensors, at the controller's sample
                measure(sensor, n_sample, sensor_params, noise, faults, history, held, onset, meas)
            controller_step(
                esp_state, sensor, meas, esp.params, esp.est_params, est_state, speeds, swas, r_table, beta_table,
                esp_work, view, esp_act, esp_out,
            )  # fmt: skip
            n_sample += 1
        if record:
            to_record = out_every
            if n_out < records.shape[0]:
                # element by element: a slice assignment makes numba compile its shape-mismatch error
                # (string formatting, ~4 s of the first compilation, measured) for a case that cannot occur
                for j in range(sensor.shape[0]):
                    records[n_out, j] = sensor[j]
                if esp.every > 0:
                    for j in range(esp_out.shape[0]):
                        esp_records[n_out, j] = esp_out[j]
                n_out += 1
        to_record -= 1
        if is_diverged(state):
            return n_out, STATUS_DIVERGED
        if abs(sensor[s.S_AY]) >= stop_ay:  # end condition of SIS-type procedures
            return n_out, STATUS_OK
    return n_out, STATUS_OK


def controller_call(esp: EspLoop) -> tuple:
    """Arguments of the types :func:`run_loop` calls ``controller_step`` with, for ``esp``: for
    compiling the controller's step on its own (:func:`esp_cli.jit.compiled_aside`)."""
    esp_act = np.zeros(s.N_ACT)
    esp_act[s.TORQUE_LIMIT] = LIMIT_OFF
    return (
        esp.state, np.zeros(s.N_SENSOR), esp.meas, esp.params, esp.est_params, esp.est_state, esp.speeds, esp.swas,
        esp.r_table, esp.beta_table, esp.work, esp.est_view, esp_act, np.full(N_CTRL_OUT, np.nan),
    )  # fmt: skip


class EspLoop(NamedTuple):
    """What the step loop needs of the ESP: its parameters, state and recording arrays, and the
    car's sensors (their models' parameters, noise draws, faults and state; used with ``estimated``
    signals only). Per-run arrays are fresh for each run (:func:`fresh`)."""

    every: int  # plant steps per controller sample; 0: no ESP
    params: ControllerParams
    state: np.ndarray  # (N_CTRL,)
    speeds: np.ndarray  # table grid (dummy for the single-track variants)
    swas: np.ndarray
    r_table: np.ndarray
    beta_table: np.ndarray
    work: np.ndarray  # (6, 4) scratch
    records: np.ndarray  # (rows, N_CTRL_OUT)
    est_params: EstimatorParams
    est_state: np.ndarray  # (N_EST,)
    sensor_params: np.ndarray  # (N_CHANNELS, N_PARAMS), esp_cli.sensors
    noise: np.ndarray  # (samples, N_CHANNELS) standard normals
    faults: np.ndarray  # (n_faults, N_FAULT_COLUMNS)
    history: np.ndarray  # the sensor models' state, esp_cli.sensors.new_sensor_state
    held: np.ndarray
    onset: np.ndarray
    meas: np.ndarray  # (N_MEAS,) the measured record
    est_view: np.ndarray  # (N_SENSOR,) the estimator's view in the sensor record's layout


def fresh(loop: EspLoop, rows: int, n_samples: int, seed: int = 0, faults: np.ndarray | None = None) -> EspLoop:
    """``loop`` with every per-run array new: controller and estimator state, scratch, ``rows``
    output rows, the sensor models' state, ``n_samples`` noise draws of ``seed`` and ``faults``.
    With ``ideal`` signals the sensor models never run, so no noise is drawn (a zero row)."""
    faults = np.zeros((0, N_FAULT_COLUMNS)) if faults is None else np.ascontiguousarray(faults, dtype=np.float64)
    history, held, onset = new_sensor_state(loop.sensor_params, faults.shape[0])
    estimated = loop.every > 0 and loop.params.signals > 0.5  # as run_loop decides
    noise = noise_array(seed, max(n_samples, 1)) if estimated else np.zeros((1, N_CHANNELS))
    return loop._replace(
        state=new_state(),
        work=new_work(),
        records=np.full((rows, N_CTRL_OUT), np.nan),
        est_state=new_estimator_state(),
        noise=noise,
        faults=faults,
        history=history,
        held=held,
        onset=onset,
        meas=np.full(N_MEAS, np.nan),
        est_view=np.zeros(s.N_SENSOR),
    )


def no_esp(rows: int = 1) -> EspLoop:
    """An EspLoop that does nothing (variant 'none')."""
    params = ControllerParams(*([0.0] * len(ControllerParams._fields)))
    grid = np.array([0.0, 1.0])
    sensor_params = np.zeros((N_CHANNELS, N_PARAMS))
    sensor_params[:, HOLD] = 1.0
    history, held, onset = new_sensor_state(sensor_params, 0)
    return EspLoop(
        0,
        params,
        new_state(),
        grid,
        grid,
        np.zeros((2, 2)),
        np.zeros((2, 2)),
        np.zeros((6, 4)),
        np.zeros((rows, N_CTRL_OUT)),
        EstimatorParams(*([0.0] * len(EstimatorParams._fields))),
        new_estimator_state(),
        sensor_params,
        np.zeros((1, N_CHANNELS)),
        np.zeros((0, N_FAULT_COLUMNS)),
        history,
        held,
        onset,
        np.zeros(N_MEAS),
        np.zeros(s.N_SENSOR),
    )


def actuation_array(n_steps: int, torque_limit: float = NO_TORQUE_LIMIT_NM) -> np.ndarray:
    """A (n_steps, N_ACT) actuation history: no input, clutch engaged, no torque limit."""
    act = np.zeros((n_steps, s.N_ACT))
    act[:, s.TORQUE_LIMIT] = torque_limit
    act[:, s.CLUTCH] = 1.0
    return act


def simulate(
    plant,
    state0: np.ndarray,
    actuation: np.ndarray,
    dt: float = PLANT_STEP_S,
    mu: float = 1.0,
    patches: np.ndarray | None = None,
    out_every: int = 1,
    target_speed: np.ndarray | float | None = None,
):
    """Run from a copy of ``state0``; returns (records, final state, status).

    ``target_speed`` (m/s, scalar or one per step; negative = off) hands throttle and
    brake pedal to the speed controller.
    """
    state = state0.copy()
    if patches is None:
        patches = np.zeros((0, 5))
    n_rows = (actuation.shape[0] + out_every - 1) // out_every
    records = np.empty((n_rows, s.N_SENSOR))
    speed = -1.0 if target_speed is None else target_speed
    target = np.broadcast_to(np.asarray(speed, dtype=np.float64), (actuation.shape[0],)).copy()
    n, status = run_loop(
        state,
        actuation,
        target,
        STEER_PRESCRIBED,
        *_NO_PATH,
        _NO_DRIVER,
        plant,
        float(mu),
        patches,
        float(dt),
        int(out_every),
        records,
        math.inf,
        no_esp(),
    )
    return records[:n], state, status
