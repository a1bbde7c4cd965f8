"""ISO 7401 step steer: the plant's transient against the linear single-track model with tyre lag.

Three checks, each against something the production code does not compute:

* the evaluation written here (:func:`iso7401`) against the closed-form step response of a
  second-order system (peak time pi / omega_d, overshoot exp(-pi zeta / sqrt(1 - zeta^2)));
* the plant's yaw-rate and a_y step responses at 80 km/h and a_y = 1 m/s^2 (linear range)
  against the linear single-track model with first-order tyre lag, compliance steer and the
  carcass damping the plant's tyre carries (:func:`linear_model`, integrated by
  ``scipy.signal.lsim``), both evaluated by :func:`iso7401`;
* :func:`esp_cli.metrics.step_steer_metrics` on the plant's trace against :func:`iso7401`.

Definitions (ISO 7401:2011 clause 10 as quoted in /work/shared/STANDARDS.md §3): t = 0 at
t50, the instant the steering-wheel angle reaches 50 % of its final value; response time
T_R = t(0.9 y_ss) - t50; peak response time T_P = t(y_max) - t50; overshoot
(y_max - y_ss) / y_ss; TB = T_P * beta_ss. The steady value y_ss is taken here as the mean of
the last second of a 7 s record (5.9 s after t50) [U: the window is a choice, as in
metrics.py].
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import signal
from scipy.optimize import brentq

from conftest import VEHICLE_FILES, assert_friction_ellipse
from esp_cli.characteristics import single_track
from esp_cli.metrics import step_steer_metrics
from esp_cli.simulate import STATUS_OK, actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle

SPEED = 80 / 3.6  # m/s, ISO 7401's usual test speed
AY_LINEAR = 1.0  # m/s^2: far inside the tyres' linear range, so the linear model applies
DT = 1e-3  # s, the plant's step
START, RAMP = 1.0, 0.15  # s: steer start and the ramp of the bundled maneuver (t50 = 1.075 s)
DURATION = 7.0  # s, as the bundled step_steer maneuver (START + 6 s)
STEADY_WINDOW = 1.0  # s at the end of the record


# ---------------------------------------------------------------------------------------
# the evaluation, written independently of esp_cli.metrics
# ---------------------------------------------------------------------------------------


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First instant y reaches ``level`` (y rising), linearly interpolated between samples."""
    k = int(np.flatnonzero(y >= level)[0])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def iso7401(t: np.ndarray, swa: np.ndarray, y: np.ndarray, window: float = STEADY_WINDOW) -> dict[str, float]:
    """ISO 7401 step-response values of ``y`` for the steering input ``swa`` (both > 0 at steady state).

    y_ss, swa_ss: means over the last ``window`` s. t50 and t(0.9 y_ss): first crossings,
    linear interpolation. The peak is refined by the parabola through the largest sample and
    its two neighbours (vertex at t_k + h (y_{k-1} - y_{k+1}) / (2 (y_{k-1} - 2 y_k + y_{k+1}))),
    so the peak time is not limited to the sampling grid."""
    steady = t >= t[-1] - window
    swa_ss, y_ss = float(swa[steady].mean()), float(y[steady].mean())
    t50 = _crossing(t, swa, 0.5 * swa_ss)
    k = int(np.argmax(y))
    t_peak, y_peak = float(t[k]), float(y[k])
    if 0 < k < len(y) - 1:
        h = t[k] - t[k - 1]
        curvature = y[k - 1] - 2.0 * y[k] + y[k + 1]
        if curvature < 0.0:
            shift = 0.5 * (y[k - 1] - y[k + 1]) / curvature
            t_peak = float(t[k] + h * shift)
            y_peak = float(y[k] - 0.25 * (y[k - 1] - y[k + 1]) * shift)
    return {
        "steady": y_ss,
        "t50": t50,
        "t_response": _crossing(t, y, 0.9 * y_ss) - t50,
        "t_peak": t_peak - t50,
        "overshoot": (y_peak - y_ss) / y_ss,
    }


def test_evaluation_reproduces_the_second_order_closed_form():
    """y = 1 - e^{-zeta w t} (cos w_d t + zeta / sqrt(1 - zeta^2) sin w_d t) from t0, w_d = w sqrt(1 - zeta^2):
    peak at pi / w_d, overshoot exp(-pi zeta / sqrt(1 - zeta^2)) (any control text, e.g. Ogata,
    Modern Control Engineering, §5-3); the 90 % time from the closed form by brentq. Sampled at
    1 ms: response time to 1e-6 s (linear interpolation on a curve of radius >> 1 ms), peak to
    1e-4 s and overshoot to 1e-6 (the parabola's error at a 1 ms grid)."""
    zeta, w = 0.45, 9.0
    wd = w * math.sqrt(1 - zeta**2)
    t0 = 1.0

    def closed(tau):
        tau = np.maximum(tau, 0.0)
        return 1 - np.exp(-zeta * w * tau) * (np.cos(wd * tau) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * tau))

    t = np.arange(0.0, 7.0, DT)
    swa = np.clip((t - (t0 - RAMP / 2)) / RAMP, 0.0, 1.0) * 0.3  # t50 = t0 exactly
    got = iso7401(t, swa, closed(t - t0))
    assert got["t50"] == pytest.approx(t0, abs=1e-9)
    assert got["t_peak"] == pytest.approx(math.pi / wd, abs=1e-4)
    assert got["overshoot"] == pytest.approx(math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2)), abs=1e-6)
    t90 = brentq(lambda tau: float(closed(np.array(tau))) - 0.9, 1e-6, math.pi / wd)
    assert got["t_response"] == pytest.approx(t90, abs=1e-6)


# ---------------------------------------------------------------------------------------
# the linear reference
# ---------------------------------------------------------------------------------------


DAMPING_LEAD = 0.1  # the plant's bound c |V_cx| / K (esp_cli/vehicle/plant.py docstring), restated


def carcass_damping(plant, speed: float, k_f: float, k_r: float) -> tuple[float, float]:
    """The carcass damping c (N s/m per tyre, front, rear) the plant applies at ``speed`` in
    straight running: the vehicle file's c, faded to 0.1 K / v where that is smaller (K the
    tyre's cornering stiffness, N/rad, at static load). Written from the plant's docstring."""
    return min(plant.p.damping_f, DAMPING_LEAD * k_f / speed), min(plant.p.damping_r, DAMPING_LEAD * k_r / speed)


def linear_model(vehicle, plant, speed: float, damping: tuple[float, float] | None = None) -> signal.StateSpace:
    """Linear single-track model with first-order tyre lag; input delta (rad, road wheel),
    outputs (r in rad/s, a_y in m/s^2). Small angles, classic signs (alpha > 0 gives F > 0, left).

    Per tyre of an axle (f, r): kinematic slip u_f = delta - beta - l_f r / v, u_r = -beta + l_r r / v;
    the tyre sees u - e F (lateral-force compliance steer, toe change -e F, the plant's
    convention); first-order relaxation sigma dalpha/dt + v alpha = v (u - e F) (Pacejka,
    Tyre and Vehicle Dynamics, 3rd ed. 2012, §7.2, sigma the relaxation length); side force
    F = K alpha + c sigma dalpha/dt (the plant's carcass damping c on the deflection rate,
    esp_cli/vehicle/plant.py docstring). Solving the two for the slip rate:

        dalpha/dt = v (u - (1 + e K) alpha) / (sigma (1 + e c v))

    Body (two tyres per axle): m v (dbeta/dt + r) = 2 F_f + 2 F_r, I_z dr/dt = 2 l_f F_f - 2 l_r F_r,
    a_y = (2 F_f + 2 F_r) / m. The tyre's K at static load comes from the axle stiffness of
    :func:`esp_cli.characteristics.single_track`, C = 2 K / (1 + K e), so K = C / (2 - C e);
    sigma is the plant's relaxation length at static load. In steady state alpha = u - e F and
    the model reduces to :class:`~esp_cli.vehicle.linear.SingleTrack`'s gains."""
    p = plant.p
    st = single_track(vehicle, plant)
    v = speed
    k_f = st.c_front / (2.0 - st.c_front * p.compliance_f)
    k_r = st.c_rear / (2.0 - st.c_rear * p.compliance_r)
    c_f, c_r = carcass_damping(plant, speed, k_f, k_r) if damping is None else damping
    axles = (
        (k_f, p.compliance_f, p.sigma_a_f, c_f, st.lf, 1.0),
        (k_r, p.compliance_r, p.sigma_a_r, c_r, -st.lr, 0.0),
    )
    # state x = (beta, r, alpha_f, alpha_r); each axle's slip rate and tyre force as rows over (x, delta)
    a = np.zeros((4, 4))
    b = np.zeros(4)
    force = []  # (row over x, coefficient of delta) of the force of one tyre
    for j, (k, e, sigma, c, arm, steered) in enumerate(axles):
        g = v / (sigma * (1.0 + e * c * v))
        rate = np.zeros(4)
        rate[0], rate[1], rate[2 + j] = -g, -g * arm / v, -g * (1.0 + e * k)
        rate_delta = g * steered
        a[2 + j], b[2 + j] = rate, rate_delta
        tyre = c * sigma * rate
        tyre[2 + j] += k
        force.append((tyre, c * sigma * rate_delta, arm))
    total = 2.0 * (force[0][0] + force[1][0])
    total_delta = 2.0 * (force[0][1] + force[1][1])
    a[0] = total / (st.mass * v)
    a[0, 1] -= 1.0
    b[0] = total_delta / (st.mass * v)
    a[1] = 2.0 * (force[0][2] * force[0][0] + force[1][2] * force[1][0]) / p.yaw_inertia
    b[1] = 2.0 * (force[0][2] * force[0][1] + force[1][2] * force[1][1]) / p.yaw_inertia
    c_out = np.vstack([[0.0, 1.0, 0.0, 0.0], total / st.mass])
    d_out = np.array([[0.0], [total_delta / st.mass]])
    return signal.StateSpace(a, b[:, None], c_out, d_out)


def test_linear_model_steady_state_is_the_single_track_gain(bmw):
    """The reference's DC gain r / delta equals SingleTrack.yaw_rate_gain (rel 1e-9): the lag,
    compliance and damping are wired so that they vanish in steady state."""
    vehicle, plant = bmw
    sys = linear_model(vehicle, plant, SPEED)
    gain = (sys.D - sys.C @ np.linalg.solve(sys.A, sys.B))[:, 0]
    st = single_track(vehicle, plant)
    assert gain[0] == pytest.approx(st.yaw_rate_gain(SPEED), rel=1e-9)
    assert gain[1] == pytest.approx(SPEED * st.yaw_rate_gain(SPEED), rel=1e-9)


# ---------------------------------------------------------------------------------------
# the plant
# ---------------------------------------------------------------------------------------


def holding_throttle(plant, speed: float) -> float:
    """The constant throttle at which the car, straight, is at ``speed`` again after 3 s (to 1e-7).

    A constant throttle rather than the speed controller: the PI controller starts with an
    empty integral and lets the speed sag by ~2 km/h and overshoot during the first 7 s, which
    moves a_y (v r) by several percent; at 1 m/s^2 the cornering drag then costs < 0.2 km/h."""
    x0 = initial_state(plant, speed)
    act = actuation_array(3000)

    def error(throttle: float) -> float:
        act[:, s.THROTTLE] = throttle
        rec, _, _ = simulate(plant, x0, act, DT, out_every=1000)
        return float(rec[-1, s.S_V] - speed)

    return brentq(error, 0.0, 1.0, xtol=1e-7)


def step_run(vehicle, plant, ay: float, speed: float = SPEED):
    """The plant's step steer to the SWA that gives ``ay`` on the linear single-track model:
    (t, SWA in rad, records at 1 ms)."""
    st = single_track(vehicle, plant)
    swa_final = ay / (speed * st.yaw_rate_gain(speed)) * plant.p.steer_ratio
    n = int(round(DURATION / DT))
    t = np.arange(n) * DT
    act = actuation_array(n)
    act[:, s.SWA] = swa_final * np.clip((t - START) / RAMP, 0.0, 1.0)
    act[:, s.THROTTLE] = holding_throttle(plant, speed)
    rec, _, status = simulate(plant, initial_state(plant, speed), act, DT)
    assert status == STATUS_OK
    assert np.all(np.isfinite(rec))
    assert_friction_ellipse(rec)
    return t, act[:, s.SWA], rec


@pytest.fixture(scope="module", params=VEHICLE_FILES, ids=[p.stem for p in VEHICLE_FILES])
def linear_run(request):
    vehicle, plant = load_vehicle(request.param)
    t, swa, rec = step_run(vehicle, plant, AY_LINEAR)
    delta = swa / plant.p.steer_ratio
    _, lin, _ = signal.lsim(linear_model(vehicle, plant, SPEED), delta, t)
    return request.param.stem, t, swa, rec, lin


# Measured agreement at 80 km/h, 1 m/s^2 (plant against reference): yaw-rate T_R -2.3 .. -0.5 %,
# overshoot +0.001 .. +0.003, a_y T_R -1.5 .. -0.9 %; the steady yaw rate 0.9-2.3 % below; T_P
# (BMW) -5.1 ms. Tolerances 1.3-2 x that (T_R 3 %). With the damping at every speed (the plant
# before issue 14) the BMW and the Escort are +4.6 / +4.7 % in T_R and fail; the Vanagon only
# +2.6 % (inside 3 %, and its T_P is not compared): on the Vanagon this step test no longer tells
# the two apart; the 1 Hz sine test below does (a review measured this with the fade switched off).
# The Escort and Vanagon (CommonRoad's tyre with
# its load terms, pac2002_chrono_sedan.tir; linear understeer gradient 0.36 / 0.14 deg/g) are
# overdamped at 80 km/h: the reference overshoots 0.04 % / 0.0 % (the plant 0.11 / 0.07 %), so
# its peak time is not defined (its maximum sits on the flat end of the record): T_P is
# compared only where the reference overshoots (PEAK_DEFINED). What remains: every car's tyre
# is nonlinear in load, and the lateral load transfer (even at 1 m/s^2) lowers the axle
# stiffness as the roll builds up, so the plant settles lower (hence the lower r_ss, a little
# more overshoot, and a shorter T_R: 90 % of a lower end value is reached earlier). With the load
# transfer removed (h_cg 0.02 m, roll centres on the ground; a diagnostic, not a test) T_R is
# +0.7 % (BMW), +1.6 % (Escort), +1.0 % (Vanagon) and r_ss within 0.3 % of the reference (the
# rolling resistance's yaw moment goes with it). On all cars the rolling resistance (0.012 F_z
# per wheel, larger on the outer wheels) gives a yaw moment against the turn (1.3-1.7 % of r_ss
# in bench/commonroad_crosscheck.py's 80 km/h step); the compliance steer uses the previous step's
# force (1 ms late); the speed drops ~0.13 km/h under the cornering drag; Ackermann toe. Against
# the lag alone (no damping in the reference) the BMW is within +0.0 .. +0.7 % in T_R and
# +2.6 .. +5.0 ms in T_P: at 80 km/h the faded damping (0.1 K / v, about 240 N s/m) is a small
# share. Before the damping faded with speed (2000 N s/m at every speed) the plant was 3.6-5.3 %
# slower than the lag alone in T_R and 45-62 ms later in T_P (the damping, through the
# compliance steer, lengthened the lag by 1 + e c v at 80 km/h).
TOL_T_RESPONSE = 0.03  # relative
TOL_T_PEAK = 0.012  # s
TOL_OVERSHOOT = 0.008  # absolute (0.8 % points)
PEAK_DEFINED = 0.005  # the reference's overshoot above which its peak time is defined (5 x the plant's 0.11 %)


def test_plant_yaw_response_matches_the_linear_model(linear_run):
    name, t, swa, rec, lin = linear_run
    plant, ref = iso7401(t, swa, rec[:, s.S_R]), iso7401(t, swa, lin[:, 0])
    assert plant["t_response"] == pytest.approx(ref["t_response"], rel=TOL_T_RESPONSE), name
    if ref["overshoot"] > PEAK_DEFINED:
        assert plant["t_peak"] == pytest.approx(ref["t_peak"], abs=TOL_T_PEAK), name
    assert plant["overshoot"] == pytest.approx(ref["overshoot"], abs=TOL_OVERSHOOT), name
    assert plant["steady"] == pytest.approx(ref["steady"], rel=0.025), name  # 0.9-2.2 % below, measured


def test_plant_lateral_acceleration_response_matches_the_linear_model(linear_run):
    name, t, swa, rec, lin = linear_run
    plant, ref = iso7401(t, swa, rec[:, s.S_AY]), iso7401(t, swa, lin[:, 1])
    assert plant["t_response"] == pytest.approx(ref["t_response"], rel=TOL_T_RESPONSE), name
    assert plant["steady"] == pytest.approx(AY_LINEAR, rel=0.03), name  # 1.0-2.3 % below, measured


def test_step_steer_metrics_agree_with_the_independent_evaluation(linear_run):
    """metrics.step_steer_metrics on the plant's 1 ms trace: response times to 1e-6 s (both
    interpolate linearly), the peak time to 1 ms (it takes the largest sample, this file the
    parabola's vertex), overshoot to 1e-5, TB = T_P |beta_ss| to 1 ms worth of T_P."""
    name, t, swa, rec, _ = linear_run
    ts = pd.DataFrame(
        {"t": t, "delta_sw": swa, "yaw_rate": rec[:, s.S_R], "ay": rec[:, s.S_AY], "beta": rec[:, s.S_BETA]}
    )
    got = step_steer_metrics(ts)
    yaw, ay = iso7401(t, swa, rec[:, s.S_R]), iso7401(t, swa, rec[:, s.S_AY])
    beta_ss = abs(float(rec[t >= t[-1] - STEADY_WINDOW, s.S_BETA].mean()))
    assert got["t_response_s"] == pytest.approx(yaw["t_response"], abs=1e-6), name
    assert got["t_peak_s"] == pytest.approx(yaw["t_peak"], abs=1e-3), name
    assert got["overshoot"] == pytest.approx(yaw["overshoot"], abs=1e-5), name
    assert got["ay_t_response_s"] == pytest.approx(ay["t_response"], abs=1e-6), name
    assert got["tb_factor"] == pytest.approx(yaw["t_peak"] * beta_ss, abs=1e-3 * beta_ss), name


# ---------------------------------------------------------------------------------------
# ISO 7401 sinusoidal input: the yaw-rate frequency response at 100 km/h
# ---------------------------------------------------------------------------------------

SINE_SPEED = 100 / 3.6  # m/s: above ~60 km/h an undamped-in-speed carcass damping cancels the tyre lag
SINE_FREQUENCIES = (0.5, 1.0)  # Hz
SINE_PERIODS = 4  # whole periods fitted, after one period faded in and one of settling
TOL_GAIN = 0.03  # relative
TOL_PHASE = 2.0  # deg


def sine_response(plant, frequency: float, swa_amplitude: float, throttle: float) -> tuple[complex, complex]:
    """The plant's steady sinusoidal yaw response r / delta (rad/s per rad of road-wheel angle)
    at ``frequency``, and the input's own phasor: least-squares fit of sin, cos and a constant
    over SINE_PERIODS whole periods, after a sin^2 fade-in of one period and one settling period."""
    w = 2.0 * math.pi * frequency
    period = 1.0 / frequency
    t_start = 0.5
    n = int(round((t_start + (2 + SINE_PERIODS) * period) / DT))
    t = np.arange(n) * DT
    tau = np.maximum(t - t_start, 0.0)
    envelope = np.where(tau < period, np.sin(0.5 * math.pi * tau / period) ** 2, 1.0)
    act = actuation_array(n)
    act[:, s.SWA] = swa_amplitude * envelope * np.sin(w * tau)
    act[:, s.THROTTLE] = throttle
    rec, _, status = simulate(plant, initial_state(plant, SINE_SPEED), act, DT)
    assert status == STATUS_OK
    fit = t >= t[-1] - SINE_PERIODS * period + 0.5 * DT
    basis = np.column_stack([np.sin(w * t[fit]), np.cos(w * t[fit]), np.ones(fit.sum())])

    def phasor(y: np.ndarray) -> complex:
        (a, b, _), *_ = np.linalg.lstsq(basis, y[fit], rcond=None)
        return complex(a, b)  # y = Im((a + j b) e^{j w t}) = a sin + b cos

    delta = phasor(act[:, s.SWA] / plant.p.steer_ratio)
    return phasor(rec[:, s.S_R]) / delta, delta


@pytest.fixture(scope="module", params=VEHICLE_FILES, ids=[p.stem for p in VEHICLE_FILES])
def sine_runs(request):
    vehicle, plant = load_vehicle(request.param)
    st = single_track(vehicle, plant)
    swa = AY_LINEAR / (SINE_SPEED * st.yaw_rate_gain(SINE_SPEED)) * plant.p.steer_ratio
    throttle = holding_throttle(plant, SINE_SPEED)
    got = {f: sine_response(plant, f, swa, throttle)[0] for f in SINE_FREQUENCIES}
    return request.param.stem, vehicle, plant, got


def _reference(vehicle, plant, frequency: float, damping) -> complex:
    """The linear model's r / delta at ``frequency``: C (j w I - A)^-1 B + D, solved directly
    (scipy's freqresp goes through a badly conditioned transfer-function form here)."""
    sys = linear_model(vehicle, plant, SINE_SPEED, damping=damping)
    jw = 2j * math.pi * frequency
    x = np.linalg.solve(jw * np.eye(sys.A.shape[0]) - sys.A, sys.B[:, 0])
    return complex(sys.C[0] @ x + sys.D[0, 0])


def test_plant_yaw_frequency_response_is_the_relaxation_models(sine_runs):
    """ISO 7401 sinusoidal input at 100 km/h, 0.5 and 1 Hz, a_y about 1 m/s^2: the plant's
    r / delta against the linear single-track model with first-order tyre lag and NO carcass
    damping (the relaxation model alone), gain within 3 %, phase within 2 deg. The same
    comparison against the model with the full 2000 N s/m damping at every speed (what the
    plant did before the damping faded with speed) must differ by more than the tolerance at
    1 Hz, or the test could not tell the two apart."""
    name, vehicle, plant, got = sine_runs
    for frequency, h in got.items():
        ref = _reference(vehicle, plant, frequency, damping=(0.0, 0.0))
        gain = abs(h) / abs(ref) - 1.0
        phase = math.degrees(np.angle(h / ref))
        print(f"{name} {frequency} Hz: gain {abs(h):.4f} 1/s, ref {abs(ref):.4f} ({gain:+.2%}), phase {phase:+.2f} deg")
        assert abs(gain) <= TOL_GAIN, (name, frequency, gain)
        assert abs(phase) <= TOL_PHASE, (name, frequency, phase)
    old = _reference(vehicle, plant, 1.0, damping=(plant.p.damping_f, plant.p.damping_r))
    lag = _reference(vehicle, plant, 1.0, damping=(0.0, 0.0))
    assert abs(abs(old) / abs(lag) - 1.0) > TOL_GAIN or abs(math.degrees(np.angle(old / lag))) > TOL_PHASE, name
