"""Results store: round trips through esp's readers and the raw Parquet readers, the fixed runs
schema, validation, atomic writes and interrupted-write debris, foreign folders."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from datetime import UTC, datetime, timedelta, timezone

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from esp_cli import store as st
from esp_cli.errors import InputError

T0 = datetime(2024, 5, 1, 12, 0, 0, tzinfo=UTC)


def make_timeseries(n: int, seed: int, extra: dict[str, np.ndarray] | None = None) -> pd.DataFrame:
    """A synthetic trace with every required column; values are irrational-ish so that a lossy
    round trip would show."""
    rng = np.random.default_rng(seed)
    data = {c: rng.normal(size=n) * 10.0 for c in st.TIMESERIES_REQUIRED}
    data["t"] = np.arange(n) * 0.01
    data["esp_active"] = rng.random(n) > 0.5
    frame = pd.DataFrame(data)
    for name, values in (extra or {}).items():
        frame[name] = values
    return frame


def lane_change_row(run_id: str, variant: str, **metrics) -> dict:
    return {
        "run_id": run_id,
        "suite": "report",
        "maneuver": "iso3888_1",
        "maneuver_type": "double_lane_change",
        "vehicle": "BMW 530i (E60)",
        "vehicle_file": "vehicles/bmw_530i_e60.yaml",
        "variant": variant,
        "mu": 1.0,
        "speed_mps": 100 / 3.6,
        "status": "ok",
        "created_utc": T0,
        "config_json": json.dumps({"driver": {"preview_s": 0.35}, "esp": {"m_lim_nm": 10000.0}}),
        **metrics,
    }


def swd_row(run_id: str, amplitude: float, direction: str, verdict: str | None) -> dict:
    return {
        "run_id": run_id,
        "suite": None,
        "maneuver": "fmvss126_swd",
        "maneuver_type": "sine_with_dwell",
        "vehicle": "BMW 530i (E60)",
        "variant": "redesigned",
        "mu": 1.0,
        "speed_mps": 80 / 3.6,
        "status": "ok",
        "series": "swd-left",
        "amplitude_deg": amplitude,
        "direction": direction,
        "series_verdict": verdict,
        "created_utc": T0.replace(minute=1),
        "r_peak_degps": 31.123456789012345,
        "ratio_cos_1000": 0.1 + 0.2,  # not 0.3 exactly: the bits must survive
        "swd_pass": True,
    }


@pytest.fixture()
def written(tmp_path):
    """A store with four runs of two maneuvers, some metrics missing, two series runs."""
    rows = [
        lane_change_row("a1", "none", cone_hits=4, max_abs_beta_deg=23.5, course_passed=False),
        lane_change_row("b2", "redesigned", cone_hits=0, max_abs_beta_deg=math.pi, course_passed=True),
        swd_row("c3", 120.0, "left", "pass"),
        {**swd_row("d4", 150.0, "left", "pass"), "status": "spun", "created_utc": T0.replace(minute=2)},
    ]
    series = {
        "a1": make_timeseries(50, 1),
        "b2": make_timeseries(70, 2),
        "c3": make_timeseries(30, 3, extra={"fz_fl": np.linspace(1.0, 2.0, 30)}),
        "d4": make_timeseries(40, 4),
    }
    for row in rows:
        st.write_run(tmp_path, row, series[row["run_id"]])
    return tmp_path, {r["run_id"]: r for r in rows}, series


def assert_row_matches(got: dict, want: dict) -> None:
    """Every RUN_COLUMNS value equals the written one exactly; omitted ones are null."""
    for col in st.RUN_COLUMNS:
        value = got[col]
        if col in want and want[col] is not None:
            if col == "created_utc":
                assert pd.Timestamp(value) == pd.Timestamp(want[col]), col
            else:
                assert value == want[col], col
        elif col in ("created_utc", "tool_version"):
            assert not pd.isna(value), f"{col} should default to a value"
        elif col in st.STORE_COLUMNS:  # the written file's size and sha256 (test_store_integrity.py)
            assert not pd.isna(value), f"{col} should record the timeseries file"
        else:
            assert pd.isna(value), f"{col} was omitted and should be null, got {value!r}"


# --------------------------------------------------------------------------- runs round trip


def test_read_runs_round_trip(written):
    store, rows, _ = written
    runs = st.read_runs(store)
    assert list(runs.columns) == list(st.RUN_COLUMNS)
    assert len(runs) == 4
    assert list(runs["run_id"]) == ["a1", "b2", "c3", "d4"]  # oldest first, then run_id
    for record in runs.to_dict("records"):
        assert_row_matches(record, rows[record["run_id"]])
    assert runs["cone_hits"].dtype == pd.Int64Dtype()
    assert runs["course_passed"].dtype == pd.BooleanDtype()
    assert runs.loc[runs.run_id == "c3", "ratio_cos_1000"].item() == 0.1 + 0.2
    assert runs["tool_version"].eq(st.__version__).all()


def test_pyarrow_dataset_and_pandas_read_the_folder(written):
    store, rows, _ = written
    table = ds.dataset(store / "runs", format="parquet").to_table()
    assert table.num_rows == 4
    assert table.schema.equals(st.RUN_SCHEMA)
    for record in table.to_pylist():
        assert_row_matches(record, rows[record["run_id"]])
    plain = pd.read_parquet(store / "runs")
    assert len(plain) == 4
    assert list(plain.columns) == list(st.RUN_COLUMNS)
    b2 = plain.set_index("run_id").loc["b2"]
    assert b2["max_abs_beta_deg"] == math.pi
    assert b2["vehicle"] == "BMW 530i (E60)"


def test_every_runs_file_has_the_same_schema(written):
    store, _, _ = written
    files = sorted((store / "runs").glob("*.parquet"))
    assert len(files) == 4
    schemas = [pq.read_schema(p).remove_metadata() for p in files]
    for schema in schemas:
        assert schema.equals(st.RUN_SCHEMA.remove_metadata())
        assert schema.names == list(st.RUN_COLUMNS)


def test_filters(written):
    store, _, _ = written
    swd = st.read_runs(store, maneuver="fmvss126_swd")
    assert sorted(swd["run_id"]) == ["c3", "d4"]
    assert set(st.read_runs(store, maneuver="iso3888_1", variant="redesigned")["run_id"]) == {"b2"}
    assert sorted(st.read_runs(store, status=["spun", "diverged"])["run_id"]) == ["d4"]
    assert sorted(st.read_runs(store, series=None)["run_id"]) == ["a1", "b2"]
    none = st.read_runs(store, maneuver="no_such")
    assert none.empty and list(none.columns) == list(st.RUN_COLUMNS)
    with pytest.raises(KeyError, match="colour"):
        st.read_runs(store, colour="red")


def test_series_rows_carry_their_own_figures_and_the_verdict(written):
    store, _, _ = written
    series = st.read_runs(store, series="swd-left").set_index("run_id")
    assert series.loc["c3", "amplitude_deg"] == 120.0
    assert series.loc["d4", "amplitude_deg"] == 150.0
    assert (series["series_verdict"] == "pass").all()
    assert (series["direction"] == "left").all()
    assert pd.isna(series.loc["c3", "suite"])


# --------------------------------------------------------------------------- timeseries


def test_timeseries_round_trip(written):
    store, _, series = written
    ts = st.read_timeseries(store)
    assert len(ts) == sum(len(f) for f in series.values())
    assert list(ts.columns[: 1 + len(st.TIMESERIES_REQUIRED)]) == ["run_id", *st.TIMESERIES_REQUIRED]
    for run_id, frame in series.items():
        got = ts[ts["run_id"] == run_id].reset_index(drop=True)
        assert len(got) == len(frame)
        for col in st.TIMESERIES_REQUIRED:
            if col == "esp_active":
                assert got[col].dtype == bool
                assert np.array_equal(got[col].to_numpy(), frame[col].to_numpy())
            else:
                assert got[col].dtype == np.float64
                np.testing.assert_allclose(got[col].to_numpy(), frame[col].to_numpy(), rtol=0, atol=1e-15)
    # An extra signal of one run is NaN in the others.
    np.testing.assert_allclose(ts.loc[ts.run_id == "c3", "fz_fl"].to_numpy(), np.linspace(1.0, 2.0, 30), atol=1e-15)
    assert ts.loc[ts.run_id != "c3", "fz_fl"].isna().all()


def test_timeseries_run_id_filter(written):
    store, _, series = written
    ts = st.read_timeseries(store, ["d4", "b2"])
    assert list(dict.fromkeys(ts["run_id"])) == ["d4", "b2"]
    assert len(ts) == len(series["d4"]) + len(series["b2"])
    assert "fz_fl" not in ts.columns
    np.testing.assert_allclose(ts.loc[ts.run_id == "b2", "t"].to_numpy(), series["b2"]["t"].to_numpy(), atol=1e-15)
    assert st.read_timeseries(store, []).empty
    with pytest.raises(InputError, match="zz9"):
        st.read_timeseries(store, ["b2", "zz9"])


def test_timeseries_readable_by_pyarrow_with_a_filter(written):
    store, _, series = written
    dataset = ds.dataset(store / "timeseries", format="parquet")
    table = dataset.to_table(filter=ds.field("run_id") == "a1")
    assert table.num_rows == len(series["a1"])
    np.testing.assert_allclose(table.column("beta").to_numpy(), series["a1"]["beta"].to_numpy(), atol=1e-15)


def test_esp_active_as_a_float_flag_is_stored_as_bool(tmp_path):
    frame = make_timeseries(5, 7)
    frame["esp_active"] = [0.0, 1.0, 1.0, 0.0, 1.0]
    st.write_run(tmp_path, lane_change_row("f1", "none"), frame)
    ts = st.read_timeseries(tmp_path, ["f1"])
    assert ts["esp_active"].tolist() == [False, True, True, False, True]


# --------------------------------------------------------------------------- validation


def test_unknown_metric_key_raises_keyerror_naming_it(tmp_path):
    with pytest.raises(KeyError, match="max_beta_typo"):
        st.write_run(tmp_path, lane_change_row("k1", "none", max_beta_typo=1.0), make_timeseries(5, 0))
    assert not (tmp_path / "runs").exists()  # nothing written on a bad row


def test_missing_timeseries_column_raises_valueerror_naming_it(tmp_path):
    frame = make_timeseries(5, 0).drop(columns=["beta_des", "p_rr_bar"])
    with pytest.raises(ValueError, match="beta_des, p_rr_bar"):
        st.write_run(tmp_path, lane_change_row("k2", "none"), frame)
    assert not st.is_store(tmp_path)


@pytest.mark.parametrize(
    ("change", "error"),
    [
        ({"status": "crashed"}, ValueError),
        ({"variant": None}, ValueError),
        ({"run_id": "../escape"}, ValueError),
        ({"run_id": "_hidden"}, ValueError),
        ({"cone_hits": 2.5}, TypeError),
        ({"course_passed": 1}, TypeError),
        ({"mu": "1.0"}, TypeError),
        ({"created_utc": datetime(2024, 1, 1)}, TypeError),  # naive: ambiguous
        ({"config_json": "{not json"}, ValueError),
    ],
)
def test_bad_rows_are_refused(tmp_path, change, error):
    with pytest.raises(error):
        st.write_run(tmp_path, {**lane_change_row("k3", "none"), **change}, make_timeseries(3, 0))


def test_config_mapping_is_stored_as_json(tmp_path):
    config = {"esp": {"m_th_nm": 1500.0}, "driver": {"rate_limit_degps": 270.0}}
    st.write_run(tmp_path, {**lane_change_row("j1", "improved"), "config_json": config}, make_timeseries(3, 0))
    assert json.loads(st.read_runs(tmp_path)["config_json"].item()) == config


# --------------------------------------------------------------------------- has_run, overwrite


def test_has_run(written):
    store, _, _ = written
    assert st.has_run(store, "a1")
    assert not st.has_run(store, "nope")
    assert not st.has_run(store / "elsewhere", "a1")


def test_overwriting_a_run_replaces_its_row_and_timeseries(written):
    store, _, _ = written
    new_frame = make_timeseries(12, 99)
    st.write_run(store, lane_change_row("a1", "none", cone_hits=7), new_frame)
    runs = st.read_runs(store)
    assert len(runs) == 4
    assert (runs["run_id"] == "a1").sum() == 1
    a1 = runs.set_index("run_id").loc["a1"]
    assert a1["cone_hits"] == 7
    assert pd.isna(a1["max_abs_beta_deg"])  # the old row's metrics are gone, not merged
    ts = st.read_timeseries(store, ["a1"])
    assert len(ts) == 12
    np.testing.assert_allclose(ts["yaw_rate"].to_numpy(), new_frame["yaw_rate"].to_numpy(), atol=1e-15)


# --------------------------------------------------------------------------- interrupted writes


def test_interrupted_write_debris_is_invisible_and_cleaned(written):
    store, _, _ = written
    good = (store / "runs" / "a1.parquet").read_bytes()
    gone = subprocess.Popen([sys.executable, "-c", "pass"])  # a writer that has ended: its pid is free
    gone.wait()
    debris = [
        store / "runs" / ".x.tmp",
        store / "runs" / f".e5.{gone.pid}.abcd1234{st.TMP_SUFFIX}",
        store / "timeseries" / ".x.tmp",
        store / "timeseries" / f".e5.{gone.pid}.abcd1234{st.TMP_SUFFIX}",
    ]
    debris[0].write_bytes(b"garbage, not parquet")
    debris[1].write_bytes(good[: len(good) // 2])  # half-written
    debris[2].write_bytes(b"PAR1 truncated")
    debris[3].write_bytes(good[:100])
    assert not any(p.match("*.parquet") for p in debris)

    assert len(st.read_runs(store)) == 4
    assert ds.dataset(store / "runs", format="parquet").to_table().num_rows == 4
    assert len(pd.read_parquet(store / "runs")) == 4
    assert ds.dataset(store / "timeseries", format="parquet").count_rows() == 50 + 70 + 30 + 40
    assert st.read_timeseries(store)["run_id"].nunique() == 4
    assert not st.has_run(store, "e5")

    removed = st.clean_temporaries(store)
    assert sorted(removed) == sorted(debris)
    assert not any(p.exists() for p in debris)
    assert len(list((store / "runs").iterdir())) == 4
    assert len(list((store / "timeseries").iterdir())) == 4
    assert st.clean_temporaries(store) == []
    assert st.clean_temporaries(store / "not_yet") == []


def test_failed_write_leaves_no_temporary(tmp_path, monkeypatch):
    st.write_run(tmp_path, lane_change_row("w1", "none"), make_timeseries(4, 0))

    def boom(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(st.os, "replace", boom)
    with pytest.raises(KeyboardInterrupt):
        st.write_run(tmp_path, lane_change_row("w2", "none"), make_timeseries(4, 1))
    leftovers = [p for p in tmp_path.rglob("*") if p.name.startswith(".")]
    assert leftovers == []
    assert not st.has_run(tmp_path, "w2")
    assert list(st.read_runs(tmp_path)["run_id"]) == ["w1"]


def test_runs_file_from_before_a_metric_was_added_reads_with_null(written):
    store, _, _ = written
    # A file missing one metric column, as an older esp would have written it.
    old = st._run_table(lane_change_row("o1", "none", cone_hits=1)).drop_columns(["max_roll_deg"])
    pq.write_table(old, store / "runs" / "o1.parquet")
    runs = st.read_runs(store).set_index("run_id")
    assert len(runs) == 5
    assert runs.loc["o1", "cone_hits"] == 1
    assert pd.isna(runs.loc["o1", "max_roll_deg"])


# --------------------------------------------------------------------------- not a store


def test_foreign_folder_raises_inputerror_with_path(tmp_path):
    foreign = tmp_path / "photos"
    foreign.mkdir()
    (foreign / "cat.jpg").write_bytes(b"\xff\xd8")
    assert not st.is_store(foreign)
    with pytest.raises(InputError, match="no runs/ folder") as info:
        st.read_runs(foreign)
    assert str(foreign) in str(info.value)
    with pytest.raises(InputError, match="no runs/ folder"):
        st.read_timeseries(foreign)
    with pytest.raises(InputError) as info:
        st.read_runs(tmp_path / "missing")
    assert str(tmp_path / "missing") in str(info.value)


def test_empty_store_raises_inputerror_with_path(tmp_path):
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / ".x.tmp").write_bytes(b"")  # debris only: still no runs
    assert st.is_store(tmp_path)
    with pytest.raises(InputError, match="holds no runs") as info:
        st.read_runs(tmp_path)
    assert str(tmp_path) in str(info.value)
    assert info.value.path == str(tmp_path)
    empty = st.read_timeseries(tmp_path)
    assert empty.empty and list(empty.columns) == ["run_id", *st.TIMESERIES_REQUIRED]


# --------------------------------------------------------------------------- other readers


def test_duckdb_reads_the_store(written):
    duckdb = pytest.importorskip("duckdb")
    store, rows, series = written
    (store / "runs" / ".x.tmp").write_bytes(b"garbage")
    con = duckdb.connect()
    got = con.execute(
        "SELECT run_id, max_abs_beta_deg, cone_hits, course_passed, series "
        f"FROM read_parquet('{store}/runs/*.parquet') ORDER BY run_id"
    ).fetchall()
    assert [r[0] for r in got] == ["a1", "b2", "c3", "d4"]
    assert got[1][1:] == (math.pi, 0, True, None)
    assert got[2][1:4] == (None, None, None)
    n = con.execute(
        f"SELECT count(*) FROM read_parquet('{store}/timeseries/*.parquet', union_by_name=true)"
    ).fetchone()[0]
    assert n == sum(len(f) for f in series.values())


def test_polars_reads_the_store(written):
    pl = pytest.importorskip("polars")
    store, _, series = written
    (store / "runs" / ".x.tmp").write_bytes(b"garbage")
    runs = pl.read_parquet(str(store / "runs" / "*.parquet")).sort("run_id")
    assert runs.height == 4
    assert runs.columns == list(st.RUN_COLUMNS)
    assert runs["max_abs_beta_deg"].to_list()[:2] == [23.5, math.pi]
    assert runs["cone_hits"].to_list() == [4, 0, None, None]
    ts = pl.scan_parquet(str(store / "timeseries" / "a1.parquet")).collect()
    assert ts.height == len(series["a1"])
    assert ts["t"].to_list() == pytest.approx(series["a1"]["t"].tolist(), abs=1e-15)


def test_runs_files_carry_design_section_7_columns_and_types(tmp_path):
    """DESIGN §7's runs contract, read from a file on disk (not from the column list the writer
    uses): the identification columns with their types, and a metric left out is a typed null."""
    st.write_run(tmp_path, lane_change_row("r1", "none", cone_hits=2), make_timeseries(5, 1))
    schema = pq.read_schema(tmp_path / "runs" / "r1.parquet")
    want = {"run_id": pa.string(), "suite": pa.string(), "maneuver": pa.string(), "vehicle": pa.string(),
            "variant": pa.string(), "mu": pa.float64(), "speed_mps": pa.float64(), "status": pa.string(),
            "series": pa.string(), "amplitude_deg": pa.float64(), "direction": pa.string(),
            "series_verdict": pa.string(), "cone_hits": pa.int64(), "swd_pass": pa.bool_()}  # fmt: skip
    for name, typ in want.items():
        assert schema.field(name).type == typ, name
    assert pa.types.is_timestamp(schema.field("created_utc").type) and schema.field("created_utc").type.tz == "UTC"
    table = pq.read_table(tmp_path / "runs" / "r1.parquet")
    assert table.column("swd_pass")[0].as_py() is None and table.column("cone_hits")[0].as_py() == 2


# --------------------------------------------------------------------------- Arrow arrays from buffers
# The store builds its arrays from NumPy buffers (no pandas in a one-run process): the Parquet
# bytes must be those of pyarrow's own conversions, Table.from_pylist and pa.array.


def _parquet(table: pa.Table, options: dict) -> bytes:
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, **options)
    return sink.getvalue().to_pybytes()


def _random_value(rng, typ: pa.DataType):
    if pa.types.is_float64(typ):
        return rng.choice([None, math.nan, math.inf, -math.inf, -0.0, 5e-324, 1e308, 3, np.float64(0.1), rng.normal()])
    if pa.types.is_int64(typ):
        return rng.choice([None, 0, -1, 2**63 - 1, -(2**63), np.int64(7)])
    if pa.types.is_boolean(typ):
        return rng.choice([None, True, False, np.bool_(True)])
    if pa.types.is_timestamp(typ):  # fixed edges, and any microsecond from 1900 to 2046
        some = datetime(1900, 1, 1, tzinfo=UTC) + timedelta(microseconds=int(rng.integers(0, 146 * 365 * 86400e6)))
        return rng.choice([None, datetime(1969, 12, 31, 23, 59, 59, 999999, tzinfo=UTC), T0, some, some,
                           datetime(2026, 1, 1, 7, 30, 0, 123456, tzinfo=timezone(timedelta(hours=-5))),
                           pd.Timestamp("1960-01-01 00:00:00.000001999", tz="UTC")])  # fmt: skip
    return rng.choice([None, "", "a", "é€😀", "x\x00y", "z" * 5000])


def test_runs_rows_are_the_bytes_of_pyarrows_own_conversion():
    rng = np.random.default_rng(3)
    for _ in range(300):
        row = {k: _random_value(rng, typ) for k, typ in st.RUN_COLUMNS.items()}
        row.update(run_id="r1", status="ok", maneuver="m", vehicle="v", variant="none")  # required
        row["config_json"] = None if row["config_json"] is None else json.dumps({"k": row["config_json"]})
        if row["created_utc"] is None:  # the writer fills it
            row["created_utc"] = T0
        values = {k: st._coerce(k, v, st.RUN_COLUMNS[k]) for k, v in row.items()}
        ours = st._run_table(row)
        theirs = pa.Table.from_pylist([values], schema=st.RUN_SCHEMA)
        assert _parquet(ours, st.RUNS_WRITE) == _parquet(theirs, st.RUNS_WRITE)
        assert str(ours.to_pylist()) == str(theirs.to_pylist())  # NaN compares by its text
        want = {k: st._json_value(v) for k, v in theirs.to_pylist()[0].items()}
        assert str(st._json_rows(ours)) == str([want])  # the index entry's values (NaN by its text)


def test_timeseries_columns_are_the_bytes_of_pa_array():
    rng = np.random.default_rng(4)
    for rows in (0, 1, 7, 8, 9, 1000, 20001):
        values = rng.normal(size=2 * rows)
        odd = rng.random(2 * rows) < 0.1
        values[odd] = rng.choice([np.nan, np.inf, -np.inf, -0.0], size=int(odd.sum()))
        assert rows < 1000 or np.isnan(values[:rows]).any()  # NaN is a value, not a null: it must be there
        for column in (values[:rows], values[::2]):  # contiguous and strided
            flags = column > 0.0
            ours = pa.table(
                {"run_id": st.run_id_array("run-é", rows), "x": st._float_array(column), "f": st._bool_array(flags)}
            )
            theirs = pa.table(
                {
                    "run_id": pa.array(["run-é"] * rows, type=pa.string()),
                    "x": pa.array(column, type=pa.float64()),
                    "f": pa.array(flags, type=pa.bool_()),
                }
            )
            assert _parquet(ours, st.TIMESERIES_WRITE) == _parquet(theirs, st.TIMESERIES_WRITE), rows
    with pytest.raises(ValueError, match="2-dimensional"):
        st._float_array(np.zeros((3, 2)))


def test_a_time_beyond_pythons_datetime_is_not_indexed(tmp_path):
    """A runs file edited outside esp with a created_utc past year 9999: its index entry is refused
    (as pyarrow's own conversion to a datetime refuses it), not written as a number later reads choke on."""
    st.write_run(tmp_path, lane_change_row("far", "none"), make_timeseries(5, 1))
    path = tmp_path / "runs" / "far.parquet"
    table = pq.read_table(path)
    k = table.schema.get_field_index("created_utc")
    field = table.schema.field(k)
    table = table.set_column(k, field, pa.array([2**62], pa.int64()).view(field.type))
    pq.write_table(table, path)
    with pytest.raises((OverflowError, ValueError)):
        table.column("created_utc")[0].as_py()  # the reference: no datetime for it
    assert st.index_entry(tmp_path, "far") is None
    st.write_run(tmp_path, lane_change_row("near", "none"), make_timeseries(5, 2))
    assert st.index_entry(tmp_path, "near")["values"]["created_utc"]["utc_us"] > 0  # a whole run is indexed
