"""The FMI 2.0 co-simulation shells (``pythonfmu`` slaves) of the ESP and the plant.

Each FMU's script (written by :mod:`esp_cli.fmu.export`) subclasses one of :class:`EspSlave` and
:class:`PlantSlave`; both read the FMU's ``resources/esp_fmu.json`` (what was exported: vehicle
file, variant, signals, the variables with units and start values, the records' layout) and keep
every variable's value in one array indexed by value reference, so a ``getReal`` of a whole record
is one fancy index. The timing rules are the package docstring's (:mod:`esp_cli.fmu`); the
numerics are :mod:`esp_cli.fmu.models`.

A refused request (a step that is not the sample time, a fixed parameter set after
initialisation, a parameter value the vehicle schema refuses, a diverged plant) is logged with
the message naming what and why (status ``fmi2Error`` and category ``logStatusError`` in the
logger callback; pythonfmu forwards messages only to an importer that instantiated with
``loggingOn``), and from then on every ``fmi2DoStep`` returns ``fmi2Discard`` repeating it: the
importer sees ``fmi2Discard`` (an early end of the simulation, fmpy: no exception, the rows up to
there) and must turn logging on to read the reason. No FMI call returns ``fmi2Error``: pythonfmu
0.7 maps a ``False`` from ``do_step`` to ``fmi2Discard`` and has no other status but an exception,
which it answers with ``fmi2Fatal`` after releasing the instance's Python objects; the importer's
``fmi2FreeInstance`` then releases them a second time (measured: every process that went on
aborted). So no exception leaves an FMI call here.

``setupExperiment``'s start time is the plant's initial time (``sensor.t``, ``measured.t`` and the
plant's clock start there); the ESP needs none (its samples are counted from the start).
"""

from __future__ import annotations

import json
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

from .. import __version__
from .. import contract as rec
from ..constants import PLANT_STEP_S
from .layout import ACTUATION, CONTROL_OUT, MEASURED_NAMES, POSE, Var, base_unit, fmi_unit, layout
from .models import EspModel, ModelError, PlantModel, plant_steps

CONFIG_FILE = "esp_fmu.json"  # in resources/
VEHICLE_DIR = "vehicle"  # resources/vehicle/: the vehicle file, its tyre files, its table
SAMPLE_TOL_S = 1e-9  # the ESP's communication step must be its sample time to this


class _UnitReal(Real):
    """pythonfmu's Real with a unit attribute on its ``<Real>`` element."""

    def __init__(self, name: str, unit: str, **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self) -> Element:
        node = super().to_xml()
        if self.unit:
            node.find("Real").set("unit", fmi_unit(self.unit))
        return node


_TYPES = {"Integer": Integer, "Boolean": Boolean, "String": String}


def read_config(resources: Path) -> dict:
    """The FMU's export record; ModelError when this package's records differ from the exporter's."""
    config = json.loads((resources / CONFIG_FILE).read_text(encoding="utf-8"))
    here = layout()
    for record, names in config["layout"].items():
        if here.get(record) != names:
            theirs, ours = set(names), set(here.get(record, []))
            change = (
                ", ".join([f"{n} new" for n in sorted(ours - theirs)] + [f"{n} gone" for n in sorted(theirs - ours)])
                or "reordered"
            )
            raise ModelError(
                f"this FMU was exported by esp {config['esp_version']} for another layout of the {record} "
                f"record ({len(names)} slots there, {len(here.get(record, []))} in the installed esp {__version__}: "
                f"{change}); export it again with the installed esp (esp export-fmu)"
            )
    return config


class _Base(Fmi2Slave):
    """Variables, their storage and the model description; the subclasses add the timing."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.folder = Path(self.resources)
        self.config = read_config(self.folder)
        self.description = self.config["description"]
        self.author = "esp (esp_cli.fmu)"
        self.version = self.config["esp_version"]
        self.license = "MIT"
        self.variables = [Var(**v) for v in self.config["variables"]]
        self.vr = {v.name: k for k, v in enumerate(self.variables)}
        self.values = np.zeros(len(self.variables))  # Real values by value reference
        self.other: dict[int, object] = {}  # Integer, Boolean and String values
        self.initialized = False
        self.inputs_changed = False
        self.params_changed = False
        self.failure: str | None = None  # the first refusal: every step after it is refused with it
        self.start_time = 0.0  # setupExperiment's
        for k, v in enumerate(self.variables):
            if v.type == "Real":
                self.values[k] = 0.0 if v.start is None else float(v.start)
                var = _UnitReal(
                    v.name,
                    v.unit,
                    getter=lambda k=k: self.values[k],
                    setter=lambda x, k=k: self._set(k, x),
                    **self._attributes(v),
                )
            else:
                self.other[k] = v.start
                var = _TYPES[v.type](
                    v.name,
                    getter=lambda k=k: self.other[k],
                    setter=lambda x, k=k: self._set(k, x),
                    **self._attributes(v),
                )
            self.register_variable(var, nested=False)

    @staticmethod
    def _attributes(v: Var) -> dict:
        return {
            "causality": Fmi2Causality[v.causality],
            "variability": Fmi2Variability[v.variability],
            "description": v.description,
        }

    def vrs(self, prefix: str, names) -> np.ndarray:
        return np.array([self.vr[f"{prefix}{n}"] for n in names], dtype=np.intp)

    def parameters(self) -> dict[str, object]:
        return {
            v.name: (self.values[k] if v.type == "Real" else self.other[k])
            for k, v in enumerate(self.variables)
            if v.causality == "parameter"
        }

    # --- FMI get/set --------------------------------------------------------------
    def _store(self, k: int, value) -> None:
        v = self.variables[k]
        if v.causality == "output":
            raise ModelError(f"{v.name} is an output of this FMU: it cannot be set")
        if v.causality == "parameter":
            if self.initialized and v.variability == "fixed":
                raise ModelError(f"{v.name} is a fixed parameter: set it before exitInitializationMode")
            self.params_changed = True
        else:
            self.inputs_changed = True
        if v.type == "Real":
            self.values[k] = value
        else:
            self.other[k] = value

    # --- the FMI calls: none lets an exception out (module docstring) ----------------
    def fail(self, exc: Exception) -> None:
        """Log a refusal (ModelError: its message; anything else: a bug, with its type) with status
        error; the next doStep returns fmi2Discard (module docstring)."""
        message = str(exc) if isinstance(exc, ModelError) else f"{type(exc).__name__}: {exc}"
        self.failure = self.failure or message
        self.log(message, Fmi2Status.error)

    def refresh(self) -> None:
        """Bring the outputs up to date before they are read (the ESP's direct feedthrough)."""

    def start(self) -> None:
        """Build the model from the parameters (``exitInitializationMode``)."""

    def advance(self, current_time: float, step_size: float) -> None:
        """One communication step (``doStep``)."""

    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None) -> None:
        self.start_time = float(start_time)

    def exit_initialization_mode(self) -> None:
        try:
            self.start()
        except Exception as exc:  # noqa: BLE001 - reported through the logger, not raised
            self.fail(exc)

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self.failure is None:
            try:
                self.advance(current_time, step_size)
                return True
            except Exception as exc:  # noqa: BLE001
                self.fail(exc)
                return False
        self.log(f"not stepped: {self.failure}", Fmi2Status.error)
        return False

    def terminate(self) -> None:
        self.model = None  # the model's arrays go now, whenever the importer frees the instance
        self.initialized = False

    def get_real(self, vrs):
        try:
            self.refresh()
        except Exception as exc:  # noqa: BLE001
            self.fail(exc)
        return self.values[vrs].tolist()

    def set_real(self, vrs, values) -> None:
        for k, x in zip(vrs, values, strict=True):
            self._set(k, x)

    def _set(self, k: int, value) -> None:
        try:
            self._store(k, value)
        except ModelError as exc:
            self.fail(exc)

    # --- the model description: units, dependencies -------------------------------
    feedthrough = True  # outputs depend on the inputs at the same instant

    def to_xml(self, model_options: dict | None = None) -> Element:
        root = super().to_xml(model_options or {})
        units = {fmi_unit(v.unit): v.unit for v in self.variables if v.type == "Real" and v.unit}  # N m, N*m: one
        definitions = Element("UnitDefinitions")
        for name in sorted(units):
            SubElement(SubElement(definitions, "Unit", name=name), "BaseUnit", base_unit(units[name]))
        root.insert(list(root).index(root.find("CoSimulation")) + 1, definitions)
        outputs = root.find("ModelStructure/Outputs")
        if outputs is not None:
            inputs = " ".join(str(k + 1) for k, v in enumerate(self.variables) if v.causality == "input")
            initial = SubElement(root.find("ModelStructure"), "InitialUnknowns")
            for unknown in outputs:
                unknown.set("dependencies", inputs if self.feedthrough else "")
                SubElement(initial, "Unknown", index=unknown.get("index"))
        return root


class EspSlave(_Base):
    """The ESP: inputs the sensor or measured record, outputs its requests and record (module
    docstring of :mod:`esp_cli.fmu` for the timing)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        signals = self.config["signals"]
        if signals == "ideal":
            names = [n for n in rec.SENSOR_NAMES if f"sensor.{n}" in self.vr]
            self.in_vrs, self.in_slots = self.vrs("sensor.", names), [rec.SENSOR_NAMES.index(n) for n in names]
        else:
            names = [n for n in MEASURED_NAMES if f"measured.{n}" in self.vr]
            self.in_vrs, self.in_slots = self.vrs("measured.", names), [MEASURED_NAMES.index(n) for n in names]
        requests = [k for k, (name, _, _) in ACTUATION.items() if name in self.vr]
        self.act_vrs = self.vrs("", [ACTUATION[k][0] for k in requests])
        self.act_slots = np.array(requests, dtype=np.intp)
        control = [n for n in CONTROL_OUT if n in self.vr]
        self.out_vrs, self.out_slots = self.vrs("", control), np.array([CONTROL_OUT[n] for n in control], dtype=np.intp)
        self.sample_time = float(self.values[self.vr["esp.sample_time"]])
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=self.sample_time)
        self.model: EspModel | None = None
        self.k = 0  # communication points passed since the start
        self.sampled = False

    def start(self) -> None:
        c = self.config
        table = self.folder / VEHICLE_DIR / c["table_file"] if c.get("table_file") else None
        self.model = EspModel(self.folder / VEHICLE_DIR / c["vehicle_file"], table, c["variant"], c["signals"])
        self.model.configure(self.parameters())
        self.sample_time = self.model.sample_time
        self.model.reset()
        self.params_changed = False
        self.initialized = True
        self.k = 0
        self.sampled = False
        self._publish()

    def _publish(self) -> None:
        self.values[self.act_vrs] = self.model.act[self.act_slots]
        self.values[self.out_vrs] = self.model.out[self.out_slots]

    def _sample(self) -> None:
        m = self.model
        if self.params_changed:
            m.configure(self.parameters())
            self.params_changed = False
        target = m.sensor if self.config["signals"] == "ideal" else m.meas
        target[self.in_slots] = self.values[self.in_vrs]
        m.sample()
        self._publish()
        self.sampled = True
        self.inputs_changed = False

    def refresh(self) -> None:
        """A read samples only when inputs or parameters were set since the last sample or commit:
        outputs read at a point before its inputs are set (a Jacobi master) are the previous
        sample's, held; never a sample of the previous inputs from the state they already moved."""
        if self.initialized and self.failure is None and self.k > 0 and (self.inputs_changed or self.params_changed):
            self._sample()

    def advance(self, current_time: float, step_size: float) -> None:
        if abs(step_size - self.sample_time) > SAMPLE_TOL_S:
            raise ModelError(
                f"communication step {step_size * 1e3:.6g} ms is not the ESP's sample time "
                f"{self.sample_time * 1e3:g} ms (esp.sample_time): the controller samples once per step, so step "
                "this FMU at exactly its sample time"
            )
        if self.k > 0 and (not self.sampled or self.inputs_changed or self.params_changed):
            self._sample()  # this point's sample, from the inputs held now (set here or before)
        if self.sampled:
            self.model.commit()
        self.k += 1
        self.sampled = False
        self.inputs_changed = False  # inputs set before this step belong to the sample just committed


class PlantSlave(_Base):
    """The plant with its ABS, powertrain and sensors: inputs the actuation record, outputs the
    sensor record, the pose and the measured record (timing: :mod:`esp_cli.fmu`)."""

    feedthrough = False  # a step's inputs act over it: the outputs at a point do not depend on its inputs

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.in_vrs = self.vrs("", [ACTUATION[k][0] for k in range(rec.N_ACT)])
        self.sensor_vrs = self.vrs("sensor.", rec.SENSOR_NAMES)
        self.pose_vrs = self.vrs("pose.", [p[0] for p in POSE])
        self.meas_vrs = self.vrs("measured.", MEASURED_NAMES)
        self.default_experiment = DefaultExperiment(start_time=0.0, step_size=PLANT_STEP_S)
        self.model: PlantModel | None = None

    def start(self) -> None:
        from ..vehicle import signals

        self.pose_slots = np.array([getattr(signals, p[1]) for p in POSE], dtype=np.intp)
        p = self.parameters()
        self.model = PlantModel(self.folder / VEHICLE_DIR / self.config["vehicle_file"])
        self.model.start(
            float(p["v0"]),
            float(p["x0"]),
            float(p["y0"]),
            float(p["psi0"]),
            float(p["mu"]),
            int(p["sensor_seed"]),
            float(p["esp_sample_time"]),
            self.values[self.in_vrs],
            self.start_time,
        )
        self.params_changed = False
        self.initialized = True
        self._publish()

    def _publish(self) -> None:
        m = self.model
        self.values[self.sensor_vrs] = m.sensor
        self.values[self.pose_vrs] = m.state[self.pose_slots]
        self.values[self.meas_vrs] = m.measured

    def advance(self, current_time: float, step_size: float) -> None:
        n = plant_steps(step_size)
        mu = float(self.values[self.vr["mu"]])
        if self.params_changed:
            self.model.check_mu(mu)
            self.params_changed = False
        self.model.step(self.values[self.in_vrs], n, mu)
        self._publish()
