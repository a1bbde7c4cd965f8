"""The FMUs' variables: names, units, descriptions and start values, derived from the contract.

Nothing here lists a channel by hand: the sensor record's channels are
:data:`esp_cli.contract.SENSOR_NAMES` (units and descriptions from the store's
:data:`esp_cli.store.TIMESERIES_UNITS`), the measured record's are :data:`esp_cli.contract.CHANNELS`
(units :data:`esp_cli.config.sensors.CHANNEL_UNITS`) plus its ABS flags and time, and the ESP's
parameters are the fields of the vehicle file's ``esp:`` section
(:class:`esp_cli.config.vehicle.EspParams`, units from the schema). The one table written here
is the actuation record's names (:data:`ACTUATION`), checked slot by slot against the contract.

Variable names (FMI ``structured`` convention):

==================  ==========================================================================
name                what
==================  ==========================================================================
``sensor.<c>``      the sensor record, channel ``c`` of SENSOR_NAMES (plant output; ESP input
                    with ``ideal`` signals)
``measured.<c>``    the measured record (plant output, the car's sensors; ESP input with
                    ``estimated`` signals)
``pose.<c>``        the plant's chassis state at the communication point: x, y, psi, vx, vy,
                    yaw_rate
``<actuation>``     swa, throttle, p_driver, p_esp_fl..rr, torque_limit, m_ext, clutch (plant
                    inputs; the ESP outputs its p_esp_*, torque_limit and, ``direct``, m_ext)
``yaw_rate_des``..  the controller's output record under the store's names (ESP outputs)
``esp.<field>``     the ``esp:`` section's figures (ESP parameters)
==================  ==========================================================================

Units are written in the notation of Modelica and the FMI examples (``N.m``, ``m/s2``) with their
SI base units, so an importing tool can convert them (:func:`fmi_unit`, :func:`base_unit`).
"""

from __future__ import annotations

import math
import re
import typing
from dataclasses import asdict, dataclass

from .. import contract as c
from ..constants import NO_TORQUE_LIMIT_NM, PLANT_STEP_S

# --- the actuation record's names, slot by slot ---------------------------------
ACTUATION: dict[int, tuple[str, str, str]] = {
    c.SWA: ("swa", "rad", "steering-wheel angle (> 0 steers left)"),
    c.THROTTLE: ("throttle", "1", "accelerator pedal, 0..1"),
    c.P_DRIVER: ("p_driver", "bar", "driver's master-cylinder pressure (>= 0; the rear scaled by the brake balance)"),
    **{
        c.P_ESP + i: (f"p_esp_{w}", "bar", f"ESP brake-pressure request, {w.upper()} wheel (>= 0)")
        for i, w in enumerate(c.WHEELS)
    },
    c.TORQUE_LIMIT: (
        "torque_limit",
        "N*m",
        f"limit on the net engine torque ({NO_TORQUE_LIMIT_NM:.0e} N.m: none); the plant applies it as given",
    ),
    c.M_EXT: ("m_ext", "N*m", "external yaw moment on the chassis (> 0 turns left; the ESP's, variant direct)"),
    c.CLUTCH: ("clutch", "1", "clutch: 1 engaged, 0 neutral"),
}
assert sorted(ACTUATION) == list(range(c.N_ACT)), "every actuation slot needs an FMU name (esp_cli.fmu.layout)"
ACTUATION_START: dict[int, float] = {c.TORQUE_LIMIT: NO_TORQUE_LIMIT_NM, c.CLUTCH: 1.0}

# --- the measured record's names ------------------------------------------------
MEASURED_NAMES: tuple[str, ...] = c.CHANNELS + tuple(f"abs_{w}" for w in c.WHEELS) + ("t",)
assert len(MEASURED_NAMES) == c.N_MEAS
assert MEASURED_NAMES[c.M_ABS] == "abs_fl" and MEASURED_NAMES[c.M_T] == "t"

# --- the plant's pose outputs: (name, state slot attribute of esp_cli.vehicle.signals, unit, what)
POSE: tuple[tuple[str, str, str, str], ...] = (
    ("x", "X", "m", "CoG position in the road frame, x"),
    ("y", "Y", "m", "CoG position in the road frame, y (> 0 left)"),
    ("psi", "PSI", "rad", "yaw angle (> 0 counter-clockwise)"),
    ("vx", "VX", "m/s", "CoG velocity in the body frame, forward"),
    ("vy", "VY", "m/s", "CoG velocity in the body frame, left"),
    ("yaw_rate", "R", "rad/s", "yaw rate (> 0 turns left)"),
)

# the controller's output record (esp_cli.contract O_* slots) under the store's column names
CONTROL_OUT: dict[str, int] = {
    "yaw_rate_des": c.O_R_DES,
    "beta_des": c.O_BETA_DES,
    "m_control": c.O_M,
    "esp_active": c.O_ACTIVE,
    "v_ref": c.O_V_REF,
    "beta_est": c.O_BETA_EST,
    "mu_est": c.O_MU_EST,
    "esp_fault": c.O_FAULT,
}
assert sorted(CONTROL_OUT.values()) == list(range(c.N_CTRL_OUT))
ESTIMATED_ONLY = ("v_ref", "beta_est", "mu_est", "esp_fault")  # beta^, mu^ and the estimator's own


@dataclass(frozen=True)
class Var:
    """One FMU variable as the model description states it (``unit`` in the project's notation)."""

    name: str
    causality: str  # input, output, parameter
    description: str
    unit: str = ""
    type: str = "Real"  # Real, Integer, Boolean, String
    variability: str = "continuous"  # continuous, discrete, fixed, tunable
    start: float | int | bool | str | None = None

    def to_json(self) -> dict:
        return asdict(self)


def layout() -> dict[str, list[str]]:
    """The records' layouts this package was built with: an FMU refuses a package whose differ."""
    return {
        "sensor": list(c.SENSOR_NAMES),
        "measured": list(MEASURED_NAMES),
        "actuation": [ACTUATION[k][0] for k in range(c.N_ACT)],
        "control": list(CONTROL_OUT),
        "plant_step_s": [repr(PLANT_STEP_S)],
    }


# --- units ------------------------------------------------------------------------
# SI base exponents (kg, m, s, rad) and factor of each symbol the project's units use
_SYMBOLS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "kg": ({"kg": 1}, 1.0),
    "m": ({"m": 1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "bar": ({"kg": 1, "m": -1, "s": -2}, 1e5),
}
_TOKEN = re.compile(r"^([A-Za-z]+|1)(?:\^(-?\d+))?$")


def _parse(unit: str) -> list[tuple[str, int]]:
    """``"N m/bar"``, ``"m/s^2"``, ``"N*m"`` as [(symbol, exponent), ...]: a product before the first
    ``/``, the quotient's factors after it."""
    numerator, _, denominator = unit.replace("*", " ").partition("/")
    out = []
    for part, sign in ((numerator, 1), (denominator, -1)):
        for token in part.split():
            match = _TOKEN.match(token)
            if match is None or match.group(1) not in _SYMBOLS:
                raise ValueError(f"unit {unit!r}: no FMI form for {token!r} (esp_cli.fmu.layout._SYMBOLS)")
            out.append((match.group(1), sign * int(match.group(2) or 1)))
    return out


def fmi_unit(unit: str) -> str:
    """The FMI/Modelica spelling of a unit: ``N*m`` -> ``N.m``, ``m/s^2`` -> ``m/s2``, ``1`` -> ``1``."""

    def spell(factors: list[tuple[str, int]]) -> str:
        return ".".join(f"{s}{abs(e)}" if abs(e) != 1 else s for s, e in factors)

    factors = _parse(unit)
    up = [(s, e) for s, e in factors if e > 0 and s != "1"]
    down = [(s, e) for s, e in factors if e < 0]
    text = spell(up) or "1"
    return f"{text}/{spell(down)}" if down else text


def base_unit(unit: str) -> dict[str, str]:
    """The ``BaseUnit`` attributes of a unit: SI exponents and, unless 1, the factor."""
    exponents: dict[str, int] = {}
    factor = 1.0
    for symbol, e in _parse(unit):
        base, f = _SYMBOLS[symbol]
        factor *= f**e
        for name, k in base.items():
            exponents[name] = exponents.get(name, 0) + k * e
    attrib = {name: str(k) for name, k in exponents.items() if k}
    if factor != 1.0:
        attrib["factor"] = repr(factor)
    return attrib


# --- the variables of each FMU ------------------------------------------------------


def _store_unit(name: str) -> tuple[str, str]:
    from ..store import column_unit

    entry = column_unit(name, "timeseries")
    if entry is None:
        raise ValueError(f"sensor channel {name!r} has no unit in esp_cli.store.TIMESERIES_UNITS")
    return entry


def sensor_vars(causality: str) -> list[Var]:
    out = []
    for name in c.SENSOR_NAMES:
        unit, what = _store_unit(name)
        out.append(Var(f"sensor.{name}", causality, what, unit, start=0.0 if causality == "input" else None))
    return out


def measured_vars(causality: str) -> list[Var]:
    from ..config.sensors import CHANNEL_UNITS

    out = []
    for name in MEASURED_NAMES:
        if name in CHANNEL_UNITS:
            unit, what = CHANNEL_UNITS[name], f"{name.replace('_', ' ')} sensor, as the control unit receives it"
        elif name == "t":
            unit, what = "s", "time of the sample"
        else:
            unit, what = "1", f"1 while the ABS limits the {name[-2:].upper()} wheel (the same control unit), else 0"
        out.append(Var(f"measured.{name}", causality, what, unit, start=0.0 if causality == "input" else None))
    return out


def _quantity_unit(info) -> str | None:
    """The SI unit of a schema field made by :func:`esp_cli.config.base.Q` (also inside ``Q | None``)."""
    for text in [info.description] + [getattr(m, "description", None) for m in _annotated_meta(info.annotation)]:
        if text and text.startswith("SI unit: "):
            return text.removeprefix("SI unit: ")
    return None


def _annotated_meta(annotation) -> list:
    found = []
    for arg in typing.get_args(annotation):
        found.extend(getattr(arg, "__metadata__", ()))
    return found


def no_effect(variant: str, weights: bool) -> dict[str, str]:
    """The ``esp:`` figures that do nothing in the ESP of ``variant`` (``weights``: the file gives a
    weight schedule, ``esp.weights``), with the reason: the controller's own dispatch
    (:func:`esp_cli.esp.controller.controller_step`), stage by stage:

    * the reference (``reference_stage``): ``redesigned`` reads r_des, beta_des from the
      desired-value table, the others from the single-track model, the only user of v_ch
      (``characteristic_speed``); the limits (``k_r``, ``beta_factor``) bound both;
    * the torque (``torque_stage``): a weight schedule replaces the limits and ``m_lim`` as the
      LQR's weights, so ``m_lim`` is then unused (``k_r``, ``beta_factor`` still bound the reference);
    * the action: ``curve_rules_stage`` (``duisburg``: ``deadband_swa``; ``improved``:
      ``deadband_ay``), ``allocation_stage`` (``redesigned``: ``secondary_effect``), none of
      those for ``direct`` (the yaw moment itself)."""
    out: dict[str, str] = {}
    if variant == "redesigned":
        out["characteristic_speed"] = "redesigned takes its desired values from the desired-value table"
    if weights:
        out["m_lim"] = "the weight schedule (esp.weights) replaces it as the LQR's torque weight"
    if variant != "duisburg":
        out["deadband_swa"] = "only duisburg's curve detection reads it"
    if variant != "improved":
        out["deadband_ay"] = "only improved's curve detection reads it"
    if variant != "redesigned":
        out["secondary_effect"] = "only the redesigned allocation reads it"
    return out


def esp_parameter_vars(esp, variant: str, signals: str, v_ch_rule: float) -> list[Var]:
    """The ``esp:`` section's figures as parameters, the vehicle file's values as start values:
    every quantity (tunable; ``sample_time`` fixed: it is the communication step), the estimator's
    with ``estimated`` signals, ``engine_cut`` for this variant and ``secondary_effect``. An optional
    figure the file leaves out (``characteristic_speed``, ``m_sat``) starts at 0, meaning "the default
    rule" (the description says which value that is: ``v_ch_rule``, the car's single-track v_ch,
    whatever the file gives). A figure that does nothing in this variant (:func:`no_effect`) says so."""
    out = []
    v_rule = (
        f"{v_ch_rule:.4g} m/s for this car" if math.isfinite(v_ch_rule) else "none for this car: it does not understeer"
    )
    given = (
        ""
        if esp.characteristic_speed is None
        else f"; the start value is the file's {esp.characteristic_speed:.4g} m/s"
    )
    notes = {
        "characteristic_speed": (
            f"0: the single-track rule sqrt(l / EG) from the axle cornering stiffnesses ({v_rule}){given}"
        ),
        "m_sat": "0: what the wheels of one side can make, from the wheel loads every sample",
    }
    dead = no_effect(variant, esp.weights is not None)
    for name, info in type(esp).model_fields.items():
        value = getattr(esp, name)
        unit = _quantity_unit(info)
        if name in ("signals", "estimator", "weights"):
            # signals: the export's choice; estimator: below; weights: a schedule (a list of nodes), kept
            # as the vehicle file gives it (no FMI variable form for a list)
            continue
        if name == "reference_dynamics":
            what = f"desired values: {' or '.join(typing.get_args(info.annotation))}"
            out.append(
                Var("esp.reference_dynamics", "parameter", what, type="String", variability="tunable", start=value)
            )
            continue
        if name == "engine_cut_variants":
            what = f"the three-phase engine cut on for {variant} (esp.engine_cut_variants)"
            out.append(
                Var("esp.engine_cut", "parameter", what, type="Boolean", variability="tunable", start=variant in value)
            )
        elif name == "secondary_effect":
            what = f"secondary effect of the redesigned allocation: {' or '.join(typing.get_args(info.annotation))}"
            if name in dead:
                what += f"; no effect in this FMU: {dead[name]}"
            out.append(
                Var("esp.secondary_effect", "parameter", what, type="String", variability="tunable", start=value)
            )
        elif unit is not None:
            what = f"esp.{name} of the vehicle file" + (f"; {notes[name]}" if name in notes else "")
            if name in dead:
                what += f"; no effect in this FMU: {dead[name]}"
            fixed = "fixed" if name == "sample_time" else "tunable"
            start = 0.0 if value is None else float(value)
            out.append(Var(f"esp.{name}", "parameter", what, unit, variability=fixed, start=start))
        else:
            raise ValueError(f"esp.{name}: no FMU parameter form for its type (esp_cli.fmu.layout)")
    if signals == "estimated":
        for name, info in type(esp.estimator).model_fields.items():
            unit = _quantity_unit(info)
            if unit is None:
                raise ValueError(f"esp.estimator.{name}: no FMU parameter form for its type (esp_cli.fmu.layout)")
            what = f"esp.estimator.{name} of the vehicle file"
            start = float(getattr(esp.estimator, name))
            out.append(Var(f"esp.estimator.{name}", "parameter", what, unit, variability="tunable", start=start))
    return out


def esp_vars(esp, variant: str, signals: str, v_ch_rule: float) -> list[Var]:
    """The ESP FMU's variables in value-reference order: inputs, outputs, parameters."""
    inputs = sensor_vars("input") if signals == "ideal" else measured_vars("input")
    outputs = [
        Var(ACTUATION[k][0], "output", ACTUATION[k][2], ACTUATION[k][1], variability="discrete")
        for k in (*range(c.P_ESP, c.P_ESP + 4), c.TORQUE_LIMIT)
    ]
    if variant == "direct":
        outputs.append(Var("m_ext", "output", ACTUATION[c.M_EXT][2], ACTUATION[c.M_EXT][1], variability="discrete"))
    for name in CONTROL_OUT:
        if name in ESTIMATED_ONLY and signals != "estimated":
            continue
        unit, what = _store_unit(name)
        if name == "esp_active":
            unit, what = "1", "1 while the ESP intervenes, else 0"
        outputs.append(Var(name, "output", what, unit, variability="discrete"))
    return inputs + outputs + esp_parameter_vars(esp, variant, signals, v_ch_rule)


def plant_vars(esp_sample_time: float) -> list[Var]:
    """The plant FMU's variables in value-reference order: inputs, outputs, parameters."""
    inputs = [
        Var(ACTUATION[k][0], "input", ACTUATION[k][2], ACTUATION[k][1], start=ACTUATION_START.get(k, 0.0))
        for k in range(c.N_ACT)
    ]
    outputs = sensor_vars("output") + [
        Var(f"pose.{name}", "output", f"{what}, at the communication point", unit) for name, _, unit, what in POSE
    ]
    outputs += [
        Var(
            v.name,
            "output",
            v.description + f" (sampled every {esp_sample_time * 1e3:g} ms, held)",
            v.unit,
            variability="discrete",
        )
        for v in measured_vars("output")
    ]
    params = [
        Var("v0", "parameter", "initial speed, straight-ahead steady rolling", "m/s", variability="fixed", start=0.0),
        Var("x0", "parameter", "initial CoG position x", "m", variability="fixed", start=0.0),
        Var("y0", "parameter", "initial CoG position y", "m", variability="fixed", start=0.0),
        Var("psi0", "parameter", "initial yaw angle", "rad", variability="fixed", start=0.0),
        Var("mu", "parameter", "road friction coefficient (uniform road)", "1", variability="tunable", start=1.0),
        Var("sensor_seed", "parameter", "seed of the sensor noise (numpy default_rng)", "", "Integer", "fixed", 0),
        Var(
            "esp_sample_time",
            "parameter",
            "the ESP's sample time, at which the car's sensors are read (the vehicle file's esp.sample_time)",
            "s",
            variability="fixed",
            start=esp_sample_time,
        ),
    ]
    return inputs + outputs + params
