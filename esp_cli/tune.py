"""``esp tune VEHICLE --suite TRAIN --validate SUITE``: search the ESP's parameters (the vehicle
file's ``esp:`` section) for the least objective on a training suite, and compare the validation
suite's KPIs before and after (issue 15, item 4).

Parameters and bounds
---------------------
A parameter is a numeric field of the esp section (``m_lim``, ``m_th``, ``k_r``, ``beta_factor``,
``deadband_ay``, ...) or a figure of a node of its weight schedule, ``weights[k].beta_tol``,
``weights[k].r_tol`` or ``weights[k].torque_budget`` (the vehicle file must have that node; the
node speeds are not tuned). Without a tuning spec the search covers :data:`DEFAULT_BOUNDS`: the
report's form (``m_lim``, ``m_th``, ``k_r``, ``beta_factor``) for a file without a schedule; for a
file with one, the schedule's figures between 1/3 and 3 times the file's values and ``m_th`` (the
schedule replaces ``k_r``, ``beta_factor`` and ``m_lim`` as weights). A curve detection's deadband is
added where the training suite runs the one variant that reads it: ``deadband_ay`` with ``improved``,
``deadband_swa`` with ``duisburg`` (``redesigned`` and ``direct`` read neither).
The default bounds are estimates: a factor of about 3 around the DESIGN §4.6 defaults each way,
inside the schema's range. A tuning spec (YAML) narrows or changes them::

    parameters:                    # name: [low, high], in the field's units (or bare SI numbers)
      m_lim: [4 kN m, 25 kN m]
      k_r: [0.5, 1.0]
      weights[0].beta_tol: [1 deg, 6 deg]
    objective:                     # weights of the terms below (those not named keep their default)
      beta: 1.0
      pressure: 0.25

A bound the schema refuses (a field's gt/le, a rule of the section, a rule of the whole vehicle
such as ``esp.p_max`` <= ``brakes.max_pressure``) is an InputError naming the file, the parameter
and its line; so are bounds that exclude the vehicle file's value (the search starts from it, and
the record's "before" is the file's own) and a field the file leaves to be derived (``None``, e.g.
``characteristic_speed``: set it in the vehicle file to tune it). The default bounds are widened
to hold the file's value where it lies outside them. A suite (training or validation) that sweeps
a tuned parameter is refused, as ``esp run --esp-params`` refuses it, before the search.

Objective
---------
Computed from the runs rows of the training suite's ESP runs (every variant but ``none``; a series'
SIS helper run left out but for ``failed`` and ``swd_fail``), each term normalised by a stated
scale so that 1 means "at the scale" and the weights mean something; J = sum of weight x term
(:data:`DEFAULT_WEIGHTS`, :data:`SCALES`):

==================  ===============================================================  ===========
term                what (a mean over the ESP runs that have the figure)              scale
==================  ===============================================================  ===========
``beta``            max |β| (deg)                                                    5° (stable, DESIGN §8)
``swd_yaw``         max(r(COS+1 s)/r_peak / 0.35, r(COS+1.75 s)/r_peak / 0.20),      FMVSS 126 limits
                    sine-with-dwell runs, floored at 0
``swd_lateral``     max(0, 1.83 m - Y(BOS+1.07 s)) / 1.83 m, runs of amplitude       FMVSS 126 limit
                    >= 5 A (A the series' SIS amplitude)
``swd_fail``        share of sine-with-dwell series whose FMVSS 126 verdict fails    1
                    (a series whose SIS found no A never runs: it fails)
``cones``           cone lines hit per lane-change run                              1 line
``deviation``       max lateral deviation from the centre line (m), lane changes     1 m
``pressure``        peak ESP brake pressure (bar)                                    150 bar (esp.p_max default)
``abs``             ABS active time (s)                                              1 s
``false``           share of judged ESP runs that false-activate (``metrics.         1
                    false_activations`` maneuvers, paired with ``none``: kpi.py)
``quiet_active``    ESP active time (s) in those maneuvers' ESP runs                 1 s
``failed``          number of ESP runs ``failed`` or ``diverged``, SIS helper runs   x :data:`FAILED_PENALTY`
                    included (their other figures left out); a candidate the schema  (weight fixed)
                    refuses, or whose runs raise, scores it once per ESP
                    specification
==================  ===============================================================  ===========

A term with no run to measure it (no lane change in the suite) is 0. A spun run is not a failure:
its max |β| (tens of degrees) is its penalty. The rule for failures: J = the weighted terms of the
runs that did not fail + FAILED_PENALTY (1000) per failed run; the weighted terms stay far below
1000 at the default weights (each is bounded by what a run can measure: max |β| <= 180° gives 36,
the whole sum stays below ~100), so a candidate with a failed run scores worse than any without.

Optimiser
---------
:func:`scipy.optimize.differential_evolution`: bounded, global and derivative-free. The objective is
a simulation's: non-smooth in the thresholds (``m_th``, ``deadband_ay`` switch the controller on and
off), with plateaus and small jumps, where gradient methods (L-BFGS-B, the default polish, which is
therefore off) stall; Nelder-Mead is local and has no bounds of its own. DE's ``rng`` seed makes the
search reproducible, and with ``vectorized=True`` (updating ``deferred``) it asks for a whole
population at once: one batch of runs through the suite machinery
(:func:`esp_cli.suites.command.run_specs`), run in parallel over ``--jobs`` processes. The vehicle
file's own values are the first member of the first population (``x0``), so the result is never
worse on the training suite than the file's. ``--budget`` is the most candidates evaluated:
S = max(5, D k) members (D parameters, k = min(10, max(1, budget // (10 D)))), budget // S - 1
generations after the first, so S (1 + generations) <= budget; a budget below one population,
max(5, D), is an InputError. ``tol = 0``, so it stops only at the budget. scipy maps each bound
range to [0, 1] and refuses an x0 its rounding puts outside: a file value on a bound is handed to it
moved inside by the last bits, and evaluated as the file's exact value.

Runs and output
---------------
The candidates' runs (each candidate's overrides are in its run ids: :mod:`esp_cli.suites.ids`)
go into a store of their own, ``--store`` (default: ``<out without .yaml>.store`` beside the output
file), where ``esp report`` shows them and a second tuning finds them. The output file holds the
tuned parameters under ``esp:`` (in SI, written exactly: a run with the file reproduces the
candidate's runs bit for bit) and the provenance under ``tuning:``; ``esp run SUITE --esp-params
FILE`` runs with it (:func:`read_esp_params`), over the vehicle file's esp section, for every ESP
variant. It is never written over a bundled vehicle file, into the bundled vehicles' folder, or
over the vehicle file tuned.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from . import __version__
from .bundled import bundled_dir, installed_dir, resolve_vehicle
from .config.base import Strict
from .config.loader import _marks, is_suite, read_yaml, validate
from .config.suite import Suite, field_unit
from .config.units import parse_quantity
from .config.vehicle import EspParams
from .errors import InputError
from .kpi import false_activations, judges_false_activations

# ----------------------------------------------------------------------------- the objective

#: Each failed or diverged ESP run (a series' SIS helper run included) adds this to J (the ``failed``
#: term, weight fixed at 1); a candidate the schema refuses or whose runs raise scores it once per
#: ESP specification of the suite. It exceeds the rest of J of any candidate without a failure at
#: the default weights (each term is bounded by what a run can measure: max |β| <= 180° is 36,
#: and the whole sum stays below ~100), so a candidate with a failed run loses to every one without.
FAILED_PENALTY = 1000.0

#: Each term's scale, in the unit of the figure it divides (module docstring).
SCALES: dict[str, float] = {
    "beta": 5.0,  # deg: BETA_STABLE_DEG, the report's stable lane change
    "swd_yaw": 1.0,  # the ratios are divided by their FMVSS 126 limits (0.35, 0.20) first
    "swd_lateral": 1.83,  # m: FMVSS 126 Y(BOS + 1.07 s), vehicles <= 3500 kg
    "swd_fail": 1.0,
    "cones": 1.0,  # cone lines per run
    "deviation": 1.0,  # m
    "pressure": 150.0,  # bar: esp.p_max's default
    "abs": 1.0,  # s
    "false": 1.0,
    "quiet_active": 1.0,  # s
    "failed": 1.0,
}

#: The terms' default weights: stability first (β, FMVSS 126), then the path, then the cost.
DEFAULT_WEIGHTS: dict[str, float] = {
    "beta": 1.0,
    "swd_yaw": 1.0,
    "swd_lateral": 1.0,
    "swd_fail": 5.0,
    "cones": 1.0,
    "deviation": 0.5,
    "pressure": 0.5,
    "abs": 0.5,
    "false": 1.0,
    "quiet_active": 0.5,
}

SWD_RATIO_LIMITS = (0.35, 0.20)  # r(COS+1.00 s)/r_peak, r(COS+1.75 s)/r_peak (esp_cli.metrics)
SWD_AMPLITUDE_FACTOR = 5.0  # the lateral criterion applies from 5 A (esp_cli.metrics)


def _num(value) -> float | None:
    """A finite float, or None (None, NaN, pandas' NA, a text)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else 0.0


def objective_terms(rows: Sequence[dict]) -> dict[str, float]:
    """The normalised terms (module docstring) of one parameter set's runs rows (its ESP runs and
    the ``none`` runs they are judged against)."""
    esp = [r for r in rows if r.get("variant") != "none" and r.get("maneuver_type") != "sis"]
    helpers = [r for r in rows if r.get("variant") != "none" and r.get("maneuver_type") == "sis"]
    failed = [r for r in esp if r.get("status") in ("failed", "diverged")]
    good = [r for r in esp if r not in failed]
    terms = {name: 0.0 for name in SCALES}
    failed_helpers = sum(r.get("status") in ("failed", "diverged") for r in helpers)
    terms["failed"] = FAILED_PENALTY * (len(failed) + failed_helpers)
    if not esp and not helpers:
        return terms

    def figures(column: str, among: list[dict] | None = None) -> list[float]:
        return [x for r in (good if among is None else among) if (x := _num(r.get(column))) is not None]

    terms["beta"] = _mean(figures("max_abs_beta_deg")) / SCALES["beta"]
    swd = [r for r in good if r.get("maneuver_type") == "sine_with_dwell"]
    yaw = []
    for r in swd:
        ratios = [_num(r.get(c)) for c in ("ratio_cos_1000", "ratio_cos_1750")]
        if all(x is not None for x in ratios):
            yaw.append(max(0.0, *(x / lim for x, lim in zip(ratios, SWD_RATIO_LIMITS, strict=True))))
    terms["swd_yaw"] = _mean(yaw) / SCALES["swd_yaw"]
    sis = {}  # (vehicle file, variant, series' maneuver, direction) -> A (deg)
    for r in rows:
        if r.get("maneuver_type") == "sis" and _num(r.get("sis_a_deg")) is not None:
            base = str(r.get("series") or "").rsplit(": ", 1)[0]
            sis[(r.get("vehicle_file"), r.get("variant"), base, r.get("direction"))] = _num(r["sis_a_deg"])
    short = []
    for r in swd:
        base = str(r.get("series") or "").rsplit(": ", 1)[0]
        a = sis.get((r.get("vehicle_file"), r.get("variant"), base, r.get("direction")))
        amplitude, y = _num(r.get("amplitude_deg")), _num(r.get("y_bos_1070_m"))
        if a is not None and amplitude is not None and y is not None and amplitude >= SWD_AMPLITUDE_FACTOR * a - 1e-9:
            short.append(max(0.0, SCALES["swd_lateral"] - abs(y)) / SCALES["swd_lateral"])
    terms["swd_lateral"] = _mean(short)
    verdicts = {(r.get("vehicle_file"), r.get("variant"), r.get("series")): r.get("series_verdict") for r in swd}
    verdicts = {k: v for k, v in verdicts.items() if isinstance(v, str)}
    from .maneuvers.types.sis import NO_A

    for r in helpers:  # a series whose SIS found no A never ran its sine-with-dwell runs: it fails
        if r.get("series_verdict") == NO_A:
            verdicts[(r.get("vehicle_file"), r.get("variant"), r.get("series"), r.get("direction"))] = "fail"
    terms["swd_fail"] = sum(v != "pass" for v in verdicts.values()) / len(verdicts) if verdicts else 0.0
    lane = [r for r in good if _num(r.get("cone_hits")) is not None]
    terms["cones"] = _mean(figures("cone_hits", lane)) / SCALES["cones"]
    terms["deviation"] = _mean(figures("max_lateral_deviation_m", lane)) / SCALES["deviation"]
    terms["pressure"] = _mean(figures("max_esp_pressure_bar")) / SCALES["pressure"]
    terms["abs"] = _mean(figures("abs_active_s")) / SCALES["abs"]
    quiet = [r for r in rows if judges_false_activations(r) and r.get("status") not in ("failed", "diverged")]
    if any(r.get("variant") != "none" for r in quiet):
        judged = false_activations(quiet)
        known = [bool(v) for v in judged["false_activation"] if v is not None]
        terms["false"] = sum(known) / len(known) if known else 0.0
        active = [x for x in (_num(v) for v in judged["esp_active_s"]) if x is not None]
        terms["quiet_active"] = _mean(active) / SCALES["quiet_active"]
    return terms


def objective(terms: dict[str, float], weights: dict[str, float]) -> float:
    """J = sum of weight x term; the ``failed`` term always with weight 1."""
    return float(sum(weights.get(name, 0.0) * value for name, value in terms.items() if name != "failed")) + terms.get(
        "failed", 0.0
    )


# ----------------------------------------------------------------------------- the parameters

NODE_FIELDS = ("speed", "beta_tol", "r_tol", "torque_budget")  # a WeightNode, in this order (SI)
TUNABLE_NODE_FIELDS = NODE_FIELDS[1:]

#: Default bounds (SI) of the report's form: estimates, about a factor 3 around DESIGN §4.6's
#: defaults each way, inside the schema's range (k_r <= 1).
DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "m_lim": (3e3, 30e3),  # N m: the LQR's torque weight (default 10 kN m)
    "m_th": (300.0, 5e3),  # N m: activation threshold (default 1.5 kN m)
    "k_r": (0.3, 1.0),  # 1: yaw-rate limit factor (default 0.8)
    "beta_factor": (0.005, 0.06),  # s^2/m: side-slip limit factor (default 0.02)
    "deadband_ay": (0.1, 2.0),  # m/s^2: improved's curve detection (default 0.5)
    "deadband_swa": (0.002, 0.06),  # rad: duisburg's curve detection (default 1 deg; 0.1-3.4 deg)
}
# the curve detections act in one variant each (esp_cli.esp.controller.curve_rules_stage): searched only
# where the training suite runs that variant, else a dimension the objective cannot feel
CURVE_DEADBANDS = {"deadband_ay": "improved", "deadband_swa": "duisburg"}
SCHEDULE_FACTOR = 3.0  # a schedule's figures: the file's value / 3 .. x 3 by default


@dataclass(frozen=True)
class Param:
    """One tuned parameter: its name (an esp field or ``weights[k].figure``), bounds in SI, unit."""

    name: str
    low: float
    high: float
    unit: str

    @property
    def node(self) -> tuple[int, str] | None:
        """(node index, figure) of a schedule parameter, else None."""
        if not self.name.startswith("weights["):
            return None
        index, _, figure = self.name.removeprefix("weights[").partition("].")
        return int(index), figure


def parse_name(name: str, esp: EspParams) -> str:
    """The SI unit of a tunable parameter of ``esp``; ValueError naming what is wrong."""
    if name.startswith("weights["):
        index, sep, figure = name.removeprefix("weights[").partition("].")
        if not sep or not index.isdigit() or figure not in TUNABLE_NODE_FIELDS:
            raise ValueError(f"{name!r}: a schedule parameter is weights[K].{'|'.join(TUNABLE_NODE_FIELDS)}")
        nodes = esp.weights or []
        if int(index) >= len(nodes):
            raise ValueError(
                f"{name!r}: the vehicle's esp section has {len(nodes)} weight node(s); add esp.weights to the "
                "vehicle file to tune a schedule (or tune k_r, beta_factor and m_lim, the report's form)"
            )
        from .config.vehicle import WeightNode

        return field_unit(WeightNode, [figure])
    if name == "sample_time":  # a whole number of plant steps (esp.params.sample_steps): not a continuum
        raise ValueError(
            "'sample_time' is a multiple of the plant step, which differential evolution cannot search: "
            "sweep it in the suite (a grid) instead"
        )
    if name in ("weights", "estimator") or name not in EspParams.model_fields:
        known = ", ".join(n for n in EspParams.model_fields if _numeric(n) and n != "sample_time")
        raise ValueError(f"{name!r} is not a tunable esp parameter (known: {known}, weights[K].beta_tol ...)")
    return field_unit(EspParams, [name])


def _numeric(name: str) -> bool:
    try:
        field_unit(EspParams, [name])
    except ValueError:
        return False
    return True


def current_values(params: Sequence[Param], esp: EspParams) -> np.ndarray:
    """The values (SI) an esp section gives the parameters (None fields: the bounds' middle)."""
    out = []
    for p in params:
        node = p.node
        value = getattr(esp.weights[node[0]], node[1]) if node else getattr(esp, p.name)
        out.append(0.5 * (p.low + p.high) if value is None else float(value))
    return np.array(out)


def to_overrides(params: Sequence[Param], x: Sequence[float], esp: EspParams) -> tuple:
    """The esp overrides ((name, SI value), ...) of a parameter vector, in the parameters' order;
    a schedule's figures as one ``("weights", ((speed, beta_tol, r_tol, torque_budget), ...))``
    over the file's nodes (:func:`esp_cli.suites.vehicles.esp_section` reads it)."""
    scalar = []
    nodes = [[float(getattr(n, f)) for f in NODE_FIELDS] for n in esp.weights or []]
    touched = False
    for p, value in zip(params, x, strict=True):
        node = p.node
        if node is None:
            scalar.append((p.name, float(value)))
        else:
            nodes[node[0]][NODE_FIELDS.index(node[1])] = float(value)
            touched = True
    if touched:
        scalar.append(("weights", tuple(tuple(n) for n in nodes)))
    return tuple(scalar)


def from_overrides(params: Sequence[Param], overrides: tuple, esp: EspParams) -> np.ndarray:
    """The parameter vector of esp overrides (the inverse of :func:`to_overrides`), through the
    esp section they make."""
    from .suites.vehicles import esp_section

    return current_values(params, esp_section(esp, overrides))


def check_esp(esp: EspParams, overrides: tuple, vehicle=None) -> EspParams:
    """The esp section with ``overrides``, validated whole by its schema, and with ``vehicle`` (a
    :class:`esp_cli.config.vehicle.Vehicle`) by the vehicle's rules too (``esp.p_max`` against
    ``brakes.max_pressure`` ...): ValidationError or ValueError if not."""
    from .suites.vehicles import esp_section

    section = EspParams.model_validate(esp_section(esp, overrides).model_dump())
    if vehicle is not None:
        check_vehicle_rules(vehicle, section)
    return section


def check_vehicle_rules(vehicle, esp: EspParams) -> None:
    """The vehicle's model validators (its rules across sections) with ``esp`` as its esp section:
    ValueError with the rule's message if one refuses it."""
    try:
        vehicle.model_copy(update={"esp": esp})._consistent()
    except ValueError as exc:
        raise ValueError(str(exc)) from None


def default_params(esp: EspParams, variants: tuple[str, ...] = ("improved", "duisburg")) -> list[Param]:
    """:data:`DEFAULT_BOUNDS` (a file without a schedule) or the schedule's figures within
    :data:`SCHEDULE_FACTOR` of the file's and m_th (module docstring); a curve detection's deadband
    only where ``variants`` (the training suite's) include the variant that reads it."""
    deadbands = [name for name, variant in CURVE_DEADBANDS.items() if variant in variants]
    if not esp.weights:
        return [
            Param(name, lo, hi, parse_name(name, esp))
            for name, (lo, hi) in DEFAULT_BOUNDS.items()
            if name not in CURVE_DEADBANDS or name in deadbands
        ]
    params = []
    for k, node in enumerate(esp.weights):
        for figure in TUNABLE_NODE_FIELDS:
            value = float(getattr(node, figure))
            high = value * SCHEDULE_FACTOR
            if figure == "beta_tol":
                high = min(high, math.radians(80.0))  # below the schema's 90 deg
            params.append(
                Param(
                    f"weights[{k}].{figure}", value / SCHEDULE_FACTOR, high, parse_name(f"weights[{k}].{figure}", esp)
                )
            )
    return params + [Param(name, *DEFAULT_BOUNDS[name], parse_name(name, esp)) for name in ("m_th", *deadbands)]


@dataclass(frozen=True)
class TuningSpec:
    params: list[Param]
    weights: dict[str, float]
    file: Path | None = None
    warnings: tuple[str, ...] = ()  # e.g. a parameter no trained variant reads


def _shown(value: float, unit: str) -> str:
    """A value for a message: with its unit, a bare number for the unit "1"."""
    return f"{value:g}" if unit == "1" else f"{value:g} {unit}"


def _line(marks: dict, key: tuple) -> str:
    where = marks.get(key)
    return f" (line {where[0]}, column {where[1]})" if where else ""


def _around_file(params: list[Param], esp: EspParams) -> list[Param]:
    """Default bounds widened to hold the file's value where it lies outside them (the search
    starts from the file's values: the "before" is the file's, never a clipped one)."""
    out = []
    for p, value in zip(params, current_values(params, esp), strict=True):
        out.append(replace(p, low=min(p.low, float(value)), high=max(p.high, float(value))))
    return out


def load_spec(
    path: Path | None,
    esp: EspParams,
    variants: tuple[str, ...] = ("improved", "duisburg"),
    vehicle=None,
) -> TuningSpec:
    """A tuning spec file (module docstring), checked against the vehicle's esp section: every
    name tunable, every bound a quantity of its unit, low < high, both bounds accepted by the
    esp section's schema (and by ``vehicle``'s rules, if given), the file's value set (not derived)
    and inside the bounds; None: the defaults (for the training suite's ``variants``), widened to
    hold the file's values."""
    if path is None:
        return TuningSpec(_around_file(default_params(esp, variants), esp), dict(DEFAULT_WEIGHTS))
    data = read_yaml(path)
    marks = _marks(path)
    unknown = [k for k in data if k not in ("parameters", "objective")]
    if unknown:
        raise InputError(
            path,
            str(unknown[0]),
            "unknown key; a tuning spec has 'parameters' and 'objective'" + _line(marks, (unknown[0],)),
        )
    weights = dict(DEFAULT_WEIGHTS)
    objective_weights = data.get("objective") or {}
    if not isinstance(objective_weights, dict):
        raise InputError(path, "objective", "must map term names to weights" + _line(marks, ("objective",)))
    for name, w in objective_weights.items():
        where = _line(marks, ("objective", name))
        if name not in DEFAULT_WEIGHTS:
            raise InputError(path, f"objective.{name}", f"unknown term; known: {', '.join(DEFAULT_WEIGHTS)}{where}")
        if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w) or w < 0:
            raise InputError(path, f"objective.{name}", f"a weight is a number >= 0, got {w!r}{where}")
        weights[name] = float(w)
    entries = data.get("parameters")
    if entries is None:
        return TuningSpec(_around_file(default_params(esp, variants), esp), weights, path)
    if not isinstance(entries, dict) or not entries:
        raise InputError(path, "parameters", "must map parameter names to [low, high]" + _line(marks, ("parameters",)))
    params = []
    for name, bounds in entries.items():
        field_name = f"parameters.{name}"
        where = _line(marks, ("parameters", name))
        try:
            unit = parse_name(str(name), esp)
        except ValueError as exc:
            raise InputError(path, field_name, f"{exc}{where}") from None
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise InputError(path, field_name, f"bounds are [low, high] in {unit}{where}")
        try:
            low, high = (parse_quantity(b, unit) for b in bounds)
        except ValueError as exc:
            raise InputError(path, field_name, f"{exc}{where}") from None
        if not low < high:
            raise InputError(path, field_name, f"low {_shown(low, unit)} is not below high {_shown(high, unit)}{where}")
        param = Param(str(name), low, high, unit)
        for label, value in (("low", low), ("high", high)):
            try:
                check_esp(esp, to_overrides([param], [value], esp), vehicle)
            except ValidationError as exc:
                first = exc.errors(include_url=False)[0]
                reason = str(first["msg"]).removeprefix("Value error, ")
                raise InputError(
                    path,
                    field_name,
                    f"the {label} bound {_shown(value, unit)} is outside the schema's range: {reason}{where}",
                ) from None
            except ValueError as exc:
                raise InputError(
                    path, field_name, f"the {label} bound {_shown(value, unit)} is refused by the vehicle: {exc}{where}"
                ) from None
        node = param.node
        current = getattr(esp.weights[node[0]], node[1]) if node else getattr(esp, param.name)
        if current is None:
            raise InputError(
                path,
                field_name,
                f"the vehicle file does not set it (derived by the ESP): set esp.{name} in the vehicle file "
                f"to tune it{where}",
            )
        if not low <= float(current) <= high:
            raise InputError(
                path,
                field_name,
                f"the vehicle file's value {_shown(float(current), unit)} lies outside "
                f"[{_shown(low, unit)}, {_shown(high, unit)}]: widen the bounds{where}",
            )
        params.append(param)
    unread = [
        f"{path}: parameters.{p.name}: only {CURVE_DEADBANDS[p.name]} reads it and the training suite does not run "
        f"it: the objective cannot feel it{_line(marks, ('parameters', p.name))}"
        for p in params
        if p.name in CURVE_DEADBANDS and CURVE_DEADBANDS[p.name] not in variants
    ]
    return TuningSpec(params, weights, path, tuple(unread))


# ----------------------------------------------------------------------------- the optimiser

Evaluator = Callable[[list[tuple]], list[dict[str, float]]]  # candidates' overrides -> their terms


@dataclass
class Search:
    """The outcome of :func:`optimise`."""

    x: np.ndarray
    value: float
    terms: dict[str, float]
    x0: np.ndarray
    value0: float
    terms0: dict[str, float]
    evaluations: int
    generations: int
    members: int
    history: list[tuple[tuple, float]] = field(default_factory=list)  # (x, J) in the order evaluated


def population(dims: int, budget: int) -> tuple[int, int]:
    """(members S, generations after the first) for ``budget`` candidates (module docstring):
    S = max(5, D k), k = min(10, max(1, budget // (10 D))), budget // S - 1 generations, so that
    S (1 + generations) <= budget; a budget below one population, max(5, D), is refused."""
    least = max(5, dims)
    if budget < least:
        raise InputError(
            "--budget",
            None,
            f"{budget} is too small: one generation of differential evolution over {dims} parameter(s) "
            f"evaluates {least} candidates (the least budget)",
        )
    members = max(5, dims * min(10, max(1, budget // (10 * dims))))
    return members, max(0, budget // members - 1)


def _inside_unit_cube(x0: np.ndarray, lows: np.ndarray, highs: np.ndarray) -> np.ndarray:
    """``x0`` moved toward the interior by the last bits scipy's map to [0, 1],
    (x - (lo + hi)/2) / |hi - lo| + 1/2, rounds a bound's value outside by (differential_evolution
    refuses it otherwise); the search's :func:`optimise` key maps the result back to ``x0``."""
    x = np.array(x0, dtype=float)
    mid, recip = 0.5 * (lows + highs), 1.0 / np.fabs(lows - highs)
    for i in range(len(x)):
        for _ in range(64):
            scaled = (x[i] - mid[i]) * recip[i] + 0.5
            if scaled < 0.0:
                x[i] = np.nextafter(x[i], highs[i])
            elif scaled > 1.0:
                x[i] = np.nextafter(x[i], lows[i])
            else:
                break
    return x


def optimise(
    params: Sequence[Param],
    evaluate: Evaluator,
    esp: EspParams,
    weights: dict[str, float],
    budget: int,
    seed: int,
    progress: Callable[[str], None] | None = None,
) -> Search:
    """Differential evolution over ``params`` (module docstring): each generation's candidates go
    to ``evaluate`` as one batch of esp overrides; the file's values are the first member."""
    from scipy.optimize import differential_evolution

    lows = np.array([p.low for p in params])
    highs = np.array([p.high for p in params])
    x0 = current_values(params, esp)
    if np.any((x0 < lows) | (x0 > highs)):
        raise ValueError("the vehicle file's values must lie inside the bounds (load_spec checks them)")
    members, generations = population(len(params), budget)
    seen: dict[tuple, tuple[float, dict]] = {}
    history: list[tuple[tuple, float]] = []

    x0_key = tuple(float(v) for v in x0)

    def key(column: np.ndarray) -> tuple:
        # DE scales to [0, 1] and back: its image of x0 differs in the last bits; it is x0
        if np.all(np.abs(column - x0) <= 1e-12 * (highs - lows)):
            return x0_key
        return tuple(float(v) for v in column)

    def batch(population_t: np.ndarray) -> np.ndarray:
        xs = [key(column) for column in np.atleast_2d(population_t).T]
        todo = list(dict.fromkeys(x for x in xs if x not in seen))
        if todo:
            for x, terms in zip(todo, evaluate([to_overrides(params, x, esp) for x in todo]), strict=True):
                seen[x] = (objective(terms, weights), terms)
                history.append((x, seen[x][0]))
        values = np.array([seen[x][0] for x in xs])
        if progress is not None:
            progress(f"{len(history)} candidates evaluated, best J = {min(v for _, v in history):.4g}")
        return values

    result = differential_evolution(
        batch,
        list(zip(lows, highs, strict=True)),
        popsize=max(1, members // len(params)) if members >= len(params) else 1,
        maxiter=generations,
        tol=0.0,
        atol=0.0,
        polish=False,
        init="latinhypercube",
        x0=_inside_unit_cube(x0, lows, highs),
        rng=np.random.default_rng(seed),
        updating="deferred",
        vectorized=True,
    )
    best_key = key(np.asarray(result.x, dtype=float))
    if best_key not in seen:  # never: DE returns a member it evaluated
        batch(np.array(best_key)[:, None])
    return Search(
        x=np.array(best_key),
        value=seen[best_key][0],
        terms=seen[best_key][1],
        x0=np.array(x0_key),
        value0=seen[x0_key][0],
        terms0=seen[x0_key][1],
        evaluations=len(history),
        generations=int(result.nit),
        members=max(5, len(params) * max(1, members // len(params))),
        history=history,
    )


# ----------------------------------------------------------------------------- the runs


def _suite_variants(path: Path, option: str) -> tuple[str, ...]:
    """A tuning's suite must be a suite file with an ESP variant; returns its variants."""
    data = read_yaml(path)
    if not is_suite(data):
        raise InputError(
            path, None, f"{option}: is a maneuver file; tuning needs a suite (maneuvers, vehicles, variants)"
        )
    suite = validate(Suite, data, path)
    if all(v == "none" for v in suite.variants):
        where = _line(_marks(path), ("variants",))
        what = "nothing to tune" if option == "--suite" else "nothing to compare"
        which = "training" if option == "--suite" else "validation"
        raise InputError(path, "variants", f"the {which} suite has no ESP variant (only none): {what}{where}")
    return tuple(suite.variants)


class SuiteEvaluator:
    """The terms of candidates, from their runs of a suite on one vehicle: all candidates' ESP
    specifications (and the ``none`` ones once) as one batch (:func:`esp_cli.suites.command.run_specs`)."""

    def __init__(self, suite: Path, vehicle_file: Path, store_dir: Path, jobs: int = 1, progress=None) -> None:
        from .suites.plan import plan
        from .vehicle.model import read_vehicle

        self.specs = plan(suite, str(vehicle_file))
        self.store_dir, self.jobs, self.progress = store_dir, jobs, progress
        self.vehicle = read_vehicle(vehicle_file)[0]
        self.esp = self.vehicle.esp

    def rows(self, candidates: list[tuple]) -> list[list[dict] | None]:
        """Each candidate's runs rows (its ESP runs and the shared ``none`` runs); None for a
        candidate the schema refuses or whose runs raised."""
        from .suites.command import run_specs

        base = [s for s in self.specs if s.variant == "none"]
        esp_specs = [s for s in self.specs if s.variant != "none"]
        valid = []
        for overrides in candidates:
            try:
                check_esp(self.esp, overrides, self.vehicle)
                valid.append(True)
            except (ValidationError, ValueError):
                valid.append(False)
        batch = list(base)
        for overrides, ok in zip(candidates, valid, strict=True):
            if ok:
                batch += [replace(s, esp_overrides=s.esp_overrides + overrides) for s in esp_specs]
        try:
            blocks = run_specs(batch, self.store_dir, False, self.jobs, self.progress)
        except (InputError, OSError):  # bad input, or the store cannot be written: stop the search
            raise
        except Exception:  # noqa: BLE001 - one candidate's trouble: run them one at a time, penalise it
            if len(candidates) == 1:
                return [None]
            return [r for c in candidates for r in self.rows([c])]
        shared = [row for block in blocks[: len(base)] for row, _ in block]
        out: list[list[dict] | None] = []
        at = len(base)
        for ok in valid:
            if not ok:
                out.append(None)
                continue
            mine = [row for block in blocks[at : at + len(esp_specs)] for row, _ in block]
            at += len(esp_specs)
            out.append(shared + mine)
        return out

    def __call__(self, candidates: list[tuple]) -> list[dict[str, float]]:
        every = max(1, sum(s.variant != "none" for s in self.specs))
        failed = {name: 0.0 for name in SCALES} | {"failed": FAILED_PENALTY * every}
        return [failed if rows is None else objective_terms(rows) for rows in self.rows(candidates)]


def _vehicle_esp(vehicle_file: Path) -> EspParams:
    from .vehicle.model import read_vehicle

    return read_vehicle(vehicle_file)[0].esp


def check_sweeps(suite: Path, vehicle_file: Path, params: Sequence[Param], option: str) -> None:
    """Refuse a suite that sweeps a tuned parameter (its grid sets the field the search sets: which
    would hold is not for the tool to guess; ``esp run --esp-params`` refuses it alike), naming the
    suite file, the field and its line."""
    from .suites.plan import plan

    tuned = {p.name if p.node is None else "weights" for p in params}
    for spec in plan(suite, str(vehicle_file)):
        swept = sorted(tuned & {name for name, _ in spec.esp_overrides})
        if swept:
            name = swept[0]
            marks = _marks(suite)
            key = next((k for k in ((name,), ("grid", f"esp.{name}"), ("grid", name)) if k in marks), (name,))
            where = _line(marks, key)
            raise InputError(
                suite,
                ".".join(key),
                f"{option}: the suite sweeps {name}, a tuned parameter: keep one (the suite's "
                f"sweep or the tuning){where}",
            )


def check_writable(out: Path) -> None:
    """Refuse an --out whose folder cannot be made or written now, before the search."""
    import os

    folder = Path(out).absolute().parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(out, "--out", f"cannot be written: its folder {folder}: {exc.strerror or exc}") from None
    if not os.access(folder, os.W_OK):
        raise InputError(out, "--out", f"cannot be written: the folder {folder} is not writable")


# ----------------------------------------------------------------------------- the file


def check_out(out: Path, vehicle_file: Path) -> None:
    """Refuse an output over a bundled vehicle file, inside the bundled vehicles' folder (the
    source checkout's or the installed package's), or over the vehicle file tuned."""
    target = Path(out).absolute().resolve()
    folders = [bundled_dir("vehicles"), installed_dir()]
    for folder in folders:
        try:
            inside = target.is_relative_to(folder.resolve())
        except OSError:
            inside = False
        if inside:
            raise InputError(
                out, "--out", f"lies in the bundled vehicles' folder {folder}: a tuned set is never written there"
            )
    if target == Path(vehicle_file).absolute().resolve():
        raise InputError(out, "--out", "is the vehicle file tuned: write the tuned esp section to a file of its own")
    if target.exists() and target.is_dir():
        raise InputError(out, "--out", "is a folder")


def _quantity(value: float, unit: str) -> str | float:
    """Exactly ``value``: its repr, with its SI unit (factor 1: read back bit for bit)."""
    return float(value) if unit == "1" else f"{float(value)!r} {unit}"


def esp_mapping(params: Sequence[Param], x: Sequence[float], esp: EspParams) -> dict:
    """The tuned ``esp:`` mapping: the scalar parameters, and the whole schedule if one is tuned."""
    out: dict = {}
    for name, value in to_overrides(params, x, esp):
        if name == "weights":
            out["weights"] = [
                {f: _quantity(v, field_unit(_node_schema(), [f])) for f, v in zip(NODE_FIELDS, node, strict=True)}
                for node in value
            ]
        else:
            out[name] = _quantity(value, field_unit(EspParams, [name]))
    return out


def _node_schema():
    from .config.vehicle import WeightNode

    return WeightNode


def read_esp_params(path: Path) -> tuple:
    """The esp overrides of an ``--esp-params`` file (a tuning's output, or a hand-written one: an
    ``esp:`` mapping of esp-section fields, and an optional ``tuning:`` record, not read): each
    field as the schema reads it, the schedule as nodes; InputError naming the file and field."""
    path = Path(path)
    data = read_yaml(path)
    marks = _marks(path)
    for key in data:
        if key not in ("esp", "tuning"):
            raise InputError(
                path, str(key), "unknown key; an esp-params file has 'esp' (and 'tuning')" + _line(marks, (key,))
            )
    section = data.get("esp")
    if not isinstance(section, dict) or not section:
        raise InputError(path, "esp", "must be a mapping of esp-section fields" + _line(marks, ("esp",)))
    if "estimator" in section:
        raise InputError(
            path, "esp.estimator", "the estimator is set in the vehicle file" + _line(marks, ("esp", "estimator"))
        )
    parsed = validate(_EspFile, {"esp": section}, path).esp
    overrides = []
    for name in section:
        value = getattr(parsed, name)
        if name == "weights":
            value = tuple(tuple(float(getattr(n, f)) for f in NODE_FIELDS) for n in value)
        elif isinstance(value, list):
            value = tuple(value)
        overrides.append((str(name), value))
    return tuple(overrides)


def esp_params_warnings(target: Path, vehicle: str | None, variant, params_file: Path) -> list[str]:
    """Warnings for ``esp run TARGET --esp-params FILE``: the run has no ESP variant (the file has
    no effect), or runs another vehicle than the one the file's ``tuning.vehicle`` was tuned on."""
    from .suites.plan import plan

    specs = plan(target, vehicle, variant)
    esp_specs = [s for s in specs if s.variant != "none"]
    if not esp_specs:
        return ["--esp-params: no ESP variant in this run; the file has no effect"]
    record = read_yaml(Path(params_file)).get("tuning")
    tuned_on = record.get("vehicle") if isinstance(record, dict) else None
    if not isinstance(tuned_on, str):
        return []
    lines = []
    for ran in dict.fromkeys(Path(s.vehicle_file).resolve() for s in esp_specs):
        if ran != Path(tuned_on).resolve():
            lines.append(f"--esp-params: tuned on {tuned_on}, running on {ran}")
    return lines


class _EspFile(Strict):
    """An esp-params file's ``esp:`` mapping, validated as a vehicle file's (the loader's messages)."""

    esp: EspParams


def _dump_yaml(data: dict) -> str:
    import yaml

    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


# ----------------------------------------------------------------------------- the validation table


KPI_COLUMNS = (  # column, header, how the runs of a (maneuver, variant) combine
    ("max_abs_beta_deg", "|β|max°", "max"),
    ("cone_hits", "cones", "sum"),
    ("max_lateral_deviation_m", "dev m", "max"),
    ("max_esp_pressure_bar", "p_esp bar", "max"),
    ("esp_active_s", "active s", "sum"),
    ("esp_activations", "activ.", "sum"),
    ("abs_active_s", "ABS s", "sum"),
)


def kpi_summary(rows: list[dict]) -> dict[tuple[str, str], dict[str, float | str]]:
    """Per (maneuver, variant) of ESP runs: the KPIs of :data:`KPI_COLUMNS`, the runs' statuses,
    the FMVSS 126 series passed, and the false activations of a maneuver that judges them."""
    esp = [r for r in rows if r.get("variant") != "none" and r.get("maneuver_type") != "sis"]
    judged = {}
    quiet = [r for r in rows if judges_false_activations(r)]
    if any(r.get("variant") != "none" for r in quiet):
        frame = false_activations(quiet)
        judged = dict(zip(frame["run_id"], frame["false_activation"], strict=True))
    out: dict[tuple[str, str], dict] = {}
    for r in esp:
        name = str(r.get("maneuver"))
        if isinstance(r.get("series"), str) and r["series"]:
            name = name.rsplit(": ", 1)[0]
        out.setdefault((name, str(r.get("variant"))), {"_rows": []})["_rows"].append(r)
    for cell in out.values():
        group = cell.pop("_rows")
        for column, _, how in KPI_COLUMNS:
            values = [x for r in group if (x := _num(r.get(column))) is not None]
            cell[column] = (max(values) if how == "max" else sum(values)) if values else None
        statuses = [r.get("status") for r in group]
        cell["ok"] = f"{statuses.count('ok')}/{len(statuses)}"
        series = {r["series"]: r.get("series_verdict") for r in group if isinstance(r.get("series_verdict"), str)}
        cell["swd"] = f"{sum(v == 'pass' for v in series.values())}/{len(series)}" if series else None
        flags = [judged.get(r.get("run_id")) for r in group if r.get("run_id") in judged]
        known = [bool(f) for f in flags if f is not None]
        cell["false"] = f"{sum(known)}/{len(known)}" if known else None
    return out


def _cell(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, str):
        return value
    return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"


def validation_lines(before: dict, after: dict) -> list[str]:
    """The validation table: one line per maneuver and variant, each KPI as before → after."""
    heads = [h for _, h, _ in KPI_COLUMNS] + ["ok", "SWD", "false"]
    keys = [c for c, _, _ in KPI_COLUMNS] + ["ok", "swd", "false"]
    body = []
    for key in dict.fromkeys([*before, *after]):
        b, a = before.get(key, {}), after.get(key, {})
        body.append([key[0][:44], key[1], *(f"{_cell(b.get(k))}→{_cell(a.get(k))}" for k in keys)])
    head = ["maneuver", "variant", *heads]
    widths = [max(len(h), *(len(row[i]) for row in body)) if body else len(h) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)).rstrip()]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in body]
    return lines


# ----------------------------------------------------------------------------- the command


@dataclass(frozen=True)
class Tuning:
    """What :func:`tune` did: the file written, the parameters (SI) before and after, the
    objective on the training suite before and after with its terms, the validation suite's KPIs
    before and after (per maneuver and variant), its objective before and after, and the lines printed."""

    out: Path
    store: Path
    params: dict[str, tuple[float, float]]  # name -> (before, after)
    objective_before: float
    objective_after: float
    terms_before: dict[str, float]
    terms_after: dict[str, float]
    validation_before: dict
    validation_after: dict
    validation_objective: tuple[float, float]
    evaluations: int
    seconds: float
    lines: list[str]


def tune(
    vehicle: str | Path,
    suite: str | Path,
    validate_suite: str | Path,
    *,
    out: str | Path | None = None,
    spec: str | Path | None = None,
    seed: int = 0,
    budget: int = 60,
    jobs: int = 1,
    store: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    evaluator: Evaluator | None = None,
    warn: Callable[[str], None] | None = None,
) -> Tuning:
    """Tune the vehicle's esp section on ``suite``, write it to ``out`` and compare the validation
    suite's KPIs before and after (module docstring). ``evaluator`` replaces the runs of the
    training suite (tests: a synthetic objective through the same parameter mapping); ``warn``
    gets the warnings before the search (default: standard error)."""
    import time

    from .suites.spec import resolve_maneuver

    started = time.perf_counter()
    vehicle_file = resolve_vehicle(str(vehicle))
    train = resolve_maneuver(str(suite))
    check = resolve_maneuver(str(validate_suite))
    variants = _suite_variants(train, "--suite")
    _suite_variants(check, "--validate")
    out = Path(out) if out is not None else Path(f"{vehicle_file.stem}_tuned_esp.yaml")
    check_out(out, vehicle_file)
    check_writable(out)
    from .vehicle.model import read_vehicle

    car = read_vehicle(vehicle_file)[0]
    esp = car.esp
    tuning = load_spec(None if spec is None else Path(spec), esp, variants, car)
    check_sweeps(train, vehicle_file, tuning.params, "--suite")
    check_sweeps(check, vehicle_file, tuning.params, "--validate")
    for warning in tuning.warnings:
        if warn is None:
            import sys

            print(f"warning: {warning}", file=sys.stderr)
        else:
            warn(warning)
    store_dir = Path(store) if store is not None else out.with_suffix(".store")
    if evaluator is None:
        evaluator = SuiteEvaluator(train, vehicle_file, store_dir, jobs)
    search = optimise(tuning.params, evaluator, esp, tuning.weights, budget, seed, progress)
    tuned_overrides = to_overrides(tuning.params, search.x, esp)

    from .suites.command import run_suite

    def rows_of(overrides: tuple) -> list[dict]:
        pairs = run_suite(check, str(vehicle_file), None, store_dir, False, jobs, None, None, overrides, out)
        return [row for row, _ in pairs]

    before_rows, after_rows = rows_of(()), rows_of(tuned_overrides)
    before, after = kpi_summary(before_rows), kpi_summary(after_rows)
    val_objective = (
        objective(objective_terms(before_rows), tuning.weights),
        objective(objective_terms(after_rows), tuning.weights),
    )
    record = {
        "vehicle": str(vehicle_file.absolute()),
        "training_suite": str(train.absolute()),
        "validation_suite": str(check.absolute()),
        "spec": None if tuning.file is None else str(tuning.file.absolute()),
        "sha256": {
            "vehicle": _sha256(vehicle_file),
            "training_suite": _sha256(train),
            "validation_suite": _sha256(check),
            **({} if tuning.file is None else {"spec": _sha256(tuning.file)}),
        },
        "optimiser": "scipy.optimize.differential_evolution (best1bin, vectorized, deferred updating, no polish; "
        "the vehicle file's values as x0)",
        "seed": seed,
        "budget": budget,
        "evaluations": search.evaluations,
        "generations": search.generations,
        "population": search.members,
        "bounds": {p.name: [_quantity(p.low, p.unit), _quantity(p.high, p.unit)] for p in tuning.params},
        "before": {p.name: _quantity(v, p.unit) for p, v in zip(tuning.params, search.x0, strict=True)},
        "objective": {
            "before": search.value0,
            "after": search.value,
            "terms_before": search.terms0,
            "terms_after": search.terms,
            "weights": tuning.weights,
            "scales": SCALES,
            "failed_penalty": FAILED_PENALTY,
        },
        "validation_objective": {"before": val_objective[0], "after": val_objective[1]},
        "date": datetime.now(UTC).isoformat(timespec="seconds"),
        "version": __version__,
        "store": str(store_dir.absolute()),
    }
    text = (
        f"# The esp section tuned by esp tune (esp_cli {__version__}): run with it by\n"
        f"#   esp run SUITE --vehicle {_named(vehicle_file, 'vehicles')} --esp-params {out.name}\n"
        "# esp: the tuned parameters in SI (exact), over the vehicle file's esp section; tuning: provenance.\n"
    )
    text += _dump_yaml({"esp": esp_mapping(tuning.params, search.x, esp)})
    text += _dump_yaml({"tuning": _plain(record)})
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out)
    seconds = time.perf_counter() - started
    lines = [
        f"tuned {len(tuning.params)} parameters of {vehicle_file.name} on {train.name}: "
        f"{search.evaluations} candidates "
        f"({search.members} members, {search.generations} generations after the first), seed {seed}, {seconds:.0f} s",
        f"objective on {train.name}: {search.value0:.4g} -> {search.value:.4g}",
        "  "
        + ", ".join(
            f"{k} {search.terms0[k]:.3g}->{search.terms[k]:.3g}" for k in SCALES if search.terms0[k] or search.terms[k]
        ),
        "parameters (SI): "
        + ", ".join(f"{p.name} {a:.4g}->{b:.4g}" for p, a, b in zip(tuning.params, search.x0, search.x, strict=True)),
        f"objective on {check.name}: {val_objective[0]:.4g} -> {val_objective[1]:.4g}",
        f"validation KPIs on {check.name} (before -> after):",
        *validation_lines(before, after),
        f"wrote {out}; runs in {store_dir}",
        f"run with it: esp run {_named(check, 'suites')} --vehicle {_named(vehicle_file, 'vehicles')} "
        f"--esp-params {out}",
    ]
    return Tuning(
        out,
        store_dir,
        {p.name: (float(a), float(b)) for p, a, b in zip(tuning.params, search.x0, search.x, strict=True)},
        search.value0,
        search.value,
        search.terms0,
        search.terms,
        before,
        after,
        val_objective,
        search.evaluations,
        seconds,
        lines,
    )


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _named(path: Path, kind: str) -> str:
    """How a command line names ``path``: a bundled file by its stem, any other by its path."""
    try:
        if Path(path).resolve().parent == bundled_dir(kind).resolve():
            return Path(path).stem
    except OSError:
        pass
    return str(path)


def _plain(value):
    """YAML-safe: floats and ints as Python's, tuples as lists, numpy scalars unwrapped."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
