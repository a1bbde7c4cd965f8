"""Like for like: our plant against CommonRoad's multi-body model on both CommonRoad cars.

For CommonRoad parameter set 1 (Ford Escort, ``vehicles/ford_escort.yaml``) and set 3 (VW
Vanagon, ``vehicles/vw_vanagon.yaml``), each built from that set, both models run open loop:

(a) step: 80 km/h straight, then the road-wheel angle rises to 1 deg in 0.1 s (a half-cosine
    ramp, peak rate 0.27 rad/s, inside CommonRoad's steering-rate limit 0.4 rad/s) at 0.5 s
    and is held; the steady yaw rate and lateral acceleration are the means over 2.5-3 s (the
    drift between 2 and 3 s is printed: settled to a few tenths of a percent, speed loss
    included);
(b) sine: the input of ``bench/commonroad_compare.py``, 20 m/s, 2 deg road-wheel angle at
    0.5 Hz for 8 s with 1 s fades; the peak |yaw rate|.

Ours: the bundled vehicle file, built in memory (no file is edited) with one of three tyre
variants (:func:`our_plant`), 1 ms steps, steering-wheel angle = ratio x road-wheel angle, the
constant throttle that holds the start speed straight over 3 s (aero drag and rolling
resistance; CommonRoad's model has neither and runs with zero acceleration input, as in
``commonroad_compare.py``):

- "ours, like for like": the same tyre as CommonRoad's, in the same load-linear form
  (``vehicles/tyres/pac2002_commonroad.tir``, K_y = 21.92 F_z at every load) and no
  compliance steer. The targets apply to this row.
- "ours, bundled (full set, load-dependent)": the vehicle file as it is, on
  ``vehicles/tyres/pac2002_chrono_sedan.tir``, the same ADAMS tyre with its load terms
  (Project Chrono's copy; K_y = PKY1 F_z0' sin(2 atan(F_z / (PKY2 F_z0'))), F_z0' = 3928.5 N).
- "ours, stand-in": the car's tyre data before issue 14, the MF 6.1 sample tyre
  ``mf61_sample_205-60R15.tir`` with the car's former LFZO and front compliance steer.

CommonRoad: ``vehicle_dynamics_mb`` with ``parameters_vehicle1`` / ``parameters_vehicle3`` and
``init_mb``, ``scipy.integrate.solve_ivp`` RK45 at rtol 1e-6 / atol 1e-9, max step 10 ms.

Targets (issue 14): step yaw rate and a_y within 10 %, sine peak yaw rate within 15 %, both sets,
like for like.

Why the bundled car differs (measured, commonroad-vehicle-models 3.0.2; the "explained" lines
print these figures on every run): CommonRoad's tyre is load-linear, K_y = 21.92 F_z, so neither
the axle loads nor the load transfer change its K_y / F_z. On the full set K_y / F_z falls with
the load (20.6 /rad at 2 kN, 17.5 at F_z0', 13.8 at 6 kN). At static load the axle cornering
stiffnesses are C_F 132.9 / C_R 93.0 kN/rad on the Escort, -18.2 % / -8.0 % against the
load-linear 162.5 / 101.1 (K_y / F_z 17.9 at the front wheels' 3708 N, 20.2 at the rear's
2305 N: the heavier axle loses more), and 136.0 / 125.6 on the Vanagon, -19.4 % / -15.8 %
against 168.8 / 149.2. The linear single-track model with these stiffnesses has an understeer
gradient of 0.36 deg/g (Escort) and 0.14 deg/g (Vanagon) where the load-linear tyre has 0.00,
so the step's steady yaw rate falls by 11.4 % / 4.6 %; measured, the bundled car is 13.5 % /
7.2 % below ours like for like. The other 2.1 / 2.6 points are the lateral load transfer (a_y
about 3 m/s^2): with K_y degressive in F_z the outer wheel gains less stiffness than the inner
one loses (CommonRoad's model transfers load too, but on its load-linear tyre that changes
nothing). So the bundled cars are 6.3 % / 7.6 % below CommonRoad in the step and 7.0 % / 7.7 %
in the sine: a difference of tyre data, not of the models.

Diagnostics of what remains different like for like, one thing changed at a time (copies of
CommonRoad's parameter object and of our vehicle data): CommonRoad's tyre without its camber
terms (p_hy1, p_hy3, p_vy1, p_vy3, p_dy3, r_vy3 = 0; their roll cambers the wheels, and at
gamma != 0 their sign(gamma) terms shift every wheel's slip angle by p_hy1 = 0.0027 rad and its
force by p_vy1 F_z = 3.7 % of the load); that with the unsprung masses moved into the sprung
mass (5 kg left per axle): their yaw balance sums the tyre moments about the SPRUNG-mass CoG
with a, b and the sprung I_z, leaving out the unsprung masses' inertial moment (m_uf a - m_ur
b) a_y, so at steady state the front tyres carry m a_y b / l instead of (m_s b / l + m_uf) a_y,
an understeer with a load-linear tyre; and ours like for like without rolling resistance
(CommonRoad has none; ours is 0.012 F_z per wheel, larger on the outer wheels loaded by the
lateral transfer: a yaw moment against the turn). Column "neutral": r_ss against the
neutral-steer v delta / l at the model's own end speed; a load-linear tyre (K_y = c F_z) on a car
whose static loads follow its CoG has the understeer gradient 0, so what is left are the effects
above. Column "1-track" (our rows): r_ss against the linear single-track model with the row's
own static axle stiffnesses, at its end speed: what the load transfer and the rest add.

Run: ``python bench/commonroad_crosscheck.py``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import importlib.metadata
import math
from collections.abc import Callable

import numpy as np
from commonroad_compare import DURATION as SINE_DURATION  # the existing bench's sine (same folder)
from commonroad_compare import SPEED as SINE_SPEED
from commonroad_compare import steer as sine_steer
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from vehiclemodels.init_mb import init_mb
from vehiclemodels.parameters_vehicle1 import parameters_vehicle1
from vehiclemodels.parameters_vehicle3 import parameters_vehicle3
from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb

from esp_cli.bundled import resolve_vehicle
from esp_cli.config.loader import read_yaml, validate
from esp_cli.config.vehicle import Vehicle
from esp_cli.simulate import STATUS_OK, actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.linear import SingleTrack
from esp_cli.vehicle.model import build_plant, initial_state, static_cornering_stiffness
from esp_cli.vehicle.plant import Plant

# CommonRoad set -> our vehicle file; LFZO = the car's mean static wheel load / 4000 N (the
# stand-in's FNOMIN, and the load-linear file's), and the front compliance steer estimate the
# car had before issue 14
SETS = {
    "ford_escort": ("set 1 (Ford Escort)", parameters_vehicle1, 0.75, "0.25 deg/kN"),
    "vw_vanagon": ("set 3 (VW Vanagon)", parameters_vehicle3, 0.91, "0.3 deg/kN"),
}
STAND_IN = "tyres/mf61_sample_205-60R15.tir"
LOAD_LINEAR = "tyres/pac2002_commonroad.tir"
# Relaxation-length scaling of the load-linear file, 1 / LFZO rounded as the vehicle files had it
# (issue 14): it cancels MF 5.2's extra LFZO factor, so sigma_kappa and sigma_alpha are the
# stand-in's at each axle's static load (the file's PTX*, PTY* are the stand-in's rescaled to its R0)
LENGTH_SCALING = {0.75: 1.333333, 0.91: 1.098901}
TYRES = ("like for like", "bundled", "stand-in")  # our variants: see our_plant

STEP_SPEED = 80.0 / 3.6  # m/s
STEP_ANGLE = math.radians(1.0)  # road-wheel angle, rad
STEP_START, STEP_RAMP = 0.5, 0.1  # s
STEP_DURATION = 3.0  # s: settled to a few 0.1 % (printed); longer runs only add the coasting speed loss
STEADY_FROM = 2.5  # s: the steady values are means over STEADY_FROM..STEP_DURATION
HOLD_TIME = 3.0  # s of straight running over which our constant throttle holds the start speed
DT = 1e-3  # s, our plant's working step
RECORD = 0.01  # s, both models are sampled on this grid
CR_SOLVER = {"method": "RK45", "rtol": 1e-6, "atol": 1e-9, "max_step": 0.01}
STEP_TARGET, SINE_TARGET = 0.10, 0.15  # relative: the targets
WIDTH = 42  # characters of the row label
UNSPRUNG_DIAGNOSTIC = 5.0  # kg per axle left unsprung in the diagnostic (a stiff but stable wheel mode)


def step_input(t: float) -> tuple[float, float]:
    """Road-wheel angle (rad) and rate (rad/s) of the step: a half-cosine ramp to STEP_ANGLE."""
    if t <= STEP_START:
        return 0.0, 0.0
    if t >= STEP_START + STEP_RAMP:
        return STEP_ANGLE, 0.0
    u = math.pi * (t - STEP_START) / STEP_RAMP
    return 0.5 * STEP_ANGLE * (1.0 - math.cos(u)), 0.5 * STEP_ANGLE * math.pi / STEP_RAMP * math.sin(u)


# --- ours ------------------------------------------------------------------


def tyre_data(name: str, tyre: str) -> dict[str, dict]:
    """The vehicle-file ``tyres`` entry of one axle for ``tyre`` (see :func:`our_plant`), and
    the ``steering`` overrides that go with it; the car's own entry for "bundled"."""
    data = read_yaml(resolve_vehicle(name))
    _, _, lfzo, compliance = SETS[name]
    axle = dict(data["tyres"]["front"])
    if tyre == "bundled":
        return {"tyre": axle, "steering": {}}
    if tyre == "like for like":
        lengths = LENGTH_SCALING[lfzo]
        axle["file"] = {"value": LOAD_LINEAR, "source": "bench: CommonRoad's load-linear tyre"}
        axle["scaling"] = {"LFZO": lfzo, "LSGKP": lengths, "LSGAL": lengths}
        return {"tyre": axle, "steering": {}}
    if tyre == "stand-in":
        axle["file"] = {"value": STAND_IN, "source": "bench: the former stand-in tyre"}
        axle["inflation_pressure"] = {"value": "2.0 bar", "source": "bench: the stand-in's NOMPRES"}
        axle["scaling"] = {"LFZO": lfzo}
        compliance_front = {"value": compliance, "source": "bench: the former estimate"}
        return {"tyre": axle, "steering": {"compliance_front": compliance_front}}
    raise ValueError(f"unknown tyre variant {tyre!r}; one of {TYRES}")


def our_plant(name: str, tyre: str = "like for like", rolling_resistance: bool = True) -> Plant:
    """The bundled vehicle's plant, built in memory (no file is edited) with ``tyre``:

    - "like for like": CommonRoad's load-linear tyre ``pac2002_commonroad.tir`` (K_y = 21.92 F_z,
      as in CommonRoad's model), LFZO the car's mean static wheel load / 4000 N and LSGKP = LSGAL
      = 1 / LFZO (the relaxation lengths of the stand-in at the car's loads), no compliance steer;
    - "bundled": the vehicle file as it is (``pac2002_chrono_sedan.tir``, the same tyre with its
      load terms, no compliance steer);
    - "stand-in": the car's tyre data before issue 14, the MF 6.1 sample tyre at the car's LFZO
      with the former front compliance steer estimate.

    ``rolling_resistance=False``: without it (a diagnostic: CommonRoad's model has none)."""
    path = resolve_vehicle(name)
    data = read_yaml(path)
    variant = tyre_data(name, tyre)
    data["tyres"]["front"] = dict(variant["tyre"])
    data["tyres"]["rear"] = dict(variant["tyre"])
    data["steering"].update(variant["steering"])
    if not rolling_resistance:
        data["resistance"]["rolling_resistance"] = {"value": 0.0, "source": "bench: diagnostic"}
    return build_plant(validate(Vehicle, data, path), path)


def our_run(plant: Plant, speed: float, road_wheel: Callable[[float], tuple[float, float]], duration: float):
    """Columns t, yaw rate r, a_y, speed v on the RECORD grid; constant throttle holding ``speed`` straight."""
    x0 = initial_state(plant, speed)

    def actuation(throttle: float, length: float, steering: bool) -> np.ndarray:
        n = int(round(length / DT))
        act = actuation_array(n)
        act[:, s.THROTTLE] = throttle
        if steering:
            act[:, s.SWA] = plant.p.steer_ratio * np.array([road_wheel(k * DT)[0] for k in range(n)])
        return act

    def speed_error(throttle: float) -> float:
        _, state, _ = simulate(plant, x0, actuation(throttle, HOLD_TIME, False), DT, out_every=1000)
        return state[s.VX] - speed

    throttle = brentq(speed_error, 0.0, 1.0, xtol=1e-6)
    rec, _, status = simulate(plant, x0, actuation(throttle, duration, True), DT, out_every=int(round(RECORD / DT)))
    assert status == STATUS_OK, "our plant diverged"
    return rec[:, [s.S_T, s.S_R, s.S_AY, s.S_V]]


# --- CommonRoad --------------------------------------------------------------


def cr_params(factory, camber_terms: bool = True, unsprung: float | None = None):
    """CommonRoad's parameter object; a copy with its tyre's camber terms off and/or the unsprung
    masses moved into the sprung mass (``unsprung`` kg left per axle) for the diagnostics."""
    p = factory()
    if camber_terms and unsprung is None:
        return p
    p = copy.deepcopy(p)
    if not camber_terms:
        p.tire = dataclasses.replace(p.tire, p_hy1=0.0, p_hy3=0.0, p_vy1=0.0, p_vy3=0.0, p_dy3=0.0, r_vy3=0.0)
    if unsprung is not None:
        p.m_s = p.m - 2.0 * unsprung
        p.m_uf = p.m_ur = unsprung
    return p


def cr_run(p, speed: float, road_wheel: Callable[[float], tuple[float, float]], duration: float):
    """Columns t, r, a_y, v as for ours; a_y is the sprung mass's dv_y/dt + r v_x (body frame)."""
    x0 = init_mb([0.0, 0.0, 0.0, speed, 0.0, 0.0, 0.0], p)

    def rhs(t: float, x: np.ndarray) -> list[float]:
        # inputs: steering-angle rate (their steering angle is state x3) and zero acceleration
        return vehicle_dynamics_mb(x.tolist(), [road_wheel(t)[1], 0.0], p)

    grid = np.arange(int(round(duration / RECORD)) + 1) * RECORD
    sol = solve_ivp(rhs, (0.0, duration), x0, t_eval=grid, **CR_SOLVER)
    assert sol.success, f"CommonRoad failed: {sol.message}"
    y = sol.y
    ay = np.array([rhs(t, y[:, k])[10] + y[5, k] * y[3, k] for k, t in enumerate(sol.t)])
    return np.column_stack([sol.t, y[5], ay, np.hypot(y[3], y[10])])


def cr_axle_stiffness(p) -> tuple[float, float]:
    """CommonRoad's axle cornering stiffnesses, N/rad: 2 |p_ky1| F_z at its static wheel loads (init_mb)."""
    g = 9.81
    fz_f = p.m_s * g * p.b / (p.a + p.b) + p.m_uf * g  # axle loads, as init_mb
    fz_r = p.m_s * g * p.a / (p.a + p.b) + p.m_ur * g
    return abs(p.tire.p_ky1) * fz_f, abs(p.tire.p_ky1) * fz_r


# --- figures -------------------------------------------------------------------


def step_figures(tab: np.ndarray) -> dict[str, float]:
    """Steady yaw rate (rad/s), a_y (m/s^2), end speed (m/s) and the yaw rate's drift over the last 1 s."""
    t = tab[:, 0]
    steady = t >= STEADY_FROM - 1e-9
    r_end, r_before = tab[-1, 1], np.interp(t[-1] - 1.0, t, tab[:, 1])
    return {
        "r": float(tab[steady, 1].mean()),
        "ay": float(tab[steady, 2].mean()),
        "v": float(tab[-1, 3]),
        "drift": float(r_end / r_before - 1.0),
    }


def sine_peak(tab: np.ndarray) -> float:
    return float(np.abs(tab[:, 1]).max())


OURS = "ours, like for like"  # the load-linear CommonRoad tyre: the row the targets apply to
BUNDLED = "ours, bundled (full set, load-dependent)"
STAND_IN_ROW, REFERENCE = "ours, stand-in", "CommonRoad MB"


def run_set(name: str, diagnostics: bool = True) -> dict[str, dict]:
    """Every model and variant of one CommonRoad set: figures of the step, the sine's peak yaw
    rate (main rows only), the axle cornering stiffnesses and the wheelbase."""
    _, factory, _, _ = SETS[name]
    ours = [
        (OURS, our_plant(name), True),
        (BUNDLED, our_plant(name, "bundled"), True),
        (STAND_IN_ROW, our_plant(name, "stand-in"), True),
    ]
    theirs = [(REFERENCE, cr_params(factory), True)]
    if diagnostics:
        ours.append(("ours like for like, no rolling res.", our_plant(name, rolling_resistance=False), False))
        theirs.append(("CR, no camber terms", cr_params(factory, camber_terms=False), False))
        diag = cr_params(factory, camber_terms=False, unsprung=UNSPRUNG_DIAGNOSTIC)
        theirs.append(("CR, no camber, unsprung in sprung", diag, False))
    out: dict[str, dict] = {}
    for key, plant, sine in ours:
        c_f, c_r = static_cornering_stiffness(plant)
        out[key] = {
            "step": step_figures(our_run(plant, STEP_SPEED, step_input, STEP_DURATION)),
            "sine": sine_peak(our_run(plant, SINE_SPEED, sine_steer, SINE_DURATION)) if sine else None,
            "C": (c_f, c_r),
            "l": plant.p.wheelbase,
            "linear": SingleTrack(plant.p.mass, plant.p.lf, plant.p.lr, c_f, c_r),
            "fz": (plant.p.fz_static_f, plant.p.fz_static_r),
        }
    for key, p, sine in theirs:
        out[key] = {
            "step": step_figures(cr_run(p, STEP_SPEED, step_input, STEP_DURATION)),
            "sine": sine_peak(cr_run(p, SINE_SPEED, sine_steer, SINE_DURATION)) if sine else None,
            "C": cr_axle_stiffness(p),
            "l": p.a + p.b,
        }
    return out


def _rel(value: float, ref: float) -> str:
    return f"{value:7.3f} ({100 * (value / ref - 1):+5.1f} %)"


def explain(res: dict[str, dict]) -> list[str]:
    """The bundled car (full set) against ours like for like (load-linear), in numbers: the
    static axle stiffnesses, the linear single-track model's understeer gradient and steady yaw
    rate with them, and the measured steady yaw rate; the rest is the load transfer."""
    full, lin = res[BUNDLED], res[OURS]
    per_load = [c / (2.0 * fz) for c, fz in zip(full["C"], full["fz"], strict=True)]  # K_y / F_z of one tyre, 1/rad
    gradient = [math.degrees(row["linear"].understeer_gradient) * 9.81 for row in (full, lin)]  # deg/g
    linear_r = [row["linear"].yaw_rate_gain(row["step"]["v"]) for row in (full, lin)]
    linear_change = linear_r[0] / linear_r[1] - 1.0
    measured = full["step"]["r"] / lin["step"]["r"] - 1.0
    stiffer = [100 * (full["C"][k] / lin["C"][k] - 1) for k in (0, 1)]
    return [
        f"  explained: full set against load-linear at static load C_F {stiffer[0]:+.1f} %, "
        f"C_R {stiffer[1]:+.1f} % (K_y/F_z {per_load[0]:.2f} and {per_load[1]:.2f} /rad "
        f"at {full['fz'][0]:.0f} and {full['fz'][1]:.0f} N; load-linear 21.92 at every load)",
        f"  explained: linear single-track with these stiffnesses: understeer gradient {gradient[0]:.2f} deg/g "
        f"against {gradient[1]:.2f}, r_ss {100 * linear_change:+.1f} %; measured {100 * measured:+.1f} %, the rest "
        f"({100 * (measured - linear_change):+.1f} points) the lateral load transfer on a K_y degressive in F_z",
    ]


def main() -> None:
    argparse.ArgumentParser(description=__doc__).parse_args()
    print(f"commonroad-vehicle-models {importlib.metadata.version('commonroad-vehicle-models')}")
    print(
        f"(a) step: {STEP_SPEED * 3.6:.0f} km/h, road-wheel angle 0 -> {math.degrees(STEP_ANGLE):g} deg in "
        f"{STEP_RAMP:g} s at {STEP_START:g} s; steady = mean over {STEADY_FROM:g}-{STEP_DURATION:g} s"
    )
    print(f"(b) sine: {SINE_SPEED:.0f} m/s, the input of bench/commonroad_compare.py; peak |yaw rate|")
    print("(%): against CommonRoad MB; neutral: r_ss against v delta / l at the model's own end speed;")
    print("1-track: r_ss against the linear single-track model with the row's static axle stiffnesses")
    print("targets: ours like for like (CommonRoad's load-linear tyre); bundled: the vehicle file (full set)")
    failed = []
    for name, (label, _, _, compliance) in SETS.items():
        res = run_set(name)
        ref = res[REFERENCE]
        print()
        print(f"CommonRoad {label} vs vehicles/{name}.yaml")
        print(
            f"  {'':<{WIDTH}}{'C_F kN/rad':>11}{'C_R kN/rad':>11}{'r_ss deg/s':>19}{'a_y,ss m/s^2':>19}"
            f"{'v_end m/s':>10}{'drift':>8}{'neutral':>9}{'1-track':>9}{'sine r_max deg/s':>21}"
        )
        for key, row in res.items():
            st, own = row["step"], key == REFERENCE
            r_deg, ref_deg = math.degrees(st["r"]), math.degrees(ref["step"]["r"])
            r_txt = f"{r_deg:7.3f}" if own else _rel(r_deg, ref_deg)
            a_txt = f"{st['ay']:7.3f}" if own else _rel(st["ay"], ref["step"]["ay"])
            neutral = st["v"] * STEP_ANGLE / row["l"]
            if row["sine"] is None:
                s_txt = "-"
            else:
                sine_deg, ref_sine = math.degrees(row["sine"]), math.degrees(ref["sine"])
                s_txt = f"{sine_deg:7.3f}" if own else _rel(sine_deg, ref_sine)
            shown = f"ours, stand-in tyre + {compliance}" if key == STAND_IN_ROW else key
            one_track = "-"
            if "linear" in row:
                one_track = f"{100 * (st['r'] / (row['linear'].yaw_rate_gain(st['v']) * STEP_ANGLE) - 1):+.1f}%"
            print(
                f"  {shown:<{WIDTH}}{row['C'][0] / 1e3:>11.1f}{row['C'][1] / 1e3:>11.1f}{r_txt:>19}{a_txt:>19}"
                f"{st['v']:>10.3f}{100 * st['drift']:>7.2f}%{100 * (st['r'] / neutral - 1):>+8.1f}%{one_track:>9}"
                f"{s_txt:>21}"
            )
        print("\n".join(explain(res)))
        ours = res[OURS]
        for what, got, want, target in (
            ("step yaw rate", ours["step"]["r"], ref["step"]["r"], STEP_TARGET),
            ("step a_y", ours["step"]["ay"], ref["step"]["ay"], STEP_TARGET),
            ("sine peak yaw rate", ours["sine"], ref["sine"], SINE_TARGET),
        ):
            ok = abs(got / want - 1.0) <= target
            failed += [] if ok else [f"{name} {what}"]
            print(f"  target {what} within {100 * target:.0f} %: {'met' if ok else 'NOT met'}")
    print()
    print("all targets met" if not failed else f"targets NOT met: {', '.join(failed)}")


if __name__ == "__main__":
    main()
