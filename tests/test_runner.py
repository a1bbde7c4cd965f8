"""esp run: maneuvers into the store, the report's test 1, series, skips and bad input."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pytest
import yaml

from conftest import BMW
from esp_cli import store, suites
from esp_cli.bundled import bundled_dir

MANEUVERS = bundled_dir("maneuvers")


def spec_for(name: str, **updates) -> suites.RunSpec:
    path = MANEUVERS / name
    maneuver = suites.load_maneuver(path)
    if updates:
        maneuver = maneuver.model_copy(update=updates)
    return suites.RunSpec(BMW, maneuver, path)


def with_preview(spec: suites.RunSpec, preview: float) -> suites.RunSpec:
    m = spec.maneuver
    pf = m.driver.path_follower.model_copy(update={"preview": preview})
    return suites.RunSpec(
        spec.vehicle_file,
        m.model_copy(update={"driver": m.driver.model_copy(update={"path_follower": pf})}),
        spec.maneuver_file,
    )


def test_bundled_iso3888_1_pins_the_reports_driver():
    m = suites.load_maneuver(MANEUVERS / "iso3888_1_100kmh.yaml")
    assert m.speed == pytest.approx(100 / 3.6)
    assert 0.3 <= m.driver.path_follower.preview <= 0.4
    assert math.degrees(m.driver.path_follower.steer_rate_limit) == pytest.approx(270.0)


def test_report_test_1_the_bmw_without_esp_becomes_unstable(tmp_path):
    """ISO 3888-1 at 100 km/h, 270 deg/s driver, no ESP: side slip beyond 5 deg, course failed."""
    (result,) = suites.execute(spec_for("iso3888_1_100kmh.yaml"), tmp_path)
    row = result.row
    assert row["max_abs_beta_deg"] > 5.0
    assert row["status"] == "spun"
    assert row["course_passed"] is False or row["cone_hits"] > 0


def test_a_longer_preview_keeps_the_car_stable(tmp_path):
    """DESIGN.md §8: with 0.5 s or more of preview the no-ESP car stays stable."""
    (result,) = suites.execute(with_preview(spec_for("iso3888_1_100kmh.yaml"), 0.6), None)
    assert result.row["status"] == "ok"
    assert result.row["max_abs_beta_deg"] < 5.0


def test_runs_are_stored_skipped_and_forced(tmp_path):
    spec = spec_for("iso3888_2_80kmh.yaml")
    (first,) = suites.execute(spec, tmp_path)
    assert store.has_run(tmp_path, first.row["run_id"])
    (again,) = suites.execute(spec, tmp_path)
    assert again.skipped and again.row["run_id"] == first.row["run_id"]
    (forced,) = suites.execute(spec, tmp_path, force=True)
    assert not forced.skipped
    runs = pd.read_parquet(tmp_path / "runs")
    assert len(runs) == 1  # the forced run replaced its row
    table = ds.dataset(tmp_path / "runs", format="parquet").to_table().to_pandas()
    assert table["run_id"].tolist() == runs["run_id"].tolist()
    ts = store.read_timeseries(tmp_path, [first.row["run_id"]])
    np.testing.assert_allclose(np.diff(ts["t"].to_numpy()), 0.01, atol=1e-9)  # 100 Hz output
    assert {"x", "y", "psi", "beta", "yaw_rate", "delta_sw", "p_fl_bar", "esp_active"} <= set(ts.columns)
    # the row carries the driver's parameters it ran with
    assert '"preview_time": 0.5' in runs["config_json"].iloc[0]


def test_run_id_is_a_content_hash():
    base = spec_for("iso3888_1_100kmh.yaml")
    assert suites.spec_run_id(base, {}) == suites.spec_run_id(spec_for("iso3888_1_100kmh.yaml"), {})
    assert suites.spec_run_id(base, {}) != suites.spec_run_id(with_preview(base, 0.5), {})
    assert suites.spec_run_id(base, {}) != suites.spec_run_id(base, {"amplitude": 1.0})


def test_sine_with_dwell_series_rows(tmp_path):
    results = suites.execute(spec_for("swd_fmvss126.yaml", direction="left"), tmp_path)
    sis = [r.row for r in results if r.row["maneuver_type"] == "sis"]
    swd = [r.row for r in results if r.row["maneuver_type"] == "sine_with_dwell"]
    assert len(sis) == 2  # the SIS search runs both directions
    a = np.mean([row["sis_a_deg"] for row in sis])
    # FMVSS 126 S7.9 written out here (not the production function): 1.5A in steps of 0.5A up to
    # the final amplitude max(6.5A, 270 deg) (300 deg when 6.5A > 300 deg), which is the last run
    final = 300.0 if 6.5 * a > 300.0 else max(6.5 * a, 270.0)
    expected = [k * a / 2 for k in range(3, 1000) if k * a / 2 < final - 1e-7] + [final]
    np.testing.assert_allclose([row["amplitude_deg"] for row in swd], expected, rtol=1e-9)
    assert {row["series"] for row in swd} == {"Sine with dwell (FMVSS 126), 80 km/h: left"}
    verdict = "pass" if all(row["swd_pass"] for row in swd) else "fail"
    stored = store.read_runs(tmp_path, maneuver_type="sine_with_dwell")
    assert set(stored["series_verdict"]) == {verdict}
    assert len(stored) == len(expected)


def test_a_series_verdict_rewrites_rows_not_timeseries(tmp_path, monkeypatch):
    """The verdict of a series (known after its last run) changes each run's row only: every run's
    timeseries is written once, and every row still records its file's size and sha256 (esp store
    check finds nothing)."""
    written: list[str] = []
    original = store._write_atomic  # noqa: SLF001 - counting the files as they are written

    def counting(data, path):
        written.append(Path(path).parent.name)
        return original(data, path)

    monkeypatch.setattr(store, "_write_atomic", counting)
    results = suites.execute(spec_for("swd_fmvss126.yaml", direction="left"), tmp_path)
    assert written.count(store.TIMESERIES_DIR) == len(results)  # one timeseries file per run, no rewrite
    series = [r for r in results if r.row["maneuver_type"] == "sine_with_dwell"]
    assert len(series) == len(results) - 2  # and the two SIS runs, which found A: no verdict of theirs
    assert written.count(store.RUNS_DIR) == len(results) + len(series)  # a series row again, with its verdict
    assert store.verify(tmp_path) == []
    runs = store.read_runs(tmp_path)
    assert runs["timeseries_sha256"].notna().all()
    assert runs.loc[runs.maneuver_type == "sine_with_dwell", "series_verdict"].notna().all()


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "esp_cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def maneuver_file(tmp_path: Path, name="iso3888_1_100kmh.yaml", **edits) -> Path:
    data = yaml.safe_load((MANEUVERS / name).read_text())
    for key, value in edits.items():
        node = data
        *parents, last = key.split(".")
        for parent in parents:
            node = node.setdefault(parent, {})
        node[last] = value
    path = tmp_path / "maneuver.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


BAD = [
    ("unknown type", {"type": "moose_test"}, [], "type"),
    ("amplitude rule", {"type": "fishhook", "driver": {"open_loop": {}}, "amplitude": "6.5 B"}, [], "amplitude"),
    ("layout wider than road", {"course.road_width": "4 m"}, [], "course.road_width"),
    (
        "patch outside",
        {"road.patches": [{"x": ["500 m", "600 m"], "y": ["-2 m", "2 m"], "mu": 0.2}]},
        [],
        "road.patches[0]",
    ),
    ("unknown variant", {}, ["--esp", "abs_plus"], "unknown variant"),
]


@pytest.mark.parametrize(
    ("esp", "field", "fragment"),
    [
        ({"sample_time": "2.5 ms"}, "esp.sample_time", "multiple of the plant step"),
        ({"m_lim": "0 N m"}, "esp.m_lim", "greater than 0"),
        ({"v_min": "-1 m/s"}, "esp.v_min", "greater than or equal to 0"),
        ({"engine_cut_variants": ["abs"]}, "esp", "unknown variant"),
    ],
)
def test_bad_esp_parameters_name_the_vehicle_file_and_field(tmp_path, esp, field, fragment):
    data = yaml.safe_load(BMW.read_text())
    data["esp"] = esp
    vehicle = tmp_path / "bmw_bad_esp.yaml"
    vehicle.write_text(yaml.safe_dump(data))
    shutil.copytree(BMW.parent / "tyres", tmp_path / "tyres")
    result = cli(
        "run",
        MANEUVERS / "step_steer_iso7401.yaml",
        "--vehicle",
        vehicle,
        "--esp",
        "improved",
        "--store",
        tmp_path / "store",
    )
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert str(vehicle) in result.stderr and field in result.stderr and fragment in result.stderr


@pytest.mark.parametrize(("label", "edits", "args", "fragment"), BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_file_field_reason_exit_2(tmp_path, label, edits, args, fragment):
    path = maneuver_file(tmp_path, **edits)
    result = cli("run", path, "--store", tmp_path / "store", *args)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr + result.stdout
    assert fragment in result.stderr
    if not args:
        assert str(path) in result.stderr
    assert not (tmp_path / "store" / "runs").exists() or not list((tmp_path / "store" / "runs").glob("*.parquet"))


def test_a_diverging_run_is_stored_and_the_suite_goes_on(tmp_path):
    """A vehicle whose roll mode is far too fast for a 1 ms step (front roll stiffness
    1e10 N m/rad: omega dt ~ 5 > 2, beyond symplectic Euler's limit) diverges; its run is
    stored as 'diverged' and the BMW's run after it still lands."""
    vehicles = tmp_path / "vehicles"
    vehicles.mkdir()
    data = yaml.safe_load(BMW.read_text())
    data["name"] = "unstable"
    data["suspension"]["roll_stiffness_front"] = "1e10 N m/rad"
    (vehicles / "unstable.yaml").write_text(yaml.safe_dump(data))
    (vehicles / "tyres").mkdir()
    (vehicles / "tyres" / "mf61_sample_205-60R15.tir").write_bytes(
        (BMW.parent / "tyres" / "mf61_sample_205-60R15.tir").read_bytes()
    )
    suite = tmp_path / "suite.yaml"
    suite.write_text(
        yaml.safe_dump(
            {
                "name": "divergence",
                "maneuvers": [str(MANEUVERS / "step_steer_iso7401.yaml")],
                "vehicles": [str(vehicles / "unstable.yaml"), str(BMW)],
                "variants": ["none"],
            }
        )
    )
    result = cli("run", suite, "--store", tmp_path / "store")
    assert result.returncode == 0, result.stderr
    runs = store.read_runs(tmp_path / "store")
    assert sorted(runs["status"]) == ["diverged", "ok"]
    assert set(runs["vehicle"]) == {"unstable", "BMW 530i (E60)"}


def test_check_summarises_maneuvers_and_suites():
    files = sorted(MANEUVERS.glob("*.yaml"))
    result = cli("check", *files)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == len(files)
    assert all(("maneuver '" in line) or ("suite:" in line) for line in lines)


def test_a_store_path_that_is_a_file_exits_2(tmp_path):
    target = tmp_path / "not_a_folder"
    target.write_text("x")
    result = cli("run", MANEUVERS / "step_steer_iso7401.yaml", "--store", target)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert str(target) in result.stderr and "not a folder" in result.stderr


def test_preview_grid_keeps_open_loop_maneuvers_once(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({
        "name": "mixed", "maneuvers": [str(MANEUVERS / "iso3888_1_100kmh.yaml"), str(MANEUVERS / "j_turn_80kmh.yaml")],
        "vehicles": ["bmw_530i_e60"], "preview": ["0.3 s", "0.4 s"],
    }))  # fmt: skip
    specs = suites.plan(suite)
    assert sorted(s.maneuver.type for s in specs) == ["iso3888_1", "iso3888_1", "j_turn"]


def test_empty_variant_list_exits_2_and_a_corrupt_store_row_is_reported(tmp_path):
    suite = tmp_path / "suite.yaml"
    suite.write_text(
        yaml.safe_dump({"name": "x", "maneuvers": ["j_turn_80kmh"], "vehicles": ["bmw_530i_e60"], "variants": []})
    )
    result = cli("check", suite)
    assert result.returncode == 2 and "variants" in result.stderr
    store_dir = tmp_path / "store"
    assert cli("run", MANEUVERS / "step_steer_iso7401.yaml", "--store", store_dir).returncode == 0
    (store_dir / "runs" / "zz.parquet").write_text("junk")
    # a run reads only its own file, so a corrupt neighbour does not stop it ...
    assert cli("run", MANEUVERS / "j_turn_80kmh.yaml", "--store", store_dir).returncode == 0
    # ... and the report renders the whole runs and lists the unreadable row on its first screen
    result = cli("report", store_dir, "--out", tmp_path / "rep", "--no-explore")
    assert result.returncode == 0 and "Traceback" not in result.stderr, result.stderr
    page = (tmp_path / "rep" / "index.html").read_text()
    note = page[page.index('<div class="damaged"') : page.index('<h2 id="summary">')]
    assert "<code>zz</code>" in note and "runs row" in note
    assert cli("store", "check", store_dir).returncode == 1  # the store's own check names it too


def test_runs_without_esp_do_not_depend_on_the_esp_section(tmp_path):
    data = yaml.safe_load(BMW.read_text())
    data["esp"] = {"m_lim": "6 kN m"}
    other = tmp_path / "bmw_other_esp.yaml"
    other.write_text(yaml.safe_dump(yaml.safe_load(BMW.read_text())))
    changed = tmp_path / "bmw_changed_esp.yaml"
    changed.write_text(yaml.safe_dump(data))
    shutil.copytree(BMW.parent / "tyres", tmp_path / "tyres")
    m = suites.load_maneuver(MANEUVERS / "step_steer_iso7401.yaml")
    same = [suites.spec_run_id(suites.RunSpec(f, m, None, "none"), {}) for f in (other, changed)]
    assert same[0] == same[1]
    differ = [suites.spec_run_id(suites.RunSpec(f, m, None, "improved"), {}) for f in (other, changed)]
    assert differ[0] != differ[1]


def test_parallel_suite_gives_the_same_store(tmp_path):
    """--jobs 2 and a serial run: the same run ids and the same metrics."""
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({
        "name": "parallel", "maneuvers": [str(MANEUVERS / "iso3888_1_100kmh.yaml")], "vehicles": ["bmw_530i_e60"],
        "variants": ["none", "improved"], "preview": ["0.35 s", "0.5 s"],
    }))  # fmt: skip
    for jobs, folder in ((1, "serial"), (2, "parallel")):
        result = cli("run", suite, "--store", tmp_path / folder, "--jobs", jobs)
        assert result.returncode == 0, result.stderr
    serial = store.read_runs(tmp_path / "serial").set_index("run_id").sort_index()
    parallel = store.read_runs(tmp_path / "parallel").set_index("run_id").sort_index()
    assert list(serial.index) == list(parallel.index) and len(serial) == 4
    for column in ("status", "max_abs_beta_deg", "cone_hits", "max_brake_pressure_bar"):
        assert serial[column].tolist() == parallel[column].tolist()


def test_several_variants_side_by_side_from_the_command_line(tmp_path):
    """`--esp none,redesigned --esp direct` runs one maneuver file with those three variants, in that
    order, each once; a misspelt one is refused before anything runs, with the known names."""
    from typer.testing import CliRunner

    from esp_cli.cli import app

    store_dir = tmp_path / "store"
    args = ["run", str(MANEUVERS / "step_steer_iso7401.yaml"), "--store", str(store_dir), "--jobs", "1"]
    result = CliRunner().invoke(app, [*args, "--esp", "none,redesigned", "--esp", "direct,none"])
    assert result.exit_code == 0, result.output
    runs = store.read_runs(store_dir)
    assert sorted(runs.variant) == ["direct", "none", "redesigned"]
    assert "3 runs" in result.output
    assert suites.plan(MANEUVERS / "step_steer_iso7401.yaml", None, "redesigned, none")[0].variant == "redesigned"
    bad = CliRunner().invoke(app, [*args, "--esp", "none,duisberg"])
    assert bad.exit_code == 2 and "duisberg" in bad.output and "duisburg" in bad.output, bad.output
    for empty in (",", " ", ""):
        nothing = CliRunner().invoke(app, [*args, "--esp", empty])
        assert nothing.exit_code == 2 and "names no variant" in nothing.output, (empty, nothing.output)
    assert len(store.read_runs(store_dir)) == 3  # nothing more stored


def test_list_names_every_bundled_file_and_variant_and_refuses_an_unknown_kind():
    """`esp list`: each bundled vehicle, maneuver and suite by the name `esp run` accepts, each in its
    own section, and the five variants; the names listed run (`resolve_maneuver` finds each)."""
    from typer.testing import CliRunner

    from esp_cli.cli import app
    from esp_cli.constants import VARIANTS

    runner = CliRunner()
    result = runner.invoke(app, ["list"], env={"COLUMNS": "40"})  # piped output ignores the width
    assert result.exit_code == 0, result.output
    kinds = ("vehicles", "maneuvers", "suites", "variants")
    names: dict[str, list[str]] = {}
    for line in result.output.splitlines():  # not a terminal: "kind<TAB>name<TAB>description" lines
        k, name, text = line.split("\t")
        assert text.strip(), line
        names.setdefault(k, []).append(name)
    assert list(names) == list(kinds)
    files = sorted(p.stem for p in MANEUVERS.glob("*.yaml"))
    assert sorted(names["maneuvers"] + names["suites"]) == files
    assert "seed_reproduction" in names["suites"] and "iso3888_1_100kmh" in names["maneuvers"]
    assert names["vehicles"] == sorted(p.stem for p in bundled_dir("vehicles").glob("*.yaml"))
    assert names["variants"] == list(VARIANTS)
    for name in names["suites"] + names["maneuvers"]:
        assert suites.resolve_maneuver(name).stem == name
    only = runner.invoke(app, ["list", "variants"])
    assert only.exit_code == 0 and only.output.count("\n") == len(VARIANTS) and "secondary effect" in only.output
    bad = runner.invoke(app, ["list", "cars"])
    assert bad.exit_code == 2 and "esp list: unknown kind 'cars'" in bad.output and "vehicles" in bad.output


def test_a_misspelt_maneuver_name_gets_a_suggestion():
    from typer.testing import CliRunner

    from esp_cli.cli import app

    result = CliRunner().invoke(app, ["run", "j_turn_80kmj", "--store", "unused"])
    assert result.exit_code == 2 and "did you mean 'j_turn_80kmh'?" in " ".join(result.output.split())
    assert "esp list" in result.output and not Path("unused").exists()


def test_the_terminal_summary_fits_80_columns_and_counts_what_the_store_holds(tmp_path):
    """`esp run` (default `--kpi summary`) on the sine-with-dwell series without ESP and with the
    redesign: a line per variant within 80 columns, its ok/spun/failed counts, largest |beta| and
    peak pressure and passing series equal to the store's rows; the last lines name the next step."""
    from typer.testing import CliRunner

    from esp_cli.cli import app

    store_dir = tmp_path / "store"
    args = ["run", str(MANEUVERS / "swd_fmvss126.yaml"), "--esp", "none,redesigned", "--store", str(store_dir)]
    result = CliRunner().invoke(app, args, env={"COLUMNS": "80"})
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    table = lines[2 : lines.index("", 2)]  # between the count of runs and the next step (which name paths)
    assert len(table) == 3 and max(len(line) for line in table) <= 80, lines
    runs = store.read_runs(store_dir)
    series_runs = runs[runs.maneuver_type == "sine_with_dwell"]
    for variant in ("none", "redesigned"):
        mine = series_runs[series_runs.variant == variant]
        (line,) = [line for line in lines if f"  {variant} " in line]
        counts = f"{(mine.status == 'ok').sum()}/{(mine.status == 'spun').sum()}/0"
        verdicts = mine.groupby("series").series_verdict.first()
        cells = line.split()
        assert counts in cells and f"{(verdicts == 'pass').sum()}/{len(verdicts)}" == cells[-1], line
        assert f"{mine.max_abs_beta_deg.max():.1f}" in cells and f"{mine.max_brake_pressure_bar.max():.1f}" in cells
    assert lines[-2] == f"next, the comparison report: esp report {store_dir} --out report"
    assert "--kpi full" in lines[-1]
    full = CliRunner().invoke(app, [*args, "--kpi", "full"])
    assert full.exit_code == 0 and "r_peak_degps" in full.output  # every run's figures
    bad = CliRunner().invoke(app, [*args, "--kpi", "some"])
    assert bad.exit_code == 2 and "--kpi" in bad.output
