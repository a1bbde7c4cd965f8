"""Execution of one specification: its cars, controller and table prepared once, then its maneuver
type (:mod:`esp_cli.maneuvers.registry`) runs it through :meth:`Context.single`, which simulates
one run (unless stored), computes its metrics and writes it to the store atomically.

Per specification, once: the simulated car (a Monte Carlo sample's), the nominal car the ESP is
calibrated on, the vehicle fingerprint and the desired-value table's digest for the run ids, and
the controller's parameters (stored in each run's ``config_json`` exactly as used).
"""

from __future__ import annotations

import json
import math
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from .. import __version__, metrics, sensors, store
from ..characteristics import single_track
from ..constants import NO_TORQUE_LIMIT_NM, PLANT_STEP_S
from ..contract import O_BETA_EST, O_FAULT, O_MU_EST, O_V_REF
from ..driver.path import DriverParams
from ..errors import InputError
from ..esp.controller import O_ACTIVE, O_BETA_DES, O_M, O_R_DES, controller_step
from ..esp.estimation import FAULT_REASONS
from ..esp.params import CarData, EspParamError, car_data, params_record
from ..esp.params import build_controller as build_esp
from ..esp.params import characteristic_speed as esp_characteristic_speed
from ..esp.reference import single_track_reference_series
from ..jit import compiled_aside
from ..maneuvers import registry
from ..maneuvers.setup import Setup, base
from ..simulate import STATUS_OK, STEER_PATH, EspLoop, controller_call, fresh, no_esp, run_loop
from ..vehicle import signals as s
from . import vehicles
from .ids import run_id
from .spec import RunSpec
from .stored import plan_keys, refresh_plan_keys
from .validate import check_fault_times, validate_spec  # noqa: F401 - validate_spec: its old home
from .vehicles import esp_section

if TYPE_CHECKING:  # pandas loads where a frame is built (frame_of): one run's start-up
    import pandas as pd

STABLE_BETA = math.radians(2.0)  # rad: the band of the stabilisation time
STABLE_YAW_ERROR = math.radians(3.0)  # rad/s


# Called with (row, already stored) as each run ends: the progress bar's tick (esp_cli.suites.backends).
on_run: Callable[[dict, bool], None] | None = None
# Called with a specification's true run count once its type knows it (a series after its SIS).
on_expect: Callable[[int], None] | None = None


def set_progress_hooks(run: Callable[[dict, bool], None] | None, expect: Callable[[int], None] | None) -> None:
    """Set (or, with None, clear) :data:`on_run` and :data:`on_expect` of this process."""
    global on_run, on_expect
    on_run, on_expect = run, expect


class RunResult:
    """One run: its runs row, its timeseries frame and whether it was in the store already.

    The frame is built when first read (:func:`frame_of` of the run's columns): a suite never
    reads it (the store writes the columns), and building it was 1.8 ms of a run's 40."""

    def __init__(
        self,
        row: dict,
        timeseries: pd.DataFrame | None = None,
        skipped: bool = False,
        columns: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        self.row, self.skipped = row, skipped
        self._frame, self._columns = timeseries, columns

    @property
    def timeseries(self) -> pd.DataFrame:
        if self._frame is None:
            if self._columns is None:
                import pandas as pd

                self._frame = pd.DataFrame()
            else:
                self._frame = frame_of(self._columns, self.row["run_id"])
        return self._frame

    def __repr__(self) -> str:
        row = self.row
        return f"RunResult(run_id={row.get('run_id')!r}, status={row.get('status')!r}, skipped={self.skipped})"


@dataclass
class Context:
    """One specification, prepared once (module docstring); maneuver types run it through
    :meth:`single`."""

    spec: RunSpec
    vehicle: object  # the simulated car (config.vehicle.Vehicle)
    plant: object  # its compiled plant
    esp_vehicle: object  # the car the ESP is calibrated on (the nominal one)
    esp_plant: object
    store_dir: Path | None
    force: bool
    vehicle_print: dict
    table_digest: str | None
    controller: EspLoop | None = None  # parameters and tables; records allocated per run
    esp_record: dict | None = None  # the controller's parameters as stored
    extra: dict = field(default_factory=dict)

    @property
    def maneuver(self):
        return self.spec.maneuver

    def expect(self, runs: int) -> None:
        """Tell the progress bar how many runs this specification makes in all."""
        if on_expect is not None:
            on_expect(runs)

    @property
    def car_print(self) -> dict:
        """The simulated car's fingerprint without its esp and sensors sections: what a run without
        ESP depends on (a type's cache key for what it finds on the car itself)."""
        return vehicles.without_esp(self.vehicle_print)

    def records_without_esp(self, setup: Setup) -> np.ndarray:
        """The sensor records of ``setup`` on the simulated car without ESP, at the maneuver's output
        rate, as the run of the variant none would record them; nothing is stored. For a type that
        finds an input on the car itself (the sine steer's amplitude), the same for every variant."""
        m = self.spec.maneuver
        out_every = max(1, int(round(1.0 / (m.metrics.output_rate * PLANT_STEP_S))))
        driver = driver_params(self.spec, self.vehicle, self.plant)
        records, _, _ = simulate_setup(self.plant, setup, m.road.mu, driver, out_every)
        return records

    def single(self, setup: Setup, details: dict, compute, frame: bool = True) -> RunResult:
        """Simulate one run (unless stored), compute metrics with ``compute(ts, status)``, store it.

        ``details`` are the run's own figures (amplitude, direction, series name ...): all but
        ``series`` enter its id. ``compute`` returns metrics (runs-row columns) and optionally
        ``annotations`` for the report (stored in ``config_json``, not as metrics). ``ts`` is the
        run's timeseries frame, a copy ``compute`` may edit; with ``frame=False`` its columns
        instead, a read-only mapping of name to read-only 1-D array that :mod:`esp_cli.metrics`
        reads as it reads a frame (``metrics.column``), and no frame is built (the built-in types:
        1.8 ms a run)."""
        spec = self.spec
        run = run_id(spec, {k: v for k, v in details.items() if k != "series"}, self.vehicle_print, self.table_digest)
        # A run is skipped only when stored whole: a row that does not read (a power cut without
        # ESP_STORE_SYNC) or a timeseries that is missing, truncated or another run's is run again.
        stored = None if self.store_dir is None or self.force else store.stored_run(self.store_dir, run)
        if stored is not None:
            if stored["status"] != "failed":  # a failed run is tried again
                refresh_plan_keys(self.store_dir, stored, spec)
                if on_run is not None:
                    on_run(stored, True)
                return RunResult(stored, skipped=True)
        check_fault_times(spec, setup.actuation.shape[0] * PLANT_STEP_S)
        driver = driver_params(spec, self.vehicle, self.plant)
        out_every = max(1, int(round(1.0 / (spec.maneuver.metrics.output_rate * PLANT_STEP_S))))
        config = {
            "maneuver": spec.maneuver.model_dump(mode="json"),
            "driver": driver._asdict(),
            "details": {k: v for k, v in details.items() if not isinstance(v, np.ndarray)},
            "plant_step_s": PLANT_STEP_S,
            "esp": self.esp_record,
            "kpi_columns": kpi_columns(spec.maneuver),
            "comparison": registry.get(spec.maneuver.type).comparison,
            "role": registry.get(spec.maneuver.type).role,
        }
        if spec.sample is not None:
            config["monte_carlo"] = {"sample": spec.sample, "vehicle": dict(spec.vehicle_overrides)}
        if spec.vehicle_overrides:  # the simulated car's changed fields, nested as in the file (the report's sweeps)
            config["vehicle"] = nested(spec.vehicle_overrides)
        config.update(plan_keys(spec))
        rows = (setup.actuation.shape[0] + out_every - 1) // out_every
        n_samples = setup.actuation.shape[0] // self.controller.every + 1 if self.controller else 0
        esp = (
            no_esp(rows)
            if self.controller is None
            else fresh(
                self.controller, rows, n_samples, spec.maneuver.sensor_seed, sensors.fault_array(spec.maneuver.faults)
            )
        )
        try:
            records, code, esp_records = simulate_setup(
                self.plant, setup, spec.maneuver.road.mu, driver, out_every, esp
            )
            columns = timeseries_columns(records, esp_records)
            ts = frame_of(columns, run) if frame else MappingProxyType(columns)
            # the figures every run has, read from the columns (the frame's own, unedited yet): no
            # pandas lookup per column; the maneuver type's compute gets the frame or the columns (frame=False)
            status = run_status(code, columns, setup)
            row = _row(spec, self.vehicle, run, status, details, config)
            row.update(metrics.general_metrics(columns))
            v_ch = esp.params.v_ch if esp.every > 0 else characteristic_speed(self.esp_vehicle, self.esp_plant)
            # judged against the nominal car's reference, for every variant alike
            row.update(esp_metrics(columns, self.esp_vehicle, self.esp_plant, v_ch))
            # how often, how long and how hard the ESP intervened (the simulated car's brakes)
            row.update(metrics.intervention_metrics(columns, self.vehicle.brakes.rear_pressure_ratio))
            computed = compute(ts, status)
            annotations = computed.pop("annotations", None)
            if annotations:
                config["annotations"] = annotations
                row["config_json"] = json.dumps(config, sort_keys=True, default=float)
            row.update(computed)
        except (ArithmeticError, ValueError, IndexError) as exc:  # a run that cannot be evaluated
            columns = timeseries_columns(np.zeros((0, s.N_SENSOR)))
            ts = None
            row = _row(spec, self.vehicle, run, "failed", details, config | {"error": str(exc)})
        if self.store_dir is not None:
            # the frame's columns, without pandas' lookups; the row keeps the file's size and sha256, so
            # that a change of the row alone (a series' verdict) can rewrite the row alone
            row.update(store.write_run(self.store_dir, row, columns))
        if on_run is not None:
            on_run(row, False)
        frame_now = ts if frame else None  # kept once: the frame, or the columns to build it from when read
        return RunResult(row, frame_now, columns=columns if frame_now is None else None)


# --------------------------------------------------------------------------- preparing a spec


def table_digest(spec: RunSpec) -> str | None:
    """sha256 of the desired-value table the redesigned ESP reads (calibrated first if missing),
    so that a recalibration is a new run, not a stale one; None for the other variants."""
    if spec.variant != "redesigned":
        return None
    from ..calibration import ensure_table, table_file

    vehicle = vehicles.vehicle_data_for(spec.vehicle_file)  # the nominal car, as controller_vehicle's
    ensure_table(spec.vehicle_file, vehicle)
    return vehicles.file_digest(table_file(spec.vehicle_file, vehicle))


# While a suite runs (:func:`shared_preparation`): what its specifications share, by _share_key (the
# same car, variant and esp overrides across maneuvers and grid points), the most recently used
# SHARED_MAX of them: a Monte Carlo suite has a key per sample and variant, 35-65 kB each (measured),
# so at most about 65 MB; with more keys than that per maneuver a suite rebuilds them (1-3 ms each)
_SHARED: OrderedDict | None = None
SHARED_MAX = 1024


@contextmanager
def shared_preparation() -> Iterator[None]:
    """Within it, :func:`prepare` builds the cars, the fingerprint, the table digest and the
    controller once per vehicle file, Monte Carlo sample, variant and esp overrides, not once per
    specification (a grid of 100 maneuvers on one car with 4 variants: 4 times, not 100). Inside,
    the vehicle and table files are not looked at again: a suite reads them at its start (its
    specifications' keys, :func:`esp_cli.suites.stored.spec_key`) and a file changed during it
    makes a new key next time. Worker processes forked inside inherit it (and what it holds)."""
    global _SHARED
    outer = _SHARED
    _SHARED = OrderedDict() if outer is None else outer
    try:
        yield
    finally:
        _SHARED = outer


def _share_key(spec: RunSpec) -> tuple | None:
    """What :func:`_shared_parts` depends on; None when it cannot be a key (an unhashable override)."""
    key = (str(spec.vehicle_file), spec.vehicle_overrides, spec.variant, spec.esp_overrides)
    try:
        hash(key)
    except TypeError:
        return None
    return key


def _shared_parts(spec: RunSpec) -> tuple:
    vehicle, plant = vehicles.vehicle_for(spec.vehicle_file, spec.vehicle_overrides)
    esp_vehicle, esp_plant = vehicles.controller_vehicle(spec.vehicle_file, spec.vehicle_overrides)
    fingerprint = vehicles.fingerprint(spec.vehicle_file, spec.vehicle_overrides)
    vehicle_print = vehicles.without_esp(fingerprint) if spec.variant == "none" else fingerprint
    controller, record = (None, None)
    if spec.variant != "none":
        controller, record = build_controller(spec, esp_vehicle, esp_plant, vehicle)
    return vehicle, plant, esp_vehicle, esp_plant, vehicle_print, table_digest(spec), controller, record


def prepare(spec: RunSpec, store_dir: Path | None, force: bool = False) -> Context:
    """Everything a specification's runs share, computed once (once per suite within
    :func:`shared_preparation`)."""
    shared = _SHARED  # read once: a warm-up thread may outlive the suite's context
    key = _share_key(spec) if shared is not None else None
    parts = shared.get(key) if key is not None else None
    if parts is None:
        parts = _shared_parts(spec)
        if key is not None:
            shared[key] = parts
            while len(shared) > SHARED_MAX:
                shared.popitem(last=False)
    elif key is not None:
        shared.move_to_end(key)
    vehicle, plant, esp_vehicle, esp_plant, vehicle_print, digest, controller, record = parts
    ctx = Context(spec, vehicle, plant, esp_vehicle, esp_plant, store_dir, force, vehicle_print, digest)
    ctx.controller, ctx.esp_record = controller, record
    return ctx


def warm_up(spec: RunSpec) -> bool:
    """Compile the step loop (the first run after an install, or after the cache was cleared) or
    load it from numba's on-disk cache, by simulating 10 ms of ``spec``'s car with its controller;
    nothing is stored. Every variant and maneuver runs the same compiled loop (one specialisation:
    the same argument types), so one warm-up serves a whole suite, and worker processes forked
    after it inherit the loop. Returns whether it compiled (False: loaded, or no JIT)."""
    stats = getattr(run_loop, "stats", None)  # absent with NUMBA_DISABLE_JIT=1
    before = sum(stats.cache_misses.values()) if stats is not None else 0
    # A cold compilation compiles the controller's step in a second process meanwhile (jit.compiled_aside),
    # started before the car is built (that compiles the tyre model here, ~3 s): the controller is
    # called with the types of an ESP that does nothing (no_esp: every variant's, 'none' too), known
    # before any car is.
    with compiled_aside(run_loop, controller_step, controller_call(no_esp(1)), early=True):
        ctx = prepare(spec, None)
        setup = base(ctx.plant, spec.maneuver, 0.01)
        rows = setup.actuation.shape[0]
        esp = no_esp(rows) if ctx.controller is None else fresh(ctx.controller, rows, rows)
        simulate_setup(ctx.plant, setup, spec.maneuver.road.mu, driver_params(spec, ctx.vehicle, ctx.plant), 1, esp)
    return stats is not None and sum(stats.cache_misses.values()) > before


def execute(spec: RunSpec, store_dir: Path | None, force: bool = False) -> list[RunResult]:
    """All runs of one spec (a series gives several), in order."""
    return registry.get(spec.maneuver.type).execute(prepare(spec, store_dir, force))


# --------------------------------------------------------------------------- driver and controller


def driver_params(spec: RunSpec, vehicle, plant) -> DriverParams:
    pf = spec.maneuver.driver.path_follower
    st = single_track(vehicle, plant)
    max_steer = pf.max_steer if pf and pf.max_steer is not None else vehicle.steering.max_steering_wheel_angle
    return DriverParams(
        preview_time=pf.preview if pf else 1.0,
        wheelbase=vehicle.geometry.wheelbase,
        understeer_gradient=max(st.understeer_gradient, 0.0),
        steer_ratio=vehicle.steering.ratio,
        rate_limit=pf.steer_rate_limit if pf else math.radians(1000.0),
        max_steer=max_steer,
    )


def car_data_of(vehicle, plant) -> CarData:
    """The car data the ESP is calibrated with: the vehicle file's data sheet, and the axle
    cornering stiffnesses and slip-angle relaxation lengths of its tyres at static load."""
    st = single_track(vehicle, plant)
    return car_data(vehicle, st.c_front, st.c_rear, plant.p.sigma_a_f, plant.p.sigma_a_r)


def characteristic_speed(vehicle, plant) -> float:
    """v_ch (m/s) of the reference the comparison metrics of a run without ESP are judged
    against: the controller's rule (:func:`esp_cli.esp.params.characteristic_speed`: the esp
    section's, else the car's single-track one), and for a car that does not understeer, where
    the controller refuses to run without a given v_ch, 1e3 m/s: no understeer limit on the
    reference (v_ch -> infinity), so that `none` still runs on such a car."""
    try:
        return esp_characteristic_speed(car_data_of(vehicle, plant), vehicle.esp)
    except EspParamError:
        return 1e3


def build_controller(spec: RunSpec, vehicle, plant, sensed_by) -> tuple[EspLoop, dict]:
    """The controller of the run's variant, built once per specification inside ``esp/`` from the
    nominal car's data, its esp section and the suite's overrides, with the sensors of the simulated
    car ``sensed_by`` (a Monte Carlo sample's); and the record of exactly the parameters it runs
    with (stored with each run)."""
    e = esp_section(vehicle.esp, spec.esp_overrides)
    table = None
    if spec.variant == "redesigned":
        from ..calibration import ensure_table

        table = ensure_table(spec.vehicle_file, vehicle)
    try:
        built = build_esp(car_data_of(vehicle, plant), e, spec.variant, PLANT_STEP_S, table)
    except EspParamError as exc:
        raise InputError(spec.vehicle_file, exc.field, exc.reason) from None
    sensor_params = sensors.sensor_params(sensed_by.sensors, built.params.sample_time)
    loop = fresh(
        no_esp()._replace(every=built.every, params=built.params, speeds=built.speeds, swas=built.swas,
                          r_table=built.r_table, beta_table=built.beta_table, est_params=built.estimator,
                          sensor_params=sensor_params),
        1, 1,
    )  # fmt: skip
    record = params_record(built.params)
    if e.signals == "estimated":  # what the estimator and the sensors ran with
        record["estimator"] = e.estimator.model_dump(mode="json")
        record["sensors"] = sensed_by.sensors.model_dump(mode="json")
    return loop, record


# --------------------------------------------------------------------------- one run


def simulate_setup(plant, setup: Setup, mu: float, driver: DriverParams, out_every: int, esp: EspLoop | None = None):
    n = setup.actuation.shape[0]
    rows = (n + out_every - 1) // out_every
    records = np.empty((rows, s.N_SENSOR))
    esp = esp if esp is not None else no_esp(rows)
    state = setup.state0.copy()
    count, status = run_loop(
        state,
        setup.actuation,
        setup.target_speed,
        setup.steer_mode,
        setup.path_x,
        setup.path_y,
        driver,
        plant,
        float(mu),
        setup.patches,
        PLANT_STEP_S,
        out_every,
        records,
        float(setup.stop_ay),
        esp,
    )
    return records[:count], status, esp.records[:count] if esp.every > 0 else None


_NO_ESP_SIGNALS = ("yaw_rate_des", "beta_des", "m_control", "v_ref", "beta_est", "mu_est", "esp_fault")


def timeseries_columns(records: np.ndarray, esp_records: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Sensor records (and the controller's outputs) as the store's timeseries columns (DESIGN.md
    §7) without ``run_id``, in :func:`to_timeseries`' order: name -> a contiguous, read-only 1-D
    array (read-only: the metrics see, and the store writes, the very numbers the loop recorded)."""
    signals = np.ascontiguousarray(np.asarray(records, dtype=np.float64).T)  # a contiguous row per signal
    columns = dict(zip(s.SENSOR_NAMES, signals, strict=True))
    limit = columns["engine_torque_limit"]
    columns["engine_torque_limit"] = np.where(limit >= NO_TORQUE_LIMIT_NM * 0.5, np.nan, limit)
    rows = signals.shape[1]
    if esp_records is None:  # no ESP in variant 'none'
        nan = np.full(rows, np.nan)
        for name in _NO_ESP_SIGNALS:
            columns[name] = nan
        columns["esp_active"] = np.zeros(rows, dtype=bool)
    else:
        outputs = np.ascontiguousarray(esp_records.T)
        for name, k in zip(
            _NO_ESP_SIGNALS, (O_R_DES, O_BETA_DES, O_M, O_V_REF, O_BETA_EST, O_MU_EST, O_FAULT), strict=True
        ):
            columns[name] = outputs[k]
        columns["esp_active"] = np.nan_to_num(outputs[O_ACTIVE]) > 0.5
    for values in columns.values():
        values.flags.writeable = False
    return columns


def frame_of(columns: dict[str, np.ndarray], run: str) -> pd.DataFrame:
    """The timeseries frame of :func:`timeseries_columns`' columns: ``run_id`` first, the columns
    copied (the columns are read-only, kept for the store; a maneuver type's ``compute`` may edit
    its frame in place; the copy costs nothing measurable beside the frame's construction).
    pandas loads here: a suite of built-in maneuver types never builds a frame (start-up)."""
    import pandas as pd

    rows = len(columns["t"])
    run_ids = pd.array(store.run_id_array(run, rows), dtype="str")
    return pd.DataFrame({"run_id": run_ids, **columns}, copy=True)


def to_timeseries(records: np.ndarray, run: str, esp_records: np.ndarray | None = None) -> pd.DataFrame:
    """Sensor records (and the controller's outputs) as the store's timeseries frame (DESIGN.md §7)."""
    return frame_of(timeseries_columns(records, esp_records), run)


def esp_metrics(ts: metrics.Trace, vehicle, plant, v_ch: float) -> dict:
    """Comparison figures of a run, the same for every variant (none included):
    ABS-active time (the ESP's activations, active time and pressure:
    :func:`esp_cli.metrics.intervention_metrics`), steering-wheel travel, peak control torque, lowest torque
    limit, and the stabilisation time: the last instant |beta| > 2 deg or the yaw rate is
    more than 3 deg/s off the single-track reference (DESIGN §4.1 at mu = 1); and the
    estimator's figures: the largest side-slip error |beta - beta_est| while the ESP is active
    (deg; with ``ideal`` signals only the sample's age, about 0.01 deg: beta_est is the value the
    controller read at its last sample, beta the plant's at the output instant) and
    ``fault_detected_s``, the time from the run's start (s, to the output rate's resolution) at
    which a sensor fault switched the ESP off, with its reason ``esp_fault``."""
    t = metrics.column(ts, "t")
    if t.size < 2:
        return {}
    dt = float(np.median(np.diff(t)))
    g = vehicle.geometry
    st = single_track(vehicle, plant)
    r_ref, _ = single_track_reference_series(
        np.ascontiguousarray(metrics.column(ts, "v"), dtype=float),
        np.ascontiguousarray(metrics.column(ts, "delta_sw"), dtype=float),
        1.0,
        vehicle.steering.ratio,
        g.wheelbase,
        g.cg_to_front_axle,
        g.cg_to_rear_axle,
        vehicle.masses.mass,
        st.c_rear,
        v_ch,
        0.8,
        0.02,
    )
    moving = metrics.column(ts, "v") > 2.0
    beta_off = np.abs(metrics.column(ts, "beta")) > STABLE_BETA
    outside = moving & (beta_off | (np.abs(metrics.column(ts, "yaw_rate") - r_ref) > STABLE_YAW_ERROR))
    # the four wheels' flags column by column: a frame of the four costs pandas 50 times as much
    abs_active = np.maximum.reduce([metrics.column(ts, f"abs_{w}") for w in ("fl", "fr", "rl", "rr")]) > 0.5
    limit = metrics.column(ts, "engine_torque_limit")
    m = metrics.column(ts, "m_control")
    active = metrics.column(ts, "esp_active") > 0.5  # a mask (the column is bool)
    error = np.abs(metrics.column(ts, "beta") - metrics.column(ts, "beta_est"))[active]
    code = np.nan_to_num(metrics.column(ts, "esp_fault"))
    faulted = np.flatnonzero(code > 0.5)
    return {
        "max_abs_beta_error_deg": math.degrees(float(np.nanmax(error))) if np.isfinite(error).any() else None,
        "fault_detected_s": float(t[faulted[0]] - t[0]) if faulted.size else None,
        "esp_fault": FAULT_REASONS[int(code[faulted[0]])] if faulted.size else None,
        "abs_active_s": float(abs_active.sum() * dt),
        "stabilisation_time_s": float(t[outside][-1] - t[0]) if outside.any() else 0.0,
        "swa_travel_deg": math.degrees(float(np.abs(np.diff(metrics.column(ts, "delta_sw"))).sum())),
        "max_abs_m_control_nm": float(np.nanmax(np.abs(m))) if np.isfinite(m).any() else None,
        "min_engine_torque_limit_nm": float(np.nanmin(limit)) if np.isfinite(limit).any() else None,
    }


#: The KPI columns a maneuver with ``metrics.false_activations`` adds to its type's: how often, how
#: long and how hard the ESP intervened (esp_cli.metrics.intervention_metrics).
INTERVENTION_COLUMNS = ("esp_activations", "esp_active_s", "max_esp_pressure_bar")


def kpi_columns(maneuver) -> list[str]:
    """The runs-row columns a run's KPI tables show (stored with it): its type's, and the ESP's
    interventions for a maneuver in which a good ESP stays silent (``metrics.false_activations``)."""
    columns = list(registry.kpi_columns(maneuver.type))
    if maneuver.metrics.false_activations:
        columns += [c for c in INTERVENTION_COLUMNS if c not in columns]
    return columns


def _row(spec: RunSpec, vehicle, run: str, status: str, details: dict, config: dict) -> dict:
    m = spec.maneuver
    return {
        "run_id": run,
        "suite": spec.suite,
        "maneuver": m.name,
        "maneuver_type": m.type,
        "vehicle": vehicle.name,
        "vehicle_file": str(spec.vehicle_file),
        "variant": spec.variant,
        "mu": m.road.mu,
        "speed_mps": m.speed,
        "status": status,
        "series": details.get("series"),
        "amplitude_deg": math.degrees(details["amplitude"]) if "amplitude" in details else None,
        "direction": details.get("direction"),
        "sample": spec.sample,
        "created_utc": datetime.now(UTC),
        "tool_version": __version__,
        "config_json": json.dumps(config, sort_keys=True, default=float),
    }


def run_status(status_code: int, ts: metrics.Trace, setup: Setup) -> str:
    """diverged, or DESIGN §4.6's spun/ok; open-loop runs without a path are judged by side
    slip alone (a J-turn or a circle turns the car on purpose)."""
    if status_code != STATUS_OK:
        return "diverged"
    has_path = setup.steer_mode == STEER_PATH or setup.heading is not None
    return metrics.status(ts, path_heading=setup.heading, heading_limit_deg=90.0 if has_path else math.inf)


def nested(overrides: tuple) -> dict:
    """((``masses.mass``, 1500.0), ...) as {"masses": {"mass": 1500.0}}."""
    out: dict = {}
    for path, value in overrides:
        *parents, leaf = str(path).split(".")
        node = out
        for name in parents:
            node = node.setdefault(name, {})
        node[leaf] = value
    return out


def spec_run_id(spec: RunSpec, details: dict) -> str:
    """The run id of one run of ``spec`` with ``details``, the fingerprint and the table digest
    looked up (calibrating a missing table, like a run would); :func:`run_id` itself is pure."""
    fingerprint = vehicles.fingerprint(spec.vehicle_file, spec.vehicle_overrides)
    vehicle_print = vehicles.without_esp(fingerprint) if spec.variant == "none" else fingerprint
    return run_id(spec, details, vehicle_print, table_digest(spec))
