"""The plant: a two-track vehicle model with roll, wheel spin, MF tyres, brakes, ABS.

One step of ``plant_step`` advances the state by ``dt`` (1 ms or finer) with
semi-implicit (symplectic) Euler: forces at t, velocities to t + dt, positions from
the new velocities; slip relaxation and wheel spin use implicit updates for their
stiff terms. It is a pure function of (state, actuation, vehicle, road) apart from
writing its results into the arrays it is handed.

Chassis (body frame at the CoG, ISO 8855, Milliken & Milliken ch. 5):

    m (dv_x/dt - r v_y) = sum F_x,i - F_aero        F_aero = 1/2 rho c_d A v_x |v_x|
    m (dv_y/dt + r v_x) = sum F_y,i
    J_z dr/dt           = sum (x_i F_y,i - y_i F_x,i) + M_ext

with the tyre forces rotated by the toe angles into the body frame. Roll of the
sprung mass m_s about the roll axis (arm h' = h_s - h_roll_axis):

    (I_xx + m_s h'^2) d2phi/dt2 = m_s h' (a_y + g phi) - (c_F + c_R) phi - (d_F + d_R) dphi/dt

Steering: toe angles from the steering-wheel angle (:mod:`.steering`) plus a
lateral-force compliance steer, delta_c,i = -e_axle F_y,i, with the side force of the
previous step (the lag breaks the algebraic loop; its gain C_alpha e is well below 1).

Vertical loads: static share plus longitudinal transfer m a_x* h / l (a_x* lagged by
the pitch time constant) and per axle lateral transfer

    dF_z,axle = [c phi + d dphi/dt + m_s (l_other / l) h_rc a_y* + m_u R_e a_y*] / T

(elastic share through the lagged roll, geometric share through a_y* lagged by a short
time constant); the right wheels gain load when a_y > 0. Loads are clipped at zero
(wheel lift).

Wheels: J_w d(omega)/dt = T_drive - R_e F_x - T_B sign(omega) - f_R F_z R_e s(omega), with
s(omega) = clip(omega R_e / 0.1 m/s, -1, 1) a rolling-resistance sign smoothed at rest; the brake
acting as a Coulomb friction torque that can hold a wheel at rest. Driven wheels with
the clutch engaged spin in a mean mode of inertia 2 J_w + J_e i^2 and a difference
mode of inertia 2 J_w (open differential).

Slip relaxation (Pacejka 2012 §7.2, first-order contact model), per wheel with the
contact-point velocities V_cx, V_cy in the wheel frame and V_sx = V_cx - omega R_e:

    sigma_k dk/dt + |V_cx| k = -V_sx        sigma_a da/dt + |V_cx| a = V_cy

so k -> -V_sx / |V_cx| and a -> V_cy / |V_cx| once rolling, and both stay bounded at
standstill, where the tyre acts as a spring of stiffness C / sigma. A carcass damping
c acts on the deflection rate u' = sigma dk/dt (resp. sigma da/dt), F = F_MF(k) +
c u', bounded by the peak force: it damps the wheel-spin/tyre mode, lightly damped by
|V_cx| / sigma alone at low speed, and keeps a car at rest from rocking on its tyres
(at rest it reduces to a damper c V_sx). Below 2 m/s a low-speed damping c_low
(1 + cos(pi |V_cx| / 2 m/s)) / 2 adds to c (as MF-Tyre does below VXLOW), so that a car
braked to rest settles instead of rocking on its tyre springs. Below 2 m/s
the slip states are bounded by |k| <= D_x / K_x and |a| <= D_y / K_y (the deflection at
which the contact patch slides), widening linearly to the full range at 2 m/s, so that
a wheel that locked while sliding keeps no unphysical deflection at rest. Relaxation
lengths are the MF 6.1 values at the static load.

Not modelled (known simplifications): the inertial coupling of roll into the lateral and
yaw equations, pitch and heave dynamics (longitudinal transfer is a first-order lag),
suspension kinematics (roll steer, camber), aligning torque and steering-system
dynamics (the steering-wheel angle is imposed), tyre vertical dynamics, aerodynamic lift,
the differential's inertia. Gear shifts are instantaneous.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ..jit import hot
from . import signals as s
from .brakes import abs_update, hydraulics_update
from .powertrain import driveline, select_gear
from .road import friction_at
from .steering import toe_tangents
from .trig import atan, cos_sin
from .tyre import MFTyre, ellipse_clamp, mf_forces, peak_slip

GRAVITY = 9.81
LOW_SLIP = 0.005  # braking slip below which the ABS needs no peak-slip estimate
SETTLE_SPEED = 2.0  # m/s, below which the tyre deflection is bounded by friction
DIVERGED_SPEED = 150.0  # m/s; faster is a numerical runaway, not a car


class PlantParams(NamedTuple):
    """Read-only vehicle figures in SI units, as compiled code needs them."""

    mass: float
    yaw_inertia: float
    roll_inertia_axis: float  # I_xx + m_s h'^2
    sprung_mass: float
    roll_arm: float  # h'
    cg_height: float
    lf: float
    lr: float
    wheelbase: float
    track_f: float
    track_r: float
    rc_height_f: float
    rc_height_r: float
    unsprung_f: float
    unsprung_r: float
    roll_stiff_f: float
    roll_stiff_r: float
    roll_damp_f: float
    roll_damp_r: float
    tau_pitch: float
    tau_lat: float
    steer_ratio: float
    ackermann: float
    max_swa: float
    compliance_f: float  # rad/N, toe change = -compliance * F_y
    compliance_r: float
    re_f: float
    re_r: float
    iw_f: float
    iw_r: float
    mu_nominal_f: float
    mu_nominal_r: float
    sigma_k_f: float
    sigma_a_f: float
    sigma_k_r: float
    sigma_a_r: float
    damping_f: float
    damping_r: float
    low_damping_f: float  # extra contact damping at standstill, fading out by SETTLE_SPEED
    low_damping_r: float
    fz_static_f: float  # per wheel
    fz_static_r: float
    brake_gain_f: float
    brake_gain_r: float
    p_max: float
    tau_brake: float
    build_rate: float
    release_rate: float
    rear_ratio: float
    abs_enabled: float
    abs_min_speed: float
    abs_dump_ratio: float
    abs_reapply_ratio: float
    abs_dump_fraction: float
    abs_reapply_rate: float
    driven_front: float  # 1 front-wheel drive, 0 rear-wheel drive
    idle_speed: float
    max_engine_speed: float
    engine_inertia: float
    final_drive: float
    efficiency: float
    upshift: float
    downshift: float
    drag_factor: float  # 1/2 rho c_d A, N s^2/m^2
    rolling_resistance: float


class Plant(NamedTuple):
    """Everything the compiled step needs to know about one vehicle: tuples only, no arrays
    (an array here would be reference counted on every step, see :mod:`.powertrain`)."""

    p: PlantParams
    tyre_f: MFTyre
    tyre_r: MFTyre
    full_load: tuple  # MAX_MAP_ROWS (engine speed rad/s, torque N m) rows, the last repeated
    drag: tuple  # the same for the drag torque
    gears: tuple  # MAX_GEARS ratios, 0.0 past the top gear


@hot
def sign(x: float) -> float:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


@hot
def rolling_torque(f_r: float, fz: float, re: float, omega: float) -> float:
    """Rolling-resistance torque f_R F_z R_e, its sign smoothed over |omega R_e| < 0.1 m/s."""
    return f_r * fz * re * min(max(omega * re * 10.0, -1.0), 1.0)


@hot
def friction_step(omega: float, d_free: float, d_brake: float) -> float:
    """Wheel speed after a step: free change ``d_free``, then a Coulomb brake of at most
    ``d_brake`` (>= 0) that may stop the wheel but never reverses it."""
    w = omega + d_free
    if abs(w) <= d_brake:
        return 0.0
    return w - math.copysign(d_brake, w)


@hot(inline=True)
def plant_step(state, act, plant, mu_default, patches, dt, sensor, publish=True):
    """Advance ``state`` in place by ``dt``; write the sensor record at time t into ``sensor``.

    ``publish=False`` skips the record's pure outputs that cost trigonometry (front toe
    angles, beta, v) on steps where nobody reads them; every other slot is written."""
    p = plant.p
    inv_dt = 1.0 / dt
    vx = state[s.VX]
    vy = state[s.VY]
    r = state[s.R]
    psi = state[s.PSI]
    phi = state[s.PHI]
    phid = state[s.PHI_DOT]
    cpsi = math.cos(psi)
    spsi = math.sin(psi)

    swa = min(max(act[s.SWA], -p.max_swa), p.max_swa)
    tan_fl, tan_fr = toe_tangents(swa, p.steer_ratio, p.ackermann, p.wheelbase, p.track_f)

    # vertical loads ------------------------------------------------------
    dfz_long = p.mass * state[s.AX_LT] * p.cg_height / p.wheelbase
    ay_lt = state[s.AY_LT]
    dfz_f = (
        p.roll_stiff_f * phi + p.roll_damp_f * phid
        + (p.sprung_mass * p.lr / p.wheelbase * p.rc_height_f + p.unsprung_f * p.re_f) * ay_lt
    ) / p.track_f  # fmt: skip
    dfz_r = (
        p.roll_stiff_r * phi + p.roll_damp_r * phid
        + (p.sprung_mass * p.lf / p.wheelbase * p.rc_height_r + p.unsprung_r * p.re_r) * ay_lt
    ) / p.track_r  # fmt: skip

    fx_b_sum = 0.0
    fy_b_sum = 0.0
    mz = 0.0
    for i in range(4):
        front = i < 2
        left = i % 2 == 0
        side = 1.0 if left else -1.0
        if front:
            xi = p.lf
            yi = 0.5 * p.track_f * side
            # kinematic toe from its tangent, then the compliance angle added exactly
            tk = tan_fl if left else tan_fr
            ck = 1.0 / math.sqrt(1.0 + tk * tk)
            sk = tk * ck
            comp = -p.compliance_f * state[s.FY_PREV + i]
            cc, sc = cos_sin(comp)
            cd = ck * cc - sk * sc
            sd = sk * cc + ck * sc
            delta = (atan(tk) + comp) if publish else 0.0
            fz = p.fz_static_f - 0.5 * dfz_long - side * dfz_f
            re = p.re_f
            sig_k = p.sigma_k_f
            sig_a = p.sigma_a_f
            damping = p.damping_f
            low_damping = p.low_damping_f
            lam_mu_nom = p.mu_nominal_f
        else:
            xi = -p.lr
            yi = 0.5 * p.track_r * side
            delta = -p.compliance_r * state[s.FY_PREV + i]
            cd, sd = cos_sin(delta)
            fz = p.fz_static_r + 0.5 * dfz_long - side * dfz_r
            re = p.re_r
            sig_k = p.sigma_k_r
            sig_a = p.sigma_a_r
            damping = p.damping_r
            low_damping = p.low_damping_r
            lam_mu_nom = p.mu_nominal_r
        fz = max(fz, 0.0)

        # road friction under the contact point
        gx = state[s.X] + xi * cpsi - yi * spsi
        gy = state[s.Y] + xi * spsi + yi * cpsi
        mu = friction_at(mu_default, patches, gx, gy)

        # contact-point velocities in the wheel frame
        vxi = vx - r * yi
        vyi = vy + r * xi
        vcx = vxi * cd + vyi * sd
        vcy = -vxi * sd + vyi * cd
        omega = state[s.OMEGA + i]
        vsx = vcx - omega * re

        kappa = state[s.KAPPA + i]
        alpha = state[s.ALPHA + i]
        # each axle's coefficients passed straight from the plant tuple: no struct copy
        if front:
            fx, fy, fx_peak, fmax, k_lin, a_lin = mf_forces(
                plant.tyre_f, fz, kappa, alpha, mu / lam_mu_nom, side, False
            )
        else:
            fx, fy, fx_peak, fmax, k_lin, a_lin = mf_forces(
                plant.tyre_r, fz, kappa, alpha, mu / lam_mu_nom, side, False
            )
        speed = abs(vcx)
        # relaxation: implicit in the |V_cx| decay, explicit in the slip velocity. Near
        # standstill the slip state is a contact-patch deflection u = sigma k, which
        # friction bounds to where the linear force reaches the peak; the bound widens
        # to the full slip range by SETTLE_SPEED.
        blend = min(speed * (1.0 / SETTLE_SPEED), 1.0)
        if blend < 1.0:
            damping += low_damping * 0.5 * (1.0 + math.cos(math.pi * blend))
        dts_k = dt / sig_k
        dts_a = dt / sig_a
        k_cap = k_lin + blend * (1.5 - k_lin)
        a_cap = a_lin + blend * (1.5 - a_lin)
        kappa_new = min(max((kappa - dts_k * vsx) / (1.0 + dts_k * speed), -k_cap), k_cap)
        alpha_new = min(max((alpha + dts_a * vcy) / (1.0 + dts_a * speed), -a_cap), a_cap)
        state[s.KAPPA + i] = kappa_new
        state[s.ALPHA + i] = alpha_new
        # carcass damping on the deflection rate u' = sigma d(slip)/dt, within the peak force
        # (the old slip taken to the new bound, so a shrinking bound is not a deflection rate)
        kappa_rate = (kappa_new - min(max(kappa, -k_cap), k_cap)) * inv_dt
        alpha_rate = (alpha_new - min(max(alpha, -a_cap), a_cap)) * inv_dt
        fx = min(max(fx + damping * sig_k * kappa_rate, -fx_peak), fx_peak)
        fy_damp = damping * sig_a * alpha_rate
        fy = min(max(fy - fy_damp, -fmax), fmax)  # F_y ~ -C alpha in ISO signs
        fx, fy = ellipse_clamp(fx, fy, fx_peak, fmax)  # the tyre's bound, after the damping

        state[s.FY_PREV + i] = fy
        fxb = fx * cd - fy * sd
        fyb = fx * sd + fy * cd
        fx_b_sum += fxb
        fy_b_sum += fyb
        mz += xi * fyb - yi * fxb

        if publish:
            sensor[s.S_DELTA + i] = delta
        sensor[s.S_FZ + i] = fz
        sensor[s.S_FMAX + i] = fmax
        sensor[s.S_FXMAX + i] = fx_peak
        sensor[s.S_FX + i] = fx
        sensor[s.S_FY + i] = fy
        sensor[s.S_OMEGA + i] = omega
        sensor[s.S_MU + i] = mu
        slip_den = max(speed, 0.1)
        brake_slip = vsx / slip_den
        sensor[s.S_SLIP + i] = -brake_slip
        sensor[s.S_P + i] = state[s.P_WHEEL + i]
        sensor[s.S_ABS + i] = 1.0 if state[s.ABS_MODE + i] != 0.0 else 0.0

        # ABS and hydraulics (the pressure acts on the wheel from the next step)
        p_driver = act[s.P_DRIVER] * (1.0 if front else p.rear_ratio)
        p_command = min(max(p_driver, act[s.P_ESP + i], 0.0), p.p_max)
        slip_rate = (brake_slip - state[s.SLIP_PREV + i]) * inv_dt
        state[s.SLIP_PREV + i] = brake_slip
        # the tyre's peak slip only matters to the ABS once the wheel slips noticeably: the
        # bundled tyre peaks beyond 0.006 even at mu = 0.05, so below LOW_SLIP the ABS builds
        # or holds either way
        # It depends on load and friction only: cached, and found again once the load has
        # moved by 1 % or the friction changed (the peak slip then moves by well under 1 %).
        s_peak = 0.1
        if p_command > 0.0 and p.abs_enabled > 0.5 and brake_slip > LOW_SLIP:
            lam = mu / lam_mu_nom
            if abs(fz - state[s.PEAK_FZ + i]) > 0.01 * fz or lam != state[s.PEAK_MU + i]:
                if front:
                    state[s.PEAK_SLIP + i] = peak_slip(plant.tyre_f, fz, lam)
                else:
                    state[s.PEAK_SLIP + i] = peak_slip(plant.tyre_r, fz, lam)
                state[s.PEAK_FZ + i] = fz
                state[s.PEAK_MU + i] = lam
            s_peak = state[s.PEAK_SLIP + i]
        mode, ceiling = abs_update(
            state[s.ABS_MODE + i], state[s.P_ABS + i], p_command, state[s.P_WHEEL + i],
            brake_slip, slip_rate, s_peak, speed, p.abs_enabled, p.abs_min_speed,
            p.abs_dump_ratio, p.abs_reapply_ratio, p.abs_dump_fraction, p.abs_reapply_rate, dt,
        )  # fmt: skip
        state[s.ABS_MODE + i] = mode
        state[s.P_ABS + i] = ceiling
        target = p_command if mode == 0.0 else min(p_command, ceiling)
        state[s.P_WHEEL + i] = hydraulics_update(
            state[s.P_WHEEL + i], target, p.tau_brake, p.build_rate, p.release_rate, p.p_max, dt
        )

    # chassis accelerations -----------------------------------------------
    f_aero = p.drag_factor * vx * abs(vx)
    ax = (fx_b_sum - f_aero) / p.mass
    ay = fy_b_sum / p.mass
    mz += act[s.M_EXT]

    # powertrain and wheel spin -------------------------------------------
    gear = int(state[s.GEAR])
    d0 = 0 if p.driven_front > 0.5 else 2
    omega_axle = 0.5 * (state[s.OMEGA + d0] + state[s.OMEGA + d0 + 1])
    t_axle, j_engine, t_engine, omega_engine = driveline(
        act[s.THROTTLE], act[s.CLUTCH], act[s.TORQUE_LIMIT], omega_axle, gear, plant.gears,
        p.final_drive, p.efficiency, p.idle_speed, p.max_engine_speed, p.engine_inertia,
        plant.full_load, plant.drag,
    )  # fmt: skip
    coupled = j_engine > 0.0  # driven pair locked to the engine through the clutch
    for i in range(4):
        front = i < 2
        re = p.re_f if front else p.re_r
        iw = p.iw_f if front else p.iw_r
        driven = i == d0 or i == d0 + 1
        if coupled and driven:
            continue  # the pair's mean and difference modes below
        t_net = -sensor[s.S_FX + i] * re - rolling_torque(
            p.rolling_resistance, sensor[s.S_FZ + i], re, state[s.OMEGA + i]
        )
        if driven:
            t_net += 0.5 * t_axle
        t_brake = (p.brake_gain_f if front else p.brake_gain_r) * sensor[s.S_P + i]
        state[s.OMEGA + i] = friction_step(state[s.OMEGA + i], dt * t_net / iw, dt * t_brake / iw)
    if coupled:
        re = p.re_f if d0 == 0 else p.re_r
        iw = p.iw_f if d0 == 0 else p.iw_r
        gain = p.brake_gain_f if d0 == 0 else p.brake_gain_r
        om_l = state[s.OMEGA + d0]
        om_r = state[s.OMEGA + d0 + 1]
        t_l = -sensor[s.S_FX + d0] * re - rolling_torque(p.rolling_resistance, sensor[s.S_FZ + d0], re, om_l)
        t_r = -sensor[s.S_FX + d0 + 1] * re - rolling_torque(p.rolling_resistance, sensor[s.S_FZ + d0 + 1], re, om_r)
        t_l -= gain * sensor[s.S_P + d0] * sign(om_l)
        t_r -= gain * sensor[s.S_P + d0 + 1] * sign(om_r)
        mean_acc = (t_axle + t_l + t_r) / (2.0 * iw + j_engine)
        diff_acc = (t_l - t_r) / (2.0 * iw)
        new_l = om_l + dt * (mean_acc + diff_acc)
        new_r = om_r + dt * (mean_acc - diff_acc)
        # a brake cannot drive a wheel through zero
        state[s.OMEGA + d0] = 0.0 if new_l * om_l < 0.0 else new_l
        state[s.OMEGA + d0 + 1] = 0.0 if new_r * om_r < 0.0 else new_r
    state[s.GEAR] = (
        select_gear(gear, omega_axle, plant.gears, p.final_drive, p.upshift, p.downshift)
        if act[s.CLUTCH] > 0.5
        else gear
    )

    # roll ------------------------------------------------------------------
    roll_acc = (
        p.sprung_mass * p.roll_arm * (ay + GRAVITY * phi)
        - (p.roll_stiff_f + p.roll_stiff_r) * phi
        - (p.roll_damp_f + p.roll_damp_r) * phid
    ) / p.roll_inertia_axis

    # sensor record at time t -------------------------------------------------
    sensor[s.S_T] = state[s.TIME]
    sensor[s.S_X] = state[s.X]
    sensor[s.S_Y] = state[s.Y]
    sensor[s.S_PSI] = psi
    sensor[s.S_VX] = vx
    sensor[s.S_VY] = vy
    if publish:
        sensor[s.S_V] = math.sqrt(vx * vx + vy * vy)
        sensor[s.S_BETA] = math.atan2(vy, vx) if vx * vx + vy * vy > 1e-12 else 0.0
    sensor[s.S_AX] = ax
    sensor[s.S_AY] = ay
    sensor[s.S_R] = r
    sensor[s.S_SWA] = swa
    sensor[s.S_PHI] = phi
    sensor[s.S_ENGINE_TORQUE] = t_engine
    sensor[s.S_ENGINE_SPEED] = omega_engine
    sensor[s.S_GEAR] = gear
    sensor[s.S_TORQUE_LIMIT] = act[s.TORQUE_LIMIT]
    sensor[s.S_M_EXT] = act[s.M_EXT]

    # semi-implicit Euler: velocities first, then positions with the new velocities
    vx_new = vx + dt * (ax + r * vy)
    vy_new = vy + dt * (ay - r * vx)
    r_new = r + dt * mz / p.yaw_inertia
    state[s.VX] = vx_new
    state[s.VY] = vy_new
    state[s.R] = r_new
    state[s.PSI] = psi + dt * r_new
    state[s.X] += dt * (vx_new * cpsi - vy_new * spsi)
    state[s.Y] += dt * (vx_new * spsi + vy_new * cpsi)
    phid_new = phid + dt * roll_acc
    state[s.PHI_DOT] = phid_new
    state[s.PHI] = phi + dt * phid_new
    # first-order lags, implicit Euler
    state[s.AX_LT] += (ax - state[s.AX_LT]) * dt / (p.tau_pitch + dt)
    state[s.AY_LT] += (ay - state[s.AY_LT]) * dt / (p.tau_lat + dt)
    state[s.TIME] += dt


def diverged(state: np.ndarray) -> bool:
    """True if the state holds NaN/inf or a runaway speed."""
    return (not np.all(np.isfinite(state))) or math.hypot(state[s.VX], state[s.VY]) > DIVERGED_SPEED
