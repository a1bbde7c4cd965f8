"""The suite's fast paths give what the plain ones give: a timeseries written from its columns is
the file written from its frame, byte for byte; the columns are the frame DESIGN §7 describes; the
cars and controllers a suite shares give the same runs; the lane change's cone hits computed once
are the ones computed twice."""

from __future__ import annotations

import importlib
from dataclasses import replace

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from conftest import BMW
from esp_cli import metrics, store, suites
from esp_cli.bundled import bundled_dir
from esp_cli.constants import NO_TORQUE_LIMIT_NM
from esp_cli.contract import (
    N_CTRL_OUT,
    O_ACTIVE,
    O_BETA_DES,
    O_BETA_EST,
    O_FAULT,
    O_M,
    O_MU_EST,
    O_R_DES,
    O_V_REF,
    SENSOR_NAMES,
)

execute = importlib.import_module("esp_cli.suites.execute")
MANEUVERS = bundled_dir("maneuvers")
ROW = {"run_id": "r1", "maneuver": "m", "vehicle": "v", "variant": "direct", "status": "ok"}


def _records(rows: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Sensor records and controller outputs as a run makes them: any floats, the torque limit at
    'none' on some rows, the ESP active on some."""
    rng = np.random.default_rng(seed)
    records = rng.normal(size=(rows, len(SENSOR_NAMES)))
    records[::3, SENSOR_NAMES.index("engine_torque_limit")] = NO_TORQUE_LIMIT_NM
    esp = rng.normal(size=(rows, N_CTRL_OUT))
    esp[:, O_ACTIVE] = rng.integers(0, 2, rows)
    esp[1, O_ACTIVE] = np.nan  # before the first sample: no flag yet
    return records, esp


def _frame_by_hand(records: np.ndarray, run: str, esp: np.ndarray | None) -> pd.DataFrame:
    """The timeseries frame of DESIGN §7 as the suite built it before (column by column)."""
    frame = pd.DataFrame(records, columns=list(SENSOR_NAMES))
    limit = frame["engine_torque_limit"].to_numpy()
    frame["engine_torque_limit"] = np.where(limit >= NO_TORQUE_LIMIT_NM * 0.5, np.nan, limit)
    outputs = {"yaw_rate_des": O_R_DES, "beta_des": O_BETA_DES, "m_control": O_M, "v_ref": O_V_REF}
    outputs |= {"beta_est": O_BETA_EST, "mu_est": O_MU_EST, "esp_fault": O_FAULT}
    for name, k in outputs.items():
        frame[name] = np.nan if esp is None else esp[:, k]
    frame["esp_active"] = False if esp is None else np.nan_to_num(esp[:, O_ACTIVE]) > 0.5
    frame.insert(0, "run_id", run)
    return frame


@pytest.mark.parametrize("with_esp", [True, False])
def test_timeseries_columns_are_the_frame_of_design_7(with_esp):
    records, esp = _records(57, 1)
    esp = esp if with_esp else None
    expected = _frame_by_hand(records, "r1", esp)
    frame = execute.to_timeseries(records, "r1", esp)
    pd.testing.assert_frame_equal(frame, expected)
    columns = execute.timeseries_columns(records, esp)
    assert list(columns) == list(expected.columns[1:])
    assert all(not c.flags.writeable for c in columns.values())  # what the metrics saw is what is stored
    with pytest.raises(ValueError):
        columns["x"][0] = 1.0


def test_the_frame_a_maneuver_type_gets_can_be_edited_and_the_stored_columns_stay(tmp_path):
    records, esp = _records(30, 4)
    columns = execute.timeseries_columns(records, esp)
    frame = execute.frame_of(columns, "r1")
    frame.loc[frame["v"] < 0.0, "beta"] = 0.0  # what a user's compute(ts, status) may do
    frame.iloc[0, frame.columns.get_loc("x")] = 123.0
    assert frame["x"].iloc[0] == 123.0
    np.testing.assert_array_equal(columns["x"], records[:, SENSOR_NAMES.index("x")])  # not through the frame
    np.testing.assert_array_equal(columns["beta"], records[:, SENSOR_NAMES.index("beta")])


@pytest.mark.parametrize("with_esp", [True, False])
def test_a_timeseries_written_from_its_columns_is_the_file_written_from_its_frame(tmp_path, with_esp):
    records, esp = _records(211, 2)
    esp = esp if with_esp else None
    frame = _frame_by_hand(records, "r1", esp)
    store.write_run(tmp_path / "a", ROW, frame)
    store.write_run(tmp_path / "b", ROW, execute.timeseries_columns(records, esp))
    a, b = (tmp_path / s / "timeseries" / "r1.parquet" for s in ("a", "b"))
    assert a.read_bytes() == b.read_bytes()
    back = pq.read_table(b).to_pandas()
    np.testing.assert_array_equal(back["x"].to_numpy(), records[:, SENSOR_NAMES.index("x")])
    assert (back["run_id"] == "r1").all()
    assert store.has_run(tmp_path / "b", "r1")
    assert store.read_run(tmp_path / "b", "r1")["timeseries_bytes"] == a.stat().st_size


def test_a_mapping_of_columns_is_checked_as_a_frame_is(tmp_path):
    records, esp = _records(20, 3)
    columns = execute.timeseries_columns(records, esp)
    with pytest.raises(ValueError, match="lacks beta"):
        store.write_run(tmp_path, ROW, {k: v for k, v in columns.items() if k != "beta"})
    with pytest.raises(ValueError, match="disagrees"):
        store.write_run(tmp_path, ROW, {"run_id": "other", **columns})
    with pytest.raises(ValueError, match="rows"):
        store.write_run(tmp_path, ROW, {**columns, "x": columns["x"][:-1]})
    with pytest.raises(ValueError, match="not float"):
        store.write_run(tmp_path, ROW, {**columns, "x": np.array(["a"] * 20)})
    assert not (tmp_path / "runs").exists() or not list((tmp_path / "runs").iterdir())  # nothing half written
    store.write_run(tmp_path, ROW, {"run_id": "r1", **columns})  # its own id, as a str, is fine
    assert store.has_run(tmp_path, "r1")


def _spec(name: str, variant: str, **updates) -> suites.RunSpec:
    maneuver = suites.load_maneuver(MANEUVERS / name)
    return suites.RunSpec(BMW, maneuver.model_copy(update=updates), MANEUVERS / name, variant)


def test_shared_preparation_builds_a_car_and_controller_once_and_changes_no_run(monkeypatch):
    specs = [_spec("iso3888_1_100kmh.yaml", "duisburg", speed=v) for v in (20.0, 25.0)]
    specs.append(_spec("iso3888_1_100kmh.yaml", "none"))
    built = []
    original = execute.build_controller
    monkeypatch.setattr(execute, "build_controller", lambda *a: built.append(a[0].variant) or original(*a))
    alone = [execute.prepare(spec, None) for spec in specs]
    assert built == ["duisburg", "duisburg"]  # outside: once per specification
    built.clear()
    with execute.shared_preparation():
        shared = [execute.prepare(spec, None) for spec in specs]
        with execute.shared_preparation():  # nested: the same cache
            again = execute.prepare(specs[0], None)
    assert built == ["duisburg"]
    assert shared[0].controller is shared[1].controller is again.controller
    assert shared[2].controller is None and shared[2].vehicle_print == alone[2].vehicle_print
    for a, b in zip(alone, shared, strict=True):
        assert a.vehicle_print == b.vehicle_print and a.esp_record == b.esp_record
        assert a.table_digest == b.table_digest
    assert execute._SHARED is None  # noqa: SLF001 - nothing cached after the suite
    # the run ids are those computed from the files directly (spec_run_id reads the fingerprint itself)
    ids = [
        execute.run_id(spec, {}, ctx.vehicle_print, ctx.table_digest) for spec, ctx in zip(specs, shared, strict=True)
    ]
    assert ids == [suites.spec_run_id(spec, {}) for spec in specs]


def test_lane_change_metrics_take_the_cone_hits_computed_before():
    from esp_cli.maneuvers.types import lane_change

    spec = _spec("iso3888_1_100kmh.yaml", "none")
    ctx = execute.prepare(spec, None)
    setup = lane_change.setup(spec.maneuver, ctx.vehicle, ctx.plant, 1.0)
    layout = setup.extra["course"]
    driver = execute.driver_params(spec, ctx.vehicle, ctx.plant)
    records, _, _ = execute.simulate_setup(ctx.plant, setup, spec.maneuver.road.mu, driver, 10)
    ts = execute.to_timeseries(records, "r")
    body = ctx.vehicle.geometry
    args = (ts, layout.gates, layout.centre_line, body.length, body.width, 0.1)
    spans = metrics.cone_hit_spans(ts, layout.gates, body.length, body.width, 0.1)
    assert spans  # the car without ESP at 100 km/h hits cones: the count is not trivially 0
    assert metrics.lane_change_metrics(*args, hit_spans=spans) == metrics.lane_change_metrics(*args)
    assert metrics.lane_change_metrics(*args, hit_spans=[])["cone_hits"] == 0  # it is what is used


def test_shared_preparation_keeps_apart_what_differs_and_holds_at_most_shared_max(monkeypatch):
    base = _spec("iso3888_1_100kmh.yaml", "duisburg")
    other_esp = replace(base, esp_overrides=(("m_th", 900.0),))
    other_car = replace(base, vehicle_overrides=(("masses.mass", 1900.0),))
    monkeypatch.setattr(execute, "SHARED_MAX", 2)
    with execute.shared_preparation():
        a, b = (execute.prepare(spec, None) for spec in (base, other_esp))
        assert execute.prepare(base, None).controller is a.controller  # used again: now the most recent
        c = execute.prepare(other_car, None)  # drops the least recently used: other_esp, not base
        assert len(execute._SHARED) == 2  # noqa: SLF001
        assert execute.prepare(base, None).controller is a.controller
        again = execute.prepare(other_esp, None)  # built anew, equal to the first
    assert a.controller.params.m_th != b.controller.params.m_th == 900.0
    assert c.plant.p.mass == 1900.0 != a.plant.p.mass
    assert again.controller is not b.controller and again.controller.params == b.controller.params


def _same(a: dict, b: dict) -> bool:
    """Equal dicts, value for value of the same type (an int is no float), NaN equal to NaN."""
    return a.keys() == b.keys() and all(
        type(x) is type(y) and (x == y or (isinstance(x, float) and np.isnan(x) and np.isnan(y)))
        for x, y in ((a[k], b[k]) for k in a)
    )


@pytest.mark.parametrize("with_esp", [True, False])
def test_the_figures_every_run_has_are_the_same_from_the_columns_as_from_the_frame(with_esp):
    """Context.single reads status, general, ESP and intervention figures from the columns (no pandas
    lookups): the very values the frame gives, the frame being what a stored run reads back as."""
    records, esp = _records(400, 5)
    records[:, SENSOR_NAMES.index("v")] = np.abs(records[:, SENSOR_NAMES.index("v")]) * 20.0  # moving
    records[:, SENSOR_NAMES.index("t")] = np.arange(400) * 0.01
    esp = esp if with_esp else None
    columns = execute.timeseries_columns(records, esp)
    frame = execute.frame_of(columns, "r1")
    ctx = execute.prepare(_spec("iso3888_1_100kmh.yaml", "direct"), None)
    for figures in (
        lambda ts: {"status": metrics.status(ts)},
        metrics.general_metrics,
        lambda ts: metrics.intervention_metrics(ts, 0.7),
        lambda ts: execute.esp_metrics(ts, ctx.esp_vehicle, ctx.esp_plant, 20.0),
    ):
        from_frame, from_columns = figures(frame), figures(columns)
        assert _same(from_frame, from_columns), (from_frame, from_columns)
    with pytest.raises(KeyError, match="no column 'nope'"):
        metrics.column(columns, "nope")


def test_a_row_rewritten_over_a_changed_timeseries_is_not_indexed_as_whole(tmp_path):
    """rewrite_row (a series' verdict) checks the timeseries against the size and sha256 the row
    records before it indexes the run: a file changed since its write must be found by the next
    run's check, not trusted by its stamps."""
    records, esp = _records(50, 6)
    row = dict(ROW)
    row.update(store.write_run(tmp_path, row, execute.timeseries_columns(records, esp)))
    assert store.written_entry(tmp_path, "r1") is not None  # a write is indexed
    store.rewrite_row(tmp_path, dict(row, series_verdict="pass"))
    assert store.written_entry(tmp_path, "r1") is not None  # a row change over the same file too
    other, _ = _records(50, 7)
    store.write_run(tmp_path / "b", dict(ROW), execute.timeseries_columns(other, esp))
    (tmp_path / "timeseries" / "r1.parquet").write_bytes((tmp_path / "b" / "timeseries" / "r1.parquet").read_bytes())
    store.rewrite_row(tmp_path, dict(row, series_verdict="fail"))
    assert store.written_entry(tmp_path, "r1") is None  # not indexed as whole
    assert [d.run_id for d in store.verify(tmp_path)] == ["r1"]


def test_a_row_read_back_and_rewritten_keeps_its_nulls(tmp_path):
    """read_run gives a null float as NaN (pandas); rewriting the row (a verdict, plan keys) must
    store null again where it was null, and NaN where it was NaN."""
    import pyarrow.parquet as pq

    records, esp = _records(20, 8)
    store.write_run(
        tmp_path, dict(ROW, sis_a_deg=None, max_abs_beta_deg=float("nan")), execute.timeseries_columns(records, esp)
    )
    back = store.read_run(tmp_path, "r1")
    assert np.isnan(back["sis_a_deg"]) and np.isnan(back["max_abs_beta_deg"])  # both NaN through pandas
    store.rewrite_row(tmp_path, dict(back, series_verdict="pass"))
    stored = pq.read_table(tmp_path / "runs" / "r1.parquet")
    assert stored.column("sis_a_deg").null_count == 1  # still null
    assert stored.column("max_abs_beta_deg").null_count == 0  # still a NaN value
    assert np.isnan(stored.column("max_abs_beta_deg")[0].as_py())
    assert stored.column("series_verdict")[0].as_py() == "pass"


def test_the_built_in_types_build_no_frame_and_a_result_still_has_its_frame(tmp_path, monkeypatch):
    # A suite of built-in types never builds a timeseries frame (its compute reads the columns);
    # a result's frame is built when read, and it is the run's stored timeseries.
    original, built = execute.frame_of, []

    def counting(columns, run):
        built.append(run)
        return original(columns, run)

    monkeypatch.setattr(execute, "frame_of", counting)
    names = ("iso3888_1_100kmh", "step_steer_iso7401", "split_mu_braking")
    for name in names:
        spec = suites.plan(MANEUVERS / f"{name}.yaml", None, "direct")[0]
        (result,) = suites.execute(spec, tmp_path / "store")
        assert built == [], (name, built)  # none while it ran and stored
        frame = result.timeseries  # now
        assert built == [result.row["run_id"]]
        stored = pq.read_table(store._timeseries_file(tmp_path / "store", result.row["run_id"])).to_pandas()
        assert set(frame.columns) == set(stored.columns)  # (the file puts the required signals first)
        pd.testing.assert_frame_equal(frame, stored[list(frame.columns)], check_dtype=False)
        built.clear()
