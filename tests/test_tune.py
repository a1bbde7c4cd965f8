"""``esp tune`` (esp_cli/tune.py): the search finds a known optimum through the parameter mapping,
is reproducible with its seed, a tiny real tuning runs end to end and its file reproduces its
objective, and bad input is refused naming the file and field."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from esp_cli import api
from esp_cli import tune as tuning
from esp_cli.bundled import bundled_dir
from esp_cli.cli import app
from esp_cli.config.vehicle import EspParams, WeightNode
from esp_cli.errors import InputError
from esp_cli.kpi import false_activations

BMW = bundled_dir("vehicles") / "bmw_530i_e60.yaml"

# an esp section with a two-node schedule, so that a schedule figure is tuned too
SCHEDULED = EspParams(
    weights=[
        WeightNode(speed=15.0, beta_tol=math.radians(3.0), r_tol=0.15, torque_budget=8e3),
        WeightNode(speed=30.0, beta_tol=math.radians(2.0), r_tol=0.08, torque_budget=10e3),
    ]
)
PARAMS = [
    tuning.Param("m_th", 300.0, 5e3, "N m"),
    tuning.Param("k_r", 0.3, 1.0, "1"),
    tuning.Param("weights[1].beta_tol", math.radians(0.5), math.radians(8.0), "rad"),
]
# the minimiser, inside the bounds, in SI (not the esp section's values: the search must move)
OPTIMUM = np.array([2345.0, 0.55, math.radians(5.0)])
SPAN = np.array([p.high - p.low for p in PARAMS])


def synthetic(calls: list | None = None):
    """An evaluator whose "runs" are a quadratic of the esp section the candidate's overrides make
    (through esp_cli.suites.vehicles.esp_section, as a run's controller gets them): terms J with a
    known minimiser. The values are read from the section's fields by hand, not by tuning.current_values."""
    from esp_cli.suites.vehicles import esp_section

    def evaluate(candidates: list[tuple]) -> list[dict]:
        if calls is not None:
            calls.append(len(candidates))
        out = []
        for overrides in candidates:
            e = esp_section(SCHEDULED, overrides)
            x = np.array([e.m_th, e.k_r, e.weights[1].beta_tol])
            assert e.weights[0] == SCHEDULED.weights[0]  # the untuned node stays the file's
            assert e.weights[1].r_tol == SCHEDULED.weights[1].r_tol
            d = (x - OPTIMUM) / SPAN
            out.append({name: 0.0 for name in tuning.SCALES} | {"beta": float(d @ d)})
        return out

    return evaluate


def test_optimiser_finds_the_known_optimum_through_the_parameter_mapping():
    calls: list = []
    search = tuning.optimise(PARAMS, synthetic(calls), SCHEDULED, {"beta": 1.0}, budget=1000, seed=3)
    # tolerance: 2 % of each parameter's range (DE with 1000 candidates in 3 dimensions gets
    # ~1e-3; a search that only sampled the first population misses by 5-8 %)
    assert np.all(np.abs(search.x - OPTIMUM) / SPAN < 0.02), (search.x, OPTIMUM)
    assert search.value < 1e-3
    assert search.evaluations <= 1000
    # the file's values were the first member: their objective is the hand-computed one
    start = np.array([SCHEDULED.m_th, SCHEDULED.k_r, SCHEDULED.weights[1].beta_tol])
    np.testing.assert_array_equal(search.x0, start)
    assert search.value0 == pytest.approx(float((((start - OPTIMUM) / SPAN) ** 2).sum()), rel=1e-12)
    # whole populations per call: one batch of runs per generation, not one run per candidate
    assert calls[0] >= 5 and len(calls) <= search.generations + 2


def test_overrides_map_back_to_the_vector():
    x = [1234.5, 0.7, math.radians(4.0)]
    overrides = tuning.to_overrides(PARAMS, x, SCHEDULED)
    assert dict(overrides)["m_th"] == 1234.5
    nodes = dict(overrides)["weights"]
    assert nodes[0] == (15.0, math.radians(3.0), 0.15, 8e3) and nodes[1][1] == math.radians(4.0)
    np.testing.assert_array_equal(tuning.from_overrides(PARAMS, overrides, SCHEDULED), x)


def test_the_search_is_reproducible_with_its_seed():
    runs = [tuning.optimise(PARAMS, synthetic(), SCHEDULED, {"beta": 1.0}, budget=60, seed=s) for s in (7, 7, 8)]
    assert runs[0].history == runs[1].history
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    assert runs[0].history != runs[2].history  # another seed searches elsewhere


def test_objective_terms_on_hand_made_rows():
    """Each term is the stated mean over the ESP runs divided by its stated scale."""
    rows = [
        {"variant": "redesigned", "maneuver_type": "iso3888_1", "status": "ok", "max_abs_beta_deg": 2.5,
         "cone_hits": 2, "max_lateral_deviation_m": 1.5, "max_esp_pressure_bar": 75.0, "abs_active_s": 0.5},
        {"variant": "redesigned", "maneuver_type": "iso3888_1", "status": "ok", "max_abs_beta_deg": 7.5,
         "cone_hits": 0, "max_lateral_deviation_m": 0.5, "max_esp_pressure_bar": 15.0, "abs_active_s": 0.0},
        {"variant": "none", "maneuver_type": "iso3888_1", "status": "spun", "max_abs_beta_deg": 90.0},
        {"variant": "redesigned", "maneuver_type": "iso3888_1", "status": "diverged", "max_abs_beta_deg": 1e9},
    ]  # fmt: skip
    terms = tuning.objective_terms(rows)
    assert terms["beta"] == pytest.approx((2.5 + 7.5) / 2 / 5.0)  # none and the diverged run left out
    assert terms["cones"] == pytest.approx(1.0)
    assert terms["deviation"] == pytest.approx(1.0)
    assert terms["pressure"] == pytest.approx(45.0 / 150.0)
    assert terms["abs"] == pytest.approx(0.25)
    assert terms["failed"] == pytest.approx(tuning.FAILED_PENALTY)  # one failed run
    weights = {"beta": 2.0, "cones": 0.5}
    assert tuning.objective(terms, weights) == pytest.approx(2.0 * 1.0 + 0.5 * 1.0 + tuning.FAILED_PENALTY)


def test_swd_terms_on_hand_made_rows():
    sis = {"variant": "redesigned", "maneuver_type": "sis", "status": "ok", "sis_a_deg": 20.0, "series": "S: SIS",
           "direction": "left", "vehicle_file": "car"}  # fmt: skip

    def swd(amplitude, y, r1, r2, verdict):
        return {"variant": "redesigned", "maneuver_type": "sine_with_dwell", "status": "ok", "series": "S: left",
                "direction": "left", "vehicle_file": "car", "amplitude_deg": amplitude, "y_bos_1070_m": y,
                "ratio_cos_1000": r1, "ratio_cos_1750": r2, "series_verdict": verdict,
                "max_abs_beta_deg": 1.0}  # fmt: skip

    terms = tuning.objective_terms([sis, swd(40.0, 1.0, 0.07, 0.0, "fail"), swd(100.0, 0.915, 0.0, 0.1, "fail")])
    assert terms["swd_yaw"] == pytest.approx((0.07 / 0.35 + 0.1 / 0.20) / 2)
    assert terms["swd_lateral"] == pytest.approx(0.5)  # only the run at >= 5 A = 100 deg counts
    assert terms["swd_fail"] == 1.0


def test_false_activation_pairing_reads_a_stored_rows_nan_direction():
    """A run without ESP read back from the store has direction NaN, a fresh ESP run None: the
    same point (this failed before kpi._point_key normalised the direction)."""
    config = '{"maneuver": {"type": "slalom", "name": "x"}, "vehicle": null}'
    stored = {"run_id": "a", "variant": "none", "maneuver_type": "slalom", "direction": float("nan"), "status": "ok",
              "max_abs_beta_deg": 1.0, "cone_hits": 0, "config_json": config, "vehicle_file": "v"}  # fmt: skip
    fresh = {"run_id": "b", "variant": "redesigned", "maneuver_type": "slalom", "direction": None, "status": "ok",
             "esp_activations": 2, "config_json": config, "vehicle_file": "v"}  # fmt: skip
    judged = false_activations([stored, fresh])
    assert judged["none_run_id"].iloc[0] == "a" and judged["false_activation"].iloc[0] is True


def _suite(folder: Path, name: str, maneuvers: list[str], variants: list[str]) -> Path:
    path = folder / f"{name}.yaml"
    path.write_text(
        f"name: {name}\nmaneuvers: [{', '.join(maneuvers)}]\nvehicles: [bmw_530i_e60]\n"
        f"variants: [{', '.join(variants)}]\n"
    )
    return path


def test_a_tiny_tuning_end_to_end(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    train = _suite(tmp_path, "train", ["step_steer_iso7401_3p5mps2.yaml"], ["none", "redesigned"])
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  m_th: [0.3 kN m, 3 kN m]\n  deadband_ay: [0.1 m/s^2, 1.5 m/s^2]\n")
    result = api.tune("bmw_530i_e60", suite=train, validate=train, spec=spec, budget=5, seed=1, jobs=1)
    out = result["out"]
    assert out == Path("bmw_530i_e60_tuned_esp.yaml") and out.is_file()
    before, after = result["objective"]
    assert after <= before  # the file's values are among the candidates
    assert set(result["params"]) == {"m_th", "deadband_ay"}
    lo, hi = 300.0, 1.5
    assert lo <= result["params"]["m_th"][1] <= 3000.0 and 0.1 <= result["params"]["deadband_ay"][1] <= hi
    assert "Step steer" in next(iter(result["validation_after"]))

    import hashlib

    import yaml

    record = yaml.safe_load(out.read_text())["tuning"]  # provenance: absolute paths, the files' digests
    assert record["training_suite"] == str(train) and Path(record["store"]).is_absolute()
    assert record["sha256"]["vehicle"] == hashlib.sha256(BMW.read_bytes()).hexdigest()
    assert record["sha256"]["spec"] == hashlib.sha256(spec.read_bytes()).hexdigest()
    overrides = tuning.read_esp_params(out)  # the file loads ...
    assert dict(overrides) == {k: v[1] for k, v in result["params"].items()}  # bit for bit
    # ... and runs: its objective recomputed from runs in a fresh store equals the recorded one
    rows = api.run(train, esp_params=out, store=tmp_path / "fresh", jobs=1).to_dict("records")
    weights = dict(tuning.DEFAULT_WEIGHTS)
    assert tuning.objective(tuning.objective_terms(rows), weights) == pytest.approx(after, rel=1e-12)
    # through the command line too (in process), and the validation KPIs were the tuned set's
    shown = CliRunner().invoke(app, ["run", str(train), "--esp-params", str(out), "--store", str(tmp_path / "fresh"),
                                     "--jobs", "1"])  # fmt: skip
    assert shown.exit_code == 0, shown.output
    assert "2 runs (2 already in the store" in shown.output

    bundled = bundled_dir("vehicles") / "bmw_530i_e60.yaml"
    text = bundled.read_text()
    for where in (bundled, bundled_dir("vehicles") / "mine.yaml"):
        with pytest.raises(InputError) as refused:
            api.tune("bmw_530i_e60", suite=train, validate=train, out=where, budget=5)
        assert refused.value.field == "--out" and "bundled" in refused.value.reason
    assert bundled.read_text() == text and not (bundled_dir("vehicles") / "mine.yaml").exists()


def test_bad_input_names_file_and_field(tmp_path):
    esp = EspParams()
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  m_lim: [5 kN m, 20 kN m]\n  k_r: [0.5, 1.5]\n")
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, esp)
    assert exc.value.path == str(spec) and exc.value.field == "parameters.k_r"
    assert "high bound 1.5" in exc.value.reason and "less than or equal to 1" in exc.value.reason
    assert "line 3" in exc.value.reason

    spec.write_text("parameters:\n  m_thresh: [1 kN m, 2 kN m]\n")
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, esp)
    assert exc.value.field == "parameters.m_thresh" and "not a tunable esp parameter" in exc.value.reason

    spec.write_text("parameters:\n  weights[0].beta_tol: [1 deg, 3 deg]\n")  # the BMW's file has no schedule
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, esp)
    assert exc.value.field == "parameters.weights[0].beta_tol" and "add esp.weights" in exc.value.reason

    spec.write_text("parameters:\n  m_th: [2 s, 3 s]\n")
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, esp)
    assert exc.value.field == "parameters.m_th" and "unit 's'" in exc.value.reason

    quiet = _suite(tmp_path, "quiet", ["step_steer_iso7401_3p5mps2.yaml"], ["none"])
    with pytest.raises(InputError) as exc:
        api.tune("bmw_530i_e60", suite=quiet, validate=quiet, budget=5, out=tmp_path / "o.yaml")
    assert exc.value.path == str(quiet) and exc.value.field == "variants" and "no ESP variant" in exc.value.reason

    params = tmp_path / "params.yaml"
    params.write_text("esp:\n  m_lim: -3 kN m\n")
    with pytest.raises(InputError) as exc:
        tuning.read_esp_params(params)
    assert exc.value.path == str(params) and exc.value.field == "esp.m_lim"


def test_cli_exit_code_2_on_a_training_suite_without_esp(tmp_path):
    quiet = _suite(tmp_path, "quiet", ["step_steer_iso7401_3p5mps2.yaml"], ["none"])
    done = subprocess.run(
        [sys.executable, "-m", "esp_cli", "tune", "bmw_530i_e60", "--suite", str(quiet), "--validate", str(quiet)],
        capture_output=True, text=True, cwd=tmp_path, timeout=120,
        env=os.environ | {"PYTHONPATH": str(Path(tuning.__file__).parents[1])},
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert f"error: {quiet}: variants: the training suite has no ESP variant" in done.stderr
    assert "Traceback" not in done.stderr


def test_the_default_search_leaves_out_a_deadband_the_training_variants_do_not_read():
    """redesigned and direct read neither curve detection (tests/test_fmu.py shows the redesigned ESP's
    outputs bit-identical with both deadbands far off): the search must not spend a dimension on them."""
    from esp_cli.config.vehicle import EspParams
    from esp_cli.tune import default_params

    esp = EspParams()
    names = {v: {p.name for p in default_params(esp, (v,))} for v in ("redesigned", "direct", "improved", "duisburg")}
    assert names["redesigned"] == names["direct"] == {"m_lim", "m_th", "k_r", "beta_factor"}
    assert names["improved"] == names["redesigned"] | {"deadband_ay"}
    assert names["duisburg"] == names["redesigned"] | {"deadband_swa"}


# ----------------------------------------------------------------------------- the review's findings


def _recording(seen: list):
    """An evaluator recording each candidate's overrides; J = the candidate's index (all distinct)."""

    def evaluate(candidates: list[tuple]) -> list[dict]:
        out = []
        for overrides in candidates:
            seen.append(dict(overrides))
            out.append({name: 0.0 for name in tuning.SCALES} | {"beta": float(len(seen))})
        return out

    return evaluate


def test_a_file_value_on_a_bound_is_evaluated_as_the_files():
    """scipy maps x0 to (x0 - mid)/span + 0.5, which rounds a bound's value outside [0, 1]: the old
    code crashed ("Some entries in x0 lay outside the specified bounds"). The first candidate must
    be the file's value exactly."""
    from esp_cli.vehicle.model import read_vehicle

    bmw = read_vehicle(BMW)[0].esp
    assert bmw.sample_time == 0.005  # the bundled file's figure the bounds below touch
    cases = [
        (bmw, tuning.Param("sample_time", 0.005, 0.020, "s")),
        (bmw, tuning.Param("sample_time", 0.001, 0.005, "s")),
        (EspParams(), tuning.Param("beta_factor", 0.02, 0.06, "s^2/m")),
        (EspParams(k_r=0.3), tuning.Param("k_r", *tuning.DEFAULT_BOUNDS["k_r"], "1")),
    ]
    for esp, param in cases:
        seen: list = []
        search = tuning.optimise([param], _recording(seen), esp, {"beta": 1.0}, budget=10, seed=0)
        file_value = getattr(esp, param.name)
        assert seen[0] == {param.name: file_value}, (param, seen[0])
        assert search.x0[0] == file_value and search.value0 == 1.0  # the first candidate's J


def test_bounds_that_exclude_the_files_value_or_a_derived_field_are_refused(tmp_path):
    """The "before" is the file's: the old code clipped the file's value into the bounds (or took the
    bounds' middle for a derived field) and recorded that as the file's."""
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  k_r: [0.3, 1.0]\n  m_th: [2 kN m, 3 kN m]\n")
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, EspParams())  # m_th 1.5 kN m
    assert exc.value.path == str(spec) and exc.value.field == "parameters.m_th"
    assert "value 1500 N m lies outside [2000 N m, 3000 N m]: widen the bounds" in exc.value.reason
    assert "line 3" in exc.value.reason
    spec.write_text("parameters:\n  sample_time: [5 ms, 20 ms]\n")  # whole plant steps only: no continuum
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, EspParams())
    assert exc.value.field == "parameters.sample_time" and "multiple of the plant step" in exc.value.reason
    spec.write_text("parameters:\n  characteristic_speed: [10 m/s, 40 m/s]\n")
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, EspParams())
    assert exc.value.field == "parameters.characteristic_speed" and "does not set it" in exc.value.reason
    # the default bounds reach the file's value: k_r 0.2 lies below DEFAULT_BOUNDS' 0.3
    params = {p.name: p for p in tuning.load_spec(None, EspParams(k_r=0.2), ("redesigned",)).params}
    assert params["k_r"].low == 0.2 and params["k_r"].high == tuning.DEFAULT_BOUNDS["k_r"][1]


def test_the_budget_is_never_exceeded_and_too_small_a_budget_is_refused():
    """The old code evaluated 6 candidates at --budget 5 with 6 parameters (a population is >= D)."""
    names = ["m_lim", "m_th", "k_r", "beta_factor", "deadband_ay", "deadband_swa", "sample_time"]
    esp = EspParams()
    for dims in range(1, len(names) + 1):
        params = [tuning.Param(n, *tuning.DEFAULT_BOUNDS.get(n, (1e-3, 0.02)), "1") for n in names[:dims]]
        least = max(5, dims)
        for budget in sorted({least, least + 1, 2 * least - 1, 23, 61}):
            seen: list = []
            search = tuning.optimise(params, _recording(seen), esp, {"beta": 1.0}, budget, seed=dims)
            assert search.evaluations == len(seen) <= budget, (dims, budget)
        with pytest.raises(InputError) as exc:
            tuning.optimise(params, _recording([]), esp, {"beta": 1.0}, least - 1, seed=0)
        assert exc.value.path == "--budget" and f"{least} candidates" in exc.value.reason


def _run(variant="redesigned", maneuver_type="slalom", status="ok", **figures) -> dict:
    return {"variant": variant, "maneuver_type": maneuver_type, "status": status, "vehicle_file": "car",
            **figures}  # fmt: skip


def test_a_series_whose_sis_finds_no_a_fails_and_a_failed_run_always_loses():
    from esp_cli.maneuvers.types.sis import NO_A

    # a series run whole (SIS, then the sine-with-dwell runs, passing) against one whose SIS found no A
    sis = {"series": "S: SIS", "direction": "left", "sis_a_deg": 20.0}
    swd = {"series": "S: left", "direction": "left", "amplitude_deg": 100.0, "y_bos_1070_m": 2.5,
           "ratio_cos_1000": 0.1, "ratio_cos_1750": 0.05, "series_verdict": "pass",
           "max_abs_beta_deg": 3.0}  # fmt: skip
    whole = [_run(maneuver_type="sis", **sis), _run(maneuver_type="sine_with_dwell", **swd)]
    no_a = [_run(maneuver_type="sis", series="S: SIS", direction="left", series_verdict=NO_A)]
    weights = dict(tuning.DEFAULT_WEIGHTS)
    terms = tuning.objective_terms(no_a)
    assert terms["swd_fail"] == 1.0  # the old code: 0 (no sine-with-dwell row to judge)
    assert tuning.objective(terms, weights) > tuning.objective(tuning.objective_terms(whole), weights)
    # a SIS run that diverged is a failed run
    assert tuning.objective_terms([_run(maneuver_type="sis", status="diverged", **sis)])["failed"] > 0

    # 41 runs, one diverged, the others calm, against 41 bad but whole runs (spun, cones down,
    # full pressure): the old share-based penalty (100/41 = 2.44) let the first win
    calm = [_run(max_abs_beta_deg=0.5, cone_hits=0, max_lateral_deviation_m=0.1, max_esp_pressure_bar=5.0)] * 40
    one_failed = calm + [_run(status="diverged", max_abs_beta_deg=1e9)]
    bad = [_run(max_abs_beta_deg=170.0, cone_hits=8, max_lateral_deviation_m=20.0, max_esp_pressure_bar=300.0,
                abs_active_s=10.0)] * 41  # fmt: skip
    j_failed = tuning.objective(tuning.objective_terms(one_failed), weights)
    j_bad = tuning.objective(tuning.objective_terms(bad), weights)
    assert j_failed > j_bad, (j_failed, j_bad)


def _no_search(candidates):
    raise AssertionError("the search ran: the refusal must come before it")


def test_refusals_come_before_the_search(tmp_path):
    train = _suite(tmp_path, "train", ["step_steer_iso7401_3p5mps2.yaml"], ["none", "redesigned"])
    swept = tmp_path / "swept.yaml"
    swept.write_text(train.read_text() + "m_th: [1 kN m, 2 kN m]\n")
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  m_th: [0.3 kN m, 3 kN m]\n")
    out = tmp_path / "o.yaml"
    for suite, validate, option in ((swept, train, "--suite"), (train, swept, "--validate")):
        with pytest.raises(InputError) as exc:
            tuning.tune(BMW, suite, validate, spec=spec, out=out, budget=5, evaluator=_no_search)
        assert exc.value.path == str(swept) and exc.value.field == "m_th", exc.value
        assert option in exc.value.reason and "line 5" in exc.value.reason
    quiet = _suite(tmp_path, "quiet", ["step_steer_iso7401_3p5mps2.yaml"], ["none"])
    with pytest.raises(InputError) as exc:
        tuning.tune(BMW, train, quiet, spec=spec, out=out, budget=5, evaluator=_no_search)
    assert exc.value.path == str(quiet) and "validation suite has no ESP variant" in exc.value.reason
    blocker = tmp_path / "plain_file"
    blocker.write_text("")
    with pytest.raises(InputError) as exc:
        tuning.tune(BMW, train, train, spec=spec, out=blocker / "o.yaml", budget=5, evaluator=_no_search)
    assert exc.value.field == "--out" and "cannot be written" in exc.value.reason


def test_the_vehicles_rules_hold_for_bounds_and_esp_params(tmp_path):
    """esp.p_max may not exceed brakes.max_pressure (200 bar on the BMW): a rule of the vehicle,
    not of the esp section, which the old code checked alone."""
    from esp_cli.suites.command import with_esp_overrides
    from esp_cli.suites.plan import plan
    from esp_cli.vehicle.model import read_vehicle

    car = read_vehicle(BMW)[0]
    assert car.brakes.max_pressure == pytest.approx(200.0)  # bar
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  p_max: [100 bar, 400 bar]\n")
    with pytest.raises(InputError) as exc:
        tuning.load_spec(spec, car.esp, ("redesigned",), car)
    assert exc.value.field == "parameters.p_max" and "exceeds brakes.max_pressure" in exc.value.reason
    params = tmp_path / "params.yaml"
    params.write_text("esp:\n  p_max: 300 bar\n")
    suite = _suite(tmp_path, "s", ["step_steer_iso7401_3p5mps2.yaml"], ["redesigned"])
    spec_run = plan(suite)[0]
    with pytest.raises(InputError) as exc:
        with_esp_overrides(spec_run, tuning.read_esp_params(params), params)
    assert exc.value.path == str(params) and "exceeds brakes.max_pressure" in exc.value.reason
    assert with_esp_overrides(spec_run, (("p_max", 150.0),), params).esp_overrides[-1] == ("p_max", 150.0)


def test_esp_params_warnings_and_the_hints_paths(tmp_path):
    params = tmp_path / "params.yaml"
    params.write_text(f"esp:\n  m_th: 2 kN m\ntuning:\n  vehicle: {tmp_path / 'other.yaml'}\n")
    quiet = _suite(tmp_path, "quiet", ["step_steer_iso7401_3p5mps2.yaml"], ["none"])
    assert tuning.esp_params_warnings(quiet, None, None, params) == [
        "--esp-params: no ESP variant in this run; the file has no effect"
    ]
    esp_suite = _suite(tmp_path, "e", ["step_steer_iso7401_3p5mps2.yaml"], ["redesigned"])
    (warning,) = tuning.esp_params_warnings(esp_suite, None, None, params)
    assert warning == f"--esp-params: tuned on {tmp_path / 'other.yaml'}, running on {BMW.resolve()}"
    params.write_text(f"esp:\n  m_th: 2 kN m\ntuning:\n  vehicle: {BMW}\n")
    assert tuning.esp_params_warnings(esp_suite, None, None, params) == []
    assert tuning._named(BMW, "vehicles") == "bmw_530i_e60"
    assert tuning._named(esp_suite, "suites") == str(esp_suite)


def test_a_parameter_no_trained_variant_reads_is_warned_and_a_store_error_stops_the_search(tmp_path, monkeypatch):
    spec = tmp_path / "spec.yaml"
    spec.write_text("parameters:\n  m_th: [0.3 kN m, 3 kN m]\n  deadband_ay: [0.1 m/s^2, 1.5 m/s^2]\n")
    (warning,) = tuning.load_spec(spec, EspParams(), ("none", "redesigned")).warnings
    assert "parameters.deadband_ay: only improved reads it" in warning and "line 3" in warning
    assert tuning.load_spec(spec, EspParams(), ("improved",)).warnings == ()

    import esp_cli.suites.command as command

    def unwritable(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(tmp_path / "store"))

    train = _suite(tmp_path, "train", ["step_steer_iso7401_3p5mps2.yaml"], ["none", "redesigned"])
    evaluator = tuning.SuiteEvaluator(train, BMW, tmp_path / "store")
    monkeypatch.setattr(command, "run_specs", unwritable)
    with pytest.raises(OSError):  # the old code scored every candidate as failed and went on
        evaluator([(("m_th", 1000.0),), (("m_th", 2000.0),)])
