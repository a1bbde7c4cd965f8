"""The results store: one Parquet file per run, readable by pandas, pyarrow, polars and DuckDB.

Layout
------
A store is a folder with two sub-folders::

    <store>/runs/<run_id>.parquet        exactly one row: identification, status, every scalar metric
    <store>/timeseries/<run_id>.parquet  one row per output sample: run_id, t, the signals (SI, angles in rad)

``run_id`` is a content hash of the resolved configuration (DESIGN §7), so it is also a safe
file name; :func:`write_run` checks that it is one (letters, digits, ``-``, ``_``, ``.``, not
starting with ``.`` or ``_``, which readers treat as hidden). Beside them a writer keeps
``<store>/.index.json``, a cache of what it stored (see "the index" below: :func:`read_index`),
which lets ``esp run`` find its stored runs without reading their files; readers never need it,
and a store without it (or with a stale one) is read as ever.

Atomicity
---------
Each file is written under a temporary name in its final folder (``.<run_id>.<pid>.<token>.tmp``),
then moved into place with :func:`os.replace`, which is atomic on POSIX and Windows within one
file system: a process that dies (Ctrl-C, kill -9, a lost worker) leaves either the whole file or
none. With ``ESP_STORE_SYNC=1`` in the environment (``esp run --durable`` sets it) each file is
also fsync'ed before the rename and the folder after it, so that the store survives a power cut or
an operating-system crash too; that costs about a quarter of a short run's time on a shared disk,
and serialises parallel writers, so it is off by default (a run file that a power cut left
unreadable is run again, not trusted). The timeseries is written first and the runs row last, and
an existing runs row is removed before its timeseries is replaced, so at every instant a runs row
implies a complete timeseries of that very run; a crash before the final rename simply leaves the
run undone and a re-run redoes it (``has_run`` is the resume test). A crash can leave a temporary
file behind; it never matches ``*.parquet`` and starts with ``.``, which pyarrow (and so pandas)
skips by default, so no reader ever opens one. :func:`clean_temporaries` removes them at the start
of a suite, only those whose writer (the pid in the name) is gone.

Integrity
---------
Nothing in the store is trusted blindly. Each runs row records its timeseries file's size
(``timeseries_bytes``) and sha256 (``timeseries_sha256``), computed from the bytes as they are
written (the file is encoded in memory first: the hash costs about 0.4 ms for a 13 s lane change's
0.6 MB, under 2 % of a write). :func:`has_run`, the resume test, is True only for a run stored
whole (:func:`stored_run`): a row that reads and is its file's run, a timeseries of the recorded
size and checksum; so a missing, truncated, rewritten or another run's timeseries is run again. A
row written before these columns (null there) falls back to a cheap test: the timeseries' footer
reads and its ``run_id`` column is the run's. Every file the store writes carries
``esp.store = runs|timeseries`` in its key-value metadata; a file in ``runs/`` that is not one
(nor an older esp's one-row runs file) is a stray and is ignored with a :class:`StoreWarning`.
:func:`verify` lists every damaged run, stray file and leftover (``esp store check``),
:func:`repair` removes them (the next ``esp run`` redoes the runs) and :func:`readable_runs` gives
a reader the whole runs and the list of the rest.

One writer
----------
A writer holds ``<store>/.lock`` (:func:`writer_lock`: created with ``O_CREAT | O_EXCL``, holding
the holder's pid, host and start time); a second writer waits for it, then refuses naming the
holder. The lock is stale, and taken over, when its pid no longer runs on this host, or when it
comes from another host and is older than :data:`LOCK_STALE_HOURS`. Readers take no lock.

Fixed schema
------------
Every ``runs/*.parquet`` file has the same schema, :data:`RUN_SCHEMA` (from :data:`RUN_COLUMNS`),
whatever metrics that run had: a missing metric is a typed null, not a missing column. Readers
that take the schema from one file (pyarrow datasets, pandas) therefore never drop or mistype a
column. To add a metric, add one line to :data:`METRIC_COLUMNS`; :func:`read_runs` reads with the
current schema, so files written before the extension read with nulls in the new column. (Raw
readers should then merge by name: DuckDB ``union_by_name=true``, polars ``pl.concat(..., how="diagonal")``.)
Timeseries files share the :data:`TIMESERIES_REQUIRED` columns (float64; ``esp_active`` bool) and
may add extra float64 columns; :func:`read_timeseries` merges them by name. A raw reader over the
whole folder takes the schema of one file, so it may not see an extra column: read one run's file,
or merge by name (DuckDB ``union_by_name=true``; polars: concatenate per-file frames with
``how="diagonal"``).

Reading
-------
pandas::

    runs = pd.read_parquet("store/runs")
    ts = pd.read_parquet("store/timeseries", filters=[("run_id", "==", run_id)])

pyarrow::

    import pyarrow.dataset as ds
    runs = ds.dataset("store/runs", format="parquet").to_table()

polars::

    runs = pl.read_parquet("store/runs/*.parquet")
    ts = pl.read_parquet(f"store/timeseries/{run_id}.parquet")

DuckDB (``maneuver`` holds the maneuver's display name, ``maneuver_type`` its file's ``type``)::

    SELECT variant, max_abs_beta_deg FROM read_parquet('store/runs/*.parquet', union_by_name = true)
        WHERE maneuver_type = 'iso3888_1';
    SELECT t, beta FROM read_parquet('store/timeseries/*.parquet', union_by_name = true) WHERE run_id = '...';

Units
-----
Every column's Parquet field metadata holds its unit under ``b"unit"`` and a short description
under ``b"description"`` (:data:`RUN_UNITS`, :data:`TIMESERIES_UNITS`: SI, angles in rad in the
timeseries; a metric whose name ends in a unit is in that unit, ``_deg`` degrees, ``_degps``
deg/s; ``tb_factor`` is in ``s*rad``; ``"1"`` dimensionless; ``""`` no unit: identifiers, text,
bools, timestamps, codes); each file also carries ``{column: unit}`` as JSON under the key
``esp.units`` of its key-value metadata, for readers that do not see Arrow field metadata. Files
written before units were stored have neither; :func:`column_units` gives the units of a store
either way. ::

    pq.read_schema("store/timeseries/<run_id>.parquet").field("beta").metadata[b"unit"]   # b'rad'
    SELECT value FROM parquet_kv_metadata('store/runs/<run_id>.parquet') WHERE key = 'esp.units';

Within esp use :func:`read_runs` and :func:`read_timeseries`: they name a missing or foreign store
in an :class:`~esp_cli.errors.InputError` and return nullable integer/boolean dtypes (``Int64``,
``boolean``), so a column's dtype does not depend on whether it holds a null.
"""

from __future__ import annotations

import errno
import hashlib
import json
import math
import os
import re
import socket
import sys
import time
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from esp_cli import __version__
from esp_cli.errors import InputError, printable
from esp_cli.kpi import LABELS

if TYPE_CHECKING:  # pandas, pyarrow.parquet and .dataset load in the functions that use them (start-up)
    import pandas as pd
    import pyarrow.dataset as ds

RUNS_DIR = "runs"
TIMESERIES_DIR = "timeseries"
TMP_SUFFIX = ".tmp"

STATUSES: tuple[str, ...] = ("ok", "spun", "diverged", "failed")
_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)  # created_utc's origin (microseconds since it, UTC)

# Identification of a run. Units: mu [-], speed_mps [m/s], amplitude_deg [deg].
ID_COLUMNS: dict[str, pa.DataType] = {
    "run_id": pa.string(),
    "suite": pa.string(),
    "maneuver": pa.string(),
    "maneuver_type": pa.string(),
    "vehicle": pa.string(),
    "vehicle_file": pa.string(),
    "variant": pa.string(),
    "mu": pa.float64(),
    "speed_mps": pa.float64(),
    "status": pa.string(),
    "series": pa.string(),
    "amplitude_deg": pa.float64(),
    "direction": pa.string(),
    "series_verdict": pa.string(),
    "sample": pa.int64(),  # Monte Carlo sample index (null outside a Monte Carlo suite)
    "created_utc": pa.timestamp("us", tz="UTC"),
    "tool_version": pa.string(),
    "config_json": pa.string(),
}

# Scalar metrics, units in the names. To add one, add a line here (append: the column order is
# part of what readers see). float64 unless stated.
METRIC_COLUMNS: dict[str, pa.DataType] = {
    # lane change
    "cone_hits": pa.int64(),
    "max_abs_beta_deg": pa.float64(),
    "max_abs_beta_course_deg": pa.float64(),
    "max_abs_yaw_rate_degps": pa.float64(),
    "max_lateral_deviation_m": pa.float64(),
    "exit_speed_mps": pa.float64(),
    "course_passed": pa.bool_(),
    # sine with dwell
    "r_peak_degps": pa.float64(),
    "ratio_cos_1000": pa.float64(),
    "ratio_cos_1750": pa.float64(),
    "y_bos_1070_m": pa.float64(),
    "y_inertial_bos_1070_m": pa.float64(),
    "swd_pass": pa.bool_(),
    # slowly increasing steer
    "sis_a_deg": pa.float64(),
    # step steer
    "t_response_s": pa.float64(),
    "t_peak_s": pa.float64(),
    "overshoot": pa.float64(),
    "tb_factor": pa.float64(),
    "ay_t_response_s": pa.float64(),
    "ay_overshoot": pa.float64(),
    # steady-state circle
    "understeer_gradient_deg_per_g": pa.float64(),
    "steady_yaw_rate_degps": pa.float64(),
    "steady_side_slip_deg": pa.float64(),
    "steady_ay_mps2": pa.float64(),
    # braking
    "stopping_distance_m": pa.float64(),
    "mean_deceleration_mps2": pa.float64(),
    "yaw_deviation_deg": pa.float64(),
    "heading_change_deg": pa.float64(),
    "lateral_drift_m": pa.float64(),
    # general
    "max_abs_ay_mps2": pa.float64(),
    "max_roll_deg": pa.float64(),
    "duration_s": pa.float64(),
    "esp_active_s": pa.float64(),
    "abs_active_s": pa.float64(),
    "stabilisation_time_s": pa.float64(),
    "swa_travel_deg": pa.float64(),
    "max_abs_m_control_nm": pa.float64(),
    "min_engine_torque_limit_nm": pa.float64(),
    "max_brake_pressure_bar": pa.float64(),
    # the ESP's estimator and monitor (esp.signals: estimated)
    "max_abs_beta_error_deg": pa.float64(),  # max |beta - beta_est| while the ESP is active
    "fault_detected_s": pa.float64(),  # when the monitor switched the ESP off (null: never)
    "esp_fault": pa.string(),  # why ("yaw_rate implausible", ...; null: no fault)
    # the ESP's interventions (esp_cli.metrics.intervention_metrics; with esp_active_s above). Whether
    # one is a false activation is judged across runs, not stored: esp_cli.kpi.false_activations
    "esp_activations": pa.int64(),
    "max_esp_pressure_bar": pa.float64(),
    # sine steer (esp_cli.maneuvers.types.sine_steer)
    "target_ay_ratio": pa.float64(),
}

# What the store itself records about a run's files (not a metric: the report does not compare
# them). Appended after the metrics; a row written before they existed reads them as null.
STORE_COLUMNS: dict[str, pa.DataType] = {
    "timeseries_bytes": pa.int64(),  # size of the timeseries file as written [bytes]
    "timeseries_sha256": pa.string(),  # sha256 of its bytes, hex
}

RUN_COLUMNS: dict[str, pa.DataType] = {**ID_COLUMNS, **METRIC_COLUMNS, **STORE_COLUMNS}

_TYPES = {"float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}

# --------------------------------------------------------------------------- units
#
# Every column's unit and a short description, written into its Parquet field metadata
# (keys UNIT_KEY, DESCRIPTION_KEY) so that a file read anywhere says what its numbers are.
# Units are ASCII: SI symbols, "*" for a product, "/" for a quotient, "^" for a power; "deg"
# where a column is stored in degrees (its name ends in _deg or _degps), "bar" where in bar;
# "1" for a dimensionless quantity (ratios, friction, slips, counts, 0/1 flags stored as
# float); "" for what is not a quantity (identifiers, text, bools, timestamps, codes). A
# column without a UNIT_KEY entry has no declared unit (a user's column nobody named one for).
# Each entry was read from where the column is produced: the runs row in
# esp_cli.suites.execute._row, the metrics in esp_cli.metrics and esp_cli.suites.execute
# (esp_metrics), the signals in esp_cli.contract's sensor and controller-output tables.

UNIT_KEY = b"unit"
DESCRIPTION_KEY = b"description"
UNITS_KEY = b"esp.units"  # the file's key-value metadata: {column: unit} as JSON
STORE_KEY = b"esp.store"  # the file's key-value metadata: b"runs" or b"timeseries", the store wrote it

RUN_UNITS: dict[str, tuple[str, str]] = {
    # identification (esp_cli.suites.execute._row)
    "run_id": ("", "content hash of the resolved configuration (docs/conventions.md)"),
    "suite": ("", "name of the suite that planned the run (null: a single maneuver)"),
    "maneuver": ("", "the maneuver's display name (its file's name:)"),
    "maneuver_type": ("", "the maneuver file's type (iso3888_1, sine_with_dwell, ...)"),
    "vehicle": ("", "the vehicle's name"),
    "vehicle_file": ("", "path of the vehicle file"),
    "variant": ("", "ESP variant: none, direct, duisburg, improved or redesigned"),
    "mu": ("1", "road friction coefficient of the maneuver"),
    "speed_mps": ("m/s", "the maneuver's speed"),
    "status": ("", "ok, spun, diverged or failed (esp_cli.suites.execute.run_status)"),
    "series": ("", "the series the run belongs to (null: none)"),
    "amplitude_deg": ("deg", "steering-wheel angle amplitude of the run"),
    "direction": ("", "first steer direction: left or right"),
    "series_verdict": ("", "pass or fail of the whole series (FMVSS 126)"),
    "sample": ("", "Monte Carlo sample index (null outside a Monte Carlo suite)"),
    "created_utc": ("", "when the run was stored (UTC)"),
    "tool_version": ("", "esp version that wrote the run"),
    "config_json": ("", "the resolved configuration, JSON"),
    # lane change (esp_cli.metrics.lane_change_metrics, esp_cli.maneuvers.types.lane_change)
    "cone_hits": ("1", "gate boundaries a body corner crossed (count)"),
    "max_abs_beta_deg": ("deg", "max |side slip| while faster than 2 m/s"),
    "max_abs_beta_course_deg": ("deg", "max |side slip| inside the course"),
    "max_abs_yaw_rate_degps": ("deg/s", "max |yaw rate|"),
    "max_lateral_deviation_m": ("m", "max |y - centre line| of the CoG in the course"),
    "exit_speed_mps": ("m/s", "speed over ground at the course exit"),
    "course_passed": ("", "no cone hit and status ok"),
    # sine with dwell (esp_cli.metrics.swd_metrics)
    "r_peak_degps": ("deg/s", "peak yaw rate after the steering reversal"),
    "ratio_cos_1000": ("1", "yaw rate 1.00 s after completion of steer / peak yaw rate"),
    "ratio_cos_1750": ("1", "yaw rate 1.75 s after completion of steer / peak yaw rate"),
    "y_bos_1070_m": ("m", "lateral displacement 1.07 s after beginning of steer (double integral of a_y)"),
    "y_inertial_bos_1070_m": ("m", "lateral displacement 1.07 s after beginning of steer, from the path"),
    "swd_pass": ("", "FMVSS 126 criteria met by this run"),
    # slowly increasing steer (esp_cli.metrics.sis_metrics)
    "sis_a_deg": ("deg", "SIS steering-wheel angle A that gives 0.3 g, rounded to 0.1 deg"),
    # step steer (esp_cli.metrics.step_steer_metrics)
    "t_response_s": ("s", "yaw-rate response time t(0.9 r_ss) - t50"),
    "t_peak_s": ("s", "yaw-rate peak response time"),
    "overshoot": ("1", "yaw-rate overshoot (r_max - r_ss) / r_ss"),
    "tb_factor": ("s*rad", "TB factor: peak time x |steady side slip| (side slip in rad)"),
    "ay_t_response_s": ("s", "lateral-acceleration response time"),
    "ay_overshoot": ("1", "lateral-acceleration overshoot"),
    # steady state (esp_cli.metrics.circle_metrics, steady_values)
    "understeer_gradient_deg_per_g": ("deg/g", "ISO 4138 understeer gradient (g = 9.81 m/s^2)"),
    "steady_yaw_rate_degps": ("deg/s", "mean yaw rate over the last second"),
    "steady_side_slip_deg": ("deg", "mean side slip over the last second"),
    "steady_ay_mps2": ("m/s^2", "mean lateral acceleration over the last second"),
    # braking (esp_cli.metrics.braking_metrics)
    "stopping_distance_m": ("m", "path length from brake start to standstill"),
    "mean_deceleration_mps2": ("m/s^2", "mean fully developed deceleration (UN R13-H)"),
    "yaw_deviation_deg": ("deg", "max |yaw angle change| after brake start"),
    "heading_change_deg": ("deg", "yaw angle change from brake start to the end (> 0 left)"),
    "lateral_drift_m": ("m", "y change from brake start to the end (road frame, > 0 left)"),
    # general (esp_cli.metrics.general_metrics, esp_cli.suites.execute.esp_metrics)
    "max_abs_ay_mps2": ("m/s^2", "max |lateral acceleration| (body frame)"),
    "max_roll_deg": ("deg", "max |roll angle|"),
    "duration_s": ("s", "length of the record"),
    "esp_active_s": ("s", "time the ESP intervened"),
    "abs_active_s": ("s", "time any wheel's ABS limited its pressure"),
    "stabilisation_time_s": ("s", "last instant |beta| > 2 deg or r off the single-track reference"),
    "swa_travel_deg": ("deg", "total steering-wheel travel"),
    "max_abs_m_control_nm": ("N*m", "max |control yaw moment M|"),
    "min_engine_torque_limit_nm": ("N*m", "lowest engine-torque limit applied (null: never limited)"),
    "max_brake_pressure_bar": ("bar", "largest wheel brake pressure"),
    "max_abs_beta_error_deg": ("deg", "max |beta - beta_est| while the ESP is active"),
    "fault_detected_s": ("s", "when the monitor switched the ESP off, from the run's start (null: never)"),
    "esp_fault": ("", "why the monitor switched the ESP off (null: no fault)"),
    "esp_activations": ("1", "ESP interventions: active spans, those less than 0.5 s apart merged (count)"),
    "max_esp_pressure_bar": ("bar", "largest wheel pressure above the driver's share: the ESP's (0: no ESP)"),
    "target_ay_ratio": ("1", "sine steer: peak |a_y| / target_ay (null: an amplitude given in the file)"),
    # the store's own record of the run's timeseries file (esp_cli.store.write_run)
    "timeseries_bytes": ("B", "size of the timeseries file as written (null: written before esp recorded it)"),
    "timeseries_sha256": ("", "sha256 of the timeseries file's bytes, hex (null: written before esp recorded it)"),
}

_WHEEL_NAMES = {"fl": "front left", "fr": "front right", "rl": "rear left", "rr": "rear right"}


def _per_wheel(pattern: str, unit: str, what: str) -> dict[str, tuple[str, str]]:
    return {pattern.format(w=w): (unit, f"{what}, {name} wheel") for w, name in _WHEEL_NAMES.items()}


# The sensor record (esp_cli.contract.SENSOR_NAMES) and the controller's outputs, as
# esp_cli.suites.execute.to_timeseries stores them; ISO 8855 axes, > 0 left (docs/conventions.md).
TIMESERIES_UNITS: dict[str, tuple[str, str]] = {
    "run_id": ("", "the run's id"),
    "t": ("s", "simulated time"),
    "x": ("m", "CoG position in the road frame, x"),
    "y": ("m", "CoG position in the road frame, y (> 0 left)"),
    "psi": ("rad", "yaw angle (> 0 counter-clockwise)"),
    "vx": ("m/s", "CoG velocity in the body frame, forward"),
    "vy": ("m/s", "CoG velocity in the body frame, left"),
    "v": ("m/s", "speed over ground sqrt(vx^2 + vy^2)"),
    "ax": ("m/s^2", "CoG acceleration in the body frame, forward"),
    "ay": ("m/s^2", "CoG acceleration in the body frame, left"),
    "yaw_rate": ("rad/s", "yaw rate r (> 0 turns left)"),
    "beta": ("rad", "side slip atan2(vy, vx)"),
    "delta_sw": ("rad", "steering-wheel angle (> 0 steers left)"),
    **_per_wheel("delta_{w}", "rad", "road-wheel toe angle"),
    **_per_wheel("omega_{w}", "rad/s", "wheel spin speed"),
    **_per_wheel("fz_{w}", "N", "wheel load"),
    **_per_wheel("fmax_{w}", "N", "maximum transferable lateral force F_max"),
    **_per_wheel("fx_{w}", "N", "tyre longitudinal force, wheel frame (> 0 driving)"),
    **_per_wheel("fy_{w}", "N", "tyre lateral force, wheel frame (> 0 left)"),
    **_per_wheel("p_{w}_bar", "bar", "wheel brake pressure"),
    **_per_wheel("abs_{w}", "1", "1 while the ABS limits the pressure, else 0"),
    **_per_wheel("slip_{w}", "1", "kinematic longitudinal slip (< 0 braking)"),
    "phi": ("rad", "roll angle (> 0 right side down)"),
    "engine_torque": ("N*m", "net engine torque"),
    "engine_speed": ("rad/s", "engine speed"),
    "gear": ("1", "engaged gear, 1-based"),
    "engine_torque_limit": ("N*m", "engine-torque limit applied (NaN: none)"),
    "m_ext": ("N*m", "external yaw moment applied (variant direct; > 0 left)"),
    **_per_wheel("mu_{w}", "1", "road friction coefficient under the wheel"),
    **_per_wheel("fxmax_{w}", "N", "peak longitudinal force D_x"),
    "p_mc_bar": ("bar", "master-cylinder pressure: the driver's brake pressure"),
    "abs_v_ref": ("m/s", "the ABS's reference speed, from the four wheel speeds only"),
    "yaw_rate_des": ("rad/s", "desired yaw rate r_des (NaN: no ESP)"),
    "beta_des": ("rad", "desired side slip beta_des (NaN: no ESP)"),
    "m_control": ("N*m", "saturated control yaw moment M (> 0 left; NaN: no ESP)"),
    "v_ref": ("m/s", "the controller's reference speed (NaN: no ESP)"),
    "beta_est": ("rad", "the side slip the controller used (NaN: no ESP)"),
    "mu_est": ("1", "the friction the controller used, mu_hat (NaN: no ESP)"),
    "esp_fault": ("", "0, or the code of the sensor fault that switched the ESP off (NaN: no ESP)"),
    "esp_active": ("", "true while the ESP intervenes"),
}


def _unit_entry(name: str, value: str | tuple[str, ...]) -> tuple[str, str]:
    if isinstance(value, str):
        return value, ""
    if not value or len(value) > 2 or not all(isinstance(v, str) for v in value):
        raise ValueError(f"column {name!r}: a unit is a str or (unit, description), not {value!r}")
    return (value[0], value[1] if len(value) == 2 else "")


def column_unit(name: str, table: str = "runs") -> tuple[str, str] | None:
    """(unit, description) of a runs (``table="runs"``) or timeseries column as this process
    knows it: from :data:`RUN_UNITS` / :data:`TIMESERIES_UNITS` (a registered column's too),
    else, for a runs column, the unit a maneuver type's ``labels`` give it
    (:data:`esp_cli.kpi.LABELS`, "-" read as "1"); None when nobody declared one."""
    units = RUN_UNITS if table == "runs" else TIMESERIES_UNITS
    if name in units:
        return units[name]
    if table == "runs" and name in LABELS:
        label, unit = LABELS[name]
        typ = RUN_COLUMNS.get(name)
        if unit in ("", "-"):  # LABELS writes "" for flags and counts, "-" for ratios
            unit = "" if typ is not None and not (pa.types.is_floating(typ) or pa.types.is_integer(typ)) else "1"
        return unit.replace("\u00b7", "*").replace("\u00b2", "^2").replace("\u00b3", "^3"), label
    return None


def _with_units(schema: pa.Schema, table: str) -> pa.Schema:
    """``schema`` with each known column's unit and description in its field metadata, and all
    units as JSON in the file's key-value metadata (:data:`UNITS_KEY`: SQL readers see only that)."""
    fields = []
    for field in schema:
        entry = column_unit(field.name, table)
        if entry is not None:
            meta = dict(field.metadata or {})
            meta[UNIT_KEY] = entry[0].encode()
            if entry[1]:
                meta[DESCRIPTION_KEY] = entry[1].encode()
            field = field.with_metadata(meta)
        fields.append(field)
    units = {f.name: f.metadata[UNIT_KEY].decode() for f in fields if f.metadata and UNIT_KEY in f.metadata}
    meta = {**(schema.metadata or {}), UNITS_KEY: json.dumps(units).encode(), STORE_KEY: table.encode()}
    return pa.schema(fields, metadata=meta)


RUN_SCHEMA: pa.Schema = _with_units(pa.schema(list(RUN_COLUMNS.items())), "runs")


def register_metric_columns(columns: Mapping[str, str | tuple[str, ...]]) -> None:
    """Add a maneuver type's own metric columns, appended after the built-in ones; a name
    already there must keep its type and unit. A value is the type (``float64``, ``int64`` or ``bool``),
    or (type, unit) or (type, unit, description): the unit goes into the column's field
    metadata (see :data:`RUN_UNITS` for the notation); without one, the unit of the type's
    ``labels`` is used. Files written with them keep them: :func:`read_runs` reads every column
    a file has, registered or not."""
    global RUN_SCHEMA
    for name, value in columns.items():
        kind, *unit = (value,) if isinstance(value, str) else tuple(value)
        if kind not in _TYPES:
            raise ValueError(f"metric column {name!r}: type {kind!r} is not one of {', '.join(_TYPES)}")
        if name in RUN_COLUMNS and RUN_COLUMNS[name] != _TYPES[kind]:
            raise ValueError(f"metric column {name!r} exists as {RUN_COLUMNS[name]}, not {kind}")
        if unit:
            entry = _unit_entry(name, tuple(unit))
            if name in RUN_UNITS and RUN_UNITS[name][0] != entry[0]:
                raise ValueError(f"metric column {name!r} is stored in {RUN_UNITS[name][0]!r}, not {entry[0]!r}")
            RUN_UNITS[name] = entry
        METRIC_COLUMNS.setdefault(name, _TYPES[kind])
        RUN_COLUMNS.setdefault(name, _TYPES[kind])
    RUN_SCHEMA = _with_units(pa.schema(list(RUN_COLUMNS.items())), "runs")


def register_signal_units(units: Mapping[str, str | tuple[str, str]]) -> None:
    """Declare the unit (and description) of extra timeseries columns a maneuver type or a
    user's code stores: name -> unit or (unit, description), notation as :data:`RUN_UNITS`.
    A built-in signal keeps its unit: redeclaring it differently is a ValueError."""
    for name, value in units.items():
        entry = _unit_entry(name, value)
        if name in TIMESERIES_UNITS and TIMESERIES_UNITS[name][0] != entry[0]:
            raise ValueError(f"signal {name!r} is stored in {TIMESERIES_UNITS[name][0]!r}, not {entry[0]!r}")
        TIMESERIES_UNITS[name] = entry


# A runs row without these cannot be found again by a report.
RUN_REQUIRED: tuple[str, ...] = ("run_id", "maneuver", "vehicle", "variant", "status")

# DESIGN §7 minimum. SI units, angles in rad, pressures in bar, torques in N·m, esp_active a flag.
TIMESERIES_REQUIRED: tuple[str, ...] = (
    "t",
    "x",
    "y",
    "psi",
    "vx",
    "vy",
    "yaw_rate",
    "beta",
    "ax",
    "ay",
    "delta_sw",
    "delta_fl",
    "delta_fr",
    "yaw_rate_des",
    "beta_des",
    "m_control",
    "p_fl_bar",
    "p_fr_bar",
    "p_rl_bar",
    "p_rr_bar",
    "engine_torque",
    "engine_torque_limit",
    "esp_active",
)
BOOL_SIGNALS: frozenset[str] = frozenset({"esp_active"})

# Not starting with '.' or '_': pyarrow would hide the file; no separators: it is a file name.
_RUN_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,199}")


# --------------------------------------------------------------------------- paths


def _check_run_id(run_id: Any) -> str:
    if not isinstance(run_id, str) or not _RUN_ID.fullmatch(run_id) or run_id.endswith(TMP_SUFFIX):
        raise ValueError(
            f"run_id {run_id!r} is not a safe file name (letters, digits, '.', '_', '-'; "
            "not starting with '.' or '_'; at most 200 characters)"
        )
    return run_id


def _run_file(store: Path, run_id: str) -> Path:
    return Path(store) / RUNS_DIR / f"{run_id}.parquet"


def _timeseries_file(store: Path, run_id: str) -> Path:
    return Path(store) / TIMESERIES_DIR / f"{run_id}.parquet"


def _parquet_files(folder: Path) -> list[Path]:
    """The store's data files in ``folder``, sorted; temporaries and foreign files are skipped."""
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.glob("*.parquet") if p.is_file() and not p.name.startswith((".", "_")))


def is_store(path: Path | str) -> bool:
    """True when ``path`` is a folder holding a ``runs/`` folder (it may hold no runs yet)."""
    return (Path(path) / RUNS_DIR).is_dir()


def has_run(store: Path | str, run_id: str) -> bool:
    """True when ``run_id`` is stored whole: its runs row reads and is that run's, and its
    timeseries is the file the row records (see :func:`stored_run`). This is the resume test: a
    run for which it is False is run again."""
    return stored_run(store, run_id) is not None


def stored_run(store: Path | str, run_id: str) -> dict | None:
    """The runs row of ``run_id`` (as :func:`read_run`) when the run is stored whole, else None.

    Whole means: ``runs/<run_id>.parquet`` reads, holds one row and that row's ``run_id`` is
    ``run_id``; and ``timeseries/<run_id>.parquet`` exists with the size and sha256 its row
    records (``timeseries_bytes``, ``timeseries_sha256``). A row written before esp recorded them
    falls back to a cheaper test: the timeseries' footer reads and its ``run_id`` column holds
    ``run_id`` only. So a missing, truncated, rewritten or another run's timeseries is not trusted.
    """
    store = Path(store)
    if not _run_file(store, _check_run_id(run_id)).is_file():
        return None
    try:
        row = read_run(store, run_id)
    except InputError:  # unreadable (a power cut without ESP_STORE_SYNC), or not a runs row
        return None
    if row.get("run_id") != run_id:
        return None
    if _timeseries_problem(store, run_id, row.get("timeseries_bytes"), row.get("timeseries_sha256")):
        return None
    return row


def _sha256(path: Path) -> str:
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def _owner(path: Path) -> set[str] | None:
    """The run ids in a timeseries file's ``run_id`` column; None when it does not read."""
    import pyarrow.parquet as pq

    try:
        column = pq.read_table(path, columns=["run_id"]).column("run_id")
    except (pa.ArrowException, OSError, KeyError):
        return None
    return {str(v) for v in column.unique().to_pylist()}


def _timeseries_problem(store: Path, run_id: str, size: Any, digest: Any) -> str | None:
    """What is wrong with the timeseries of ``run_id`` against what its row records (``size``
    [bytes], ``digest`` sha256 hex; null for a row written before they were recorded), or None."""
    path = _timeseries_file(store, run_id)
    try:
        actual = path.stat().st_size
    except FileNotFoundError:
        return "its timeseries is missing"
    except OSError as exc:
        return f"its timeseries cannot be read: {exc.strerror or exc}"
    recorded = not (size is None or _is_na(size) or digest is None or not isinstance(digest, str))

    def whose() -> str:
        owners = _owner(path)
        if owners is None:
            return ""
        others = sorted(owners - {run_id})
        return f"; it holds the samples of run {', '.join(others)}" if others else ""

    if recorded:
        if actual != int(size):
            cut = " (truncated)" if actual < int(size) else ""
            return f"its timeseries is {actual} bytes, its row records {int(size)}{cut}{whose()}"
        try:
            if _sha256(path) != digest:
                return f"its timeseries' sha256 differs from the one its row records (rewritten or damaged){whose()}"
        except OSError as exc:
            return f"its timeseries cannot be read: {exc.strerror or exc}"
        return None
    owners = _owner(path)  # a row from before checksums: the footer reads and the run is this one
    if owners is None:
        return "its timeseries does not read as Parquet (truncated or damaged)"
    others = sorted(owners - {run_id})
    if others:
        return f"its timeseries holds the samples of run {', '.join(others)}"
    return None


def _pid_of_temporary(path: Path) -> int | None:
    """The writer's pid in a temporary's name ``.<run_id>.<pid>.<token>.tmp``; None if it has none."""
    parts = path.name[1 : -len(TMP_SUFFIX)].rsplit(".", 2)
    if len(parts) == 3 and parts[1].isdigit():
        return int(parts[1])
    return None


# A temporary this old is debris whoever wrote it (no run's write takes a day).
TEMPORARY_MAX_AGE_S = 24 * 3600.0


def _temporary_in_flight(path: Path) -> bool:
    """Whether a temporary may still be written: its writer's pid runs on this host and the file
    is younger than :data:`TEMPORARY_MAX_AGE_S`. A name without a pid is another program's debris."""
    pid = _pid_of_temporary(path)
    if pid is None:
        return False
    try:
        if time.time() - path.stat().st_mtime > TEMPORARY_MAX_AGE_S:
            return False
    except OSError:
        return False
    return _pid_alive(pid)


def _temporaries(store: Path) -> list[Path]:
    found: list[Path] = []
    for sub in (RUNS_DIR, TIMESERIES_DIR):
        folder = Path(store) / sub
        if folder.is_dir():
            found.extend(p for p in folder.glob(f".*{TMP_SUFFIX}") if p.is_file())
    return sorted(found)


def clean_temporaries(store: Path | str) -> list[Path]:
    """Remove temporary files left by interrupted writes; returns the removed paths.

    Only a temporary whose writer is gone is removed: its name holds the writer's pid
    (``.<run_id>.<pid>.<token>.tmp``), and one whose pid still runs on this host is left alone
    (another process's write in flight), unless it is older than :data:`TEMPORARY_MAX_AGE_S`.
    A temporary without a pid in its name is removed. :func:`esp_cli.suites.command.run_suite`
    calls it under the store's :func:`writer_lock`.
    """
    removed: list[Path] = []
    for p in _temporaries(Path(store)):
        if not _temporary_in_flight(p):
            p.unlink(missing_ok=True)
            removed.append(p)
    return sorted(removed)


# --------------------------------------------------------------------------- writing


def _coerce(key: str, value: Any, typ: pa.DataType) -> Any:
    """A Python value of the column's type, or None; raises TypeError naming the column."""
    if value is None:
        return None
    ok = True
    if pa.types.is_string(typ):
        ok = isinstance(value, str)
        value = str(value) if ok else value
    elif pa.types.is_float64(typ):
        ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_)
        value = float(value) if ok else value
    elif pa.types.is_int64(typ):
        ok = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
        value = int(value) if ok else value
    elif pa.types.is_boolean(typ):
        ok = isinstance(value, bool | np.bool_)
        value = bool(value) if ok else value
    elif pa.types.is_timestamp(typ):
        # A naive time is ambiguous; the column is UTC.
        ok = isinstance(value, datetime) and value.tzinfo is not None
        value = value.astimezone(UTC) if ok else value
    else:  # a new column type in RUN_COLUMNS needs a branch here
        raise TypeError(f"run column {key!r}: no conversion for {typ}")
    if not ok:
        raise TypeError(f"run column {key!r}: {value!r} ({type(value).__name__}) is not {typ}")
    return value


def _is_na(value: Any) -> bool:
    """pandas' NA or NaT (only where pandas is loaded: no other value can be one)."""
    pd = sys.modules.get("pandas")
    return pd is not None and (value is pd.NA or value is pd.NaT)


def _missing(value: Any, typ: pa.DataType) -> bool:
    if _is_na(value):
        return True
    return isinstance(value, float) and math.isnan(value) and not pa.types.is_float64(typ)


def _run_table(row: Mapping[str, Any]) -> pa.Table:
    """The one-row runs table of ``row`` in RUN_SCHEMA; fills created_utc and tool_version."""
    unknown = [k for k in row if k not in RUN_COLUMNS]
    if unknown:
        raise KeyError(f"not a run column: {', '.join(map(repr, unknown))} (add it to esp_cli.store.METRIC_COLUMNS)")
    # A row read back from the store has pandas' missing values (NA in Int64/boolean columns, NaN
    # in string ones): they are the column's null.
    values = {k: None if _missing(v, RUN_COLUMNS[k]) else v for k, v in row.items()}
    values.setdefault("created_utc", datetime.now(UTC))
    values.setdefault("tool_version", __version__)
    config = values.get("config_json")
    if isinstance(config, Mapping):
        values["config_json"] = json.dumps(config, sort_keys=True)
    elif isinstance(config, str):
        try:
            json.loads(config)
        except json.JSONDecodeError as exc:
            raise ValueError(f"run column 'config_json' is not valid JSON: {exc}") from None
    missing = [k for k in RUN_REQUIRED if values.get(k) is None]
    if missing:
        raise ValueError(f"run row lacks {', '.join(missing)}")
    _check_run_id(values["run_id"])
    if values["status"] not in STATUSES:
        raise ValueError(f"run status {values['status']!r} is not one of {', '.join(STATUSES)}")
    coerced = {k: _coerce(k, values.get(k), typ) for k, typ in RUN_COLUMNS.items()}
    schema = RUN_SCHEMA
    if not all(f.metadata for f in schema):  # a type's labels registered after its columns
        schema = _with_units(schema, "runs")
    return pa.Table.from_arrays([_cell(coerced[f.name], f.type) for f in schema], schema=schema)


# The store builds its Arrow arrays from NumPy buffers itself (Array.from_buffers) rather than
# with pa.array or Table.from_pylist: those import pandas on their first call (to ask whether the
# values are a pandas object), 0.35-0.45 s of a one-run ``esp run`` that otherwise never loads it
# (measured). The Parquet bytes are the same (test_store: against Table.from_pylist / pa.array).
_NULL = pa.py_buffer(b"\x00")  # a one-row validity bitmap: null (bytes: immutable, shared by every null cell)
_NUMPY = {pa.float64(): np.float64, pa.int64(): np.int64}


def _cell(value: Any, typ: pa.DataType) -> pa.Array:
    """A one-row array of one of :func:`_coerce`'s values (str, float, int, bool, UTC datetime or
    None) in column type ``typ``."""
    null = value is None
    if pa.types.is_string(typ):
        data = b"" if null else value.encode("utf-8")
        values = [pa.py_buffer(np.array([0, len(data)], dtype=np.int32)), pa.py_buffer(data)]
    elif pa.types.is_timestamp(typ):  # microseconds since the epoch, UTC (RUN_SCHEMA's unit)
        values = [pa.py_buffer(np.array([0 if null else (value - _EPOCH) // timedelta(microseconds=1)], np.int64))]
    elif pa.types.is_boolean(typ):
        values = [pa.py_buffer(np.array([0 if null else int(value)], dtype=np.uint8))]
    else:  # float64, int64
        values = [pa.py_buffer(np.array([0 if null else value], dtype=_NUMPY[typ]))]
    return pa.Array.from_buffers(typ, 1, [_NULL if null else None, *values], null_count=int(null))


def run_id_array(run_id: str, rows: int) -> pa.Array:
    """A timeseries' ``run_id`` column: a string array of ``run_id`` on each of ``rows`` rows
    (built whole: Array.take would load pyarrow.compute, 0.07 s of a process's start)."""
    data = run_id.encode("utf-8")
    offsets = np.arange(rows + 1, dtype=np.int64) * len(data)
    if offsets[-1] > np.iinfo(np.int32).max:
        raise ValueError(f"{rows} rows of run id {run_id!r} exceed a string column's 2 GiB")
    return pa.Array.from_buffers(
        pa.string(), rows, [None, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(data * rows)]
    )


def _float_array(values: np.ndarray) -> pa.Array:
    """A float64 array of the 1-D ``values`` (NaN a value, not null: as pa.array builds it)."""
    if values.ndim != 1:
        raise ValueError(f"{values.ndim}-dimensional, not a column")
    values = np.ascontiguousarray(values, dtype=np.float64)  # native order: the buffer is read as it is
    return pa.Array.from_buffers(pa.float64(), len(values), [None, pa.py_buffer(values)])


def _bool_array(values: np.ndarray) -> pa.Array:
    """A bool array of the truth of ``values`` (bit-packed, least significant bit first: Arrow's layout)."""
    if values.ndim != 1:
        raise ValueError(f"{values.ndim}-dimensional, not a column")
    bits = np.packbits(np.asarray(values, dtype=bool), bitorder="little")
    return pa.Array.from_buffers(pa.bool_(), len(values), [None, pa.py_buffer(bits)])


def _timeseries_schema(names: tuple[str, ...]) -> pa.Schema:
    """The timeseries schema of these columns (run_id first): string, bool for a flag, else float64,
    with units (:func:`_with_units`); cached, keyed also by the units the columns have now (a unit
    registered later gives a new schema)."""
    key = (names, tuple(TIMESERIES_UNITS.get(n) for n in names))
    schema = _TS_SCHEMAS.get(key)
    if schema is None:
        types = [pa.string(), *(pa.bool_() if n in BOOL_SIGNALS else pa.float64() for n in names[1:])]
        schema = _with_units(pa.schema(list(zip(names, types, strict=True))), "timeseries")
        if len(_TS_SCHEMAS) >= 64:
            _TS_SCHEMAS.clear()
        _TS_SCHEMAS[key] = schema
    return schema


_TS_SCHEMAS: dict[tuple, pa.Schema] = {}


def _timeseries_table(run_id: str, frame: pd.DataFrame | Mapping[str, Any]) -> pa.Table:
    """The timeseries table: run_id, the required signals in order, then the caller's extras.

    ``frame`` is a DataFrame or a mapping of column name to 1-D array (all of one length; its
    ``run_id``, if any, an array or a str): the same table from the same columns. A mapping skips
    pandas' per-column lookups (about 30 us a column: 2 ms a run for the 70 columns of a run)."""
    is_mapping = isinstance(frame, Mapping)
    columns = list(frame.keys()) if is_mapping else list(frame.columns)
    missing = [c for c in TIMESERIES_REQUIRED if c not in columns]
    if missing:
        raise ValueError(f"timeseries of run {run_id!r} lacks {', '.join(missing)}")
    if not is_mapping and frame.columns.duplicated().any():
        raise ValueError(f"timeseries of run {run_id!r} has duplicate columns")
    required = set(TIMESERIES_REQUIRED)
    for name in columns:
        if not isinstance(name, str):
            raise ValueError(f"timeseries column name {name!r} is not a string")
    names = ("run_id", *TIMESERIES_REQUIRED, *(c for c in columns if c not in required and c != "run_id"))
    rows = len(frame) if not is_mapping else len(np.asarray(frame["t"]))
    if "run_id" in columns:
        given = frame["run_id"]
        if is_mapping and isinstance(given, str):
            given = [given] * rows
        given = np.asarray(given, dtype=object) if is_mapping else given.astype(str)
        if len(given) != rows or not (given == run_id).all():
            raise ValueError(f"timeseries run_id column disagrees with the row's run_id {run_id!r}")
    # the run's id on every row, built whole (run_id_array)
    arrays = [run_id_array(run_id, rows)]
    for name in names[1:]:
        col = frame[name]
        try:
            if name in BOOL_SIGNALS:
                values = np.asarray(col, dtype=float) if is_mapping else col.to_numpy(dtype=float)
                if not np.isfinite(values).all():
                    raise ValueError("not finite")
                arrays.append(_bool_array(values != 0.0))
            else:
                values = np.asarray(col, dtype=np.float64) if is_mapping else col.to_numpy(dtype=np.float64)
                arrays.append(_float_array(values))
        except (TypeError, ValueError) as exc:
            kind = "a finite flag" if name in BOOL_SIGNALS else "float"
            raise ValueError(f"timeseries column {name!r} of run {run_id!r} is not {kind}: {exc}") from None
        if len(arrays[-1]) != rows:
            raise ValueError(f"timeseries column {name!r} of run {run_id!r} has {len(arrays[-1])} rows, not {rows}")
    return pa.Table.from_arrays(arrays, schema=_timeseries_schema(names))


def durable() -> bool:
    """Whether writes are fsync'ed (``ESP_STORE_SYNC=1``): read at each write, so that worker
    processes started with the variable follow it."""
    return os.environ.get("ESP_STORE_SYNC", "0") == "1"


def _fsync_dir(folder: Path) -> None:
    # Makes the rename durable on POSIX; Windows cannot open a folder, and there it is not needed.
    if not durable():
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


# Dictionary pages and statistics for the columns readers filter on only: the float signals
# neither repeat nor get filtered, and encoding them so cost 3x the write time.
TIMESERIES_WRITE = {"use_dictionary": ["run_id"], "write_statistics": ["run_id", "t"], "write_batch_size": 16384}
# (write_batch_size: the column writers take the values 16384 at a time, not 1024: the same bytes
# (pages still close at data_page_size), 0.26 ms less of a lane change's 2.9 ms encoding, measured)
# A runs file is one row: dictionary pages repeat nothing there (0.33 ms of its 2.8 ms encoding,
# measured on a busy machine; statistics stay, for readers that filter files on them).
RUNS_WRITE = {"use_dictionary": False}


def _encode(table: pa.Table, **options: Any) -> pa.Buffer:
    """``table`` as the bytes of a Parquet file (in memory: its size and checksum are known before
    it is written, at no second read)."""
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, **options)
    return sink.getvalue()


def _write_atomic(data: pa.Buffer | bytes, final: Path) -> None:
    """Write ``data`` to ``final`` through a hidden temporary in the same folder."""
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.parent / f".{final.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}{TMP_SUFFIX}"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            if durable():
                os.fsync(fh.fileno())
        os.replace(tmp, final)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if exc.filename is None:  # write/fsync errors (ENOSPC, EIO) carry no file name: say which file
            raise OSError(exc.errno, exc.strerror or str(exc), str(final)) from exc
        raise
    except BaseException:  # Ctrl-C included: leave no temporary behind when we can help it
        tmp.unlink(missing_ok=True)
        raise
    _fsync_dir(final.parent)


def _with_value(table: pa.Table, name: str, value: Any) -> pa.Table:
    index = table.schema.get_field_index(name)
    field = table.schema.field(index)
    return table.set_column(index, field, _cell(value, field.type))


def write_run(
    store: Path | str, row: Mapping[str, Any], timeseries: pd.DataFrame | Mapping[str, Any]
) -> dict[str, Any]:
    """Store one run atomically: its timeseries, then its runs row (replacing an earlier one).

    ``row`` maps RUN_COLUMNS names to values; it needs ``run_id``, ``maneuver``, ``vehicle``,
    ``variant`` and ``status``; any other column may be omitted (null). ``created_utc`` defaults
    to now, ``tool_version`` to this package's version; ``config_json`` may be a str of JSON or a
    mapping (dumped with sorted keys). NaN is stored as NaN, not null. ``timeseries`` needs the
    TIMESERIES_REQUIRED columns; other columns are stored as float64; its index is dropped. It may
    also be a mapping of column name to 1-D array, in the frame's column order (the same file).
    ``timeseries_bytes`` and ``timeseries_sha256`` are always those of the file written here
    (any value in ``row`` is replaced): :func:`stored_run` checks the file against them. Returns
    them (``{"timeseries_bytes": ..., "timeseries_sha256": ...}``): a row updated with them can be
    given to :func:`rewrite_row` later, when only the row changes.

    Raises KeyError for a key not in RUN_COLUMNS, ValueError for a missing required key or
    timeseries column, a bad status or run_id, and TypeError for a value of the wrong type.
    """
    store = Path(store)
    runs_table = _run_table(row)  # validate everything before touching the disk
    run_id = runs_table.column("run_id")[0].as_py()
    ts_bytes = _encode(_timeseries_table(run_id, timeseries), **TIMESERIES_WRITE)
    # sha256 runs at about 1.5 GB/s here: 0.4 ms for the 0.6 MB of a 13 s lane change
    record = {"timeseries_bytes": int(ts_bytes.size), "timeseries_sha256": hashlib.sha256(ts_bytes).hexdigest()}
    for name, value in record.items():
        runs_table = _with_value(runs_table, name, value)
    (store / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    (store / TIMESERIES_DIR).mkdir(parents=True, exist_ok=True)
    # Drop the old row first: while the timeseries is being replaced the run counts as undone.
    run_file = _run_file(store, run_id)
    if run_file.exists():
        run_file.unlink()
        _fsync_dir(run_file.parent)
    _write_atomic(ts_bytes, _timeseries_file(store, run_id))
    _write_atomic(_encode(runs_table, **RUNS_WRITE), run_file)
    _remember(store, run_id, runs_table)
    return record


def rewrite_row(store: Path | str, row: Mapping[str, Any]) -> None:
    """Replace the runs row of a stored run (its timeseries stays): for keys that are not the
    run's content, such as the suite position the report orders by, or a series' verdict. Atomic
    like :func:`write_run`; raises InputError when the run has no timeseries (a row must never point
    to none). ``row`` should carry the file's ``timeseries_bytes`` and ``timeseries_sha256`` (a row
    read from the store has them; :func:`write_run` returns them): without them the run reads as
    written before esp recorded them, unchecked."""
    store = Path(store)
    table = _run_table(row)
    run_id = table.column("run_id")[0].as_py()
    if not _timeseries_file(store, run_id).is_file():
        raise InputError(store, None, f"run {run_id} has no timeseries: its row is not rewritten")
    kept = _keep_nulls(_run_file(store, run_id), row)
    if kept is not row:
        table = _run_table(kept)
    _write_atomic(_encode(table, **RUNS_WRITE), _run_file(store, run_id))
    # indexed as whole only if its timeseries still is the file the row records (a stat and a sha256):
    # a file changed since (outside esp) is then found by the next run's check, not trusted by stamp
    size, digest = row.get("timeseries_bytes"), row.get("timeseries_sha256")
    if size is None or digest is None or _timeseries_problem(store, run_id, size, digest) is None:
        _remember(store, run_id, table)
    else:
        written_entry(store, run_id)  # nor by the entry its first write left


def _keep_nulls(run_file: Path, row: Mapping[str, Any]) -> Mapping[str, Any]:
    """``row`` with None where it has NaN and the stored row ``run_file`` has null: a row read back
    through pandas (:func:`read_run`) turns null floats into NaN, and a rewrite of its other keys
    must not store them as NaN (SQL's IS NULL and the index would see a value). ``row`` itself when
    nothing changes or there is no readable stored row."""
    import pyarrow.parquet as pq

    try:
        old = pq.read_table(run_file).to_pylist()[0]
    except (OSError, pa.ArrowException, IndexError):
        return row
    nulls = [k for k, v in row.items() if isinstance(v, float) and math.isnan(v) and k in old and old[k] is None]
    return {**row, **dict.fromkeys(nulls)} if nulls else row


# --------------------------------------------------------------------------- reading


def _nullable_dtype(typ: pa.DataType) -> Any:
    import pandas as pd

    # Without this an int column turns float and a bool column object as soon as one value is null.
    if pa.types.is_int64(typ):
        return pd.Int64Dtype()
    if pa.types.is_boolean(typ):
        return pd.BooleanDtype()
    return None


def _filter_expression(filters: Mapping[str, Any]) -> ds.Expression | None:
    import pyarrow.dataset as ds

    expr: ds.Expression | None = None
    for key, value in filters.items():
        if key not in RUN_COLUMNS:
            raise KeyError(f"not a run column: {key!r}")
        field = ds.field(key)
        if value is None:
            term = field.is_null()
        elif isinstance(value, list | tuple | set | frozenset):
            term = field.isin(list(value))
        else:
            term = field == value
        expr = term if expr is None else expr & term
    return expr


def read_runs(store: Path | str, **filters: Any) -> pd.DataFrame:
    """All runs rows, oldest first, columns in RUN_COLUMNS order.

    ``filters`` are equalities on run columns (``maneuver="iso3888_1", variant="improved"``);
    a list/tuple/set value means "one of", None means null. No match gives an empty frame with
    the RUN_COLUMNS columns. int64 columns come back as ``Int64``, bool ones as ``boolean``.

    Raises InputError when ``store`` is not a store (no runs/ folder) or holds no runs, and
    KeyError for a filter that is not a run column.
    """
    store = Path(store)
    if not is_store(store):
        raise InputError(store, None, f"not a results store: no {RUNS_DIR}/ folder")
    files = _parquet_files(store / RUNS_DIR)
    if not files:
        raise InputError(store, None, f"the results store holds no runs ({RUNS_DIR}/ has no .parquet file)")
    expr = _filter_expression(filters)
    files = _run_files(store, files, warn=True)
    if not files:
        raise InputError(store, None, f"the results store holds no runs (only files esp did not write in {RUNS_DIR}/)")
    return _read_rows(store, files, expr)


def _read_rows(store: Path, files: list[Path], expr: ds.Expression | None = None) -> pd.DataFrame:
    import pyarrow.dataset as ds

    if not files:
        return RUN_SCHEMA.empty_table().to_pandas(types_mapper=_nullable_dtype)
    # The explicit schema reads files written before a metric was added (null there) and fixes the
    # order; a maneuver type's own columns that this process has not registered are added after it.
    try:
        schema = _store_schema(files)
        table = ds.dataset([str(p) for p in files], schema=schema, format="parquet").to_table(filter=expr)
    except (pa.ArrowException, OSError) as exc:
        bad = next((p for p in files if not _readable(p)), store / RUNS_DIR)
        raise InputError(bad, None, f"not a readable run file of this store: {exc}") from None
    frame = table.to_pandas(types_mapper=_nullable_dtype)
    return frame.sort_values(["created_utc", "run_id"], kind="stable").reset_index(drop=True)


class StoreWarning(UserWarning):
    """A file in the store that esp does not read (a stray file in ``runs/``)."""


def _stray_reason(path: Path, kind: str) -> str | None:
    """Why ``path`` (in ``runs/`` when ``kind == "runs"``, else ``timeseries/``) is not a file the
    store wrote, or None when it is one. A file carries ``esp.store`` in its key-value metadata
    since esp recorded it; an older runs file is recognised by one row with the required columns,
    an older timeseries file by its ``run_id`` and ``t`` columns. Raises OSError / ArrowException
    when the file does not read."""
    try:
        path.name.encode("utf-8")
    except UnicodeEncodeError:  # a byte Python keeps as a surrogate escape: pyarrow cannot open the file
        return "its name is not UTF-8 text (pyarrow opens UTF-8 names only)"
    st = path.stat()
    schema, rows = _file_info(str(path), st.st_mtime_ns, st.st_size)
    marker = (schema.metadata or {}).get(STORE_KEY)
    if marker is not None and marker != kind.encode():
        return f"an esp {marker.decode(errors='replace')} file, not a {kind} file"
    if kind == "runs":
        if marker is None and not all(
            n in schema.names and pa.types.is_string(schema.field(n).type) for n in RUN_REQUIRED
        ):
            return f"not written by esp (no {STORE_KEY.decode()} marker, without the {', '.join(RUN_REQUIRED)} columns)"
        if rows != 1:
            return f"holds {rows} rows (a runs file holds one)"
        return None
    if marker is None and not {"run_id", "t"} <= set(schema.names):
        return f"not written by esp (no {STORE_KEY.decode()} marker, without run_id and t columns)"
    return None


def _run_files(store: Path, files: list[Path], warn: bool) -> list[Path]:
    """``files`` of ``runs/`` without the stray ones (a :class:`StoreWarning` each when ``warn``);
    a file that does not read is kept (its reader names it)."""
    kept = []
    for path in files:
        try:
            reason = _stray_reason(path, "runs")
        except (pa.ArrowException, OSError):
            reason = None
        if reason is None:
            kept.append(path)
        elif warn:
            warnings.warn(
                f"{printable(path)}: not a run of this store, ignored: {reason} "
                f"(esp store check {store} --repair moves it out)",
                StoreWarning,
                stacklevel=3,
            )
    return kept


def _store_schema(files: list[Path]) -> pa.Schema:
    """RUN_SCHEMA, then any column a file has beyond it (each file's schema read once per version)."""
    extra: dict[str, pa.Field] = {}
    for path in files:
        st = path.stat()
        for field in _file_schema(str(path), st.st_mtime_ns, st.st_size):
            if field.name not in RUN_COLUMNS and field.name not in extra:
                extra[field.name] = field  # with the unit its writer gave it
    return pa.schema([*RUN_SCHEMA, *extra.values()])


@lru_cache(maxsize=100_000)
def _file_info(path: str, mtime_ns: int, size: int) -> tuple[pa.Schema, int]:
    """A Parquet file's Arrow schema and row count (cached per version of the file)."""
    import pyarrow.parquet as pq

    meta = pq.read_metadata(path)
    return meta.schema.to_arrow_schema(), meta.num_rows


def _file_schema(path: str, mtime_ns: int, size: int) -> pa.Schema:
    return _file_info(path, mtime_ns, size)[0]


def _readable(path: Path) -> bool:
    import pyarrow.parquet as pq

    try:
        pq.read_metadata(path)
        return True
    except (pa.ArrowException, OSError):
        return False


def read_run(store: Path | str, run_id: str) -> dict:
    """The runs row of one run as a dict (reads only that run's file)."""
    import pyarrow.parquet as pq

    path = _run_file(Path(store), _check_run_id(run_id))
    try:
        table = pq.read_table(path, schema=RUN_SCHEMA)
    except (pa.ArrowException, OSError) as exc:
        raise InputError(path, None, f"not a readable run file of this store: {exc}") from None
    if table.num_rows != 1:
        raise InputError(path, None, f"not a run file of this store: {table.num_rows} rows (a runs file holds one)")
    return table.to_pandas(types_mapper=_nullable_dtype).iloc[0].to_dict()


def read_timeseries(store: Path | str, run_ids: Iterable[str] | None = None) -> pd.DataFrame:
    """The timeseries of ``run_ids`` (all runs when None), in that order, each in time order.

    Columns: run_id, TIMESERIES_REQUIRED, then the union of the extra columns (NaN where a run
    lacks one). Raises InputError when ``store`` is not a store or a requested run has no
    timeseries.
    """
    import pyarrow.parquet as pq

    store = Path(store)
    if not is_store(store):
        raise InputError(store, None, f"not a results store: no {RUNS_DIR}/ folder")
    if run_ids is None:
        files = [p for p in _parquet_files(store / TIMESERIES_DIR) if _is_timeseries_file(p)]
    else:
        ids = list(dict.fromkeys(_check_run_id(r) for r in ([run_ids] if isinstance(run_ids, str) else run_ids)))
        files = [_timeseries_file(store, r) for r in ids]
        absent = [r for r, p in zip(ids, files, strict=True) if not p.is_file()]
        if absent:
            raise InputError(store, None, f"no timeseries for run(s) {', '.join(absent)}")
    if not files:
        empty = pa.schema(
            [("run_id", pa.string())]
            + [(c, pa.bool_() if c in BOOL_SIGNALS else pa.float64()) for c in TIMESERIES_REQUIRED]
        )
        return empty.empty_table().to_pandas()
    try:
        tables = [pq.read_table(p) for p in files]
    except (pa.ArrowException, OSError) as exc:
        bad = next((p for p in files if not _readable(p)), store / TIMESERIES_DIR)
        raise InputError(bad, None, f"not a readable timeseries file of this store: {exc}") from None
    # Runs may carry different extra signals: merge by name, nulls where absent.
    table = pa.concat_tables(tables, promote_options="default")
    return table.to_pandas()


def _is_timeseries_file(path: Path) -> bool:
    try:
        return _stray_reason(path, "timeseries") is None
    except (pa.ArrowException, OSError):
        return True  # its reader names it


def column_info(
    store: Path | str, run_ids: Iterable[str] | None = None
) -> dict[str, dict[str, tuple[str | None, str]]]:
    """(unit, description) of every column the store holds: ``{"runs": {...}, "timeseries": {...}}``,
    columns in the order :func:`read_runs` and :func:`read_timeseries` give them; the timeseries
    ones over ``run_ids`` (all runs when None).

    A column's unit is the one its files carry in their field metadata (:data:`UNIT_KEY`); for
    files written before units were stored, the one this process knows (:func:`column_unit`);
    None when neither declares one. Raises InputError when ``store`` is not a store, holds no
    runs, lacks a requested run's timeseries, or two files give one column different units.
    """
    store = Path(store)
    if not is_store(store):
        raise InputError(store, None, f"not a results store: no {RUNS_DIR}/ folder")
    run_files = _parquet_files(store / RUNS_DIR)
    if not run_files:
        raise InputError(store, None, f"the results store holds no runs ({RUNS_DIR}/ has no .parquet file)")
    run_files = _run_files(store, run_files, warn=False)
    if run_ids is None:
        ts_files = [p for p in _parquet_files(store / TIMESERIES_DIR) if _is_timeseries_file(p)]
    else:
        ids = [_check_run_id(r) for r in ([run_ids] if isinstance(run_ids, str) else run_ids)]
        ts_files = [_timeseries_file(store, r) for r in ids]
        absent = [r for r, p in zip(ids, ts_files, strict=True) if not p.is_file()]
        if absent:
            raise InputError(store, None, f"no timeseries for run(s) {', '.join(absent)}")
    runs_order = [*RUN_COLUMNS]
    ts_order = ["run_id", *TIMESERIES_REQUIRED]
    return {
        "runs": _units_of(run_files, runs_order, "runs"),
        "timeseries": _units_of(ts_files, ts_order, "timeseries"),
    }


def column_units(store: Path | str, run_ids: Iterable[str] | None = None) -> dict[str, dict[str, str | None]]:
    """The unit of every column the store holds, ``{"runs": {column: unit}, "timeseries": {...}}``
    (None: no declared unit); see :func:`column_info`."""
    return {table: {c: u for c, (u, _) in cols.items()} for table, cols in column_info(store, run_ids).items()}


def _units_of(files: list[Path], order: list[str], table: str) -> dict[str, tuple[str | None, str]]:
    found: dict[str, tuple[str, str, Path]] = {}
    names = dict.fromkeys(order)
    for path in files:
        try:
            st = path.stat()
            schema = _file_schema(str(path), st.st_mtime_ns, st.st_size)
        except (pa.ArrowException, OSError) as exc:
            raise InputError(path, None, f"not a readable file of this store: {exc}") from None
        for field in schema:
            names.setdefault(field.name)
            meta = field.metadata or {}
            if UNIT_KEY not in meta:
                continue
            unit, text = meta[UNIT_KEY].decode(), meta.get(DESCRIPTION_KEY, b"").decode()
            if field.name not in found:
                found[field.name] = (unit, text, path)
            elif found[field.name][0] != unit:
                raise InputError(
                    path, field.name, f"stored in {unit!r}, but in {found[field.name][0]!r} in {found[field.name][2]}"
                )
    out: dict[str, tuple[str | None, str]] = {}
    for name in names:
        if name in found:
            out[name] = found[name][:2]
        else:
            known = column_unit(name, table)
            out[name] = known if known is not None else (None, "")
    return out


# --------------------------------------------------------------------------- one writer
#
# A store has one writer at a time: `esp run` (run_suite) holds <store>/.lock while it cleans
# temporaries and writes. Readers (esp report, read_runs) take no lock: every file appears by an
# atomic rename, so a reader sees whole runs whatever a writer does.

LOCK_FILE = ".lock"
# A lock from another host (a store on a shared file system) whose process cannot be asked.
LOCK_STALE_HOURS = 24.0
# How long a second writer waits for the holder before it gives up (ESP_STORE_LOCK_WAIT overrides).
LOCK_WAIT_S = 10.0
# A lock file that does not parse yet is being written by its creator, for this long at most.
_LOCK_WRITE_S = 60.0


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host (a zombie counts as gone). On Windows, where
    ``os.kill(pid, 0)`` would end the process, every pid counts as running (locks there go
    stale by age only)."""
    if pid <= 0:
        return False
    if os.name == "nt":
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it runs
        pass
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True  # no /proc (macOS): kill(0) said it runs
    return state not in ("Z", "X")


def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux /proc/<pid>/stat field 22),
    which tells a reused pid from its first owner; None where there is no /proc."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _lock_path(store: Path) -> Path:
    return Path(store) / LOCK_FILE


def lock_holder(store: Path | str) -> dict | None:
    """The holder of the store's writer lock (``pid``, ``host``, ``started_utc``, ``command``),
    None when nobody holds it; ``{}`` when the lock file does not parse (being written)."""
    try:
        text = _lock_path(Path(store)).read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        info = json.loads(text)
    except json.JSONDecodeError:
        return {}
    return info if isinstance(info, dict) else {}


def _stale(info: dict, age_s: float) -> str | None:
    """Why a lock is stale, or None while its holder may live. The rule: on this host, the
    holder's pid no longer runs (or now belongs to a process started later: a reused pid); from
    another host, the lock is older than :data:`LOCK_STALE_HOURS`; a lock file that does not parse,
    older than a minute (a creator that died between creating and writing it)."""
    if not info:
        return "it does not parse and is older than a minute" if age_s > _LOCK_WRITE_S else None
    pid = info.get("pid")
    if info.get("host") == socket.gethostname() and isinstance(pid, int):
        if not _pid_alive(pid):
            return f"process {pid} is gone"
        start = _process_start(pid)
        if start is not None and info.get("pid_start") not in (None, start):
            return f"pid {pid} belongs to another process now"
        return None
    if age_s > LOCK_STALE_HOURS * 3600:
        return f"it is older than {LOCK_STALE_HOURS:g} h and from another host"
    return None


def _describe(info: dict) -> str:
    if not info:
        return "a process that is creating the lock"
    what = f"process {info.get('pid')} on {info.get('host')} since {info.get('started_utc')}"
    return what + (f" ({info['command']})" if info.get("command") else "")


def _break_stale(lock: Path, seen: bytes) -> None:
    """Remove a stale lock, unless another process replaced it meanwhile: under a second lock
    (``.lock.break``) the file is read again and removed only if it is still the one judged stale."""
    breaker = lock.with_name(LOCK_FILE + ".break")
    try:
        fd = os.open(breaker, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    except FileExistsError:
        try:  # a breaker that died within these lines left it
            if time.time() - breaker.stat().st_mtime > _LOCK_WRITE_S:
                breaker.unlink(missing_ok=True)
        except OSError:
            pass
        return
    try:
        try:
            if lock.read_bytes() == seen:
                lock.unlink()
        except FileNotFoundError:
            pass
    finally:
        os.close(fd)
        breaker.unlink(missing_ok=True)


def _create_lock(lock: Path, data: bytes) -> bool:
    """Create ``lock`` holding ``data``, atomically and never empty (an empty lock, seen between
    an O_EXCL create and its write, was judged stale by two waiters at once): the data is written
    to a temporary and hard-linked into place, which fails if the lock exists. Returns False when
    another holder's lock exists. A file system without hard links gets O_EXCL and a write."""
    tmp = lock.with_name(f"{LOCK_FILE}.{os.getpid()}.{uuid.uuid4().hex[:8]}{TMP_SUFFIX}")
    with open(tmp, "wb") as fh:
        fh.write(data)
    try:
        os.link(tmp, lock)
        return True
    except FileExistsError:
        return False
    except OSError as exc:
        if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV):
            raise
        try:
            fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            return False
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        return True
    finally:
        tmp.unlink(missing_ok=True)


@contextmanager
def writer_lock(
    store: Path | str, wait_s: float | None = None, on_wait: Callable[[str], None] | None = None
) -> Iterator[dict]:
    """Hold the store's writer lock, ``<store>/.lock``, for the ``with`` block.

    The lock file is created atomically (``O_CREAT | O_EXCL``) and holds JSON: the holder's
    ``pid``, ``host``, ``started_utc``, ``command`` line, the pid's start time (``pid_start``)
    and a random ``token``; it is removed at the end of the block only if it is still this
    holder's. A lock held by another process is waited for up to ``wait_s`` seconds (default
    ``ESP_STORE_LOCK_WAIT`` or :data:`LOCK_WAIT_S`), ``on_wait`` told once with the holder's
    description; then InputError naming the lock file and its holder. A stale lock (see
    :func:`_stale`: the holder's pid is gone on this host, or it is older than
    :data:`LOCK_STALE_HOURS` from another host) is removed and taken. The store folder is created.
    """
    store = Path(store)
    if wait_s is None:
        try:
            wait_s = float(os.environ.get("ESP_STORE_LOCK_WAIT", LOCK_WAIT_S))
        except ValueError:
            wait_s = LOCK_WAIT_S
    store.mkdir(parents=True, exist_ok=True)
    lock = _lock_path(store)
    info = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
        "command": " ".join(sys.argv)[:300],
        "pid_start": _process_start(os.getpid()),
        "token": uuid.uuid4().hex,
    }
    deadline = time.monotonic() + max(0.0, wait_s)
    told = False
    held = False
    while not held:
        try:
            held = _create_lock(lock, json.dumps(info).encode())
            if held:
                break
            try:
                seen = lock.read_bytes()
                age = time.time() - lock.stat().st_mtime
            except FileNotFoundError:
                continue  # released meanwhile: try again at once
            holder = (lock_holder(store) if seen else {}) or {}
            if _stale(holder, age) is not None:
                _break_stale(lock, seen)
                continue
            if time.monotonic() >= deadline:
                raise InputError(
                    lock,
                    None,
                    f"the store is being written by {_describe(holder)}: one writer at a time. "
                    "Wait for it to end, or use another --store (if that process is gone for good, "
                    "delete this file)",
                ) from None
            if on_wait is not None and not told:
                on_wait(f"waiting for {_describe(holder)}, which writes to {store}")
                told = True
            time.sleep(0.2)
        except OSError as exc:
            if exc.errno not in (errno.EROFS, errno.EACCES, errno.EPERM):
                raise
            # A store nobody here may write to (a read-only disk, another user's): there is no
            # writer to exclude; runs already stored are read, and a write fails naming its file.
            break
    if not held:
        yield {**info, "token": None}
        return
    try:
        yield info
    finally:
        current = lock_holder(store)
        if current and current.get("token") == info["token"]:
            lock.unlink(missing_ok=True)


# --------------------------------------------------------------------------- the index
#
# ``<store>/.index.json`` lets a writer find runs it has stored before without reading their files:
# for each run the stamps (size, modification time in ns, inode) of its runs row and its timeseries
# as they were when the run was last known whole (written by this writer, or checked by
# :func:`stored_run`: size and sha256), and the row's values; and, opaque to the store, named lists
# of run ids (``esp run`` keeps each specification's runs there, esp_cli.suites.stored). A run whose
# two files still carry the recorded stamps is the run that was indexed, stored whole, as git trusts
# its index: a file changed in place within the same nanosecond stamp, size and inode is not seen
# (``esp store check`` reads every file; ``esp run --force`` runs again). The index is a cache:
# written under the writer's lock through a temporary and a rename, ignored when missing, unreadable
# or of another format, and never read by readers of the store (a hidden file beside runs/).

INDEX_FILE = ".index.json"
INDEX_FORMAT = 1


def _stamp(path: Path) -> list[int] | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return [st.st_size, st.st_mtime_ns, st.st_ino]


def read_index(store: Path | str) -> dict:
    """The store's index: ``{"runs": {run_id: entry}, "lists": {name: [run_id, ...]}}``, both
    empty when there is none (or it does not read, or is of another format)."""
    try:
        data = json.loads((Path(store) / INDEX_FILE).read_bytes())
    except (OSError, ValueError):
        data = None
    if not isinstance(data, dict) or data.get("format") != INDEX_FORMAT:
        return {"runs": {}, "lists": {}}
    runs, lists = data.get("runs"), data.get("lists")
    return {"runs": runs if isinstance(runs, dict) else {}, "lists": lists if isinstance(lists, dict) else {}}


def write_index(store: Path | str, index: Mapping[str, Any]) -> None:
    """Replace the store's index (atomically; under the writer's lock, :func:`writer_lock`). Entries
    whose runs row is gone are dropped, and lists naming a run without an entry."""
    store = Path(store)
    runs = {r: e for r, e in index.get("runs", {}).items() if _run_file(store, r).is_file()}
    lists = {k: v for k, v in index.get("lists", {}).items() if all(r in runs for r in v)}
    data = json.dumps({"format": INDEX_FORMAT, "runs": runs, "lists": lists}, separators=(",", ":"))
    _write_atomic(data.encode(), store / INDEX_FILE)


def _json_value(value: Any) -> Any:
    if isinstance(value, datetime):  # created_utc: whole microseconds since the epoch, UTC
        return {"utc_us": (value - _EPOCH) // timedelta(microseconds=1) if value.tzinfo else None}
    return value


_US_MIN = (datetime.min.replace(tzinfo=UTC) - _EPOCH) // timedelta(microseconds=1)
_US_MAX = (datetime.max.replace(tzinfo=UTC) - _EPOCH) // timedelta(microseconds=1)


def _json_rows(table: pa.Table) -> list[dict[str, Any]]:
    """The rows of a runs table with :func:`_json_value`'s values, a time zone's timestamps read as
    their integers (pyarrow's datetime of one imports pandas: 0.35-0.45 s of a process's start)."""
    columns = {}
    for name, column in zip(table.column_names, table.columns, strict=True):
        if pa.types.is_timestamp(column.type) and column.type.tz is not None and column.type.unit == "us":
            us = [v for chunk in column.chunks for v in chunk.view(pa.int64()).to_pylist()]
            if any(v is not None and not _US_MIN <= v <= _US_MAX for v in us):  # as_py refused these
                raise pa.ArrowInvalid(f"column {name!r} holds a time outside Python's datetime range")
            columns[name] = [None if v is None else {"utc_us": v} for v in us]
        else:
            columns[name] = [_json_value(v) for v in column.to_pylist()]
    return [dict(zip(columns, values, strict=True)) for values in zip(*columns.values(), strict=True)]


def index_entry(store: Path | str, run_id: str) -> dict | None:
    """The index entry of a run stored whole (the caller knows: it wrote it, or :func:`stored_run`
    said so): its files' stamps and its row's values as the runs file holds them (every column it
    has). Reads the runs file, not the timeseries. None when either file is missing or unreadable."""
    import pyarrow.parquet as pq

    store = Path(store)
    row_file, ts_file = _run_file(store, _check_run_id(run_id)), _timeseries_file(store, run_id)
    row_stamp, ts_stamp = _stamp(row_file), _stamp(ts_file)
    if row_stamp is None or ts_stamp is None:
        return None
    try:
        values = _json_rows(pq.read_table(row_file))
    except (pa.ArrowException, OSError):
        return None
    if len(values) != 1 or values[0].get("run_id") != run_id or _stamp(row_file) != row_stamp:
        return None
    return {"row": row_stamp, "ts": ts_stamp, "values": values[0]}


# The index entries of the runs this process wrote (write_run, rewrite_row): what a writer indexes
# without reading the files again (:func:`written_entry`); bounded, a forgotten one is read.
_WRITTEN: dict[tuple[str, str], dict] = {}
_WRITTEN_MAX = 4096


def _remember(store: Path, run_id: str, table: pa.Table) -> None:
    stamps = _stamp(_run_file(store, run_id)), _stamp(_timeseries_file(store, run_id))
    if None in stamps:
        return
    if len(_WRITTEN) >= _WRITTEN_MAX:
        _WRITTEN.clear()
    values = _json_rows(table)[0]
    _WRITTEN[(str(Path(store).resolve()), run_id)] = {"row": stamps[0], "ts": stamps[1], "values": values}


def written_entry(store: Path | str, run_id: str) -> dict | None:
    """The index entry of a run this process stored last (taken: asked once), or None; as
    :func:`index_entry` would read it from the files while they are as written."""
    return _WRITTEN.pop((str(Path(store).resolve()), run_id), None)


def _from_json(value: Any) -> Any:
    if isinstance(value, dict) and "utc_us" in value:
        us = value["utc_us"]
        return None if us is None else _EPOCH + timedelta(microseconds=us)
    return value


def index_current(store: Path | str, run_id: str, entry: Any) -> bool:
    """Whether a run's two files still carry the stamps its index entry records."""
    store = Path(store)
    try:
        recorded = [entry["row"], entry["ts"]]
    except (KeyError, TypeError):
        return False
    return recorded == [_stamp(_run_file(store, _check_run_id(run_id))), _stamp(_timeseries_file(store, run_id))]


def indexed_rows(store: Path | str, entries: Mapping[str, Mapping[str, Any]]) -> dict[str, dict]:
    """The runs rows of the indexed runs (run id -> entry) whose two files still carry the stamps
    their entries record: stored whole, unchanged since they were indexed. Rows have the
    RUN_COLUMNS keys (null where the file had none, as :func:`read_run`); where pandas is loaded
    their values are read_run's own (its conversion, on a table of all of them), else plain Python:
    str, float (NaN for null), int, bool or None, ``created_utc`` a datetime (the same in a KPI table)."""
    store = Path(store)
    kept: dict[str, dict] = {}
    for run_id, entry in entries.items():
        values = entry.get("values") if isinstance(entry, Mapping) else None
        if isinstance(values, dict) and index_current(store, run_id, entry):
            kept[run_id] = {k: _from_json(values.get(k)) for k in RUN_COLUMNS}
    if not kept:
        return {}
    if "pandas" in sys.modules:  # read_run's values exactly: its conversion of the same table
        try:
            table = pa.Table.from_pylist(list(kept.values()), schema=RUN_SCHEMA)
        except (pa.ArrowException, TypeError, ValueError):
            return {}
        frame = table.to_pandas(types_mapper=_nullable_dtype)
        return {run_id: frame.iloc[k].to_dict() for k, run_id in enumerate(kept)}
    for row in kept.values():
        for k, typ in RUN_COLUMNS.items():
            if row[k] is None and pa.types.is_float64(typ):
                row[k] = math.nan
    return kept


# --------------------------------------------------------------------------- verifying


@dataclass(frozen=True)
class Damage:
    """One thing wrong with a store. ``kind``: ``row`` (a runs row that does not read or is not
    its file's run), ``timeseries`` (missing, truncated, rewritten or another run's), ``stray`` (a
    file in runs/ or timeseries/ esp did not write), ``orphan`` (a timeseries without a runs row:
    an interrupted write), ``temporary`` (a temporary whose writer is gone). ``run_id`` and the
    run's ``maneuver``, ``vehicle`` and ``variant`` are None where no row says them."""

    kind: str
    path: Path
    problem: str
    run_id: str | None = None
    maneuver: str | None = None
    vehicle: str | None = None
    variant: str | None = None

    def line(self) -> str:
        """One line for a person: run id, maneuver / vehicle / variant, the file and the problem."""
        who = self.run_id or "-"
        what = " / ".join(str(v) for v in (self.maneuver, self.vehicle, self.variant) if v is not None)
        return f"{who}  {what + '  ' if what else ''}{self.kind}: {printable(self.path)}: {self.problem}"


_ROW_KEYS = ("run_id", "maneuver", "vehicle", "variant", "timeseries_bytes", "timeseries_sha256")


def _check_row(store: Path, path: Path) -> tuple[dict | None, Damage | None]:
    """A runs file's identifying values, or what is wrong with it (its timeseries included)."""
    import pyarrow.parquet as pq

    stem = path.stem
    try:
        reason = _stray_reason(path, "runs")
    except (pa.ArrowException, OSError) as exc:
        return None, Damage("row", path, f"the runs row does not read: {exc}", run_id=stem)
    if reason is not None:
        return None, Damage("stray", path, reason)
    try:
        schema = _file_schema(str(path), path.stat().st_mtime_ns, path.stat().st_size)
        cols = [c for c in _ROW_KEYS if c in schema.names]
        row = pq.read_table(path, columns=cols).to_pylist()[0]
    except (pa.ArrowException, OSError, IndexError) as exc:
        return None, Damage("row", path, f"the runs row does not read: {exc}", run_id=stem)
    ident = {k: row.get(k) for k in ("maneuver", "vehicle", "variant")}
    if row.get("run_id") != stem:
        return row, Damage("row", path, f"the row is run {row.get('run_id')!r}'s, not {stem!r}'s", run_id=stem, **ident)
    problem = _timeseries_problem(store, stem, row.get("timeseries_bytes"), row.get("timeseries_sha256"))
    if problem is not None:
        return row, Damage("timeseries", _timeseries_file(store, stem), problem, run_id=stem, **ident)
    return row, None


def verify(store: Path | str) -> list[Damage]:
    """Everything damaged in ``store``, in file order: each runs row is read and its timeseries
    checked against the size and sha256 it records (:func:`stored_run`'s test, which a resume
    applies too); files esp did not write, timeseries without a row and temporaries whose writer
    is gone are listed as well. A temporary of a live writer is not damage (a write in flight).
    Costs a read of every file: about 1 ms per run. Raises InputError when ``store`` is not a store."""
    store = Path(store)
    if not is_store(store):
        raise InputError(store, None, f"not a results store: no {RUNS_DIR}/ folder")
    found: list[Damage] = []
    rows: set[str] = set()
    for path in _parquet_files(store / RUNS_DIR):
        row, damage = _check_row(store, path)
        if damage is None or damage.kind != "stray":
            rows.add(path.stem)
        if damage is not None:
            found.append(damage)
    for path in _parquet_files(store / TIMESERIES_DIR):
        try:
            reason = _stray_reason(path, "timeseries")
        except (pa.ArrowException, OSError):
            reason = None  # a damaged file of a run: its row's check says so; without a row, an orphan
        if reason is not None:
            found.append(Damage("stray", path, reason))
        elif path.stem not in rows:
            found.append(
                Damage("orphan", path, "a timeseries without a runs row (an interrupted write)", run_id=path.stem)
            )
    for path in _temporaries(store):
        if not _temporary_in_flight(path):
            pid = _pid_of_temporary(path)
            whose = f"process {pid} is gone" if pid is not None else "no writer's pid in its name"
            found.append(Damage("temporary", path, f"a temporary left by an interrupted write ({whose})"))
    return found


STRAY_DIR = "stray"


def repair(store: Path | str, damage: Iterable[Damage] | None = None) -> list[str]:
    """Repair ``damage`` (default: :func:`verify`'s), under the store's :func:`writer_lock`;
    returns what was done, one line each.

    A damaged run loses its runs row and its timeseries file, so that the next ``esp run`` of
    its suite runs it again (repair does not simulate: it knows no suite); an orphan timeseries
    and a dead writer's temporary are removed; a stray file is moved, not deleted, to
    ``<store>/stray/`` (nothing of the user's is lost). Raises InputError when another process
    holds the lock."""
    store = Path(store)
    if not is_store(store):
        raise InputError(store, None, f"not a results store: no {RUNS_DIR}/ folder")
    done: list[str] = []
    with writer_lock(store):
        # what is damaged now, under the lock (a list made before it may be stale: a run redone
        # meanwhile is whole again); strays first, so that a stray file that is also a run's
        # "timeseries" is moved, not deleted
        found = verify(store)
        if damage is not None:
            asked = {(d.kind, d.path) for d in damage}
            found = [d for d in found if (d.kind, d.path) in asked]
        for d in sorted(found, key=lambda d: d.kind != "stray"):
            if d.kind in ("row", "timeseries") and d.run_id is not None:
                _run_file(store, d.run_id).unlink(missing_ok=True)
                _fsync_dir(store / RUNS_DIR)
                _timeseries_file(store, d.run_id).unlink(missing_ok=True)
                done.append(f"removed run {d.run_id} ({d.problem}): the next esp run of its suite runs it again")
            elif d.kind in ("orphan", "temporary") and d.path.exists():
                d.path.unlink(missing_ok=True)
                done.append(f"removed {d.path} ({d.kind})")
            elif d.kind == "stray":
                target = store / STRAY_DIR / d.path.parent.name / d.path.name
                target.parent.mkdir(parents=True, exist_ok=True)
                if not d.path.exists():
                    continue
                k = 1
                while target.exists():  # a stray moved by an earlier repair keeps its place
                    target = target.with_name(f"{d.path.stem}.{k}{d.path.suffix}")
                    k += 1
                os.replace(d.path, target)
                done.append(f"moved {printable(d.path)} to {printable(target)} (not a file of this store)")
    return done


def readable_runs(
    store: Path | str, exclude: tuple[str, ...] = ("row", "timeseries")
) -> tuple[pd.DataFrame, list[Damage]]:
    """The runs rows of the runs stored whole (as :func:`read_runs`, no filters) and what is
    damaged (:func:`verify`), for a reader that renders what it can and reports the rest: a run
    whose row or timeseries is damaged is not in the frame. The frame may be empty (with the
    RUN_COLUMNS columns). ``exclude=("row",)`` keeps the rows of runs whose timeseries is damaged
    (the report lists them by name). Raises InputError when ``store`` is not a store or holds no
    runs file."""
    store = Path(store)
    damage = verify(store)
    files = _parquet_files(store / RUNS_DIR)
    if not files:
        raise InputError(store, None, f"the results store holds no runs ({RUNS_DIR}/ has no .parquet file)")
    bad = {d.path for d in damage if d.kind == "stray"}
    bad |= {_run_file(store, d.run_id) for d in damage if d.kind in exclude and d.run_id}
    return _read_rows(store, [p for p in files if p not in bad]), damage
