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
    assert terms["failed"] == pytest.approx(tuning.FAILED_PENALTY / 3)
    weights = {"beta": 2.0, "cones": 0.5}
    assert tuning.objective(terms, weights) == pytest.approx(2.0 * 1.0 + 0.5 * 1.0 + tuning.FAILED_PENALTY / 3)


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
