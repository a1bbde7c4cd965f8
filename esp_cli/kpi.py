"""Key performance indicators: what people call the stored metrics (with units), and the fixed
order of the variants. Which metrics a maneuver type shows is the type's own (its module in
:mod:`esp_cli.maneuvers.types`, stored with each run).

A neutral module below both the runner (its KPI table on the terminal) and the report (its
tables and its "which variant, by how much" comparison); it imports nothing of the simulation.

=====================  =========================================================================
name                   meaning
=====================  =========================================================================
LABELS                 per column, (human header, unit); the unit is "" for flags and counts
VARIANT_ORDER          the fixed order of ESP variants in every table and figure
BETA_STABLE_DEG        |β| bound of a stable lane change (deg), DESIGN §8 / the report's 5°
false_activations      the judgement across runs of a maneuver in which a good ESP stays silent:
                       an ESP run that intervened where the run without ESP at the same point
                       stays stable and on its path (the runner's block and the report's column)
=====================  =========================================================================
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

from .constants import VARIANTS

if TYPE_CHECKING:
    import pandas as pd

VARIANT_ORDER: tuple[str, ...] = VARIANTS

#: A lane change is stable when the car did not spin and |β| stayed below this (deg): the
#: report's criterion for its four conclusions (DESIGN §8, "keeps |β| below 5°").
BETA_STABLE_DEG = 5.0

LABELS: dict[str, tuple[str, str]] = {
    # identification
    "maneuver": ("maneuver", ""),
    "vehicle": ("vehicle", ""),
    "variant": ("variant", ""),
    "status": ("status", ""),
    "direction": ("direction", ""),
    "amplitude_deg": ("amplitude", "deg"),
    "mu": ("μ", ""),
    "speed_mps": ("speed", "m/s"),
    "sample": ("sample", ""),
    "series_verdict": ("series verdict", ""),
    # lane change
    "cone_hits": ("cone lines hit", ""),  # gate boundaries (gate x side) a body corner crossed
    "max_abs_beta_deg": ("max |β|", "deg"),
    "max_abs_beta_course_deg": ("max |β| in the course", "deg"),
    "max_abs_yaw_rate_degps": ("max |r|", "deg/s"),
    "max_lateral_deviation_m": ("max lateral deviation", "m"),
    "exit_speed_mps": ("exit speed", "m/s"),
    "course_passed": ("course passed", ""),
    # sine with dwell
    "r_peak_degps": ("peak yaw rate", "deg/s"),
    "ratio_cos_1000": ("r(COS+1.00 s)/r_peak", "-"),
    "ratio_cos_1750": ("r(COS+1.75 s)/r_peak", "-"),
    "y_bos_1070_m": ("lateral displacement Y(BOS+1.07 s)", "m"),
    "y_inertial_bos_1070_m": ("inertial Y(BOS+1.07 s)", "m"),
    "swd_pass": ("FMVSS 126 pass", ""),
    "sis_a_deg": ("SIS A", "deg"),
    # step steer
    "t_response_s": ("yaw-rate response time", "s"),
    "t_peak_s": ("yaw-rate peak time", "s"),
    "overshoot": ("yaw-rate overshoot", "-"),
    "tb_factor": ("TB factor", "s·rad"),
    "ay_t_response_s": ("a_y response time", "s"),
    "ay_overshoot": ("a_y overshoot", "-"),
    # steady state
    "understeer_gradient_deg_per_g": ("understeer gradient", "deg/g"),
    "steady_yaw_rate_degps": ("steady yaw rate", "deg/s"),
    "steady_side_slip_deg": ("steady side slip", "deg"),
    "steady_ay_mps2": ("steady a_y", "m/s²"),
    # braking
    "stopping_distance_m": ("stopping distance", "m"),
    "mean_deceleration_mps2": ("mean deceleration", "m/s²"),
    "yaw_deviation_deg": ("yaw deviation", "deg"),
    "heading_change_deg": ("heading change", "deg"),
    "lateral_drift_m": ("lateral drift", "m"),
    # general
    "max_abs_ay_mps2": ("max |a_y|", "m/s²"),
    "max_roll_deg": ("max roll", "deg"),
    "duration_s": ("duration", "s"),
    "esp_active_s": ("ESP active", "s"),
    "esp_activations": ("ESP activations", ""),
    "max_esp_pressure_bar": ("peak ESP pressure", "bar"),
    # sine steer
    "target_ay_ratio": ("peak |a_y| / target", "-"),
    "abs_active_s": ("ABS active", "s"),
    "stabilisation_time_s": ("settling time", "s"),
    "swa_travel_deg": ("steering travel", "deg"),
    "max_abs_m_control_nm": ("max |M|", "N·m"),
    "min_engine_torque_limit_nm": ("min engine-torque limit", "N·m"),
    "max_brake_pressure_bar": ("peak pressure", "bar"),
}


def header(column: str) -> str:
    """The human header of a column with its unit, e.g. 'max |β| (deg)'; the column name when unknown."""
    label, unit = LABELS.get(column, (column.replace("_", " "), ""))
    return f"{label} ({unit})" if unit and unit != "-" else label


def variant_rank(variant: str) -> int:
    """Position of a variant in :data:`VARIANT_ORDER`; unknown variants after the known ones."""
    return VARIANT_ORDER.index(variant) if variant in VARIANT_ORDER else len(VARIANT_ORDER)


# --------------------------------------------------------------------------- false activations


def _missing(value: Any) -> bool:
    """None, NaN or pandas' NA (no pandas needed: the terminal's start-up imports this module)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return True
    return type(value).__name__ in ("NAType", "NaTType")


def _stable_on_path(row: Mapping[str, Any]) -> bool:
    """A run stays stable and on its path: status ``ok`` (not spun, DESIGN §4.6), max |β| below
    :data:`~esp_cli.kpi.BETA_STABLE_DEG` (5°, the report's stable lane change) and, where it has a
    course (a cone count), no cone line hit. An open-loop run has no path: stability alone."""
    beta = row.get("max_abs_beta_deg")
    hits = row.get("cone_hits")
    beta_ok = beta is not None and not _missing(beta) and float(beta) < BETA_STABLE_DEG
    path_ok = hits is None or _missing(hits) or int(hits) == 0
    return bool(row.get("status") == "ok" and beta_ok and path_ok)


def _point_key(row: Mapping[str, Any]) -> str | None:
    """What "the same car, the same maneuver, the same point" means for the pairing of
    :func:`false_activations`: the vehicle file, the simulated car's overrides (a grid point, a
    Monte Carlo sample), the resolved maneuver without its name, description and what only an ESP
    reads (sensor faults and their noise seed), the direction and the amplitude; None for a row
    whose configuration does not read."""
    try:
        config = json.loads(row.get("config_json") or "")
    except (TypeError, json.JSONDecodeError):
        return None
    maneuver = config.get("maneuver")
    if not isinstance(maneuver, dict):
        return None
    maneuver = {k: v for k, v in maneuver.items() if k not in ("name", "description", "faults", "sensor_seed")}
    amplitude = row.get("amplitude_deg")
    amplitude = None if amplitude is None or _missing(amplitude) else round(float(amplitude), 9)
    sample = row.get("sample")
    sample = None if sample is None or _missing(sample) else int(sample)
    car = [config.get("vehicle"), (config.get("monte_carlo") or {}).get("vehicle")]
    direction = row.get("direction")  # NaN in a row read back from the store, None in a fresh one
    direction = None if direction is None or _missing(direction) else direction
    parts = [str(row.get("vehicle_file")), car, sample, maneuver, direction, amplitude]
    return json.dumps(parts, sort_keys=True, default=str)


def judges_false_activations(row: Mapping[str, Any]) -> bool:
    """The run's maneuver is one in which a good ESP stays silent (``metrics.false_activations``
    in its stored configuration), so :func:`false_activations` judges it."""
    try:
        config = json.loads(row.get("config_json") or "{}")
    except (TypeError, json.JSONDecodeError):
        return False
    maneuver = config.get("maneuver") if isinstance(config, dict) else None
    settings = maneuver.get("metrics") if isinstance(maneuver, dict) else None
    return bool(settings.get("false_activations")) if isinstance(settings, dict) else False


def false_activations(runs: pd.DataFrame | Iterable[Mapping[str, Any]]) -> pd.DataFrame:
    """The judgement "false activation", across the runs of a store or a suite (not a runs-row
    column: a run's row is written when it ends, before or after the run without ESP it is judged
    against, DESIGN §7).

    Each ESP run (variant other than ``none``, not a series' helper run such as the SIS) is paired
    with the run without ESP at the same point (:func:`_point_key`). Its intervention is a
    **false activation** when the ESP intervened (``esp_activations`` > 0) although the car without
    ESP stays stable and on its path there (:func:`_stable_on_path`): status ok, max |β| < 5° and
    no cone line hit. Returns one row per ESP run, in the order given: ``run_id``, ``none_run_id``,
    ``none_stable_on_path`` and ``false_activation`` (both None where no run without ESP matches:
    nothing to judge against), and the run's ``esp_activations``, ``esp_active_s`` and
    ``max_esp_pressure_bar``."""
    import pandas as pd  # here: pandas costs start-up time the KPI names do not need

    rows = runs.to_dict("records") if isinstance(runs, pd.DataFrame) else [dict(r) for r in runs]
    baseline: dict[str, Mapping[str, Any]] = {}
    for row in rows:
        if row.get("variant") == "none" and row.get("maneuver_type") != "sis":
            key = _point_key(row)
            if key is not None:
                baseline.setdefault(key, row)
    out = []
    for row in rows:
        if row.get("variant") in (None, "none") or row.get("maneuver_type") == "sis":
            continue
        key = _point_key(row)
        reference = baseline.get(key) if key is not None else None
        count = row.get("esp_activations")
        count = None if count is None or _missing(count) else int(count)
        quiet = None if reference is None else _stable_on_path(reference)
        out.append(
            {
                "run_id": row.get("run_id"),
                "none_run_id": None if reference is None else reference.get("run_id"),
                "none_stable_on_path": quiet,
                "false_activation": None if quiet is None or count is None else bool(quiet and count > 0),
                "esp_activations": count,
                "esp_active_s": row.get("esp_active_s"),
                "max_esp_pressure_bar": row.get("max_esp_pressure_bar"),
            }
        )
    columns = ["run_id", "none_run_id", "none_stable_on_path", "false_activation", "esp_activations",
               "esp_active_s", "max_esp_pressure_bar"]  # fmt: skip
    # True / False / None as Python objects, whether or not a None is among them
    return pd.DataFrame(out, columns=columns).astype({"none_stable_on_path": object, "false_activation": object})
