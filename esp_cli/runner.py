"""From maneuver and suite files to runs in the results store.

``plan`` resolves a maneuver (or every cell of a suite's grid) into :class:`RunSpec`
objects; ``execute`` simulates each (a series such as the FMVSS 126 sine with dwell
first runs its slowly-increasing-steer search for A), computes the metrics, and writes
each run to the store atomically. ``run_id`` is a content hash of the resolved
configuration (vehicle data including the tyre file, maneuver, variant, tool version):
a run already in the store is skipped unless forced.

Per type, ``_setup`` turns the maneuver into the plant's inputs: initial state, the
actuation rows, where the speed controller holds a speed, whether the preview driver
steers along a path, and the road's patches.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError

from . import __version__, metrics, store
from .bundled import bundled_dir, is_file, resolve_vehicle
from .characteristics import single_track
from .config.loader import read_yaml, validate
from .config.maneuver import LANE_CHANGES, Maneuver
from .config.suite import Suite
from .driver.path import DriverParams
from .errors import InputError
from .esp.controller import N_CTRL_OUT, O_ACTIVE, O_BETA_DES, O_M, O_R_DES, VARIANT_IDS, ControllerParams, new_state
from .esp.reference import single_track_reference_series
from .kpi import KPI_COLUMNS, VARIANT_ORDER
from .maneuvers import courses, signals
from .road import patch, split_mu_patches
from .simulate import STATUS_OK, STEER_PATH, STEER_PRESCRIBED, EspLoop, actuation_array, no_esp, run_loop
from .suites import sampling
from .vehicle import signals as s
from .vehicle.model import build_plant, check_plant, initial_state, load_vehicle

DT = 1e-3  # plant step, s
VARIANTS = VARIANT_ORDER
AVAILABLE_VARIANTS = VARIANTS
STABLE_BETA = math.radians(2.0)  # rad: the band of the stabilisation time
STABLE_YAW_ERROR = math.radians(3.0)  # rad/s
NO_LIMIT = 1e6  # N m: "no engine-torque limit" for the plant
G = 9.81


@dataclass(frozen=True)
class RunSpec:
    """One resolved run (or series) of a maneuver on a vehicle with a variant."""

    vehicle_file: Path
    maneuver: Maneuver
    maneuver_file: Path | None
    variant: str = "none"
    suite: str | None = None
    esp_overrides: tuple = ()  # ((name, value), ...) over the vehicle file's esp section
    vehicle_overrides: tuple = ()  # ((dotted path, SI value), ...): a Monte Carlo sample's car
    sample: int | None = None  # the Monte Carlo sample's index
    position: int | None = None  # the maneuver's index in its suite's list (the report's order); not in the run id
    base_name: str | None = None  # the maneuver's name before the suite's grid tags (the report's groups)


@dataclass
class Setup:
    """Everything the step loop needs for one run."""

    state0: np.ndarray
    actuation: np.ndarray
    target_speed: np.ndarray
    steer_mode: int = STEER_PRESCRIBED
    path_x: np.ndarray = field(default_factory=lambda: np.array([0.0, 1.0]))
    path_y: np.ndarray = field(default_factory=lambda: np.zeros(2))
    patches: np.ndarray = field(default_factory=lambda: np.zeros((0, 5)))
    stop_ay: float = math.inf  # end the run when |a_y| reaches this (m/s^2)
    heading: object = None  # callable x -> path heading (rad) for the spin check, or None (straight)
    extra: dict = field(default_factory=dict)


@dataclass
class RunResult:
    row: dict
    timeseries: pd.DataFrame
    skipped: bool = False


# --------------------------------------------------------------------------- planning


def load_maneuver(path: Path) -> Maneuver:
    return validate(Maneuver, read_yaml(path), path)


def resolve_maneuver(name_or_path: str, relative_to: Path | None = None) -> Path:
    """A path as given (or relative to a suite file), else a bundled maneuver by name."""
    candidates = [Path(name_or_path)]
    if relative_to is not None:
        candidates.insert(0, relative_to.parent / name_or_path)
    folder = bundled_dir("maneuvers")
    candidates += [folder / name_or_path, folder / f"{name_or_path}.yaml"]
    for candidate in candidates:
        if is_file(candidate):
            return candidate
    raise InputError(name_or_path, None, "no such maneuver file and no bundled maneuver of that name")


def is_suite(data: dict) -> bool:
    """A suite has maneuvers (or, when they are missing, the other keys only a suite has)."""
    return "type" not in data and any(key in data for key in ("maneuvers", "vehicles", "variants"))


def check_variant(variant: str, where: Path | str | None, field_name: str) -> None:
    if variant not in VARIANTS:
        raise InputError(where, field_name, f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")
    if variant not in AVAILABLE_VARIANTS:
        raise InputError(where, field_name, f"variant {variant!r} is not available yet (available: none)")


def validate_spec(spec: RunSpec) -> None:
    """Checks that need the vehicle: the cone layout fits the road, patches touch the course."""
    m, where = spec.maneuver, spec.maneuver_file
    vehicle, _ = spec_vehicle(spec)
    y_range = (-10.0, 10.0)
    x_range = (0.0, m.speed * (m.duration or 30.0))
    if m.type in LANE_CHANGES:
        try:
            course = _course(m, vehicle.geometry.width)
        except ValueError as exc:
            field_name = "course.road_width" if m.course.road_width is not None else "course"
            raise InputError(
                where, field_name, f"for {vehicle.name} (width {vehicle.geometry.width:.3f} m): {exc}"
            ) from None
        y_range = (min(g.y_min for g in course.gates) - 5.0, max(g.y_max for g in course.gates) + 5.0)
        x_range = (-m.course.run_up, course.length + 40.0)
    for k, p in enumerate(m.road.patches):
        if p.x[1] <= x_range[0] or p.x[0] >= x_range[1] or p.y[1] <= y_range[0] or p.y[0] >= y_range[1]:
            raise InputError(
                where, f"road.patches[{k}]",
                f"the patch x {p.x[0]:g}..{p.x[1]:g} m, y {p.y[0]:g}..{p.y[1]:g} m lies outside the course "
                f"(x {x_range[0]:g}..{x_range[1]:g} m, y {y_range[0]:g}..{y_range[1]:g} m)",
            )  # fmt: skip


def plan(target: Path, vehicle: str | None = None, variant: str | None = None) -> list[RunSpec]:
    """Resolve a maneuver or suite file into run specifications (validated against their vehicles)."""
    specs = _plan(target, vehicle, variant)
    for spec in specs:
        validate_spec(spec)
    return specs


def _plan(target: Path, vehicle: str | None = None, variant: str | None = None) -> list[RunSpec]:
    data = read_yaml(target)
    if not is_suite(data):
        maneuver = validate(Maneuver, data, target)
        v = variant or "none"
        check_variant(v, "--esp", None)
        vehicle_file = resolve_vehicle(vehicle or "bmw_530i_e60")
        return [RunSpec(vehicle_file, maneuver, target, v)]
    suite = validate(Suite, data, target)
    variants = [variant] if variant else suite.variants
    for k, v in enumerate(variants):
        check_variant(v, target, f"variants[{k}]")
    vehicle_files = [resolve_vehicle(vehicle)] if vehicle else []
    if not vehicle_files:
        for k, name in enumerate(suite.vehicles):
            try:
                vehicle_files.append(
                    resolve_vehicle(str(target.parent / name))
                    if is_file(target.parent / name)
                    else resolve_vehicle(name)
                )
            except InputError as exc:
                raise InputError(target, f"vehicles[{k}]", exc.reason) from None
    specs = []
    seen: set = set()
    for k, name in enumerate(suite.maneuvers):
        try:
            path = resolve_maneuver(name, target)
        except InputError as exc:
            raise InputError(target, f"maneuvers[{k}]", exc.reason) from None
        base = load_maneuver(path)
        for grid_maneuver in _grid(base, suite, target):
            for overrides in _esp_grid(suite):
                tags = ", ".join(f"{k} {v / 1e3:g} kN m" for k, v in overrides)
                for vehicle_file in vehicle_files:
                    for sample, maneuver, car in _samples(suite, target, grid_maneuver, vehicle_file):
                        tagged = maneuver.model_copy(update={"name": f"{maneuver.name} [{tags}]"})
                        for v in variants:
                            if v == "none":  # the ESP grid does not apply: one run
                                spec = RunSpec(vehicle_file, maneuver, path, v, suite.name, (), car, sample, k,
                                               base.name)  # fmt: skip
                            else:
                                spec = RunSpec(vehicle_file, tagged if overrides else maneuver, path, v, suite.name,
                                               overrides, car, sample, k, base.name)  # fmt: skip
                            key = (str(vehicle_file), spec.maneuver.model_dump_json(), v,
                                   overrides if v != "none" else (), car)  # fmt: skip
                            if key not in seen:
                                seen.add(key)
                                specs.append(spec)
    return specs


def _samples(suite: Suite, where: Path, maneuver: Maneuver, vehicle_file: Path):
    """(sample index, maneuver, vehicle overrides) for each Monte Carlo sample; one
    (None, maneuver, ()) without a monte_carlo section."""
    mc = suite.monte_carlo
    if mc is None:
        yield None, maneuver, ()
        return
    draws = _draws(mc.model_dump_json())
    nominal, _ = load_vehicle(vehicle_file)
    for k in range(mc.samples):
        picks: dict[str, list] = {"vehicle": [], "maneuver": []}
        for j, d in enumerate(mc.parameters):
            root, rest = d.parameter.split(".", 1)
            picks[root].append((rest, d.mode, float(draws[k, j])))
        applied = {}
        for root, obj in (("maneuver", maneuver), ("vehicle", nominal)):
            try:
                applied[root] = sampling.apply(obj, picks[root])
            except ValidationError as exc:
                first = exc.errors(include_url=False)[0]
                reason = str(first["msg"]).removeprefix("Value error, ")
                field_name = ".".join(str(x) for x in first["loc"])
                raise InputError(
                    where, "monte_carlo.parameters",
                    f"sample {k} gives a {root} the schema refuses ({field_name}: {reason}); "
                    "narrow the distribution or clip it",
                ) from None  # fmt: skip
        yield k, applied["maneuver"][0], tuple(sorted(applied["vehicle"][1].items()))


@lru_cache(maxsize=8)
def _draws(mc_json: str) -> np.ndarray:
    return sampling.draw(sampling.MonteCarlo.model_validate_json(mc_json))


def _esp_grid(suite: Suite) -> list[tuple]:
    """The product of the suite's ESP-parameter grids as override tuples (one empty tuple if none)."""
    out = [()]
    for name in ("m_lim", "m_th"):
        values = getattr(suite, name)
        if values:
            out = [prev + ((name, value),) for prev in out for value in values]
    return out


def _checked(m: Maneuver, where: Path, field_name: str, value: float) -> Maneuver:
    """``m`` validated again after a grid value was set (model_copy does not validate)."""
    try:
        return Maneuver.model_validate(m.model_dump())
    except ValidationError as exc:
        first = exc.errors(include_url=False)[0]
        reason = str(first["msg"]).removeprefix("Value error, ")
        inner = ".".join(str(x) for x in first["loc"])
        raise InputError(
            where, field_name, f"{value:g} (SI) is outside what {m.type} accepts: {inner}: {reason}"
        ) from None


def _grid(base: Maneuver, suite: Suite, where: Path) -> list[Maneuver]:
    out = []
    for mu in suite.mu or [None]:
        for speed in suite.speed or [None]:
            for preview in suite.preview or [None]:
                m = base
                tags = []
                if mu is not None:
                    tags.append(f"mu {mu:g}")
                if speed is not None:
                    tags.append(f"{speed * 3.6:.0f} km/h")
                if preview is not None:
                    tags.append(f"preview {preview:g} s")
                if tags:
                    m = m.model_copy(update={"name": f"{m.name} [{', '.join(tags)}]"})
                if mu is not None:
                    m = _checked(m.model_copy(update={"road": m.road.model_copy(update={"mu": mu})}), where, "mu", mu)
                if speed is not None:
                    m = _checked(m.model_copy(update={"speed": speed}), where, "speed", speed)
                if preview is not None:
                    if m.driver.path_follower is None:
                        # the preview grid only applies to path-following maneuvers: this one once
                        if preview == suite.preview[0]:
                            out.append(m)
                        continue
                    pf = m.driver.path_follower.model_copy(update={"preview": preview})
                    m = m.model_copy(update={"driver": m.driver.model_copy(update={"path_follower": pf})})
                    m = _checked(m, where, "preview", preview)
                out.append(m)
    return out


# --------------------------------------------------------------------------- run ids


def _file_digest(path: Path) -> str:
    """sha256 of a file, read again only when its size or modification time changes."""
    st = Path(path).stat()
    return _digest(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=256)
def _digest(path: str, mtime_ns: int, size: int) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def spec_vehicle(spec: RunSpec):
    """(vehicle, plant) the run simulates: the file's, with a Monte Carlo sample's values set."""
    return vehicle_for(spec.vehicle_file, spec.vehicle_overrides)


def vehicle_for(vehicle_file: Path, overrides: tuple = ()):
    """(vehicle, plant) of a vehicle file with ((dotted path, SI value), ...) set."""
    if not overrides:
        return load_vehicle(vehicle_file)
    file = Path(vehicle_file).resolve()
    return _sampled_vehicle(str(file), file.stat().st_mtime, overrides)


@lru_cache(maxsize=64)
def _sampled_vehicle(file: str, mtime: float, overrides: tuple):
    nominal, _ = load_vehicle(file)
    vehicle, _ = sampling.apply(nominal, [(path, "absolute", value) for path, value in overrides])
    try:
        plant = build_plant(vehicle, Path(file))
        check_plant(plant, Path(file))
    except (ArithmeticError, InputError) as exc:
        values = ", ".join(f"{path} = {value:.6g}" for path, value in overrides)
        raise InputError(file, getattr(exc, "field", None), f"with the Monte Carlo sample {values}: {exc}") from None
    return vehicle, plant


def controller_vehicle(spec: RunSpec):
    """(vehicle, plant) the ESP is built from: the nominal car (a control unit is calibrated
    on it, not on the sampled one), with the sampled car's esp section (its own parameters)."""
    nominal, plant = load_vehicle(spec.vehicle_file)
    if not spec.vehicle_overrides:
        return nominal, plant
    return nominal.model_copy(update={"esp": spec_vehicle(spec)[0].esp}), plant


def vehicle_fingerprint(vehicle_file: Path, overrides: tuple = ()) -> dict:
    vehicle, _ = vehicle_for(vehicle_file, overrides)
    from .config.vehicle import tyre_path

    return {
        "vehicle": vehicle.model_dump(mode="json"),
        "tyres": {
            axle: _file_digest(tyre_path(vehicle_file, getattr(vehicle.tyres, axle))) for axle in ("front", "rear")
        },
    }


def _without_esp(fingerprint: dict) -> dict:
    """A run without ESP does not depend on the vehicle's esp section."""
    vehicle = {k: v for k, v in fingerprint["vehicle"].items() if k != "esp"}
    return {**fingerprint, "vehicle": vehicle}


def _table_digest(spec: RunSpec) -> str:
    """sha256 of the desired-value table the redesigned ESP will read (calibrated first if missing),
    so that a recalibration is a new run, not a stale one."""
    from .calibration import ensure_table, table_file

    vehicle, _ = load_vehicle(spec.vehicle_file)
    ensure_table(spec.vehicle_file, vehicle)
    return _file_digest(table_file(spec.vehicle_file, vehicle))


def run_id(spec: RunSpec, details: dict) -> str:
    """Content hash of the resolved configuration of one run."""
    payload = {
        "table": _table_digest(spec) if spec.variant == "redesigned" else None,
        "vehicle": _without_esp(vehicle_fingerprint(spec.vehicle_file, spec.vehicle_overrides))
        if spec.variant == "none"
        else vehicle_fingerprint(spec.vehicle_file, spec.vehicle_overrides),
        "maneuver": spec.maneuver.model_dump(mode="json"),
        "variant": spec.variant,
        "esp_overrides": list(spec.esp_overrides),
        "details": details,
        "version": __version__,
        "plant_step": DT,
    }
    text = json.dumps(payload, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


# --------------------------------------------------------------------------- setups


def _driver(spec: RunSpec, vehicle, plant) -> DriverParams:
    pf = spec.maneuver.driver.path_follower
    st = single_track(vehicle, plant)
    max_steer = pf.max_steer if pf and pf.max_steer is not None else vehicle.steering.max_steering_wheel_angle
    return DriverParams(
        preview_time=pf.preview if pf else 1.0,
        wheelbase=vehicle.geometry.wheelbase,
        understeer_gradient=max(st.understeer_gradient, 0.0),
        steer_ratio=vehicle.steering.ratio,
        rate_limit=pf.steer_rate_limit if pf else math.radians(1000.0),
        max_steer=max_steer,
    )


def _road_patches(m: Maneuver) -> np.ndarray:
    rows = [patch(p.mu, p.x[0], p.x[1], p.y[0], p.y[1]) for p in m.road.patches]
    return np.array(rows) if rows else np.zeros((0, 5))


def _base(plant, m: Maneuver, duration: float, x0: float = 0.0) -> Setup:
    n = int(round(duration / DT))
    act = actuation_array(n, torque_limit=NO_LIMIT)
    return Setup(
        state0=initial_state(plant, m.speed, x=x0),
        actuation=act,
        target_speed=np.full(n, m.speed),
        patches=_road_patches(m),
    )


def _course(m: Maneuver, width: float) -> courses.Course:
    if m.type == "iso3888_1":
        course = courses.iso3888_1(width, exit_length=m.course.exit_length, offset=m.course.offset)
    elif m.type == "iso3888_2":
        course = courses.iso3888_2(width)
    else:
        course = courses.iso3888_1_low_mu(width)
    courses.validate_course(course, m.course.road_width)
    return course


def _speed_mode(setup: Setup, m: Maneuver, default: str, start: float) -> None:
    """Apply the driver's pedal rule from ``start`` (s): hold, coast or brake."""
    mode = m.driver.speed_control or default
    t = np.arange(setup.actuation.shape[0]) * DT
    if mode == "coast":
        setup.target_speed[t >= start] = -1.0
        setup.actuation[t >= start, s.THROTTLE] = 0.0
    elif mode == "brake":
        setup.target_speed[t >= start] = -1.0
        setup.actuation[t >= start, s.THROTTLE] = 0.0
        setup.actuation[t >= start, s.P_DRIVER] = m.pedal
        setup.actuation[t >= start, s.CLUTCH] = 0.0


def setup_lane_change(spec: RunSpec, vehicle, plant, path_setup: bool = True) -> Setup:
    m = spec.maneuver
    course = _course(m, vehicle.geometry.width)
    run_up = m.course.run_up
    # long enough to see the car settle (or not) after the last gate: 150 m and 2 s more
    duration = m.duration or (run_up + course.length + 150.0) / m.speed + 2.0
    setup = _base(plant, m, duration, x0=-run_up)
    x = np.arange(-run_up - 20.0, course.length + 200.0, 0.25)
    setup.path_x, setup.path_y = x, course.centre_line(x)
    setup.steer_mode = STEER_PATH
    # ISO 3888-1 holds the speed; ISO 3888-2 and the low-mu variant release the throttle at the entry
    _speed_mode(setup, m, "hold" if m.type == "iso3888_1" else "coast", run_up / m.speed)
    setup.heading = course.heading
    setup.extra = {"course": course}
    return setup


def setup_sis(spec: RunSpec, plant, keys, direction: float) -> Setup:
    """Slowly increasing steer at a held speed, ramp from 1 s, up to 270 deg."""
    m = spec.maneuver.model_copy(update={"speed": keys.speed})
    start = 1.0
    duration = start + math.radians(270.0) / keys.rate + 0.5
    setup = _base(plant, m, duration)
    t = np.arange(setup.actuation.shape[0]) * DT
    setup.actuation[:, s.SWA] = signals.sis_ramp(t, keys.rate, start, math.radians(270.0), direction)
    setup.stop_ay = keys.ay_stop
    return setup


def setup_open_loop(spec: RunSpec, vehicle, plant, amplitude: float, direction: float) -> Setup:
    """Open-loop steering maneuvers: sine with dwell, fishhook, j-turn, step steer, circle."""
    m = spec.maneuver
    start = 1.0
    t_end = {
        "sine_with_dwell": start + 1.0 / m.frequency + (m.dwell if m.dwell is not None else 0.5) + 3.0,
        "fishhook": signals.fishhook_times(
            amplitude,
            start,
            m.rate or math.radians(720.0),
            m.dwell if m.dwell is not None else 0.25,
            m.countersteer_hold,
        )[-1]
        + 3.0,
        "j_turn": start + 6.0,
        "step_steer": start + 6.0,
        "constant_steer": start + 8.0,
    }
    if m.type == "steady_circle":
        levels = np.arange(m.ay_step, m.ay_max + 1e-9, m.ay_step)
        t_end["steady_circle"] = start + len(levels) * m.hold
    duration = m.duration or t_end[m.type]
    setup = _base(plant, m, duration)
    t = np.arange(setup.actuation.shape[0]) * DT
    extra: dict = {"amplitude": amplitude, "direction": "left" if direction > 0 else "right"}
    if m.type == "sine_with_dwell":
        dwell = m.dwell if m.dwell is not None else 0.5
        setup.actuation[:, s.SWA] = signals.sine_with_dwell(t, amplitude, direction, start, m.frequency, dwell)
        bos, cos = signals.sine_with_dwell_times(amplitude, direction, start, m.frequency, dwell)
        extra.update(bos=bos, cos=cos)
        _speed_mode(setup, m, "coast", start)
    elif m.type == "fishhook":
        rate = m.rate or math.radians(720.0)
        setup.actuation[:, s.SWA] = signals.fishhook(
            t,
            amplitude,
            direction,
            start,
            rate=rate,
            dwell=m.dwell if m.dwell is not None else 0.25,
            countersteer_hold=m.countersteer_hold,
        )
        _speed_mode(setup, m, "coast", start)
    elif m.type == "j_turn":
        setup.actuation[:, s.SWA] = direction * signals.j_turn(t, amplitude, start, m.rate or math.radians(500.0))
        _speed_mode(setup, m, "coast", start)
    elif m.type == "step_steer":
        setup.actuation[:, s.SWA] = direction * signals.ramp_step(t, amplitude, start, m.ramp_time)
        _speed_mode(setup, m, "hold", start)
    elif m.type == "constant_steer":
        setup.actuation[:, s.SWA] = direction * signals.j_turn(t, amplitude, start, math.radians(100.0))
        _speed_mode(setup, m, "hold", start)
    elif m.type == "steady_circle":
        st = single_track(vehicle, plant)
        levels = np.arange(m.ay_step, m.ay_max + 1e-9, m.ay_step)
        swa = np.zeros_like(t)
        for k, ay in enumerate(levels):
            delta = ay / (m.speed * st.yaw_rate_gain(m.speed))
            swa[t >= start + k * m.hold] = direction * delta * vehicle.steering.ratio
        setup.actuation[:, s.SWA] = swa
        extra.update(levels=levels, start=start)
    setup.extra = extra
    return setup


def setup_braking(spec: RunSpec, vehicle, plant) -> Setup:
    m = spec.maneuver
    v = m.speed
    duration = m.duration or m.brake_at + v / (0.5 * m.road.mu * G) + 3.0
    setup = _base(plant, m, duration)
    if m.type == "split_mu_braking":
        split = split_mu_patches(m.high_side, m.mu_high)
        setup.patches = np.vstack([setup.patches, split]) if setup.patches.size else split
    if m.driver.path_follower is not None:
        x = np.arange(-50.0, v * duration + 100.0, 0.5)
        setup.path_x, setup.path_y = x, np.zeros_like(x)
        setup.steer_mode = STEER_PATH
    _speed_mode(setup, m, "brake", m.brake_at)
    setup.extra = {"brake_at": m.brake_at}
    return setup


# --------------------------------------------------------------------------- execution


def esp_params(spec: RunSpec, vehicle):
    """The vehicle's esp section with the run's overrides."""
    return vehicle.esp.model_copy(update=dict(spec.esp_overrides))


def esp_loop(spec: RunSpec, vehicle, plant, rows: int) -> EspLoop:
    """The controller for the run's variant, from the vehicle's (and the suite's) ESP parameters."""
    if spec.variant == "none":
        return no_esp(rows)
    e = esp_params(spec, vehicle)
    every = int(round(e.sample_time / DT))
    if every < 1 or abs(every * DT - e.sample_time) > 1e-12:
        raise InputError(
            spec.vehicle_file,
            "esp.sample_time",
            f"{e.sample_time * 1e3:g} ms is not a multiple of the plant step {DT * 1e3:g} ms",
        )
    st = single_track(vehicle, plant)
    v_ch = e.characteristic_speed or st.characteristic_speed
    if not math.isfinite(v_ch):
        raise InputError(
            spec.vehicle_file,
            "esp.characteristic_speed",
            "the car does not understeer in the linear range: give the characteristic speed",
        )
    if spec.variant == "redesigned":
        from .calibration import ensure_table

        table = ensure_table(spec.vehicle_file, vehicle)
        speeds, swas, r_table, beta_table = table.speeds, table.swas, table.yaw_rate, table.side_slip
    else:
        speeds = swas = np.array([0.0, 1.0])
        r_table = beta_table = np.zeros((2, 2))
    g, b = vehicle.geometry, vehicle.brakes
    params = ControllerParams(
        variant=float(VARIANT_IDS[spec.variant]), sample_time=every * DT, k_r=e.k_r, beta_factor=e.beta_factor,
        m_lim=e.m_lim, m_th=e.m_th, m_sat=e.m_sat or 0.0, v_min=e.v_min, p_up=e.p_up_rate, p_down=e.p_down_rate,
        p_max=e.p_max, v_ch=v_ch, engine_cut=1.0 if spec.variant in e.engine_cut_variants else 0.0,
        cut_hold=e.engine_cut_hold, cut_ramp=e.engine_cut_ramp,
        torque_full=max(torque for _, torque in plant.full_load), deadband_swa=e.deadband_swa,
        deadband_ay=e.deadband_ay,
        refined=1.0 if e.secondary_effect == "refined" else 0.0, mass=vehicle.masses.mass,
        yaw_inertia=vehicle.masses.yaw_inertia, lf=g.cg_to_front_axle, lr=g.cg_to_rear_axle,
        c_front=st.c_front, c_rear=st.c_rear, wheelbase=g.wheelbase, steer_ratio=vehicle.steering.ratio,
        track_f=g.track_front, track_r=g.track_rear, re_f=plant.p.re_f, re_r=plant.p.re_r,
        gain_f=b.torque_gain_front, gain_r=b.torque_gain_rear,
    )  # fmt: skip
    return EspLoop(every, params, new_state(), np.ascontiguousarray(speeds), np.ascontiguousarray(swas),
                   np.ascontiguousarray(r_table), np.ascontiguousarray(beta_table), np.zeros((6, 4)),
                   np.full((rows, N_CTRL_OUT), np.nan))  # fmt: skip


def simulate_setup(plant, setup: Setup, mu: float, driver: DriverParams, out_every: int, esp: EspLoop | None = None):
    n = setup.actuation.shape[0]
    rows = (n + out_every - 1) // out_every
    records = np.empty((rows, s.N_SENSOR))
    esp = esp if esp is not None else no_esp(rows)
    state = setup.state0.copy()
    count, status = run_loop(
        state, setup.actuation, setup.target_speed, setup.steer_mode, setup.path_x, setup.path_y, driver, plant,
        float(mu), setup.patches, DT, out_every, records, float(setup.stop_ay), esp,
    )  # fmt: skip
    return records[:count], status, esp.records[:count] if esp.every > 0 else None


def to_timeseries(records: np.ndarray, run: str, esp_records: np.ndarray | None = None) -> pd.DataFrame:
    """Sensor records (and the controller's outputs) as the store's timeseries frame (DESIGN.md §7)."""
    frame = pd.DataFrame(records, columns=list(s.SENSOR_NAMES))
    limit = frame["engine_torque_limit"].to_numpy()
    frame["engine_torque_limit"] = np.where(limit >= NO_LIMIT * 0.5, np.nan, limit)
    if esp_records is None:  # no ESP in variant 'none'
        for name in ("yaw_rate_des", "beta_des", "m_control"):
            frame[name] = np.nan
        frame["esp_active"] = False
    else:
        frame["yaw_rate_des"] = esp_records[:, O_R_DES]
        frame["beta_des"] = esp_records[:, O_BETA_DES]
        frame["m_control"] = esp_records[:, O_M]
        frame["esp_active"] = np.nan_to_num(esp_records[:, O_ACTIVE]) > 0.5
    frame.insert(0, "run_id", run)
    return frame


def esp_metrics(ts: pd.DataFrame, vehicle, plant, v_ch: float) -> dict:
    """Comparison figures of a run, the same for every variant (none included):
    ESP- and ABS-active time, steering-wheel travel, peak control torque, lowest torque
    limit, and the stabilisation time: the last instant |beta| > 2 deg or the yaw rate is
    more than 3 deg/s off the single-track reference (DESIGN §4.1 at mu = 1)."""
    t = ts["t"].to_numpy()
    if t.size < 2:
        return {}
    dt = float(np.median(np.diff(t)))
    g = vehicle.geometry
    st = single_track(vehicle, plant)
    r_ref, _ = single_track_reference_series(
        np.ascontiguousarray(ts["v"].to_numpy(), dtype=float), np.ascontiguousarray(ts["delta_sw"].to_numpy(),
        dtype=float), 1.0, vehicle.steering.ratio, g.wheelbase, g.cg_to_front_axle, g.cg_to_rear_axle,
        vehicle.masses.mass, st.c_rear, v_ch, 0.8, 0.02,
    )  # fmt: skip
    moving = ts["v"].to_numpy() > 2.0
    outside = moving & ((np.abs(ts["beta"].to_numpy()) > STABLE_BETA)
                        | (np.abs(ts["yaw_rate"].to_numpy() - r_ref) > STABLE_YAW_ERROR))  # fmt: skip
    abs_active = ts[["abs_fl", "abs_fr", "abs_rl", "abs_rr"]].to_numpy().max(axis=1) > 0.5
    limit = ts["engine_torque_limit"].to_numpy()
    m = ts["m_control"].to_numpy()
    return {
        "esp_active_s": float(ts["esp_active"].to_numpy().sum() * dt),
        "abs_active_s": float(abs_active.sum() * dt),
        "stabilisation_time_s": float(t[outside][-1] - t[0]) if outside.any() else 0.0,
        "swa_travel_deg": math.degrees(float(np.abs(np.diff(ts["delta_sw"].to_numpy())).sum())),
        "max_abs_m_control_nm": float(np.nanmax(np.abs(m))) if np.isfinite(m).any() else None,
        "min_engine_torque_limit_nm": float(np.nanmin(limit)) if np.isfinite(limit).any() else None,
    }


def _row(spec: RunSpec, vehicle, run: str, status: str, details: dict, config: dict) -> dict:
    m = spec.maneuver
    return {
        "run_id": run,
        "suite": spec.suite,
        "maneuver": m.name,
        "maneuver_type": m.type,
        "vehicle": vehicle.name,
        "vehicle_file": str(spec.vehicle_file),
        "variant": spec.variant,
        "mu": m.road.mu,
        "speed_mps": m.speed,
        "status": status,
        "series": details.get("series"),
        "amplitude_deg": math.degrees(details["amplitude"]) if "amplitude" in details else None,
        "direction": details.get("direction"),
        "sample": spec.sample,
        "created_utc": datetime.now(UTC),
        "tool_version": __version__,
        "config_json": json.dumps(config, sort_keys=True, default=float),
    }


def _v_ch(vehicle, plant) -> float:
    v_ch = vehicle.esp.characteristic_speed or single_track(vehicle, plant).characteristic_speed
    return v_ch if math.isfinite(v_ch) else 1e3


def _status(status_code: int, ts: pd.DataFrame, setup: Setup) -> str:
    """diverged, or DESIGN §4.6's spun/ok; open-loop runs without a path are judged by side
    slip alone (a J-turn or a circle turns the car on purpose)."""
    if status_code != STATUS_OK:
        return "diverged"
    has_path = setup.steer_mode == STEER_PATH or setup.heading is not None
    return metrics.status(ts, path_heading=setup.heading, heading_limit_deg=90.0 if has_path else math.inf)


def _single(
    spec: RunSpec, vehicle, plant, setup: Setup, details: dict, store_dir: Path | None, force: bool, compute
) -> RunResult:
    """Simulate one run (unless stored), compute metrics with ``compute(ts, status)``, store it."""
    run = run_id(spec, {k: v for k, v in details.items() if k != "series"})
    if store_dir is not None and not force and store.has_run(store_dir, run):
        try:
            stored = store.read_run(store_dir, run)
        except InputError:  # unreadable (a power cut without ESP_STORE_SYNC): run it again
            stored = {"status": "failed"}
        if stored["status"] != "failed":  # a failed run is tried again
            _refresh_plan_keys(store_dir, stored, spec)
            return RunResult(stored, pd.DataFrame(), skipped=True)
    driver = _driver(spec, vehicle, plant)
    out_every = max(1, int(round(1.0 / (spec.maneuver.metrics.output_rate * DT))))
    config = {
        "maneuver": spec.maneuver.model_dump(mode="json"),
        "driver": driver._asdict(),
        "details": {k: v for k, v in details.items() if not isinstance(v, np.ndarray)},
        "plant_step_s": DT,
        "esp": None if spec.variant == "none" else esp_params(spec, vehicle).model_dump(mode="json"),
    }
    if spec.sample is not None:
        config["monte_carlo"] = {"sample": spec.sample, "vehicle": dict(spec.vehicle_overrides)}
    config.update(_plan_keys(spec))
    rows = (setup.actuation.shape[0] + out_every - 1) // out_every
    esp_vehicle, esp_plant = controller_vehicle(spec)
    esp = esp_loop(spec, esp_vehicle, esp_plant, rows)
    if esp.every > 0:
        config["esp"]["characteristic_speed_used"] = esp.params.v_ch
    try:
        records, code, esp_records = simulate_setup(plant, setup, spec.maneuver.road.mu, driver, out_every, esp)
        ts = to_timeseries(records, run, esp_records)
        status = _status(code, ts, setup)
        row = _row(spec, vehicle, run, status, details, config)
        row.update(metrics.general_metrics(ts))
        v_ch = esp.params.v_ch if esp.every > 0 else _v_ch(esp_vehicle, esp_plant)
        row.update(esp_metrics(ts, esp_vehicle, esp_plant, v_ch))  # judged against the nominal car's reference
        computed = compute(ts, status)
        annotations = computed.pop("annotations", None)  # for the report (e.g. where cones were hit), not metrics
        if annotations:
            config["annotations"] = annotations
            row["config_json"] = json.dumps(config, sort_keys=True, default=float)
        row.update(computed)
    except (ArithmeticError, ValueError, IndexError) as exc:  # a run that cannot be evaluated
        ts = to_timeseries(np.zeros((0, s.N_SENSOR)), run)
        row = _row(spec, vehicle, run, "failed", details, config | {"error": str(exc)})
    if store_dir is not None:
        store.write_run(store_dir, row, ts)
    return RunResult(row, ts)


def _plan_keys(spec: RunSpec) -> dict:
    """What the report orders and groups by, from the plan rather than the run's content: the
    maneuver's position in its suite and its untagged name (not part of the run id)."""
    keys = {"maneuver_name": spec.base_name or spec.maneuver.name}
    if spec.position is not None:
        keys["suite_position"] = spec.position
    return keys


def _refresh_plan_keys(store_dir: Path, stored: dict, spec: RunSpec) -> None:
    """A stored run met again in another (or a reordered) suite takes that suite's plan keys,
    so the report follows the suite the user ran last; only the runs row is rewritten."""
    try:
        config = json.loads(stored.get("config_json") or "{}")
    except json.JSONDecodeError:
        return
    keys = _plan_keys(spec)
    if all(config.get(k) == v for k, v in keys.items()):
        return
    config.update(keys)
    stored["config_json"] = json.dumps(config, sort_keys=True, default=float)
    store.rewrite_row(store_dir, stored)


def execute(spec: RunSpec, store_dir: Path | None, force: bool = False) -> list[RunResult]:
    """All runs of one spec (a series gives several), in order."""
    vehicle, plant = spec_vehicle(spec)
    m = spec.maneuver
    if m.type in LANE_CHANGES:
        setup = setup_lane_change(spec, vehicle, plant)
        course = setup.extra.pop("course")
        body = vehicle.geometry
        ahead = 0.5 * (body.cg_to_front_axle - body.cg_to_rear_axle)  # body centre at mid-wheelbase (estimate)

        def compute(ts, status):
            out = metrics.lane_change_metrics(ts, course.gates, course.centre_line, body.length, body.width, ahead)
            out["course_passed"] = bool(out["cone_hits"] == 0 and status == "ok")
            x = ts["x"].to_numpy()
            inside = (x >= 0.0) & (x <= course.length) & (ts["v"].to_numpy() > 2.0)
            beta = np.abs(ts["beta"].to_numpy()[inside])
            out["max_abs_beta_course_deg"] = math.degrees(float(beta.max())) if beta.size else None
            spans = metrics.cone_hit_spans(ts, course.gates, body.length, body.width, ahead)
            out["annotations"] = {"cone_hits": [[section, side, x0, x1] for section, side, x0, x1 in spans]}
            return out

        gates = [[g.x_start, g.x_end, g.y_min, g.y_max] for g in course.gates]
        details = {"course": course.name, "gates": gates}
        return [_single(spec, vehicle, plant, setup, details, store_dir, force, compute)]
    if m.type == "sis":
        return [
            r
            for r, _ in _sis_runs(
                spec,
                vehicle,
                plant,
                m.sis.model_copy(
                    update={
                        "rate": m.rate or m.sis.rate,
                        "ay_stop": m.ay_stop,
                        "direction": m.direction,
                        "speed": m.speed,
                    }
                ),
                store_dir,
                force,
            )
        ]
    if m.type in ("straight_braking", "split_mu_braking"):
        setup = setup_braking(spec, vehicle, plant)
        return [
            _single(
                spec,
                vehicle,
                plant,
                setup,
                {},
                store_dir,
                force,
                lambda ts, st: metrics.braking_metrics(ts, m.brake_at),
            )
        ]
    if m.type == "sine_with_dwell":
        return _swd_series(spec, vehicle, plant, store_dir, force)
    return _open_loop_runs(spec, vehicle, plant, store_dir, force)


def _directions(direction: str) -> list[float]:
    return {"left": [1.0], "right": [-1.0], "both": [1.0, -1.0]}[direction]


def _sis_runs(spec, vehicle, plant, keys, store_dir, force):
    """SIS runs; returns [(RunResult, A in rad)]."""
    out = []
    sis_spec = replace(spec, maneuver=spec.maneuver.model_copy(update={"type": "sis", "speed": keys.speed}))
    for direction in _directions(keys.direction):
        setup = setup_sis(sis_spec, plant, keys, direction)
        found: list[float] = []

        def compute(ts, status, found=found):
            a = metrics.sis_a(ts)
            found.append(a)
            return {"sis_a_deg": math.degrees(a)}

        details = {
            "series": f"{spec.maneuver.name}: SIS",
            "direction": "left" if direction > 0 else "right",
            "sis": keys.model_dump(mode="json"),
        }
        result = _single(sis_spec, vehicle, plant, setup, details, store_dir, force, compute)
        a = found[0] if found else math.radians(result.row.get("sis_a_deg") or float("nan"))
        out.append((result, a))
    return out


NO_A = "not run: the slowly increasing steer found no A (a_y never reached 0.3 g)"


def _sis_a(spec, vehicle, plant, store_dir, force, keys=None):
    """(A in rad, the SIS runs); A is None when no run reached 0.3 g (a low-mu road, a
    spin): the SIS runs are then stored with that verdict and the amplitudes built on A
    are not run, and the suite goes on."""
    keys = keys or spec.maneuver.sis
    runs = _sis_runs(spec, vehicle, plant, keys, store_dir, force)
    values = [a for _, a in runs if math.isfinite(a)]
    if not values:
        for result, _ in runs:
            if result.row.get("series_verdict") != NO_A:
                result.row["series_verdict"] = NO_A
                if store_dir is not None:
                    frame = result.timeseries if not result.skipped else store.read_timeseries(
                        store_dir, [result.row["run_id"]])  # fmt: skip
                    store.write_run(store_dir, result.row, frame)
        return None, [r for r, _ in runs]
    return float(np.mean(np.abs(values))), [r for r, _ in runs]


def _resolve_amplitude(rule, a_sis: float | None, where, field_name) -> float:
    kind, value = rule
    if kind == "rad":
        return value
    if a_sis is None:
        raise InputError(where, field_name, "an amplitude in multiples of A needs the SIS result")
    return value * a_sis


def _swd_series(spec, vehicle, plant, store_dir, force):
    m = spec.maneuver
    a_sis, results = _sis_a(spec, vehicle, plant, store_dir, force)
    if a_sis is None:
        return results
    if m.amplitudes == "series":
        amplitudes = list(signals.swd_amplitudes(a_sis))
    else:
        amplitudes = [_resolve_amplitude(rule, a_sis, spec.maneuver_file, "amplitudes") for rule in m.amplitudes]
    series_runs = []
    for direction in _directions(m.direction):
        name = f"{m.name}: {'left' if direction > 0 else 'right'}"
        for amplitude in amplitudes:
            setup = setup_open_loop(spec, vehicle, plant, amplitude, direction)
            extra = setup.extra

            def compute(ts, status, extra=extra, amplitude=amplitude):
                return metrics.swd_metrics(
                    ts, extra["bos"], extra["cos"], amplitude, a_sis, vehicle.masses.mass, filter=m.metrics.filter
                )

            details = {"series": name, "amplitude": amplitude, "direction": extra["direction"], "a_sis": a_sis}
            series_runs.append((name, _single(spec, vehicle, plant, setup, details, store_dir, force, compute)))
    # the series verdict on every row of it
    for name in {n for n, _ in series_runs}:
        rows = [r.row for n, r in series_runs if n == name]
        verdict = metrics.swd_series_verdict(rows)
        for n, r in series_runs:
            if n == name and r.row.get("series_verdict") != verdict:
                r.row["series_verdict"] = verdict
                if store_dir is not None and not r.skipped:
                    store.write_run(store_dir, r.row, r.timeseries)
                elif store_dir is not None:
                    store.write_run(store_dir, r.row, store.read_timeseries(store_dir, [r.row["run_id"]]))
    return results + [r for _, r in series_runs]


def _open_loop_runs(spec, vehicle, plant, store_dir, force):
    m = spec.maneuver
    results = []
    a_sis = None
    rules = [m.amplitude] if m.amplitude is not None else []
    if m.type == "fishhook" and not rules:
        rules = [("A", 6.5)]
    if any(kind == "A" for kind, _ in rules):
        a_sis, results = _sis_a(spec, vehicle, plant, store_dir, force)
        if a_sis is None:
            return results
    directions = _directions(m.direction)
    for direction in directions:
        if m.type == "steady_circle":
            amplitude = 0.0
        elif m.type == "step_steer" and not rules:
            st = single_track(vehicle, plant)
            amplitude = m.target_ay / (m.speed * st.yaw_rate_gain(m.speed)) * vehicle.steering.ratio
        else:
            amplitude = _resolve_amplitude(rules[0], a_sis, spec.maneuver_file, "amplitude")
        setup = setup_open_loop(spec, vehicle, plant, amplitude, direction)
        extra = setup.extra

        def compute(ts, status, extra=extra):
            if m.type == "step_steer":
                return metrics.step_steer_metrics(ts)
            if m.type == "steady_circle":
                return {"understeer_gradient_deg_per_g": _circle_gradient(ts, extra, m, vehicle)}
            if m.type == "constant_steer":
                return metrics.steady_values(ts)
            return {}

        details = {"amplitude": amplitude, "direction": extra["direction"]}
        if m.type == "steady_circle":
            details.pop("amplitude")
        results.append(_single(spec, vehicle, plant, setup, details, store_dir, force, compute))
    return results


def _circle_gradient(ts: pd.DataFrame, extra: dict, m: Maneuver, vehicle) -> float:
    """Steady points: the mean of the last second of every held steering step."""
    t = ts["t"].to_numpy()
    ay, swa, v = [], [], []
    for k in range(len(extra["levels"])):
        end = extra["start"] + (k + 1) * m.hold
        window = (t > end - 1.0) & (t <= end)
        if window.any():
            ay.append(abs(ts["ay"].to_numpy()[window].mean()))
            swa.append(abs(ts["delta_sw"].to_numpy()[window].mean()))
            v.append(ts["v"].to_numpy()[window].mean())
    return metrics.understeer_gradient(
        np.array(ay), np.array(swa), float(np.mean(v)), vehicle.steering.ratio, vehicle.geometry.wheelbase
    )


# --------------------------------------------------------------------------- the command


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def kpi_table(rows: list[dict]) -> list[str]:
    """One block per maneuver type: a header line and one line per run."""
    lines: list[str] = []
    by_type: dict[str, list[dict]] = {}
    for row in rows:
        by_type.setdefault(row["maneuver_type"], []).append(row)
    for kind, group in by_type.items():
        metric_names = KPI_COLUMNS.get(kind, ())
        sampled = any(r.get("sample") is not None for r in group)  # a Monte Carlo suite: which car, which road
        extra = ("sample", "mu", "speed_mps") if sampled else ()
        head = ["maneuver", "vehicle", "variant", *extra, "dir", "amp_deg", "status", *metric_names, "verdict"]
        body = [
            [
                str(r["maneuver"])[:40], str(r["vehicle"])[:24], r["variant"], *(_fmt(r.get(k)) for k in extra),
                _fmt(r.get("direction")), _fmt(r.get("amplitude_deg")), r["status"],
                *(_fmt(r.get(k)) for k in metric_names), _fmt(r.get("series_verdict")),
            ]
            for r in group
        ]  # fmt: skip
        widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
        lines.append("")
        lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
        lines.extend("  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body)
    return lines


def execute_rows(args: tuple) -> list[tuple[dict, bool]]:
    """Worker of a suite: one spec's rows (the timeseries stay in the store), each with
    whether it was already stored."""
    spec, store_dir, force = args
    return [(result.row, result.skipped) for result in execute(spec, store_dir, force)]


def _absolute(spec: RunSpec) -> RunSpec:
    """Paths a worker on another machine (or in another folder) can open."""
    maneuver_file = Path(spec.maneuver_file).resolve() if spec.maneuver_file is not None else None
    return replace(spec, vehicle_file=Path(spec.vehicle_file).resolve(), maneuver_file=maneuver_file)


def run_target(
    target: Path,
    vehicle: str | None,
    variant: str | None,
    store_dir: Path,
    force: bool,
    jobs: int = 1,
    progress=None,
    scheduler: str | None = None,
) -> list[str]:
    """``esp run``: plan, execute into the store, and return the KPI table's lines.

    ``jobs > 1`` runs the specifications in that many processes, ``scheduler`` (a Dask
    scheduler address) on a cluster; each run is written atomically by whoever ran it, so
    the store is the same as a serial run's (same run ids, same metrics). ``progress`` is
    a text stream for the progress bar, or None.
    """
    from .suites.backends import Progress, run_all

    if store_dir.exists() and not store_dir.is_dir():
        raise InputError(store_dir, "--store", "exists and is not a folder")
    store_dir = store_dir.resolve()
    specs = [_absolute(spec) for spec in plan(target, vehicle, variant)]
    if store_dir.exists():
        store.clean_temporaries(store_dir)
    for spec in specs:  # read-only table files are made before the workers start
        if spec.variant == "redesigned":
            _table_digest(spec)
    bar = Progress(len(specs), progress)
    outcomes = run_all(execute_rows, [(spec, store_dir, force) for spec in specs], jobs, scheduler, bar)
    rows = [row for block in outcomes for row, _ in block]
    skipped = sum(flag for block in outcomes for _, flag in block)
    failures = sum(row["status"] in ("failed", "diverged") for row in rows)
    header = f"{len(rows)} runs ({skipped} already in the store, {failures} failed or diverged) -> {store_dir}"
    return [header, *kpi_table(rows)]
