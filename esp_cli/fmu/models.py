"""The FMUs' numerics: the project's plant and ESP stepped from Python, one communication step at a time.

No second copy of either model: :class:`PlantModel` steps the plant through
:func:`esp_cli.simulate.run_loop` (without ESP and without driver, the actuation held over the
step: the same compiled :func:`~esp_cli.vehicle.plant.plant_step` the in-process runs execute) and
reads the car's sensors with :func:`esp_cli.sensors.measure`; :class:`EspModel` builds the
controller with :func:`esp_cli.esp.params.build_controller` from the vehicle file's car data
(:func:`esp_cli.suites.execute.car_data_of`) and samples it with
:func:`esp_cli.esp.controller.controller_step`. The FMI shell (:mod:`esp_cli.fmu.slave`) owns the
variables and the timing rules; this module knows nothing of FMI.

The compiled functions are called through their entry points for the argument types of the
first call (:func:`compiled`): numba's dispatcher types every argument on every call (the plant's
parameter tuple holds 349 numbers), 56 us per call against 17 us through the entry point on
the bench machine, against 1 us for the plant step itself.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .. import contract as rec
from ..constants import PLANT_STEP_S
from ..errors import InputError

NOISE_CHUNK = 4096  # sensor noise rows drawn at a time (20 s at 5 ms); the stream continues seamlessly
STEP_TOL_S = 1e-9  # a communication step within this of a whole number of plant steps is that number
_LOCATION = re.compile(r",? ?\(line \d+(?:, column \d+)?\)")  # a schema message's place in the file


def preload() -> None:
    """Import what the models use, in the host, before an FMU of this package is instantiated.

    Measured with fmpy 0.3.32 and pythonfmu 0.7.0 (issue 18's review and its fix): when these
    packages are imported after an FMU's library was loaded, processes abort at exit with a
    corrupted C heap (glibc detects it in scipy's libgfortran exit handler, after the simulation
    ran to its end): ``fmpy simulate`` of the estimated ESP FMU 5 of 5, of the plant FMU 0 of 10;
    with this called first (a Python host before loading the FMUs, :class:`esp_cli.fmu.cosim.Slave`
    does; fmpy's command line through a ``sitecustomize.py`` that calls it) 0 of 5 and 0 of 10. Not
    the cause: pythonfmu's reference to the script's namespace (balanced, see the script's
    comment), the FMI calls (a process that only loads the library, then imports these, aborts
    too). A non-Python host (Python started by the FMU's wrapper) still aborts at exit whenever
    numba-compiled code has run, with this preloaded by ``sitecustomize.py`` or not (3 of 3;
    ``NUMBA_DISABLE_JIT=1``: 0 of 2), and so does a trivial pythonfmu FMU without this package
    that compiles and calls one numba function (3 of 3): pythonfmu 0.7 with numba in a non-Python
    host, not solved here."""
    from .. import desired_table, sensors, simulate  # noqa: F401
    from ..config import loader, vehicle  # noqa: F401
    from ..esp import controller, estimation, params  # noqa: F401
    from ..suites import execute  # noqa: F401
    from ..vehicle import model  # noqa: F401
    from . import layout  # noqa: F401


class ModelError(Exception):
    """A request the model refuses: the message names the variable (or the step) and why."""


def compiled(dispatcher, *args):
    """``dispatcher``'s compiled entry point for the types of ``args`` (compiled, or loaded from
    numba's cache, now); the function itself where numba is off (``NUMBA_DISABLE_JIT=1``). Later
    calls must pass arguments of the same types."""
    compile_ = getattr(dispatcher, "compile", None)
    if compile_ is None:
        return dispatcher
    return compile_(tuple(dispatcher.typeof_pyval(a) for a in args))


def plant_steps(h: float, what: str = "the plant's communication step") -> int:
    """Whole plant steps in ``h`` s (>= 1); ModelError otherwise."""
    n = int(round(h / PLANT_STEP_S))
    if n < 1 or abs(n * PLANT_STEP_S - h) > STEP_TOL_S:
        raise ModelError(
            f"{what} {h * 1e3:.6g} ms is not a whole number of plant steps of {PLANT_STEP_S * 1e3:g} ms "
            "(the plant integrates at a fixed step)"
        )
    return n


def _vehicle(vehicle_file: Path):
    from ..vehicle.model import load_vehicle

    return load_vehicle(vehicle_file)


def _file_value(esp: dict, name: str, default):
    """The vehicle file's ``esp.name`` in the FMU parameter's form (an optional figure left out: 0)."""
    value = esp.get(name, default)
    return 0.0 if value is None and name in ("characteristic_speed", "m_sat") else value


class PlantModel:
    """The vehicle plant with its ABS, powertrain and sensors, from a vehicle file.

    :meth:`start` puts it in straight-ahead steady rolling (:func:`esp_cli.vehicle.model.initial_state`)
    and publishes the record at t0; :meth:`step` advances ``n`` plant steps with the actuation held.
    ``sensor`` is the last published sensor record, ``state`` the plant's state (the pose at the
    communication point), ``measured`` the car's sensors' last reading (sampled every ESP sample)."""

    def __init__(self, vehicle_file: Path) -> None:
        from ..simulate import no_esp

        self.vehicle, self.plant = _vehicle(vehicle_file)
        self._no_esp = no_esp(1)  # run_loop without controller and without driver: the plant alone
        self._no_path = (np.array([0.0, 1.0]), np.zeros(2))
        self._patches = np.zeros((0, 5))  # a uniform road
        self._buffers: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._loop = None
        self.sensor = np.zeros(rec.N_SENSOR)
        self.measured = np.full(rec.N_MEAS, np.nan)

    def start(
        self,
        v0: float,
        x0: float,
        y0: float,
        psi0: float,
        mu: float,
        seed: int,
        sample_time: float,
        actuation: np.ndarray,
        t0: float = 0.0,
    ) -> None:
        """Initial state at time ``t0`` (s), sensor models, and the record at t0 (published by
        stepping a copy once)."""
        from ..config.sensors import timing_errors
        from ..esp.params import EspParamError, sample_steps
        from ..sensors import NOISE, measure, new_sensor_state, sensor_params
        from ..vehicle.model import initial_state

        for name, value in (("v0", v0), ("x0", x0), ("y0", y0), ("psi0", psi0), ("mu", mu), ("start time", t0)):
            if not math.isfinite(value):
                raise ModelError(f"{name}: {value} is not a finite number")
        if seed < 0:
            raise ModelError(
                f"sensor_seed: {seed} is negative: it seeds numpy's random generator (default_rng), which takes "
                "a non-negative integer"
            )
        if v0 < 0.0:
            raise ModelError(f"v0: {v0:g} m/s: the plant starts at rest or rolling forward (v0 >= 0)")
        self.check_mu(mu)
        try:
            self.every = sample_steps(sample_time)
        except EspParamError as exc:
            raise ModelError(f"esp_sample_time: {exc.reason}") from None
        problem = timing_errors(self.vehicle.sensors, sample_time)
        if problem:
            raise ModelError(f"esp_sample_time: {sample_time * 1e3:g} ms does not fit the car's sensors: {problem}")
        self.state = initial_state(self.plant, v0, x=x0, y=y0, psi=psi0)
        self.state[_state_slot("TIME")] = t0  # the importer's start time (setupExperiment)
        self.params = sensor_params(self.vehicle.sensors, sample_time)
        self.history, self.held, self.onset = new_sensor_state(self.params, 0)
        self.faults = np.zeros((0, self.params.shape[1]))
        self._rng = np.random.default_rng(int(seed))
        self.noise = self._rng.standard_normal((NOISE_CHUNK, rec.N_CHANNELS))
        self.steps = 0
        self.samples = 0
        self._measure = compiled(
            measure,
            self.sensor,
            0,
            self.params,
            self.noise,
            self.faults,
            self.history,
            self.held,
            self.onset,
            self.measured,
        )
        # t0: the record a step from here publishes (its values are those at t0), on a copy
        saved = self.state.copy()
        self.step(actuation, 1, mu, sample=False)
        self.state, self.steps = saved, 0
        # ... and the sensors' noise-free reading of it (no message has arrived yet at t0)
        quiet = self.params.copy()
        quiet[:, NOISE] = 0.0
        history, held, onset = new_sensor_state(quiet, 0)
        self._measure(self.sensor, 0, quiet, self.noise, self.faults, history, held, onset, self.measured)

    def check_mu(self, mu: float) -> None:
        if not (math.isfinite(mu) and 0.0 < mu <= 2.0):
            raise ModelError(f"mu: {mu:g} is not a road friction coefficient (0 < mu <= 2)")

    def step(self, actuation: np.ndarray, n: int, mu: float, sample: bool = True) -> None:
        """``n`` plant steps with the actuation record ``actuation`` (N_ACT) held; the car's sensors
        read at every ESP sample instant among them. ModelError when the plant diverges."""
        from ..simulate import _NO_DRIVER, STATUS_OK, STEER_PRESCRIBED, run_loop

        buffers = self._buffers.get(n)
        if buffers is None:  # per step count, so that the loop's arrays keep their types
            buffers = self._buffers[n] = (np.empty((n, rec.N_SENSOR)), np.empty((n, rec.N_ACT)), np.full(n, -1.0))
        records, acts, target = buffers
        acts[:] = actuation
        args = (
            self.state,
            acts,
            target,
            STEER_PRESCRIBED,
            *self._no_path,
            _NO_DRIVER,
            self.plant,
            float(mu),
            self._patches,
            PLANT_STEP_S,
            1,
            records,
            math.inf,
            self._no_esp,
        )
        if self._loop is None:
            self._loop = compiled(run_loop, *args)
        count, status = self._loop(*args)
        for j in range(count):
            self.steps += 1
            if sample and self.steps % self.every == 0:  # an ESP sample instant: the sensors deliver
                if self.samples >= self.noise.shape[0]:
                    self.noise = np.concatenate([self.noise, self._rng.standard_normal((NOISE_CHUNK, rec.N_CHANNELS))])
                self.sensor[:] = records[j]
                self._measure(
                    self.sensor,
                    self.samples,
                    self.params,
                    self.noise,
                    self.faults,
                    self.history,
                    self.held,
                    self.onset,
                    self.measured,
                )
                self.samples += 1
        if count:
            self.sensor[:] = records[count - 1]
        if status != STATUS_OK:
            raise ModelError(
                f"the plant diverged at t = {self.state[_state_slot('TIME')]:.4f} s (NaN/inf or a runaway speed): "
                "no car state to continue from"
            )


def _state_slot(name: str) -> int:
    from ..vehicle import signals

    return getattr(signals, name)


class EspModel:
    """The ESP of one variant for a vehicle file, its parameters overridable (:meth:`configure`).

    :meth:`sample` computes one controller sample from the committed controller state into
    scratch copies (so that it may be computed again with other inputs at the same instant);
    :meth:`commit` makes it the state the next sample starts from."""

    def __init__(self, vehicle_file: Path, table_file: Path | None, variant: str, signals: str) -> None:
        from ..suites.execute import car_data_of

        self.vehicle_file = Path(vehicle_file)
        self.vehicle, plant = _vehicle(self.vehicle_file)
        self.car = car_data_of(self.vehicle, plant)
        self.variant, self.signals = variant, signals
        self.table = None
        if variant == "redesigned":
            from ..desired_table import load_for_vehicle

            self.table = load_for_vehicle(Path(table_file), self.vehicle_file, self.vehicle)

    def esp_section(self, values: dict[str, object]):
        """The vehicle file's ``esp:`` section with ``values`` (FMU parameter name -> value) set,
        validated by the vehicle schema (its rules and bounds); ModelError naming the parameter."""
        from ..config.loader import validate
        from ..config.vehicle import Vehicle

        esp = self.vehicle.esp.model_dump(mode="python")
        esp["signals"] = self.signals
        for name, value in values.items():
            field = name.removeprefix("esp.")
            if field == "engine_cut":
                others = [v for v in esp["engine_cut_variants"] if v != self.variant]
                esp["engine_cut_variants"] = others + ([self.variant] if value else [])
            elif field in ("characteristic_speed", "m_sat"):
                esp[field] = None if value == 0.0 else value
            elif field.startswith("estimator."):
                esp["estimator"][field.removeprefix("estimator.")] = value
            else:
                esp[field] = value
        data = self.vehicle.model_dump(mode="python")
        data["esp"] = esp
        try:
            return validate(Vehicle, data, self.vehicle_file).esp
        except InputError as exc:
            # the line and column point into the FMU's own copy of the vehicle file: of no use for a
            # value the importer set, so the message says where it came from instead
            file_esp = self.vehicle.esp.model_dump(mode="python")
            lines = []
            for field, reason in ((exc.field, exc.reason), *exc.more):
                reason = _LOCATION.sub("", reason)
                name = (field or "").removeprefix("esp.")
                changed = [
                    n for n, value in values.items() if _file_value(file_esp, n.removeprefix("esp."), value) != value
                ]
                through_fmi = any(n.removeprefix("esp.") == name or (not name and n in reason) for n in changed)
                lines.append(f"{field or 'esp'}: {reason}" + (" (set through FMI)" if through_fmi else ""))
            raise ModelError("; ".join(lines)) from None

    def configure(self, values: dict[str, object]) -> None:
        """Build the controller's parameters from the esp section with ``values`` set (the state stays)."""
        from ..esp.params import EspParamError
        from ..esp.params import build_controller as build_esp

        try:
            built = build_esp(self.car, self.esp_section(values), self.variant, PLANT_STEP_S, self.table)
        except EspParamError as exc:
            raise ModelError(f"{exc.field}: {exc.reason}") from None
        self.every, self.params, self.est_params = built.every, built.params, built.estimator
        self.tables = (built.speeds, built.swas, built.r_table, built.beta_table)
        self.sample_time = built.params.sample_time

    def reset(self) -> None:
        """A fresh controller: inactive, no request (:func:`esp_cli.esp.controller.new_state`)."""
        from ..esp.controller import LIMIT_OFF, controller_step, new_state, new_work
        from ..esp.estimation import new_estimator_state

        self.state, self.est_state = new_state(), new_estimator_state()
        self.view = np.zeros(rec.N_SENSOR)
        self.work = new_work()
        self.act = np.zeros(rec.N_ACT)
        self.act[rec.TORQUE_LIMIT] = LIMIT_OFF
        # the controller's record before its first sample: NaN (no ESP yet), as in-process, except
        # the flags, which are 0 (not active, no fault)
        self.out = np.full(rec.N_CTRL_OUT, np.nan)
        self.out[[rec.O_ACTIVE, rec.O_FAULT]] = 0.0
        # the sample's scratch: the state it starts from is copied in, so a sample can be redone
        self._next = (self.state.copy(), self.est_state.copy(), self.view.copy())
        # the record the controller must not read with estimated signals: NaN shows any such read
        self.sensor = np.zeros(rec.N_SENSOR) if self.signals == "ideal" else np.full(rec.N_SENSOR, np.nan)
        self.meas = np.full(rec.N_MEAS, np.nan)
        cs, es, view = self._next
        self._step = compiled(
            controller_step,
            cs,
            self.sensor,
            self.meas,
            self.params,
            self.est_params,
            es,
            *self.tables,
            self.work,
            view,
            self.act,
            self.out,
        )

    def sample(self) -> None:
        """One controller sample from the committed state with the current inputs (``sensor`` or
        ``meas``): ``act`` and ``out`` hold its requests and record."""
        cs, es, view = self._next
        cs[:], es[:], view[:] = self.state, self.est_state, self.view
        self._step(
            cs,
            self.sensor,
            self.meas,
            self.params,
            self.est_params,
            es,
            *self.tables,
            self.work,
            view,
            self.act,
            self.out,
        )

    def commit(self) -> None:
        """The last sample's controller state becomes the one the next sample starts from."""
        cs, es, view = self._next
        self.state[:], self.est_state[:], self.view[:] = cs, es, view
