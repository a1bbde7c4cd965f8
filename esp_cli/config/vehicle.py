"""Schema of a vehicle file (``vehicles/*.yaml``).

Conventions (DESIGN.md §2): SI inside, ISO 8855 axes (x forward, y left, z up),
wheels in the order FL, FR, RL, RR. Every number carries a unit or is read in the
SI unit the field documents; see :mod:`esp_cli.config.base` for the three ways to
write a figure and its source.

Cross-field checks reject vehicles that cannot exist: l_F + l_R must equal the
wheelbase (to 1 mm), the CoG must sit below the roof and above the ground, the
tracks must fit inside the body width, the unsprung masses must be less than the
total mass, and so on.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from ..constants import VARIANTS, G
from .base import Q, QList, Strict, Table, Text
from .estimator import Estimator
from .sensors import Sensors

# MF scaling factors that may be zero or negative: the curvatures and the shifts (0 switches them off)
# The MF 6.1 scaling factors a .tir file's [SCALING_COEFFICIENTS] may set (the tyre model reads these).
SCALING_NAMES = (
    "LFZO", "LCX", "LMUX", "LEX", "LKX", "LHX", "LVX", "LCY", "LMUY", "LEY", "LKY",
    "LHY", "LVY", "LXAL", "LYKA", "LVYKA", "LSGKP", "LSGAL",
)  # fmt: skip
SIGNED_SCALING = ("LEX", "LEY", "LHX", "LVX", "LHY", "LVY", "LVYKA")

# the compiled plant holds the engine maps and gear ratios as fixed-size tuples (vehicle.powertrain)
MAX_MAP_ROWS = 16
MAX_GEARS = 12


class Geometry(Strict):
    """Body geometry. Lengths in m."""

    wheelbase: Q("m", gt=0)
    cg_to_front_axle: Q("m", gt=0)  # l_F
    cg_to_rear_axle: Q("m", gt=0)  # l_R
    track_front: Q("m", gt=0)
    track_rear: Q("m", gt=0)
    cg_height: Q("m", gt=0)  # h, total-mass CoG above ground
    length: Q("m", gt=0)
    width: Q("m", gt=0)
    height: Q("m", gt=0)

    @model_validator(mode="after")
    def _consistent(self) -> Geometry:
        total = self.cg_to_front_axle + self.cg_to_rear_axle
        if abs(total - self.wheelbase) > 1e-3:
            raise ValueError(
                f"cg_to_front_axle + cg_to_rear_axle = {total:.4f} m differs from "
                f"wheelbase = {self.wheelbase:.4f} m by more than 1 mm"
            )
        if self.cg_height >= self.height:
            raise ValueError(f"cg_height {self.cg_height:.3f} m is not below the roof (height {self.height:.3f} m)")
        for name in ("track_front", "track_rear"):
            if getattr(self, name) >= self.width:
                raise ValueError(f"{name} {getattr(self, name):.3f} m is not less than width {self.width:.3f} m")
        if self.wheelbase >= self.length:
            raise ValueError(f"wheelbase {self.wheelbase:.3f} m is not less than length {self.length:.3f} m")
        return self


class Masses(Strict):
    """Masses in kg, inertias in kg m^2."""

    mass: Q("kg", gt=0, le=1e5)  # total mass as simulated (kerb + driver + load); a 100 t bound catches typos
    unsprung_mass_front: Q("kg", ge=0)  # per axle
    unsprung_mass_rear: Q("kg", ge=0)  # per axle
    yaw_inertia: Q("kg m^2", gt=0)  # J_z of the whole car about the CoG
    roll_inertia: Q("kg m^2", gt=0)  # I_xx of the sprung mass about its own CoG

    @model_validator(mode="after")
    def _consistent(self) -> Masses:
        if self.unsprung_mass_front + self.unsprung_mass_rear >= self.mass:
            raise ValueError("unsprung masses add up to the total mass or more")
        return self


class Suspension(Strict):
    """Roll stiffness and damping per axle, roll centres, longitudinal load-transfer lag."""

    roll_centre_height_front: Q("m", ge=0)
    roll_centre_height_rear: Q("m", ge=0)
    roll_stiffness_front: Q("N m/rad", gt=0)
    roll_stiffness_rear: Q("N m/rad", gt=0)
    roll_damping_front: Q("N m s/rad", ge=0)
    roll_damping_rear: Q("N m s/rad", ge=0)
    pitch_time_constant: Q("s", gt=0)  # first-order lag of the longitudinal load transfer
    lateral_transfer_time_constant: Q("s", gt=0)  # lag of the geometric (roll-centre) part


class Steering(Strict):
    """Steering-wheel angle to toe angles: delta = delta_SW / ratio, then Ackermann."""

    ratio: Q("1", gt=1)  # i_L, steering-wheel angle per mean road-wheel angle
    ackermann: Q("1", ge=0, le=1.2)  # 0 parallel steer, 1 full Ackermann
    max_steering_wheel_angle: Q("rad", gt=0)
    # Lateral-force compliance steer per wheel: toe change = -compliance * F_y (tyre side
    # force). > 0 yields to the force: understeer at the front (steering-system
    # elasticity times the total trail), oversteer at the rear; < 0 at the rear is the
    # stabilising elastokinematic toe-in of a multi-link axle.
    compliance_front: Q("rad/N", ge=-1e-4, le=1e-4) = 0.0
    compliance_rear: Q("rad/N", ge=-1e-4, le=1e-4) = 0.0
    # Brake steer per wheel: toe-in change (ISO 8855 toe angle, toe-in > 0) = brake_steer * F_x
    # (F_x < 0 braking), the left and right wheels mirrored, so only one-sided braking steers.
    # > 0 toes a braked wheel out (positive scrub radius on a compliant steering: c = steering
    # compliance x scrub radius); < 0 toes it in (negative scrub radius; a rear axle's bushings).
    # Production cars: 0.03-0.15 deg/kN, toe-out at the front, toe-in at the rear under braking
    # (race.software, "Brake steer"); the bound, 5.7 deg/kN, is beyond any road car's.
    # Default 0: no source gives it for the bundled cars.
    brake_steer_front: Q("rad/N", ge=-1e-4, le=1e-4) = 0.0
    brake_steer_rear: Q("rad/N", ge=-1e-4, le=1e-4) = 0.0
    # Aligning-moment compliance steer per wheel: the toe's stiffness k against the tyre's
    # aligning moment M_z (MF 6.1, about z up): steer-angle change = M_z / k, the wheel yields
    # to the moment (the steering's elasticity at the road wheel at the front, the knuckle's
    # bushings at the rear). Omitted: rigid, no aligning-moment steer (no source gives it for
    # the bundled cars). Bound >= 5000 N m/rad (1.1 deg per 100 N m): estimate, several times
    # softer than a passenger car's steering; softer makes the lagged toe loop ring.
    aligning_stiffness_front: Q("N m/rad", ge=5e3) | None = None
    aligning_stiffness_rear: Q("N m/rad", ge=5e3) | None = None

    @property
    def aligning_compliance(self) -> tuple[float, float]:
        """(front, rear) aligning-moment compliance 1 / k in rad/(N m), 0 where rigid."""
        return tuple(
            0.0 if k is None else 1.0 / k for k in (self.aligning_stiffness_front, self.aligning_stiffness_rear)
        )


class Tyre(Strict):
    """One axle's tyres: a Magic Formula 6.1 property file plus mounting data.

    ``file`` is relative to the vehicle file; resolved (symlinks too), it must lie in the vehicle
    file's folder or below it, in the bundled vehicles' folder, or in a folder listed in the
    environment variable ``ESP_TYRE_PATH`` (``os.pathsep``-separated). ``scaling`` overrides the file's
    scaling factors (LMUX, LKY, ...); the road friction multiplies LMUX/LMUY on top
    (lambda_mu = mu_road / mu_nominal).
    """

    file: Text
    size: Text
    rolling_radius: Q("m", gt=0, le=2.0)  # effective rolling radius R_e (2 m: beyond any road tyre)
    wheel_inertia: Q("kg m^2", gt=0)  # spin inertia of wheel, tyre, disc, hub
    inflation_pressure: Q("bar", gt=0)
    mu_nominal: Q("1", gt=0) = 1.0  # road friction the property file was measured on
    scaling: dict[str, Q("1")] = Field(default_factory=dict)
    # damping of the contact-patch deflection, both directions; the lateral share fades with
    # speed to 0.1 K_y / v so that it never cancels the relaxation's lag (vehicle/plant.py)
    carcass_damping: Q("N s/m", ge=0) = 2000.0
    # extra damping that fades in below 2 m/s (MF-Tyre's low-speed damping); default:
    # 0.7 of critical for a quarter of the car on one tyre's longitudinal stiffness
    low_speed_damping: Q("N s/m", ge=0) | None = None

    @field_validator("file")
    @classmethod
    def _file(cls, file: str, info: ValidationInfo) -> str:
        if not file.strip() or "\0" in file:
            raise ValueError("must name a tyre property file (.tir)")
        vehicle_file = (info.context or {}).get("file")  # given by config.loader.validate
        if vehicle_file is not None:
            path = resolve_tyre_file(Path(vehicle_file), file)  # refused outside the allowed folders
            try:
                found = path.is_file()
            except OSError as exc:  # e.g. a name too long for the file system
                raise ValueError(f"cannot read {str(path)[:80]!r}: {exc.strerror}") from None
            if not found:
                raise ValueError(f"no tyre property file at {str(path)[:200]!r}")
        return file

    @field_validator("scaling")
    @classmethod
    def _scaling(cls, scaling: dict[str, float]) -> dict[str, float]:
        for name, factor in scaling.items():
            if name not in SCALING_NAMES:
                raise ValueError(
                    f"unknown or unsupported scaling factor {name[:40]!r}; use one of {', '.join(SCALING_NAMES)}"
                )
            if name not in SIGNED_SCALING and factor <= 0:
                raise ValueError(f"{name} scales a stiffness, friction, load or length: it must be positive")
        return scaling


class Tyres(Strict):
    front: Tyre
    rear: Tyre


class Brakes(Strict):
    """Hydraulic brakes per wheel: pressure -> torque, lag, rate limits, maximum."""

    torque_gain_front: Q("N m/bar", gt=0)  # per wheel
    torque_gain_rear: Q("N m/bar", gt=0)
    max_pressure: Q("bar", gt=0)
    time_constant: Q("s", gt=0)
    build_rate: Q("bar/s", gt=0)
    release_rate: Q("bar/s", gt=0)
    rear_pressure_ratio: Q("1", gt=0, le=1) = 1.0  # driver pressure reaching the rear circuit


class Abs(Strict):
    """ABS per wheel on its own signals: a reference speed from the wheel speeds, a slip target it
    adapts from the wheels' behaviour, dump / hold / reapply (esp_cli/vehicle/brakes.py)."""

    enabled: bool = True
    min_speed: Q("m/s", ge=0)  # below this reference speed the ABS lets the wheel lock
    dump_slip_ratio: Q("1", gt=1, le=3)  # slip / the ABS's slip target above which a wheel falling behind is dumped
    reapply_slip_ratio: Q("1", gt=0, lt=1)  # slip / slip target below which pressure builds again
    dump_fraction: Q("1", gt=0, lt=1)  # share of the locking pressure released per dump step
    reapply_rate: Q("bar/s", gt=0)
    # the slip target before the ABS has found one: it adapts from the first cycle on
    slip_target_initial: Q("1", gt=0, lt=1) = 0.1
    slip_target_min: Q("1", gt=0, lt=1) = 0.02  # the target's lower bound (road tyres peak at 3-20 % slip)
    slip_target_max: Q("1", gt=0, lt=1) = 0.3  # its upper bound
    # the target's relative rise per second between the cycles that set it, so that it follows a rise in friction
    slip_target_rise: Q("1/s", ge=0, le=10) = 0.2
    # how much faster than the deceleration measured from the wheels the reference may fall while every wheel slips
    reference_margin: Q("m/s^2", ge=0, le=5) = 1.0
    # the largest car deceleration the reference believes: 1.22 g, beyond any road car on road tyres
    reference_max_deceleration: Q("m/s^2", gt=0, le=20) = 12.0

    @model_validator(mode="after")
    def _consistent(self) -> Abs:
        if not self.slip_target_min <= self.slip_target_initial <= self.slip_target_max:
            raise ValueError("need slip_target_min <= slip_target_initial <= slip_target_max")
        return self


class Powertrain(Strict):
    """Engine map, gearbox, final drive and an open differential on one axle."""

    driven_axle: Literal["front", "rear"]
    full_load_torque: Table("rad/s", "N m")  # engine speed, torque at full throttle
    drag_torque: Table("rad/s", "N m")  # engine speed, drag at closed throttle (>= 0)
    idle_speed: Q("rad/s", gt=0)
    max_speed: Q("rad/s", gt=0)
    engine_inertia: Q("kg m^2", gt=0)
    gear_ratios: QList("1")
    final_drive: Q("1", gt=0)
    efficiency: Q("1", gt=0, le=1)
    upshift_speed: Q("rad/s", gt=0)
    downshift_speed: Q("rad/s", gt=0)

    @model_validator(mode="after")
    def _consistent(self) -> Powertrain:
        for name in ("full_load_torque", "drag_torque"):
            table = getattr(self, name)
            speeds = [row[0] for row in table]
            if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)):
                raise ValueError(f"{name}: engine speeds must increase strictly")
            if any(row[1] < 0 for row in table):
                raise ValueError(f"{name}: torques must be >= 0")
            if len(table) > MAX_MAP_ROWS:
                raise ValueError(f"{name}: at most {MAX_MAP_ROWS} rows")
        if len(self.gear_ratios) > MAX_GEARS:
            raise ValueError(f"gear_ratios: at most {MAX_GEARS} gears")
        if any(r <= 0 for r in self.gear_ratios):
            raise ValueError("gear_ratios must be positive")
        if any(b >= a for a, b in zip(self.gear_ratios, self.gear_ratios[1:], strict=False)):
            raise ValueError("gear_ratios must decrease from first to top gear")
        if not self.idle_speed < self.downshift_speed < self.upshift_speed <= self.max_speed:
            raise ValueError("need idle_speed < downshift_speed < upshift_speed <= max_speed")
        return self


class Aerodynamics(Strict):
    drag_coefficient: Q("1", gt=0, lt=2)
    frontal_area: Q("m^2", gt=0)
    air_density: Q("kg/m^3", gt=0) = 1.204  # dry air at 20 degC, 1013 hPa


class Resistance(Strict):
    rolling_resistance: Q("1", ge=0, lt=0.1)  # f_R, rolling resistance force / wheel load


MAX_WEIGHT_NODES = 4  # the compiled controller holds the schedule in fixed slots


class WeightNode(Strict):
    """One node of the LQR's weight schedule (``esp.weights``), each figure at mu = 1 (all scale with
    mu_hat as the reference's limits do): the side slip and the yaw-rate error the controller tolerates
    and the yaw moment it may spend. Q = diag(1/beta_lim^2, 1/r_lim^2), R = 1/M^2 with
    beta_lim = atan(mu tan beta_tol), r_lim = mu r_tol v_node / v; between nodes tan(beta_tol),
    r_tol v_node (the lateral-acceleration error tolerated) and the budget interpolate linearly in speed,
    beyond the end nodes the end node holds. The report's form is one node: beta_tol = atan(beta_factor g),
    r_tol = k_r g / speed, torque_budget = m_lim."""

    speed: Q("m/s", gt=0)
    beta_tol: Q("rad", gt=0, lt=1.5707963267948966)  # tolerated side slip (below 90 deg)
    r_tol: Q("rad/s", gt=0)  # tolerated yaw-rate error at this speed
    torque_budget: Q("N m", gt=0)  # the LQR's torque weight (R = 1/M^2), not a bound


class EspParams(Strict):
    """The ESP's parameters (DESIGN.md §4.6 defaults, SI units): M_lim is the LQR's torque
    weight (R = 1/M_lim^2), not a bound; M_sat the separate saturation; M_th the activation
    threshold on a dry road, scaled by min(1, mu_hat / mu_dry) (off below half of it); v_min the
    activation speed; ``signals`` what the controller reads (``estimated``: the car's sensors
    through its own estimator; ``ideal``: the plant's record, the report's setting)."""

    sample_time: Q("s", gt=0) = 0.005
    k_r: Q("1", gt=0, le=1) = 0.8
    beta_factor: Q("s^2/m", gt=0) = 0.02
    m_lim: Q("N m", gt=0) = 10_000.0
    m_th: Q("N m", ge=0) = 1_500.0  # on a dry road; scaled by min(1, mu_hat / mu_dry)
    # at or below what mu_hat reads on a dry road (the BMW: 0.881 at the least, sine with dwell), so that
    # the scaled threshold is the fixed one on dry roads; DESIGN §4.6 says 0.9, which moves dry results
    mu_dry: Q("1", gt=0, le=1.5) = 0.85
    v_min: Q("m/s", ge=0) = 4.0  # DESIGN §4.6 (the first design: 5 m/s)
    p_up_rate: Q("bar/s", gt=0) = 300.0
    p_down_rate: Q("bar/s", gt=0) = 600.0
    p_max: Q("bar", gt=0) = 150.0
    characteristic_speed: Q("m/s", gt=0) | None = None  # default: from the axle stiffnesses
    m_sat: Q("N m", gt=0) | None = None  # default: what the wheels of one side can make
    engine_cut_variants: list[str] = Field(default_factory=lambda: ["redesigned"])
    engine_cut_hold: Q("s", ge=0) = 0.2
    engine_cut_ramp: Q("s", gt=0) = 0.5
    deadband_swa: Q("rad", ge=0) = 0.017453292519943295  # 1 deg: curve detection of duisburg
    deadband_ay: Q("m/s^2", ge=0) = 0.5  # curve detection of improved (redesigned allocates by the torque)
    secondary_effect: Literal["at_limit", "refined"] = "at_limit"
    # what the controller reads (DESIGN §4.7): its own estimates from the car's sensors, or the
    # plant's record (beta, wheel loads, friction limits: the report's oracle)
    signals: Literal["ideal", "estimated"] = "estimated"
    estimator: Estimator = Field(default_factory=Estimator)  # its estimator and plausibility monitor
    # the LQR's weights as tolerances with physical meaning, optionally over speed (WeightNode); when
    # given they replace the reference's limits (k_r, beta_factor) and m_lim as weights, nothing else
    weights: list[WeightNode] | None = None
    # the desired values: the steady-state ones (the report's), or through the single-track model's own
    # transient with the tyres' lag (the report's recommendation against activations in quick steering)
    reference_dynamics: Literal["static", "single_track"] = "static"

    @model_validator(mode="after")
    def _consistent(self) -> EspParams:
        if self.weights is not None:
            if not 1 <= len(self.weights) <= MAX_WEIGHT_NODES:
                raise ValueError(f"weights: 1 to {MAX_WEIGHT_NODES} nodes, got {len(self.weights)}")
            speeds = [node.speed for node in self.weights]
            if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)):
                raise ValueError(f"weights: node speeds must increase strictly, got {speeds} m/s")
        known = [v for v in VARIANTS if v != "none"]  # the variants with a controller
        unknown = [v for v in self.engine_cut_variants if v not in known]
        if unknown:
            raise ValueError(f"engine_cut_variants: unknown variant(s) {unknown}; known: {known}")
        if self.sample_time > 0.05:
            raise ValueError("sample_time above 50 ms is not a control unit's")
        return self


class Vehicle(Strict):
    """A whole vehicle file."""

    name: Text
    description: Text = ""
    geometry: Geometry
    masses: Masses
    suspension: Suspension
    steering: Steering
    tyres: Tyres
    brakes: Brakes
    abs: Abs
    powertrain: Powertrain
    aerodynamics: Aerodynamics
    resistance: Resistance
    esp: EspParams = Field(default_factory=EspParams)
    sensors: Sensors = Field(default_factory=Sensors)  # what the ESP measures (esp.signals: estimated)

    @model_validator(mode="after")
    def _consistent(self) -> Vehicle:
        g, m = self.geometry, self.masses
        sprung = m.mass - m.unsprung_mass_front - m.unsprung_mass_rear
        for axle in ("front", "rear"):
            rc = getattr(self.suspension, f"roll_centre_height_{axle}")
            if rc >= g.cg_height:
                raise ValueError(f"suspension.roll_centre_height_{axle} must be below geometry.cg_height")
        if sprung <= 0:
            raise ValueError("masses: no sprung mass left")
        if self.brakes.max_pressure < self.esp.p_max:
            raise ValueError("esp.p_max exceeds brakes.max_pressure")
        return self

    # Derived figures used by the plant, the tests and the ESP.
    @property
    def static_axle_loads(self) -> tuple[float, float]:
        """(front, rear) static axle loads in N."""
        g = self.geometry
        w = self.masses.mass * G
        return w * g.cg_to_rear_axle / g.wheelbase, w * g.cg_to_front_axle / g.wheelbase

    @property
    def sprung_mass(self) -> float:
        """m_s = m - m_u,F - m_u,R in kg."""
        m = self.masses
        return m.mass - m.unsprung_mass_front - m.unsprung_mass_rear

    @property
    def roll_arm(self) -> float:
        """h' in m: the sprung CoG's height above the roll axis at the CoG.

        The sprung CoG height follows from the total one with the unsprung masses at wheel-centre
        height (the rolling radius); the roll axis height at the CoG interpolates the roll centres,
        h_axis = (h_rc,F l_R + h_rc,R l_F) / l."""
        g, m, su, t = self.geometry, self.masses, self.suspension, self.tyres
        h_sprung = (
            m.mass * g.cg_height
            - m.unsprung_mass_front * t.front.rolling_radius
            - m.unsprung_mass_rear * t.rear.rolling_radius
        ) / self.sprung_mass
        h_axis = (
            su.roll_centre_height_front * g.cg_to_rear_axle + su.roll_centre_height_rear * g.cg_to_front_axle
        ) / g.wheelbase
        return h_sprung - h_axis

    @property
    def roll_gradient(self) -> float:
        """Steady roll per lateral acceleration, d phi / d a_y = m_s h' / (c_F + c_R - m_s h' g),
        in rad per m/s^2 (the plant's roll equation at rest, :mod:`esp_cli.vehicle.plant`)."""
        su = self.suspension
        moment = self.sprung_mass * self.roll_arm
        return moment / (su.roll_stiffness_front + su.roll_stiffness_rear - moment * G)


TYRE_PATH_ENV = "ESP_TYRE_PATH"  # folders (os.pathsep-separated) that may hold tyre files as well
_PACKAGE = Path(__file__).resolve().parents[1]


def _bundled_vehicles() -> Path:
    """The bundled vehicles' folder, as :func:`esp_cli.bundled.bundled_dir` finds it (the config
    room may not import that module: tests/test_layers.py); a test checks the two agree."""
    installed = _PACKAGE / "bundled" / "vehicles"
    return installed if installed.is_dir() else _PACKAGE.parent / "vehicles"


def tyre_folders(vehicle_file: Path) -> list[Path]:
    """The folders whose trees may hold a vehicle file's tyre files, resolved: the vehicle file's
    own folder, the bundled vehicles' folder (shipped data, read by every bundled vehicle), and
    each folder the user lists in the environment variable ``ESP_TYRE_PATH`` (separated by
    ``os.pathsep``, ':' on Linux), e.g. a company's tyre library."""
    folders = [Path(vehicle_file).absolute().parent, _bundled_vehicles()]
    folders += [Path(entry) for entry in os.environ.get(TYRE_PATH_ENV, "").split(os.pathsep) if entry.strip()]
    out = []
    for folder in folders:
        try:
            out.append(folder.resolve())
        except (OSError, RuntimeError, ValueError):  # a folder that cannot be resolved allows nothing
            continue
    return out


def resolve_tyre_file(vehicle_file: Path, file: str) -> Path:
    """The tyre property file ``file`` names (relative to the vehicle file's folder), resolved
    (symlinks too); a ValueError unless it lies in a folder of :func:`tyre_folders`.

    Why: a vehicle file may come from anyone, and its tyre path is read; without a bound it
    could name any file the user can read (``/proc/self/environ``, ``~/.ssh/...``), and a
    message about it could show its content. A file outside is refused before it is looked
    at; the user allows other folders explicitly with ``ESP_TYRE_PATH``."""
    path = Path(file) if Path(file).is_absolute() else Path(vehicle_file).parent / file
    try:
        resolved = path.resolve()
    except (OSError, RuntimeError, ValueError) as exc:  # a symlink loop, a name the OS refuses
        raise ValueError(f"cannot resolve {str(path)[:200]!r}: {exc}") from None
    folders = tyre_folders(vehicle_file)
    if not any(resolved.is_relative_to(folder) for folder in folders):
        raise ValueError(
            f"{str(path)[:200]!r} lies outside the vehicle file's folder {str(folders[0])[:200]!r}: a tyre file "
            f"must be in that folder or below it, or in the bundled vehicles' folder; set {TYRE_PATH_ENV}=FOLDER"
            f"[{os.pathsep}FOLDER...] to allow others"
        )
    return resolved


def tyre_path(vehicle_file: Path, tyre: Tyre) -> Path:
    """The property file of ``tyre``, resolved relative to its vehicle file; an InputError if it
    lies outside the folders :func:`tyre_folders` allows (checked again here: a vehicle
    validated without its file's name, or a folder changed since, reaches no other file)."""
    from ..errors import InputError

    try:
        return resolve_tyre_file(Path(vehicle_file), tyre.file)
    except ValueError as exc:
        raise InputError(vehicle_file, "tyres.file", str(exc)) from None
