"""The FMUs of the ESP and of the plant (esp export-fmu, esp_cli.fmu).

The reference is the in-process loop (esp_cli.simulate.run_loop through the runner's own setup of
the bundled ISO 3888-1 lane change): closed through FMI by fmpy, with the driver in Python, the
FMU pair must reproduce its trajectory, wheel pressures and controller record to 1e-6 (measured:
below 1e-8; the driver's speed is summed in Python, the loop's with fused multiply-adds, so the
two part at the last bit). A one-sample delay in the coupling (the Jacobi order) is shown to miss
that tolerance by orders of magnitude, so the comparison can fail. fmpy's model-description
validation, fmpy's own master (simulate_fmu) in a folder without the project, the variables
against the contract, and the refusals (wrong step, bad parameters, bad command lines) complete it.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from typer.testing import CliRunner

from conftest import BMW
from esp_cli import contract
from esp_cli.bundled import bundled_dir
from esp_cli.cli import app
from esp_cli.config.sensors import CHANNEL_UNITS
from esp_cli.fmu.cosim import FmuCallError, Slave, couple
from esp_cli.fmu.export import export_esp, export_plant
from esp_cli.fmu.layout import CONTROL_OUT, MEASURED_NAMES, fmi_unit
from esp_cli.maneuvers.types.lane_change import setup as lane_change_setup
from esp_cli.simulate import fresh
from esp_cli.store import TIMESERIES_UNITS
from esp_cli.suites.execute import driver_params, prepare, simulate_setup
from esp_cli.suites.plan import plan
from esp_cli.suites.spec import resolve_maneuver
from esp_cli.vehicle import signals as s

TOL = 1e-6  # issue 18: the FMU loop's trajectory and pressures against the in-process run's
LANE_CHANGE = "iso3888_1_100kmh"


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """The BMW's plant FMU and its ESP FMUs (variant, signals) -> path, built on demand."""
    folder = tmp_path_factory.mktemp("fmus")
    built = {"plant": export_plant("bmw_530i_e60", folder / "plant.fmu")[0]}

    def get(variant: str, signals: str):
        key = (variant, signals)
        if key not in built:
            built[key] = export_esp("bmw_530i_e60", variant, folder / f"esp_{variant}_{signals}.fmu", signals)[0]
        return built[key]

    return built["plant"], get


def in_process(variant: str, signals: str, esp_overrides: tuple = ()):
    """The runner's lane change on the BMW with ``out_every = 1``: (setup, driver, mu, seed, every,
    records, controller records)."""
    spec = plan(resolve_maneuver(LANE_CHANGE), "bmw_530i_e60", variant)[0]
    spec = dataclasses.replace(spec, esp_overrides=(("signals", signals), *esp_overrides))
    ctx = prepare(spec, None)
    m = spec.maneuver
    setup = lane_change_setup(m, ctx.vehicle, ctx.plant)
    driver = driver_params(spec, ctx.vehicle, ctx.plant)
    n = setup.actuation.shape[0]
    every = ctx.controller.every
    loop = fresh(ctx.controller, n, n // every + 1, m.sensor_seed)
    records, status, controls = simulate_setup(ctx.plant, setup, m.road.mu, driver, 1, loop)
    assert status == 0 and records.shape[0] == n
    return setup, driver, m.road.mu, m.sensor_seed, every, records, controls


def compare(coupled, every: int, records: np.ndarray, controls: np.ndarray) -> dict[str, float]:
    """Largest differences, FMU loop against in-process: trajectory, wheel pressures, every record
    slot, and the controller's record from its first sample on (NaN before it, in-process)."""
    rows = slice(every - 1, None)
    cols = [CONTROL_OUT[n] for n in coupled.control_names]
    pose = [s.S_X, s.S_Y, s.S_PSI]
    return {
        "trajectory": float(np.max(np.abs(coupled.records[:, pose] - records[:, pose]))),
        "pressures": float(np.max(np.abs(coupled.records[:, s.S_P : s.S_P + 4] - records[:, s.S_P : s.S_P + 4]))),
        "record": float(np.max(np.abs(coupled.records - records))),
        "controller": float(np.max(np.abs(coupled.controls[rows] - controls[rows][:, cols]))),
    }


@pytest.mark.parametrize(
    ("variant", "signals"), [("redesigned", "estimated"), ("redesigned", "ideal"), ("direct", "ideal")]
)
def test_the_lane_change_closed_through_fmi_is_the_in_process_run(fmus, variant, signals):
    plant_fmu, esp_fmu = fmus
    setup, driver, mu, seed, every, records, controls = in_process(variant, signals)
    coupled = couple(plant_fmu, esp_fmu(variant, signals), setup, driver, mu, seed)
    assert coupled.steps == records.shape[0]
    diff = compare(coupled, every, records, controls)
    assert max(diff.values()) < TOL, diff
    # a run worth comparing: the ESP intervened, with brake pressure (redesigned) or yaw moment (direct)
    assert np.nanmax(controls[:, contract.O_ACTIVE]) == 1.0
    if variant == "direct":
        assert np.max(np.abs(records[:, s.S_M_EXT])) > 500.0
    else:
        assert np.max(records[:, s.S_P : s.S_P + 4]) > 20.0
    if signals == "estimated":
        assert {"beta_est", "mu_est"} <= set(coupled.control_names)


def test_a_one_sample_delay_in_the_coupling_misses_the_tolerance(fmus):
    """The comparison can fail: the ESP sampled on the record of one sample earlier (what a Jacobi
    master gives) moves the trajectory by far more than TOL."""
    plant_fmu, esp_fmu = fmus
    setup, driver, mu, seed, every, records, controls = in_process("redesigned", "ideal")
    late = couple(plant_fmu, esp_fmu("redesigned", "ideal"), setup, driver, mu, seed, delay=1)
    diff = compare(late, every, records, controls)
    assert diff["trajectory"] > 1e3 * TOL and diff["pressures"] > 1e3 * TOL, diff


def _open_loop(fmu, inputs: np.ndarray, jacobi: bool, start: dict | None = None) -> tuple[list[str], np.ndarray]:
    """The ESP FMU alone on a given input row per sample instant, by an FMI master in the
    Gauss-Seidel order (set the inputs, read the outputs, step) or the Jacobi order (read every
    output, then set the inputs, then step): the outputs read at each instant, one row each."""
    esp = Slave(fmu, start)
    try:
        names, outs = esp.names("input"), esp.names("output")
        in_refs, out_refs = esp.refs(names), esp.refs(outs)
        u, y = esp.buffer(len(names)), esp.buffer(len(outs))
        ts = float(esp.variables["esp.sample_time"].start)
        esp.step(0.0, ts)
        rows = []
        for j, row in enumerate(inputs, start=1):
            u[:] = row
            if jacobi:
                rows.append(list(esp.get(out_refs, y)))
                esp.set(in_refs, u)
            else:
                esp.set(in_refs, u)
                rows.append(list(esp.get(out_refs, y)))
            esp.step(j * ts, ts)
    finally:
        esp.close()
    return outs, np.array(rows)


def test_a_jacobi_master_gets_exactly_one_sample_of_delay(fmus):
    """The in-process run's sensor records at its sample instants fed to the ESP FMU open loop:
    in the Gauss-Seidel order the outputs at instant j are the in-process controller's sample j,
    in the Jacobi order they are its sample j - 1 (the pure one-sample delay the docs state), and
    no request at the first instant. Before the fix, a read at a new instant re-sampled the
    previous inputs from the state that had already used them: the requests were neither the
    delayed nor the current ones (measured: torque_limit off by 1e6 N m on 478 samples; this test
    failed on the requests line)."""
    _, esp_fmu = fmus
    fmu = esp_fmu("redesigned", "ideal")
    _, _, _, _, every, records, controls = in_process("redesigned", "ideal")
    n = records.shape[0] // every
    instants = np.arange(1, n + 1) * every - 1  # plant step after which sample j is taken
    names = [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "input"]
    cols = [contract.SENSOR_NAMES.index(v.removeprefix("sensor.")) for v in names]
    inputs = records[instants][:, cols]
    outs, gs = _open_loop(fmu, inputs, jacobi=False)
    _, jac = _open_loop(fmu, inputs, jacobi=True)
    ctl = [outs.index(name) for name in ("yaw_rate_des", "beta_des", "m_control", "esp_active")]
    reference = controls[instants][:, [CONTROL_OUT[outs[i]] for i in ctl]]
    assert np.max(np.abs(gs[:, ctl] - reference)) < 1e-9  # Gauss-Seidel: the in-process samples
    assert np.max(np.abs(jac[1:, ctl] - reference[:-1])) < 1e-9  # Jacobi: the same, one sample late
    assert np.array_equal(jac[1:], gs[:-1], equal_nan=True)  # every output, the requests too, exactly
    first = dict(zip(outs, jac[0], strict=True))
    assert first["torque_limit"] == contract.NO_TORQUE_LIMIT_NM and first["p_esp_fl"] == 0.0
    assert first["esp_active"] == 0.0 and np.isnan(first["m_control"])  # no sample yet: NaN, as in-process
    assert np.max(gs[:, outs.index("p_esp_fl")]) > 20.0  # the ESP braked: a run worth comparing


def _sample_inputs(fmu, variant: str):
    """The in-process lane change's sensor records at its sample instants, in the FMU's input order."""
    _, _, _, _, every, records, _ = in_process(variant, "ideal")
    names = [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "input"]
    instants = np.arange(1, records.shape[0] // every + 1) * every - 1
    return records[instants][:, [contract.SENSOR_NAMES.index(v.removeprefix("sensor.")) for v in names]]


def test_a_parameter_described_as_without_effect_changes_nothing(fmus):
    """The redesigned ESP's figures its descriptions call "no effect in this FMU" (the curve
    detections' dead bands, the single-track v_ch), set far from the file's, leave every output of
    the lane change's samples as it was; a figure with an effect (p_max) changes them."""
    _, esp_fmu = fmus
    fmu = esp_fmu("redesigned", "ideal")
    described = {v["name"]: v["description"] for v in _variables_list(fmu)}
    dead = [n for n, d in described.items() if "no effect in this FMU" in d]
    assert {"esp.deadband_swa", "esp.deadband_ay", "esp.characteristic_speed"} <= set(dead)
    assert "esp.secondary_effect" not in dead and "esp.p_max" not in dead
    inputs = _sample_inputs(fmu, "redesigned")
    _, base = _open_loop(fmu, inputs, jacobi=False)
    far = {"esp.deadband_swa": 0.5, "esp.deadband_ay": 5.0, "esp.characteristic_speed": 10.0}
    _, moved = _open_loop(fmu, inputs, jacobi=False, start=far)
    assert np.array_equal(moved, base, equal_nan=True)
    _, bitten = _open_loop(fmu, inputs, jacobi=False, start={"esp.p_max": 25.0})
    assert np.nanmax(np.abs(bitten - base)) > 1.0


def _variables_list(fmu) -> list[dict]:
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    return [dict(sv.attrib) for sv in root.iter("ScalarVariable")]


def test_a_tuned_parameter_acts_as_the_vehicle_files_figure(fmus):
    """esp.p_max set on the FMU gives the run of a vehicle file with that p_max (a suite override)."""
    plant_fmu, esp_fmu = fmus
    setup, driver, mu, seed, every, records, controls = in_process("redesigned", "ideal", (("p_max", 25.0),))
    coupled = couple(plant_fmu, esp_fmu("redesigned", "ideal"), setup, driver, mu, seed, esp_start={"esp.p_max": 25.0})
    assert max(compare(coupled, every, records, controls).values()) < TOL
    assert np.max(records[:, s.S_P : s.S_P + 4]) <= 25.0 + 1e-9  # and the figure bites


def _variables(fmu) -> dict[str, dict]:
    root = ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))
    out = {}
    for sv in root.iter("ScalarVariable"):
        typed = next(iter(sv))
        out[sv.get("name")] = {**sv.attrib, "type": typed.tag, **{f"_{k}": v for k, v in typed.attrib.items()}}
    return out


def test_fmpy_validates_both_model_descriptions(fmus):
    plant_fmu, esp_fmu = fmus
    for fmu in (plant_fmu, esp_fmu("redesigned", "estimated"), esp_fmu("direct", "ideal")):
        assert validate_fmu(str(fmu)) == []


def test_the_variables_are_the_contracts_records_with_their_units(fmus):
    plant_fmu, esp_fmu = fmus
    plant = _variables(plant_fmu)
    ideal = _variables(esp_fmu("redesigned", "ideal"))
    estimated = _variables(esp_fmu("redesigned", "estimated"))
    for name in contract.SENSOR_NAMES:  # the sensor record: the plant's output, the ideal ESP's input
        unit = TIMESERIES_UNITS[name][0]
        for table, causality in ((plant, "output"), (ideal, "input")):
            v = table[f"sensor.{name}"]
            assert v["causality"] == causality and v.get("_unit", "") == (fmi_unit(unit) if unit else "")
    assert not any(n.startswith("sensor.") for n in estimated)  # estimated: only what the car's sensors give
    inputs = [n for n, v in estimated.items() if v["causality"] == "input"]
    assert inputs == [f"measured.{n}" for n in MEASURED_NAMES] and len(inputs) == contract.N_MEAS
    for channel, unit in CHANNEL_UNITS.items():
        assert estimated[f"measured.{channel}"]["_unit"] == fmi_unit(unit) == plant[f"measured.{channel}"]["_unit"]
    requests = {"p_esp_fl", "p_esp_fr", "p_esp_rl", "p_esp_rr", "torque_limit"}
    assert requests <= {n for n, v in ideal.items() if v["causality"] == "output"}
    assert all(plant[n]["causality"] == "input" and plant[n]["_unit"] in ("bar", "N.m") for n in requests)
    assert "m_ext" not in ideal and _variables(esp_fmu("direct", "ideal"))["m_ext"]["causality"] == "output"
    # the esp: figures as parameters, the vehicle file's values as start values, in SI
    assert float(estimated["esp.sample_time"]["_start"]) == 0.005 and estimated["esp.sample_time"]["_unit"] == "s"
    assert estimated["esp.sample_time"]["variability"] == "fixed"
    assert float(estimated["esp.p_max"]["_start"]) == 150.0 and estimated["esp.p_max"]["_unit"] == "bar"
    assert estimated["esp.m_th"]["_unit"] == "N.m" and estimated["esp.k_r"]["variability"] == "tunable"
    assert "esp.estimator.mu_default" in estimated and "esp.estimator.mu_default" not in ideal
    # the desired-value table travels inside (redesigned), the plant's outputs have no direct feedthrough
    assert "resources/vehicle/bmw_530i_e60.table.parquet" in zipfile.ZipFile(esp_fmu("redesigned", "ideal")).namelist()
    root = ET.fromstring(zipfile.ZipFile(plant_fmu).read("modelDescription.xml"))
    assert {u.get("dependencies") for u in root.find("ModelStructure/Outputs")} == {""}


RUN_ELSEWHERE = """
import json, sys
import fmpy
from esp_cli.fmu.models import preload
preload()  # a Python host imports the models' packages before the FMUs' first call (esp_cli.fmu.models)
plant, esp = sys.argv[1], sys.argv[2]
r = fmpy.simulate_fmu(plant, stop_time=1.0, start_values={"v0": 20.0, "mu": 0.9},
                      output=["pose.x", "pose.vx", "sensor.t"])
e = fmpy.simulate_fmu(esp, stop_time=0.1, output=["p_esp_fl", "torque_limit", "mu_est"])
print(json.dumps({"x": float(r["pose.x"][-1]), "vx": float(r["pose.vx"][-1]), "t": float(r["sensor.t"][-1]),
                  "p": float(e["p_esp_fl"][-1]), "limit": float(e["torque_limit"][-1])}))
"""


def test_the_fmus_run_without_the_vehicle_files_and_outside_the_project(tmp_path):
    """Exported from a copy of the BMW's files that is then deleted, run by fmpy's own master in an
    empty folder: the FMUs carry what they need. The plant's coast from 20 m/s is the in-process one."""
    car = tmp_path / "car"
    (car / "tyres").mkdir(parents=True)
    source = bundled_dir("vehicles")
    for name in ("bmw_530i_e60.yaml", "bmw_530i_e60.table.parquet", "tyres/mf61_sample_205-60R15.tir"):
        shutil.copyfile(source / name, car / name)
    plant_fmu = export_plant(str(car / "bmw_530i_e60.yaml"), tmp_path / "plant.fmu")[0]
    esp_fmu = export_esp(str(car / "bmw_530i_e60.yaml"), "redesigned", tmp_path / "esp.fmu", "estimated")[0]
    shutil.rmtree(car)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    script = elsewhere / "run.py"
    script.write_text(textwrap.dedent(RUN_ELSEWHERE))
    done = subprocess.run(
        [sys.executable, str(script), str(plant_fmu), str(esp_fmu)],
        cwd=elsewhere, capture_output=True, text=True, timeout=300, env={**os.environ, "PYTHONDONTWRITEBYTECODE": "1"},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    import json

    got = json.loads(done.stdout.strip().splitlines()[-1])
    from esp_cli.simulate import actuation_array, simulate
    from esp_cli.vehicle.model import initial_state, load_vehicle

    _, plant = load_vehicle(BMW)
    rec, state, _ = simulate(plant, initial_state(plant, 20.0), actuation_array(1000), mu=0.9)
    assert abs(got["x"] - state[s.X]) < 1e-9 and abs(got["vx"] - state[s.VX]) < 1e-9
    assert abs(got["t"] - rec[-1, s.S_T]) < 1e-12  # the record of the last 1 ms step: its start
    assert 19.0 < got["vx"] < 20.0  # coasting
    assert got["p"] == 0.0 and got["limit"] == contract.NO_TORQUE_LIMIT_NM  # at rest, no request


def _refused(fmu, start: dict | None, call, match: str) -> None:
    """``call(slave)`` on a fresh instance fails with the FMU's message matching ``match``
    (pythonfmu reports an exception as fmi2Fatal: the instance is only freed afterwards)."""
    slave = Slave(fmu, start)
    try:
        with pytest.raises(FmuCallError, match=match):
            call(slave)
    finally:
        slave.close()


def test_a_step_that_is_not_the_sample_time_is_refused_with_its_reason(fmus):
    plant_fmu, esp_fmu = fmus
    esp = esp_fmu("redesigned", "ideal")
    _refused(esp, None, lambda f: f.step(0.0, 0.001), r"communication step 1 ms is not the ESP's sample time 5 ms")
    _refused(plant_fmu, {"v0": 10.0}, lambda f: f.step(0.0, 0.0015), r"1\.5 ms is not a whole number of plant steps")
    _refused(plant_fmu, {"v0": 10.0}, lambda f: f.set_value("v0", 5.0), r"v0 is a fixed parameter: set it before")
    with pytest.raises(FmuCallError, match=r"sensor_seed: -1 is negative: it seeds numpy's random generator"):
        Slave(plant_fmu, {"sensor_seed": -1})
    plant = Slave(plant_fmu, {"v0": 10.0})
    try:
        plant.step(0.0, 0.005)  # five plant steps at once
        pose = plant.get(plant.refs(["pose.x", "sensor.t"]), plant.buffer(2))
        assert abs(pose[0] - 0.05) < 1e-3 and abs(pose[1] - 0.004) < 1e-12
    finally:
        plant.close()
    late = Slave(plant_fmu, {"v0": 10.0}, t0=10.0)  # setupExperiment's start time is the plant's
    try:
        late.step(10.0, 0.01)
        t_sensor, t_measured = late.get(late.refs(["sensor.t", "measured.t"]), late.buffer(2))
        assert abs(t_sensor - 10.009) < 1e-9 and abs(t_measured - 10.009) < 1e-9  # the last 1 ms step's start
    finally:
        late.close()


def test_a_parameter_the_schema_refuses_is_refused_naming_it(fmus):
    _, esp_fmu = fmus
    with pytest.raises(FmuCallError, match=r"esp\.k_r: Input should be less than or equal to 1 \(set through FMI\)$"):
        Slave(esp_fmu("redesigned", "ideal"), {"esp.k_r": 1.5})  # no line of the FMU's copy of the file
    with pytest.raises(FmuCallError, match=r"esp\.p_max exceeds brakes\.max_pressure"):
        Slave(esp_fmu("redesigned", "ideal"), {"esp.p_max": 1000.0})
    with pytest.raises(FmuCallError, match=r"esp\.sample_time: 2\.5 ms is not a multiple of the plant step 1 ms"):
        Slave(esp_fmu("redesigned", "ideal"), {"esp.sample_time": 0.0025})
    with pytest.raises(FmuCallError, match=r"esp\.secondary_effect: Input should be 'at_limit' or 'refined'"):
        Slave(esp_fmu("redesigned", "ideal"), {"esp.secondary_effect": "both"})
    fine = Slave(esp_fmu("redesigned", "ideal"), {"esp.secondary_effect": "refined", "esp.engine_cut": False})
    fine.step(0.0, 0.005)
    fine.close()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--variant", "bogus"], "--variant: unknown variant 'bogus'; known: direct, duisburg, improved, redesigned"),
        (["--variant", "none"], "--variant: 'none' has no controller to export"),
        (["--plant", "--variant", "direct"], "--variant: a plant FMU has no ESP"),
        ([], "give --variant V to export the ESP, or --plant"),
        (
            ["--variant", "direct", "--signals", "perfect"],
            "--signals: unknown signals 'perfect'; known: ideal, estimated",
        ),
    ],
)
def test_bad_command_lines_exit_2_naming_what_and_why(tmp_path, args, message):
    result = CliRunner().invoke(app, ["export-fmu", "bmw_530i_e60", *args, "--out", str(tmp_path / "x.fmu")])
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert not (tmp_path / "x.fmu").exists()


def test_an_unwritable_output_exits_2_before_building(tmp_path):
    (tmp_path / "file").write_text("")
    (tmp_path / "folder.fmu").mkdir()
    cases = [
        (tmp_path / "no" / "x.fmu", "does not exist"),
        (tmp_path / "file" / "x.fmu", "not a folder"),
        (tmp_path / "x.zip", "an FMU's file name ends in .fmu"),
        (tmp_path / "folder.fmu", "is a folder"),
    ]
    for out, message in cases:
        result = CliRunner().invoke(app, ["export-fmu", "bmw_530i_e60", "--plant", "--out", str(out)])
        assert result.exit_code == 2 and message in result.output and "Traceback" not in result.output, result.output


def test_the_command_writes_an_fmu(tmp_path):
    result = CliRunner().invoke(app, ["export-fmu", str(BMW), "--variant", "direct", "--out", str(tmp_path / "e.fmu")])
    assert result.exit_code == 0, result.output
    assert "ESP of BMW 530i (E60), variant direct, estimated signals" in result.output
    assert "runs in a Python with esp-cli installed" in result.output
    assert validate_fmu(str(tmp_path / "e.fmu")) == []


def test_a_redesigned_export_without_a_table_says_it_calibrates_one(tmp_path, monkeypatch):
    """The desired-value table a redesigned FMU needs is calibrated when the car has none, and
    written beside its vehicle file: the command says so, where, and about how long. (The
    calibration itself is esp calibrate's, tested there: here it copies the bundled table of the
    same file, which a calibration of it would give, so that the test takes seconds.)"""
    import esp_cli.calibration

    source = bundled_dir("vehicles")
    calibrated = []

    def calibrate(vehicle_file, path):
        calibrated.append(path)
        shutil.copyfile(source / "bmw_530i_e60.table.parquet", path)

    monkeypatch.setattr(esp_cli.calibration, "calibrate", calibrate)
    (tmp_path / "tyres").mkdir()
    for name in ("bmw_530i_e60.yaml", "tyres/mf61_sample_205-60R15.tir"):
        shutil.copyfile(source / name, tmp_path / name)
    out = tmp_path / "e.fmu"
    result = CliRunner().invoke(
        app, ["export-fmu", str(tmp_path / "bmw_530i_e60.yaml"), "--variant", "redesigned", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    table = tmp_path / "bmw_530i_e60.table.parquet"
    assert calibrated == [table] and out.exists()
    assert (
        "no desired-value table for BMW 530i (E60): calibrating one (about 11 s, longer while numba first "
        f"compiles), written to {table}" in result.output.replace("\n", " ")
    )


def test_esp_help_imports_neither_pythonfmu_nor_fmpy_nor_numba():
    code = (
        "import sys\nfrom typer.testing import CliRunner\nfrom esp_cli.cli import app\n"
        "assert CliRunner().invoke(app, ['--help']).exit_code == 0\n"
        "assert CliRunner().invoke(app, ['export-fmu', '--help']).exit_code == 0\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'pythonfmu', 'fmpy', 'numba'}))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_an_fmu_of_another_record_layout_is_refused_naming_the_change(fmus, tmp_path):
    """An FMU exported before the sensor record gained a channel must not run on the new layout
    (its value references would address other slots): refused, naming the record and the change."""
    import json
    import re

    from esp_cli.fmu.models import ModelError
    from esp_cli.fmu.slave import CONFIG_FILE, read_config

    plant_fmu, _ = fmus
    config = json.loads(zipfile.ZipFile(plant_fmu).read(f"resources/{CONFIG_FILE}"))
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    assert read_config(tmp_path)["layout"]["sensor"] == list(contract.SENSOR_NAMES)
    n, last = contract.N_SENSOR, contract.SENSOR_NAMES[-1]
    config["layout"]["sensor"] = config["layout"]["sensor"][:-1]  # as exported by an esp without the last channel
    (tmp_path / CONFIG_FILE).write_text(json.dumps(config))
    expected = (
        rf"another layout of the sensor record \({n - 1} slots there, {n} in the installed .*{re.escape(last)} new\)"
    )
    with pytest.raises(ModelError, match=expected + "; export it again"):
        read_config(tmp_path)
