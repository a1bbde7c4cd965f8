"""Brake steer and aligning-moment compliance steer (:func:`esp_cli.vehicle.plant.compliance_steer`).

The BMW 530i (rear-wheel drive: its front wheels carry brake forces only) held at 80 km/h by the
speed controller, one front wheel braked through its ESP pressure slot (20 bar). References,
each independent of the plant's code:

- the toe the plant uses (published as the record's toe angle) against the formula
  delta_c = -e F_y - s c_x F_x with the forces the plant reported one step before (rel 1e-9);
- left/right symmetry: the right wheel braked gives the mirrored toe and yaw rate (rel 1e-9),
  both braked equally no yaw (|r| < 1e-9 rad/s);
- the yaw the brake steer adds against the linear single-track model's steady yaw gain
  r / delta = v / (l + K v^2), K = m / l (l_R / C_F - l_F / C_R), C_axle = 2 K_ya / (1 + K_ya e)
  (Gillespie, Fundamentals of Vehicle Dynamics, eq. 6-15), within 20 % (the toe input is
  one wheel's, the a_y is 0.2 m/s^2: the single-track linearisation and the load transfer of
  the braked wheel stay well inside that);
- the aligning moment against MF 6.1's published formula (Pacejka 2012, eq. 4.E31-4.E78 at
  zero camber), written out here from the .tir file (rel 1e-9), and the toe = M_z / k.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from esp_cli.bundled import bundled_dir
from esp_cli.cli import app
from esp_cli.simulate import actuation_array, simulate
from esp_cli.vehicle import signals as s
from esp_cli.vehicle.model import initial_state, load_vehicle
from esp_cli.vehicle.tir import read_tir
from esp_cli.vehicle.tyre import cornering_stiffness, mf_forces

BMW = bundled_dir("vehicles") / "bmw_530i_e60.yaml"
SPEED = 80.0 / 3.6
DT = 1e-3
C_X = math.radians(0.5) / 1e3  # 0.5 deg/kN brake steer, rad/N
P_BRAKE = 20.0  # bar


@pytest.fixture(scope="module")
def bmw():
    return load_vehicle(BMW)


def _with(plant, **fields):
    return plant._replace(p=plant.p._replace(**fields))


def _brake_run(plant, wheels=(0,), duration=2.0, swa=0.0):
    """Records every step of ``duration`` s at 80 km/h, ``wheels`` braked by 20 bar from 0.2 s."""
    n = int(round(duration / DT))
    act = actuation_array(n)
    act[:, s.SWA] = swa
    for i in wheels:
        act[200:, s.P_ESP + i] = P_BRAKE
    rec, state, _ = simulate(plant, initial_state(plant, SPEED), act, DT, target_speed=SPEED)
    assert len(rec) == n
    return rec, state


def test_brake_steer_toe_is_cx_fx(bmw):
    """delta_FL(t) = -e F_y(t - dt) - c_x F_x(t - dt) (left: s = +1), the rear's likewise with its
    drive force; the braked wheel toes out (steers left) by c_x |F_x|."""
    _, plant = bmw
    p = plant.p
    c_r = -0.3 * C_X  # toe-in under braking at the rear: the opposite sign exercised too
    rec, _ = _brake_run(_with(plant, brake_steer_f=C_X, brake_steer_r=c_r))
    side = np.array([1.0, -1.0, 1.0, -1.0])
    e = np.array([p.compliance_f] * 2 + [p.compliance_r] * 2)
    c = np.array([C_X, C_X, c_r, c_r])
    fx = rec[:-1, s.S_FX : s.S_FX + 4]
    fy = rec[:-1, s.S_FY : s.S_FY + 4]
    expected = -e * fy - side * c * fx
    got = rec[1:, s.S_DELTA : s.S_DELTA + 4]
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-15)
    # the brake force is a real one, and the toe change it causes is the designed one
    assert rec[-1, s.S_FX] < -1500.0
    brake_part = -C_X * rec[-2, s.S_FX]
    assert brake_part == pytest.approx(C_X * abs(rec[-2, s.S_FX]), rel=1e-12) and brake_part > 1.3e-2


def test_brake_steer_mirrors_left_to_right(bmw):
    """The right wheel braked: toe and yaw rate the mirror of the left's; both braked: no yaw."""
    _, plant = bmw
    steer = _with(plant, brake_steer_f=C_X)
    left, _ = _brake_run(steer, (0,))
    right, _ = _brake_run(steer, (1,))
    np.testing.assert_allclose(right[:, s.S_DELTA + 1], -left[:, s.S_DELTA], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(right[:, s.S_DELTA], -left[:, s.S_DELTA + 1], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(right[:, s.S_R], -left[:, s.S_R], rtol=1e-9, atol=1e-15)
    assert left[-1, s.S_R] > 0.01  # the left wheel braked yaws the car left
    both, _ = _brake_run(steer, (0, 1))
    np.testing.assert_allclose(both[:, s.S_DELTA], -both[:, s.S_DELTA + 1], rtol=1e-9, atol=1e-15)
    assert np.max(np.abs(both[:, s.S_R])) < 1e-9
    assert both[-1, s.S_DELTA] > 1.0e-2  # each braked wheel toes out, mirrored: no net steer


def test_brake_steer_yaw_against_single_track(bmw):
    """The yaw rate the brake steer adds to one-sided braking: the single-track model's steady
    gain times the axle's mean toe change (-c_x F_x,FL + c_x F_x,FR) / 2, within 20 %, and to
    the left (toe-out of the braked left wheel)."""
    vehicle, plant = bmw
    p = plant.p
    plain, _ = _brake_run(plant)
    steer, _ = _brake_run(_with(plant, brake_steer_f=C_X))
    window = slice(-300, None)  # the last 0.3 s, 1.5 s after the brake applied
    extra_r = np.mean(steer[window, s.S_R] - plain[window, s.S_R])
    toe_in = np.mean(-C_X * steer[window, s.S_FX] + C_X * steer[window, s.S_FX + 1]) / 2.0
    k_f = cornering_stiffness(plant.tyre_f, p.fz_static_f)
    k_r = cornering_stiffness(plant.tyre_r, p.fz_static_r)
    c_f = 2.0 * k_f / (1.0 + k_f * vehicle.steering.compliance_front)
    c_r = 2.0 * k_r / (1.0 + k_r * vehicle.steering.compliance_rear)
    g = vehicle.geometry
    l, lf, lr = g.wheelbase, g.cg_to_front_axle, g.cg_to_rear_axle
    k_us = vehicle.masses.mass / l * (lr / c_f - lf / c_r)
    v = float(np.mean(steer[window, s.S_VX]))
    estimate = v * toe_in / (l + k_us * v * v)
    assert toe_in > 5e-3 and extra_r > 0.0
    assert extra_r == pytest.approx(estimate, rel=0.2), (extra_r, estimate)


def _mz_mf61(tir: dict, lfzo: float, fz, kappa, alpha, fx, fy, side) -> float:
    """MF 6.1 aligning moment, zero camber, V_cx > 0 (Pacejka 2012 eq. 4.E31-4.E78), from the
    .tir values; written from the book's equations, independent of the plant's code."""
    q = lambda k, d=0.0: float(tir.get(k, d))  # noqa: E731
    fz0 = q("FNOMIN") * lfzo
    r0 = q("UNLOADED_RADIUS")
    a = side * alpha
    fy = side * fy
    dfz = fz / fz0 - 1.0
    lky, lmuy = q("LKY", 1.0), q("LMUY", 1.0)
    # the force model's K_ya, B_y C_y, S_Hy, S_Vy, K_xk at zero camber and the nominal pressure
    kya = q("PKY1") * fz0 * math.sin(q("PKY4", 2.0) * math.atan(fz / (q("PKY2") * fz0))) * lky
    muy = (q("PDY1") + q("PDY2") * dfz) * lmuy
    cy = q("PCY1") * q("LCY", 1.0)
    by = kya / (cy * muy * fz)
    shy = (q("PHY1") + q("PHY2") * dfz) * q("LHY", 1.0)
    svy = fz * (q("PVY1") + q("PVY2") * dfz) * q("LVY", 1.0) * (10.0 * lmuy / (1.0 + 9.0 * lmuy))
    kxk = fz * (q("PKX1") + q("PKX2") * dfz) * math.exp(q("PKX3") * dfz) * q("LKX", 1.0)
    # pneumatic trail (eq. 4.E35-4.E43, 4.E77)
    at = a + q("QHZ1") + q("QHZ2") * dfz
    at_eq = math.copysign(math.hypot(at, kxk / kya * kappa), at)
    bt = (q("QBZ1") + q("QBZ2") * dfz + q("QBZ3") * dfz**2) * lky / lmuy
    ct = q("QCZ1")
    dt = fz * (r0 / fz0) * (q("QDZ1") + q("QDZ2") * dfz) * q("LTR", 1.0)
    et = (q("QEZ1") + q("QEZ2") * dfz + q("QEZ3") * dfz**2) * (1 + q("QEZ4") * 2 / math.pi * math.atan(bt * ct * at))
    et = min(et, 1.0)
    cos_a = math.cos(math.atan(a))
    x = bt * at_eq
    t = dt * math.cos(ct * math.atan(x - et * (x - math.atan(x)))) * cos_a
    # residual moment (eq. 4.E44-4.E48, 4.E78)
    ar = a + shy + svy / kya
    ar_eq = math.copysign(math.hypot(ar, kxk / kya * kappa), ar)
    br = q("QBZ9") * lky / lmuy + q("QBZ10") * by * cy
    dr = fz * r0 * (q("QDZ6") + q("QDZ7") * dfz) * q("LRES", 1.0) * lmuy * cos_a
    mzr = dr * math.cos(math.atan(br * ar_eq))
    s_arm = r0 * (q("SSZ1") + q("SSZ2") * fy / fz0) * q("LS", 1.0)
    return side * (-t * fy + mzr + s_arm * fx)


def test_aligning_compliance_toe_is_mz_over_k(bmw):
    """Steady left corner (30 deg steering-wheel angle, 80 km/h): the plant's M_z of each wheel
    equals MF 6.1's at its slips and forces (rel 1e-9), and the next step's toe adds M_z / k;
    the front moments turn the wheels out of the corner (understeer)."""
    vehicle, plant = bmw
    p = plant.p
    stiffness = 2.0e4  # N m/rad
    steer = _with(plant, align_comp_f=1.0 / stiffness, align_comp_r=1.0 / stiffness)
    swa = math.radians(30.0)
    n = 2500
    act = actuation_array(n + 2)
    act[:, s.SWA] = swa
    state = initial_state(steer, SPEED)
    _, state_a, _ = simulate(steer, state, act[:n], DT, target_speed=SPEED)
    rec_b, state_b, _ = simulate(steer, state_a, act[n : n + 1], DT, target_speed=SPEED)
    rec_c, _, _ = simulate(steer, state_b, act[n + 1 :], DT, target_speed=SPEED)
    # the property file with the vehicle's scaling factors over it (the BMW sets LMUY)
    tir = {**read_tir(BMW.parent / vehicle.tyres.front.file), **vehicle.tyres.front.scaling}
    assert vehicle.tyres.front == vehicle.tyres.rear
    lfzo = float(tir.get("LFZO", 1.0))
    assert vehicle.tyres.front.inflation_pressure * 1e5 == pytest.approx(tir["NOMPRES"])  # dpi = 0 in the reference
    side = (1.0, -1.0, 1.0, -1.0)
    mz = []
    for i in range(4):
        # M_z takes the Magic Formula forces at the step's slips, without the carcass damping's
        # share (which reacts to this step's toe: fed back through the lagged compliance it chattered)
        fz, kappa, alpha = rec_b[0, s.S_FZ + i], state_a[s.KAPPA + i], state_a[s.ALPHA + i]
        tyre, mu_nominal = (steer.tyre_f, p.mu_nominal_f) if i < 2 else (steer.tyre_r, p.mu_nominal_r)
        forces = mf_forces(tyre, fz, kappa, alpha, 1.0 / mu_nominal, side[i], False)
        assert forces.fy == pytest.approx(rec_b[0, s.S_FY + i], rel=2e-3)  # the damping share is small here
        ref = _mz_mf61(tir, lfzo, fz, kappa, alpha, forces.fx, forces.fy, side[i])
        # M_z is a difference of terms of the order F_z R0: rel 1e-9 of that scale (the plant's
        # atan is within 2 ulp of libm, its divisions carry a 1e-9 guard)
        scale = rec_b[0, s.S_FZ + i] * tir["UNLOADED_RADIUS"]
        assert state_b[s.MZ_PREV + i] == pytest.approx(ref, rel=1e-9, abs=1e-9 * scale), i
        mz.append(ref)
    assert mz[0] < -10.0 and mz[1] < -10.0  # F_y > 0 in a left turn, M_z < 0: the wheels turn right
    # the next step's toe: kinematic (Ackermann) + compliance from the forces and moments above
    t = math.tan(swa / p.steer_ratio)
    half = 0.5 * p.ackermann * p.track_f * t
    kin = (math.atan(p.wheelbase * t / (p.wheelbase - half)), math.atan(p.wheelbase * t / (p.wheelbase + half)), 0, 0)
    e = (p.compliance_f,) * 2 + (p.compliance_r,) * 2
    for i in range(4):
        expected = kin[i] - e[i] * rec_b[0, s.S_FY + i] + mz[i] / stiffness
        assert rec_c[0, s.S_DELTA + i] == pytest.approx(expected, rel=1e-9), i
    assert state_b[s.MZ_PREV] / stiffness < -5e-4  # the aligning steer is a real one


def _write(tmp_path: Path, **steering) -> Path:
    data = yaml.safe_load(BMW.read_text())
    data["steering"].update(steering)
    data["tyres"]["front"]["file"]["value"] = str(BMW.parent / data["tyres"]["front"]["file"]["value"])
    data["tyres"]["rear"] = data["tyres"]["front"]
    path = tmp_path / "car.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def test_zero_defaults_reproduce_the_bundled_car(bmw, tmp_path):
    """The bundled cars have neither brake nor aligning steer; fields written as 0 / omitted
    give the bundled car's records bit for bit under one-sided braking."""
    for car in sorted(bundled_dir("vehicles").glob("*.yaml")):
        p = load_vehicle(car)[1].p
        assert (p.brake_steer_f, p.brake_steer_r, p.align_comp_f, p.align_comp_r) == (0.0, 0.0, 0.0, 0.0), car
    _, plant = bmw
    _, explicit = load_vehicle(_write(tmp_path, brake_steer_front="0 deg/kN", brake_steer_rear=0.0))
    a, _ = _brake_run(plant, duration=0.5)
    b, _ = _brake_run(explicit, duration=0.5)
    np.testing.assert_array_equal(a, b)


def test_brake_steer_read_in_deg_per_kn(tmp_path):
    _, plant = load_vehicle(_write(tmp_path, brake_steer_front="0.5 deg/kN", aligning_stiffness_rear="500 N m/deg"))
    assert plant.p.brake_steer_f == pytest.approx(C_X, rel=1e-15)
    assert plant.p.align_comp_r == pytest.approx(math.radians(1.0) / 500.0, rel=1e-15)


@pytest.mark.parametrize(
    ("field", "value"),
    [("brake_steer_front", "6 deg/kN"), ("brake_steer_rear", -2e-4), ("aligning_stiffness_front", "1000 N m/rad")],
)
def test_out_of_range_is_exit_2_with_file_field_and_line(tmp_path, field, value):
    from typer.testing import CliRunner

    path = _write(tmp_path, **{field: value})
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    line = next(k for k, text in enumerate(path.read_text().splitlines(), start=1) if text.strip().startswith(field))
    assert f"{path}" in result.output and f"steering.{field}" in result.output, result.output
    assert f"line {line}" in result.output, result.output


def test_aligning_steer_needs_the_trail_coefficients(tmp_path):
    """A tyre file without QDZ1 is refused once the aligning moment steers: file, key, exit 2."""
    from typer.testing import CliRunner

    source = BMW.parent / yaml.safe_load(BMW.read_text())["tyres"]["front"]["file"]["value"]
    tir = tmp_path / "tyre.tir"
    tir.write_text("".join(line for line in source.read_text().splitlines(True) if not line.startswith("QDZ1 ")))
    path = _write(tmp_path, aligning_stiffness_front="2e4 N m/rad")
    data = yaml.safe_load(path.read_text())
    data["tyres"]["front"]["file"]["value"] = "tyre.tir"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 2 and "tyre.tir" in result.output and "QDZ1" in result.output, result.output


def test_the_aligning_steer_does_not_chatter_at_speed(bmw):
    """The softest aligning steer the schema allows (5000 N m/rad) at 250 km/h straight ahead: the toe
    settles (it alternated by 0.07 rad from step to step while M_z took the damped force)."""
    _, plant = bmw
    soft = _with(plant, align_comp_f=1.0 / 5e3, align_comp_r=1.0 / 5e3)
    speed = 250 / 3.6
    rec, _, status = simulate(soft, initial_state(soft, speed), actuation_array(3000), DT, target_speed=speed)
    assert status == 0
    assert np.abs(np.diff(rec[-200:, s.S_DELTA])).max() < 1e-6


def test_a_side_force_compliance_that_would_chatter_is_refused_and_one_below_the_bound_settles(bmw, tmp_path):
    """Loop gain e c_y v >= 1 at 70 m/s (the schema's fastest maneuver), c_y the lateral carcass
    damping faded to 0.1 K / v at speed (plant.py): the toe would alternate from step to step.
    On the BMW's tyre (K = 53.7 kN/rad) the schema's largest compliance, 1e-4 rad/N, gives 0.54;
    with the tyre's cornering stiffness four times (LKY = 4) it gives 2.1, and esp check refuses it
    naming the field. Simulated straight (the plant built directly, past the schema's range): at 0.9
    of the bound the toe settles at 70 m/s; at 3 times it alternates at 40 m/s (measured: settled
    at gain 1.07; at 2.7 the toe swings by several rad from step to step at 20 and 40 m/s)."""
    from typer.testing import CliRunner

    from esp_cli.vehicle.model import MAX_SPEED_MPS
    from esp_cli.vehicle.tyre import cornering_stiffness

    _, plant = bmw
    path = _write(tmp_path, compliance_front="1e-4 rad/N")
    data = yaml.safe_load(path.read_text())
    data["tyres"]["front"]["scaling"] = {"LKY": 4.0}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 2 and "steering.compliance_front" in result.output, result.output
    assert "alternate from step to step from 18 km/h" in result.output, result.output
    k = cornering_stiffness(plant.tyre_f, plant.p.fz_static_f)
    assert k == pytest.approx(53.7e3, rel=0.01)
    loop = min(plant.p.damping_f * MAX_SPEED_MPS, 0.1 * k)  # the faded damping's c_y v, restated
    near = _with(plant, compliance_f=0.9 / loop)
    rec, _, status = simulate(near, initial_state(near, MAX_SPEED_MPS), actuation_array(3000), DT,
                              target_speed=MAX_SPEED_MPS)  # fmt: skip
    assert status == 0 and np.abs(np.diff(rec[-200:, s.S_DELTA])).max() < 1e-6
    over = _with(plant, compliance_f=3.0 / loop)  # what the check keeps out
    rec, _, _ = simulate(over, initial_state(over, 40.0), actuation_array(3000), DT, target_speed=40.0)
    assert np.abs(np.diff(rec[-200:, s.S_DELTA])).max() > 1e-2


def test_a_compliance_that_would_chatter_on_the_low_speed_damping_is_refused(bmw, tmp_path):
    """Below 2 m/s the low-speed damping adds to the carcass damping unfaded: 1e-4 rad/N (the schema's
    largest) with low_speed_damping 30 000 N s/m gives e c v up to ~2.2 near 1.2 m/s, where the toe
    swings by 0.7 rad from step to step (measured by a review, status ok); esp check refuses it."""
    from typer.testing import CliRunner

    path = _write(tmp_path, compliance_front="1e-4 rad/N")
    data = yaml.safe_load(path.read_text())
    data["tyres"]["front"]["low_speed_damping"] = {"value": "30000 N s/m", "source": "test"}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    result = CliRunner().invoke(app, ["check", str(path)])
    assert result.exit_code == 2 and "steering.compliance_front" in result.output, result.output
    assert "below 2 m/s" in result.output, result.output
    _, plant = bmw
    soft = _with(plant, compliance_f=1e-4, low_damping_f=30000.0)
    rec, _, _ = simulate(soft, initial_state(soft, 1.2), actuation_array(2000), DT, target_speed=1.2)
    assert np.abs(np.diff(rec[-200:, s.S_DELTA])).max() > 0.1
