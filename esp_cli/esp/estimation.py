"""The ESP's estimator and plausibility monitor (DESIGN.md §4.7): the car's measured channels in, the
signals the controller needs out, and a latched sensor fault.

With ``esp.signals: estimated`` the controller reads no plant truth. Each sample (T_s, 5 ms by
default) :func:`estimation_stage` reads the **measured record** (:data:`esp_cli.contract.N_MEAS`:
four wheel speeds omega_i rad/s, yaw rate r rad/s, body-fixed a_x and a_y m/s^2 (a_y,meas = a_y +
g sin(phi), phi > 0 in a left turn), steering-wheel angle SWA rad, master-cylinder pressure P_MC bar,
engine torque T_e N m, the ABS flags, time) and the ESP's own commanded pressures of the last sample,
and writes a **view** in the sensor record's layout that the controller's stages read instead of the
truth: S_T, S_V, S_VX, S_VY, S_AX, S_AY, S_R, S_BETA, S_SWA, S_DELTA + i, S_OMEGA + i, S_FZ + i,
S_FMAX + i, S_FY + i, S_ABS + i, S_P_MC, S_ENGINE_TORQUE (the other slots are left alone). SI units,
ISO 8855 axes, wheels FL, FR, RL, RR; wheel positions x_i = l_F (front), -l_R (rear), y_i = +T/2
(left), -T/2 (right). Every tuning figure below is a field of
:class:`esp_cli.config.estimator.Estimator` (default in brackets); [E] marks this project's estimate,
[M] a published service-manual figure (DESIGN §4.7).

1. Inputs
---------
Every channel is held at its last valid value (a missing message reads NaN); the time it has read NaN
is counted for the monitor. The ABS flags are exact (same control unit). The lateral acceleration is
corrected for the body roll the accelerometer sees: a_y,c solves

    a_y,meas = a_y,c + g sin(k a_y,c),      k = d phi / d a_y   (CarData.roll_gradient, rad per m/s^2)

(two Newton steps from a_y,meas / (1 + g k); the steady roll, the roll's lag in transients neglected).
a_x is corrected by a learned offset b_x (section 2): a_x,c = a_x - b_x.

2. Reference speed v_ref (the CoG's velocity along the body x axis, m/s)
------------------------------------------------------------------------
Wheel speed to the CoG, with delta = SWA / i_L the mean front toe and beta_hat of the last sample
(clipped to +-0.2 rad):

    rear:   v_i = omega_i R_e + r y_i
    front:  omega_i R_e = (v_x - r y_i) cos(delta) + (v_x tan(beta_hat) + r l_F) sin(delta), solved for v_x

Neglected: the longitudinal slip (the rule below is about it), the tyre slip angle (a wheel rolls at its
contact velocity along its heading: a factor cos(alpha), 0.4 % at 5 deg), the Ackermann and compliance
differences of the toe angles, the rolling radius' change with load.

Rule. A wheel is *braked* when P_MC > ``brake_pressure_threshold`` [2 bar: the pressure sensor's
residual bias 0.5 bar + 5 sigma of its 0.3 bar noise], the ESP commands more than
``esp_pressure_threshold`` [1 bar] on it, or its ABS flag is set. *Driving hard*: T_e >
``drive_torque_fraction`` [0.5] x the full-load torque.

* no wheel braked: raw = the mean of the non-driven axle (drive slip cannot lift it, engine drag cannot
  slow it);
* a wheel braked: raw = the fastest wheel (the driven ones left out while driving hard);
* bound: v_ref(k) = clip(raw, v(k-1) + (vdot - da_down) T_s, v(k-1) + (vdot + da_up) T_s) with
  vdot = (a_x,c(k) + a_x,c(k-1)) / 2 + r v_ref tan(beta_hat)  (dv_x/dt = a_x + r v_y, trapezoidal);
  margins: not braking da_down = da_up = ``accel_margin_free`` [2 m/s^2: a glitch guard only];
  braking da_down = da_up = ``accel_margin`` [0.5 m/s^2]; **every wheel braked** (and the fastest one
  rolling above ``standstill_speed``): da_down = 0 and the lower bound never rises above v(k-1) --
  no braked wheel is faster than the car, so the wheels bound v_ref from below only and the
  accelerometer alone carries it down: this is what keeps v_ref up when every wheel slips under ABS;
  the wheels' bound is then raw - ``wheel_noise_margin`` [0.1 m/s, about 3 sigma of the default
  wheel-speed noise 0.1 rad/s x 0.3 m]: the fastest of four noisy wheels would otherwise ratchet
  v_ref up by its noise peaks (measured: 0.10-0.14 m/s high through a whole stop, 2.8 % at 5 m/s);
* at rest: every wheel below ``standstill_speed`` [0.5 m/s] and the filtered |a| below
  ``standstill_accel`` [1 m/s^2] -> v_ref = raw (locked wheels slide at |a| ~ mu g, a car at rest
  does not);
* initialised from the first sample with four valid wheel speeds; a NaN channel is held.

Deviation from the issue's rule (one margin da both ways): measured on the plant's ABS stops from
100 km/h, every wheel slips 3-30 % nearly all the time (the fastest wheel is 25-31 % below the speed
at times), so a downward margin of 0.5 m/s^2 let v_ref sink by 0.5 m/s per second: 12.7 % low at
5 m/s on mu = 1 (BMW), 3.5 % on mu = 0.3. With da_down = 0 while every wheel is braked the error
stays below 0.7 % above 5 m/s (tests). The price: a_x must be right, hence the offset learning:

    b_x += ((LPF(a_x) - LPF(dv_ref/dt - r v_y)) - b_x) T_s / ``ax_bias_time_constant`` [2 s]

(LPF first order, ``ax_filter`` [0.2 s]) while free rolling, straight (|a_y| < 0.1 g), away from the
limit and above ``monitor_speed``; |b_x| <= ``ax_bias_max`` [1 m/s^2]. It learns the sensor's residual
bias and a slow slope alike (both make a_x differ from dv_x/dt). Approach: the reference speed of ABS
and ESP units, the fastest wheel with a deceleration bound from the vehicle's deceleration (van Zanten
et al., "VDC, the vehicle dynamics control system of Bosch", SAE 950759, 1995; Kiencke and Nielsen,
Automotive Control Systems, Springer 2000, ch. 8; quoted, not checked against a stored copy).

3. The linear single-track model
--------------------------------
The yaw rate and side slip a linear car would have (DESIGN §4.2's matrices, C_1, C_2 the axle
cornering stiffnesses), explicit Euler at v_dyn = max(v, ``low_speed``), v = v_ref / cos(beta_hat):

    d beta_lin / dt = -(C1 + C2)/(m v) beta_lin + ((C2 l_R - C1 l_F)/(m v^2) - 1) r_lin + C1/(m v) delta
    d r_lin / dt    = (C2 l_R - C1 l_F)/J_z beta_lin - (C1 l_F^2 + C2 l_R^2)/(J_z v) r_lin + C1 l_F/J_z delta

held at its steady state below ``low_speed`` [3 m/s] and at the first sample. The measured r and r_lin
are compared after the same first-order filter (``monitor_filter`` [0.05 s]): the yaw deviation
e = |r_lin| - |r| (same sign; > 0 understeer: the car yaws less than the linear car), -(|r| + |r_lin|)
for opposite signs; its band b_e = ``yaw_deviation_relative`` [0.15] |r_lin| covers the plant's
load-transfer understeer (measured r / r_lin = 0.89-0.99 at a_y = 4 m/s^2, 40-120 km/h, all three cars).

4. Side slip beta_hat (rad): a complementary observer
-----------------------------------------------------
    d beta_hat / dt = (a_y,c cos(beta_hat) - a_x,c sin(beta_hat)) / v - r  +  w (beta_m - beta_hat) / tau

(explicit Euler, clipped to +-1.5 rad; below ``low_speed`` beta_hat = 0). The first term is the exact
kinematics dbeta/dt = (a_y cos(beta) - a_x sin(beta))/v - r of which a_y/v - r is the small-angle
form: integrated alone it is right near the limit and drifts with every sensor offset. beta_m is the
model-based estimate: each linear axle solved for beta,

    beta_F = delta - l_F r / v - F_y,F / C1,     beta_R = l_R r / v - F_y,R / C2
    F_y,F = (m l_R a_y,c + J_z rdot) / l,       F_y,R = (m l_F a_y,c - J_z rdot) / l     (force + yaw balance)
    beta_m = (s_F C1 beta_F + s_R C2 beta_R) / (s_F C1 + s_R C2)

With s_F = s_R = 1 this is [C1 (delta - l_F r/v) + C2 l_R r/v - m a_y,c] / (C1 + C2), exact for the
linear single-track at every instant (rdot cancels). An axle past its linear range is dropped: with
x = clip((|e| - b_e - ``yaw_deviation_linear`` [1 deg/s]) / (``yaw_deviation_limit`` [4 deg/s] -
``yaw_deviation_linear``), 0, 1), understeer (e > 0) sets s_F = 1 - x (the saturated front's
C1 (delta - alpha) is not its force), oversteer s_R = 1 - x. (Measured, 40 deg/s steering ramp to the
limit at 80 km/h on mu = 0.6, no spin: max |beta - beta_hat| 7.0 -> 2.5 deg BMW, 5.2 -> 1.2 deg Ford.)

The weight w is the confidence in the linear range:

    w = max(w_min, w_u w_r),   w_u = clip((u_lim - rho) / (u_lim - u_lin), 0, 1),   w_r = 1 - x
    rho = |a| / (mu_hat g),    |a| = hypot(a_x,c, a_y,c) filtered (``utilisation_filter`` [0.05 s])

u_lin = ``utilisation_linear`` [0.5], u_lim = ``utilisation_limit`` [0.8], tau = ``beta_time_constant``
[0.25 s: about m v / (C1 + C2) at 100 km/h, 0.23 s for the BMW, the linear car's side-slip time
constant], w_min = ``beta_weight_min`` [0.1]. w = 1 well inside the linear range, w_min at the limit.

Drift bound: a constant yaw-rate bias b_r shifts the equilibrium of beta_hat by b_r tau / w, at most
b_r tau / w_min = 2.5 s x b_r (the sensor model's residual 0.3 deg/s: 0.08 deg in the linear range,
0.75 deg at the limit; a 10 deg/s fault: up to 25 deg until the monitor latches it). An a_y bias b_y
shifts it by b_y [tau / (w v) - m / (C1 + C2)] (section 9). Approach: blending the kinematic integral
with a model-based estimate by a measure of the nonlinearity (e.g. Fukada, "Slip-angle estimation for
vehicle stability control", Vehicle System Dynamics 32, 1999; van Zanten, "Bosch ESP systems: 5 years
of experience", SAE 2000-01-1633; quoted, not checked against a stored copy).

5. Friction mu_hat
------------------
*At the limit* when any of: the yaw deviation |e| > ``limit_yaw_deviation`` [1.5 deg/s] + b_e; or
|beta_hat - beta_m| > ``limit_side_slip`` [2 deg] (both only with v_ref > ``low_speed`` and
|a|/g > ``limit_utilisation_min`` [0.05]); an ABS flag; drive slip (T_e > 0 and the driven axle's
mean faster than the non-driven's by ``drive_slip_speed`` [0.5 m/s] + ``drive_slip_ratio`` [0.05]
v_ref). Then

    mu_hat += (u_peak - mu_hat) T_s / ``mu_time_constant`` [0.15 s]

u_peak the held peak of |a|/g, decaying at ``utilisation_peak_decay`` [0.1 1/s] (an ABS cycle's release
phase or a brief dip does not pull mu_hat down); with drive slip the target is at least
m a_x,c / F_z,driven (the driven axle's friction). Otherwise mu_hat moves towards ``mu_default``
[0.9: about what sum F_max / sum F_z reads on a dry road with the bundled tyres, DESIGN §4.6's mu_dry]
at ``mu_return_rate`` [0.05 1/s] and never below the utilised friction |a|/g. Bounds [``mu_min``
0.1, ``mu_max`` 1.2]. What it can read is the *utilised* friction: on a road of mu = 0.6 the plant's
tyres give sum F_max / sum F_z = 0.52 and the cars reach |a|/g = 0.49-0.54, so mu_hat reads about
0.1 below the road's figure (tests: within 0.1 of the road at mu = 0.3, within 0.05 of the tyres'
friction potential at 0.3 and 0.6, 1 s after an axle saturates).

6. Wheel loads and side forces
------------------------------
    F_z,i = m g l_{R|F} / (2 l)  -+  m a_x,c h / (2 l)  -+  m a_y,c h s_j / T_j,     each >= 0

(front: -, rear: + for a_x; left -, right + for a_y; s_j the axle's roll-stiffness share
``CarData.roll_share_front``, 1 - it at the rear, h the CoG height). Simplifications: quasi-static (no
pitch or roll lag), the whole overturning moment m a_y h split by the roll stiffnesses (the plant splits
the geometric roll-centre part by the axle loads; measured: rear transfer 10-12 % low, each wheel
within 5 % of the plant's at a_y = 4 m/s^2), no aerodynamic lift. Side forces per axle from the force
and yaw balance above, rdot the filtered difference of r (``yaw_acceleration_filter`` [0.05 s]; unfiltered
it carries the yaw-rate noise times 2 / T_s), split in proportion to the wheel loads, reported as the
body-lateral force (the toe's cos(delta) and the longitudinal forces' share neglected). F_max,i =
mu_hat F_z,i, so that the controller's mu_hat = sum F_max / sum F_z is this one.

7. The view
-----------
S_V = v_ref / cos(beta_hat), S_VX = v_ref, S_VY = v_ref tan(beta_hat), S_AX = a_x,c, S_AY = a_y,c,
S_R = r, S_BETA = beta_hat, S_SWA = SWA, S_DELTA = SWA / i_L front (both), 0 rear, the loads, forces
and F_max above, the ABS flags, the held wheel speeds, P_MC and T_e.

8. Plausibility monitor
-----------------------
Codes (:data:`FAULT_REASONS`, index = code): 0 ""; 1-10 "<channel> missing" (channels of
:data:`esp_cli.contract.CHANNELS`); 11 "yaw_rate implausible", 12 "ay implausible", 13 "ax implausible",
14 "steering_wheel_angle implausible", 15-18 "wheel_speed_<w> implausible", 19
"master_cylinder_pressure implausible". The first confirmed fault is latched with its time (state
E_FAULT, E_FAULT_T) and stays; the controller then switches the ESP off. A check's timer counts up by
T_s while it is violated and down (to 0) otherwise; it confirms at its time. The references compared
are first-order filtered (``monitor_filter`` [0.05 s]); the speed checks run above ``monitor_speed``
[5 m/s]. When in doubt a check is suspended, never fired: each check's "calm" gate leaves out the
sensor it tests, so a fault that disturbs the estimates cannot hide itself. *Calm*: |a|/g <
``monitor_utilisation`` [0.5] x max(mu_hat, ``monitor_mu_floor`` [0.5]) (the floor: a fault that drags
mu_hat down does not close the gate) and |beta_hat| < ``monitor_side_slip`` [10 deg].

* missing: a channel NaN for >= ``missing_time`` [0.1 s; M: 100-500 ms] -> "<channel> missing".
* yaw rate: references r_w = (v_right - v_left) / T of the non-driven pair while it is unbraked (else
  of the driven pair while unbraked and not driven hard; the front's divided by cos(delta)),
  r_a = a_y,c / v, and r_lin (linear range: |v r| < ``linear_ay`` [4 m/s^2] and |a| < mu_hat g / 2);
  violated when at least two are valid, they agree pairwise within ``yaw_agreement`` [3 deg/s] and
  r differs from each by more than ``yaw_threshold`` [5 deg/s: above the raw sensor offset 3.5 deg/s
  of DESIGN §4.7], with |a| calm and the wheels' yaw rate following the steering (|r_w - r_lin| <
  ``stable_yaw_deviation`` [3 deg/s] + b_e); confirmed after ``yaw_time`` [0.3 s] (measured: a 10 deg/s
  offset step at 100 km/h straight latches after 0.33 s). Standstill: every wheel below
  ``standstill_speed``, |a| < ``standstill_accel`` and |r| > ``standstill_yaw`` [7 deg/s; M] for
  ``standstill_time`` [2 s; M] -> "yaw_rate implausible".
* a_y: |a_y,c - v r| > ``ay_threshold`` [2 m/s^2; M: 2.5 m/s^2] while r agrees with r_w within
  ``yaw_agreement``, the car follows the steering (|r - r_lin| < ``stable_yaw_deviation`` + b_e) and
  hypot(a_x, v r) is calm (a_y itself is left out); ``ay_time`` [1 s; M: 1.6 s].
* steering-wheel angle: the linear model's yaw rate against r, as a steering-wheel angle,
  |i_L (r_lin - r) / (r/delta)_ss| > max(``swa_threshold`` [15 deg], ``swa_relative`` [0.3] |SWA|),
  while r, r_w and r_a agree pairwise, |a_y| < ``swa_ay_max`` [1.5 m/s^2], |a| < mu_hat g / 2, calm, and
  the steering rate < ``swa_rate_max`` [30 deg/s]; ``swa_time`` [0.5 s]. (Near-straight only: at the
  understeer limit on a low mu the steering and the yaw rate disagree just as with a faulty sensor.)
* wheel speeds: each CoG-corrected wheel speed against the median of the four, |v_i - median| >
  max(``wheel_threshold`` [1.5 m/s], ``wheel_relative`` [0.1] median), no wheel braked, calm, |a| <
  mu_hat g / 2, driven wheels skipped while driving hard or with drive slip; ``wheel_time`` [0.3 s].
* a_x: |LPF(a_x) - LPF(dv_ref/dt - r v_y)| > ``ax_threshold`` [1.5 m/s^2: a 15 % slope passes] while
  free rolling (not braking, not driving hard, no drive slip), straight (|r| < ``yaw_threshold``,
  |a_y| < ``ay_threshold``), calm; ``ax_time`` [1 s].
* master-cylinder pressure: P_MC > ``pressure_check`` [20 bar] while neither a_x nor the fastest wheel
  shows a deceleration of ``pressure_deceleration`` [1 m/s^2], no ABS flag, straight, calm;
  ``pressure_time`` [0.5 s].

What the monitor cannot see: a fault that starts at the limit is confirmed only once the car is calm
again (measured in the closed loop, ISO 3888-1 at 100 km/h with a fault 3 s in: most faults stay
unconfirmed because the ESP, acting on the faulty signal, keeps the car at the limit); a yaw-rate
offset below 5 deg/s, an a_y offset below 2 m/s^2 (a 12 deg bank reads so) and a steering offset below
15 deg are within the thresholds.

9. What the estimator cannot see
--------------------------------
A slow road bank or slope. On a bank of angle theta the accelerometer reads a_y,meas = (the tyres'
lateral force) / m = a_y + g sin(theta): the model part reads it correctly as tyre force, but the
kinematic integral reads g sin(theta) as lateral acceleration and beta_hat settles at

    delta_beta = g sin(theta) tau / (w v)                                     (a true bank)
    delta_beta = g sin(theta) [tau / (w v) - m / (C1 + C2)]                   (an a_y offset of g sin(theta))

For the BMW at 100 km/h (m = 1655 kg, C1 + C2 = 203 kN/rad, tau / v = 0.009 s^2/m) per degree of bank:
a true bank 0.088 deg (w = 1, linear range) to 0.88 deg (w = w_min, at the limit); an equivalent
a_y offset 0.008 deg (w = 1: tau is close to m v / (C1 + C2), the two parts nearly cancel) to 0.80 deg
(w_min). The test feeds a flat-road run a_y + g sin(2 deg) (an offset: the plant has no bank) and finds
0.016 deg in straight driving and 0.24 / 0.60 deg at a_y = 5.6 / 6.1 m/s^2 (w = 0.43 / 0.23), as the
formula predicts; the monitor does not fire (0.34 m/s^2 is below every threshold). A slope adds
g sin(slope) to a_x: the offset learning of section 2 absorbs a slow one (it cannot tell it from a
sensor bias, nor need it), a slope that changes during an ABS stop goes into v_ref's integral. That
production estimators integrating inertial sensors suffer from bank and grade is stated e.g. by Yih,
Ryu and Gerdes, "Vehicle state estimation using steering torque", American Control Conference 2004.
Also unseen: roll and pitch dynamics (the steady roll gradient only), tyre-radius tolerances, a
friction change under a car that is not at its limit (mu_hat returns to mu_default).

10. State (``N_EST`` floats, :func:`new_estimator_state`; slot names in :data:`STATE_SLOTS`)
------------------------------------------------------------------------------------------
==================  ===========================================================  ======
slot                meaning                                                      unit
==================  ===========================================================  ======
E_INIT, E_VINIT     1 once the first sample / valid wheel speeds were read       -
E_T                 time of the last sample                                      s
E_VREF              v_ref                                                        m/s
E_BETA              beta_hat                                                     rad
E_MU                mu_hat                                                       -
E_UTIL, E_UPEAK     filtered utilisation |a|/g, its held peak                    -
E_BETA_LIN, E_R_LIN the linear single-track model's state                        rad, rad/s
E_R_PREV, E_RDOT    last yaw rate, filtered yaw acceleration                     rad/s, rad/s^2
E_BETA_M            beta_m                                                       rad
E_WEIGHT            w                                                            -
E_LIMIT             1 while at the limit                                         -
E_AY_C              a_y,c                                                        m/s^2
E_MODE              v_ref rule: 0 free rolling, 1 braking                        -
E_FAULT, E_FAULT_T  latched fault code, its time (NaN: none)                     -, s
E_VRAW_PREV         last fastest CoG wheel speed                                 m/s
E_F_R, E_F_RLIN     filtered r and r_lin                                         rad/s
E_F_RW, E_F_RA      filtered wheel yaw rate, a_y / v                             rad/s
E_F_AY, E_F_VR      filtered a_y,c and v r                                       m/s^2
E_RW_OK             the wheel yaw rate was valid at the last sample              -
E_SWA_PREV          last SWA                                                     rad
E_F_SWA_RATE        filtered steering rate                                       rad/s
E_F_AX, E_F_VDOT    a_x and dv_ref/dt - r v_y filtered with ax_filter            m/s^2
E_F_WDOT            d(fastest wheel)/dt filtered with ax_filter                  m/s^2
E_AX_BIAS           learned a_x offset b_x                                       m/s^2
E_AX_PREV           last a_x,c                                                   m/s^2
E_HOLD + c          last valid value of channel c                                channel's
E_MISSING + c       time channel c has read NaN                                  s
E_TIMER + j         net violation time of check j (T_YAW ... T_PMC)              s
==================  ===========================================================  ======

Compiled with :func:`esp_cli.jit.hot` (``estimation_stage`` inlined into the controller); the same code
runs with ``NUMBA_DISABLE_JIT=1``. Allocation-free; NaN tests use :func:`esp_cli.fastmath.finite`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from .. import contract as rec
from ..constants import G
from ..contract import CHANNELS, N_CHANNELS, N_MEAS, N_SENSOR
from ..fastmath import finite
from ..jit import hot

if TYPE_CHECKING:
    from ..config.estimator import Estimator
    from .params import CarData

__all__ = [
    "FAULT_REASONS",
    "N_EST",
    "Estimate",
    "EstimatorParams",
    "build_estimator",
    "estimate_series",
    "estimation_stage",
    "monitor_stage",
    "new_estimator_state",
]

# --------------------------------------------------------------------------- fault codes

FAULT_REASONS: tuple[str, ...] = (
    ("",)
    + tuple(f"{name} missing" for name in CHANNELS)
    + (
        "yaw_rate implausible",
        "ay implausible",
        "ax implausible",
        "steering_wheel_angle implausible",
    )
    + tuple(f"{name} implausible" for name in CHANNELS[:4])
    + ("master_cylinder_pressure implausible",)
)
F_MISSING = 1  # + channel index
F_YAW = 1 + N_CHANNELS
F_AY = F_YAW + 1
F_AX = F_YAW + 2
F_SWA = F_YAW + 3
F_WHEEL = F_YAW + 4  # + wheel index
F_PMC = F_WHEEL + 4
assert FAULT_REASONS[F_PMC] == "master_cylinder_pressure implausible"
assert FAULT_REASONS[F_MISSING + rec.M_R] == "yaw_rate missing"

# --------------------------------------------------------------------------- state slots

E_INIT = 0  # 1 once the first sample has been read
E_VINIT = 1  # 1 once v_ref has been initialised from valid wheel speeds
E_T = 2  # time of the last sample, s
E_VREF = 3  # v_ref, m/s
E_BETA = 4  # beta_hat, rad
E_MU = 5  # mu_hat, -
E_UTIL = 6  # filtered utilisation |a| / g, -
E_UPEAK = 7  # held peak of the utilisation, -
E_BETA_LIN = 8  # linear single-track model: side slip, rad
E_R_LIN = 9  # linear single-track model: yaw rate, rad/s
E_R_PREV = 10  # yaw rate of the last sample, rad/s
E_RDOT = 11  # filtered yaw acceleration, rad/s^2
E_BETA_M = 12  # model-based side slip beta_m, rad
E_WEIGHT = 13  # model weight w, -
E_LIMIT = 14  # 1 while the car is at the limit, -
E_AY_C = 15  # roll-corrected lateral acceleration, m/s^2
E_MODE = 16  # v_ref rule: 0 free rolling, 1 braking, -
E_FAULT = 17  # latched fault code (FAULT_REASONS), -
E_FAULT_T = 18  # time the fault was latched, s (NaN: none)
E_VRAW_PREV = 19  # fastest wheel's CoG speed of the last sample, m/s
E_F_R = 20  # monitor: filtered measured yaw rate, rad/s
E_F_RW = 21  # monitor: filtered yaw rate of the wheel speeds, rad/s
E_F_RA = 22  # monitor: filtered a_y / v, rad/s
E_F_AY = 23  # monitor: filtered a_y, m/s^2
E_F_VR = 24  # monitor: filtered v r, m/s^2
E_RW_OK = 25  # monitor: the wheel yaw rate was valid at the last sample, -
E_SWA_PREV = 26  # steering-wheel angle of the last sample, rad
E_F_SWA_RATE = 27  # monitor: filtered steering-wheel rate, rad/s
E_F_AX = 28  # monitor: a_x filtered with ax_filter, m/s^2
E_F_VDOT = 29  # monitor: (dv_ref/dt - r v_y) filtered with ax_filter, m/s^2
E_F_WDOT = 30  # monitor: d(fastest wheel)/dt filtered with ax_filter, m/s^2
E_AX_BIAS = 31  # learned a_x offset (sensor bias + slope), m/s^2
E_AX_PREV = 32  # corrected a_x of the last sample, m/s^2
E_F_RLIN = 33  # filtered linear-model yaw rate (monitor_filter, as E_F_R), rad/s
E_HOLD = 34  # + channel: last valid value of each measured channel
E_MISSING = E_HOLD + N_CHANNELS  # + channel: time the channel has read NaN, s
E_TIMER = E_MISSING + N_CHANNELS  # + check: net violation time of each plausibility check, s
T_YAW = 0
T_STILL = 1
T_AY = 2
T_AX = 3
T_SWA = 4
T_WHEEL = 5  # + wheel
T_PMC = 9
N_TIMERS = 10
N_EST = E_TIMER + N_TIMERS

STATE_SLOTS: tuple[str, ...] = (
    "init", "vinit", "t", "v_ref", "beta", "mu", "util", "upeak", "beta_lin", "r_lin", "r_prev", "rdot",
    "beta_m", "weight", "limit", "ay_c", "mode", "fault", "fault_t", "vraw_prev", "f_r", "f_rw", "f_ra",
    "f_ay", "f_vr", "rw_ok", "swa_prev", "f_swa_rate", "f_ax", "f_vdot", "f_wdot", "ax_bias", "ax_prev", "f_rlin",
) + tuple(f"hold_{c}" for c in CHANNELS) + tuple(f"missing_{c}" for c in CHANNELS) + (
    "timer_yaw", "timer_standstill", "timer_ay", "timer_ax", "timer_swa",
    "timer_wheel_fl", "timer_wheel_fr", "timer_wheel_rl", "timer_wheel_rr", "timer_pmc",
)  # fmt: skip
assert len(STATE_SLOTS) == N_EST


class EstimatorParams(NamedTuple):
    """Read-only parameters of the estimator and the monitor (SI units; flags as 0/1 floats).

    The car data (:class:`~.params.CarData`): ``mass`` kg, ``yaw_inertia`` kg m^2, ``lf``/``lr`` m,
    ``c_front``/``c_rear`` N/rad (axle), ``track_front``/``track_rear`` m, ``re_front``/``re_rear``
    m, ``steer_ratio`` -, ``cg_height`` m, ``roll_gradient`` rad/(m/s^2), ``roll_share_front`` -,
    ``driven_front`` (1 front-, 0 rear-wheel drive), ``torque_full`` N m, ``v_ch`` m/s (the
    controller's characteristic speed), ``sample_time`` s. The tuning figures carry the names and
    units of :class:`esp_cli.config.estimator.Estimator` (table there).
    """

    sample_time: float
    mass: float
    yaw_inertia: float
    lf: float
    lr: float
    c_front: float
    c_rear: float
    track_front: float
    track_rear: float
    re_front: float
    re_rear: float
    steer_ratio: float
    cg_height: float
    roll_gradient: float
    roll_share_front: float
    driven_front: float
    torque_full: float
    v_ch: float
    # observer and friction
    low_speed: float
    beta_time_constant: float
    beta_weight_min: float
    utilisation_linear: float
    utilisation_limit: float
    yaw_deviation_linear: float
    yaw_deviation_limit: float
    yaw_deviation_relative: float
    mu_default: float
    mu_min: float
    mu_max: float
    mu_time_constant: float
    mu_return_rate: float
    utilisation_filter: float
    utilisation_peak_decay: float
    limit_yaw_deviation: float
    limit_side_slip: float
    limit_utilisation_min: float
    yaw_acceleration_filter: float
    # reference speed
    brake_pressure_threshold: float
    esp_pressure_threshold: float
    drive_torque_fraction: float
    accel_margin: float
    accel_margin_free: float
    wheel_noise_margin: float
    drive_slip_speed: float
    drive_slip_ratio: float
    # monitor
    missing_time: float
    monitor_speed: float
    monitor_filter: float
    monitor_utilisation: float
    monitor_mu_floor: float
    monitor_side_slip: float
    yaw_threshold: float
    yaw_agreement: float
    yaw_time: float
    standstill_speed: float
    standstill_yaw: float
    standstill_time: float
    standstill_accel: float
    ay_threshold: float
    ay_time: float
    linear_ay: float
    stable_yaw_deviation: float
    swa_threshold: float
    swa_relative: float
    swa_time: float
    swa_rate_max: float
    swa_ay_max: float
    wheel_threshold: float
    wheel_relative: float
    wheel_time: float
    ax_filter: float
    ax_bias_time_constant: float
    ax_bias_max: float
    ax_threshold: float
    ax_time: float
    pressure_check: float
    pressure_deceleration: float
    pressure_time: float


_CAR_FIELDS = (
    "mass", "yaw_inertia", "lf", "lr", "c_front", "c_rear", "track_front", "track_rear", "re_front", "re_rear",
    "steer_ratio", "cg_height", "roll_gradient", "roll_share_front", "driven_front", "torque_full",
)  # fmt: skip


def build_estimator(car: CarData, cfg: Estimator, sample_time: float, v_ch: float) -> EstimatorParams:
    """The estimator's parameters from the car data, the ``esp.estimator`` section, the controller's
    sample time T_s (s) and characteristic speed v_ch (m/s)."""
    if not (sample_time > 0.0 and math.isfinite(sample_time)):
        raise ValueError(f"sample_time must be a positive number of seconds, got {sample_time!r}")
    if not (v_ch > 0.0 and math.isfinite(v_ch)):
        raise ValueError(f"v_ch must be a positive finite speed, got {v_ch!r}")
    values = {name: float(getattr(car, name)) for name in _CAR_FIELDS}
    values.update({name: float(value) for name, value in cfg.model_dump().items()})
    values["sample_time"] = float(sample_time)
    values["v_ch"] = float(v_ch)
    return EstimatorParams(**values)


def new_estimator_state() -> np.ndarray:
    """A fresh estimator state (N_EST floats): nothing read yet (the first sample initialises it)."""
    state = np.zeros(N_EST)
    state[E_FAULT_T] = np.nan
    return state


class Estimate(NamedTuple):
    """Output of :func:`estimation_stage` (all floats).

    =====  ==============================================================  =====
    field  meaning                                                         unit
    =====  ==============================================================  =====
    v      speed over ground v_ref / cos(beta_hat)                         m/s
    v_ref  reference speed: CoG velocity along the body x axis             m/s
    beta   side-slip estimate beta_hat                                     rad
    mu     friction estimate mu_hat                                        -
    fault  latched fault code (:data:`FAULT_REASONS`), 0: none             -
    =====  ==============================================================  =====
    """

    v: float
    v_ref: float
    beta: float
    mu: float
    fault: float


# --------------------------------------------------------------------------- helpers


@hot
def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


# inlined: called with a dozen constant slots, each of which numba would otherwise compile as its own
# Literal[int] specialisation (12 compilations of the first run, measured)
@hot(inline=True)
def _lowpass(es, slot: int, x: float, ts: float, tau: float) -> float:
    """First-order filter y += (x - y) T_s / max(tau, T_s) in state slot ``slot``; returns y."""
    y = es[slot] + (x - es[slot]) * (ts / max(tau, ts))
    es[slot] = y
    return y


@hot
def _count(es, slot: int, violated: bool, ts: float) -> float:
    """A check's net timer: up by T_s while violated, down by T_s (to 0) otherwise; returns it."""
    t = es[slot] + ts if violated else max(es[slot] - ts, 0.0)
    es[slot] = t
    return t


@hot
def _front_speed(wheel: float, y: float, lf: float, r: float, cd: float, sd: float, tan_b: float) -> float:
    """A front wheel's speed omega R_e corrected to the CoG's v_x (toe and v_y included):
    omega R_e = (v_x - r y) cos d + (v_x tan(beta) + r l_F) sin d  solved for v_x."""
    return (wheel + r * y * cd - r * lf * sd) / (cd + tan_b * sd)


@hot
def _roll_corrected(ay_meas: float, roll_gradient: float) -> float:
    """a_y,c solving a_y,meas = a_y,c + g sin(k a_y,c), k the roll gradient (two Newton steps
    from the small-angle solution a_y,meas / (1 + g k))."""
    k = roll_gradient
    a = ay_meas / (1.0 + G * k)
    for _ in range(2):
        a -= (a + G * math.sin(k * a) - ay_meas) / (1.0 + G * k * math.cos(k * a))
    return a


@hot(inline=True)
def _linear_matrix(v: float, ep):
    """The linear single-track model at speed v (m/s): (a11, a12, a21, a22, b1, b2) of
    d/dt [beta, r] = A [beta, r] + b delta."""
    c1, c2, m, jz, lf, lr = ep.c_front, ep.c_rear, ep.mass, ep.yaw_inertia, ep.lf, ep.lr
    a11 = -(c1 + c2) / (m * v)
    a12 = (c2 * lr - c1 * lf) / (m * v * v) - 1.0
    a21 = (c2 * lr - c1 * lf) / jz
    a22 = -(c1 * lf * lf + c2 * lr * lr) / (jz * v)
    return a11, a12, a21, a22, c1 / (m * v), c1 * lf / jz


@hot(inline=True)
def _steady_gains(v: float, ep):
    """Steady-state (beta / delta, r / delta) of the linear single-track model at v (m/s)."""
    a11, a12, a21, a22, b1, b2 = _linear_matrix(max(v, 0.1), ep)
    det = a11 * a22 - a12 * a21
    return -(a22 * b1 - a12 * b2) / det, -(a11 * b2 - a21 * b1) / det


# --------------------------------------------------------------------------- monitor


@hot
def monitor_stage(
    es, ep, t, v_ref, v_dyn, r, ay, swa, delta, w0, w1, w2, w3, c0, c1, c2, c3,
    bk0, bk1, bk2, bk3, braking, any_abs, pmc, driving_hard, drive_slip,
) -> float:  # fmt: skip
    """The plausibility monitor, one sample (module docstring, "Plausibility monitor"): updates the
    missing times (already counted by :func:`estimation_stage`), the references, the checks' net
    timers, and latches the first confirmed fault with its time. ``w*`` the raw wheel speeds
    omega R_e, ``c*`` the CoG-corrected ones (m/s); ``bk*`` a wheel is braked. Returns the code."""
    ts = ep.sample_time
    tau = ep.monitor_filter
    beta = es[E_BETA]
    mu = es[E_MU]
    util = es[E_UTIL]
    r_lin = es[E_F_RLIN]  # filtered like f_r

    # --- references
    # the wheels' yaw rate (v_right - v_left) / T: the non-driven pair's while it is unbraked, else the
    # driven pair's while it is unbraked and not driven hard (a drive torque makes the loaded and the
    # unloaded wheel slip differently)
    rear_driven = ep.driven_front < 0.5
    rear_ok = not (bk2 or bk3) and not (rear_driven and (driving_hard or drive_slip))
    front_ok = not (bk0 or bk1) and not ((not rear_driven) and (driving_hard or drive_slip))
    r_w_rear = (w3 - w2) / ep.track_rear
    r_w_front = (w1 - w0) / (ep.track_front * math.cos(delta))
    if rear_driven:
        r_w = r_w_front if front_ok else r_w_rear
    else:
        r_w = r_w_rear if rear_ok else r_w_front
    rw_ok = v_ref > ep.monitor_speed and (rear_ok or front_ok)
    if rw_ok and es[E_RW_OK] < 0.5:
        es[E_F_RW] = r_w  # a reference that was not valid starts from its value
    if rw_ok:
        _lowpass(es, E_F_RW, r_w, ts, tau)
    es[E_RW_OK] = 1.0 if rw_ok else 0.0
    f_rw = es[E_F_RW]
    f_r = es[E_F_R]  # filtered by estimation_stage
    f_ra = _lowpass(es, E_F_RA, ay / v_dyn, ts, tau)
    f_ay = _lowpass(es, E_F_AY, ay, ts, tau)
    f_vr = _lowpass(es, E_F_VR, v_dyn * r, ts, tau)
    swa_rate = _lowpass(es, E_F_SWA_RATE, (swa - es[E_SWA_PREV]) / ts, ts, tau)
    es[E_SWA_PREV] = swa
    moving = v_ref > ep.monitor_speed
    # calm: away from the friction limit (against mu_hat, but never below a floor, so that a fault
    # that drags mu_hat down cannot hide itself) and not sliding; every check but standstill needs it
    calm = util < ep.monitor_utilisation * max(mu, ep.monitor_mu_floor) and abs(beta) < ep.monitor_side_slip
    linear = abs(f_vr) < ep.linear_ay and util < 0.5 * mu
    agree = ep.yaw_agreement

    # --- yaw rate against the wheel speeds, a_y / v and (linear range) the steering model
    n_ref = 0
    off_all = True
    lin_ok = moving and linear and abs(f_ay) < ep.linear_ay
    if rw_ok:
        n_ref += 1
        off_all = off_all and abs(f_r - f_rw) > ep.yaw_threshold
    if moving:
        n_ref += 1
        off_all = off_all and abs(f_r - f_ra) > ep.yaw_threshold
    if lin_ok:
        n_ref += 1
        off_all = off_all and abs(f_r - r_lin) > ep.yaw_threshold
    refs_agree = True
    if rw_ok and moving:
        refs_agree = refs_agree and abs(f_rw - f_ra) < agree
    if rw_ok and lin_ok:
        refs_agree = refs_agree and abs(f_rw - r_lin) < agree
    if lin_ok and moving:
        refs_agree = refs_agree and abs(f_ra - r_lin) < agree
    # calm without the yaw rate under test: away from the limit by the accelerometers, and the wheels'
    # yaw rate following the steering (no side-slip gate: beta_hat integrates the yaw rate)
    band = ep.yaw_deviation_relative * abs(r_lin)
    util_gate = util < ep.monitor_utilisation * max(mu, ep.monitor_mu_floor)
    follows = (not rw_ok) or abs(f_rw - r_lin) < ep.stable_yaw_deviation + band
    calm_yaw = util_gate and follows
    _count(es, E_TIMER + T_YAW, moving and calm_yaw and n_ref >= 2 and refs_agree and off_all, ts)
    still = max(max(abs(c0), abs(c1)), max(abs(c2), abs(c3))) < ep.standstill_speed
    at_rest = still and math.sqrt(f_ay * f_ay + es[E_F_AX] ** 2) < ep.standstill_accel
    _count(es, E_TIMER + T_STILL, at_rest and abs(r) > ep.standstill_yaw, ts)

    # --- a_y against v r, while the yaw rate is confirmed by the wheels and the car follows the steering
    stable = abs(f_r - r_lin) < ep.stable_yaw_deviation + band
    # calm without the a_y under test: the utilisation from a_x and v r (no side-slip gate: beta_hat
    # integrates a_y), the car following the steering (stable) and the wheels confirming r
    util_r = math.sqrt(es[E_F_AX] ** 2 + f_vr * f_vr) / G
    calm_ay = util_r < ep.monitor_utilisation * max(mu, ep.monitor_mu_floor)
    ay_on = moving and calm_ay and rw_ok and abs(f_r - f_rw) < agree and stable
    _count(es, E_TIMER + T_AY, ay_on and abs(f_ay - f_vr) > ep.ay_threshold, ts)

    # --- steering-wheel angle against the yaw rate through the linear model (linear, quasi-steady)
    swa_on = (
        moving and calm and rw_ok and abs(f_r - f_rw) < agree and abs(f_r - f_ra) < agree and abs(f_rw - f_ra) < agree
        and abs(f_ay) < ep.swa_ay_max and util < 0.5 * mu and abs(swa_rate) < ep.swa_rate_max
    )  # fmt: skip
    _, gain_r = _steady_gains(v_dyn, ep)
    swa_eq = ep.steer_ratio * (r_lin - f_r) / gain_r if abs(gain_r) > 1e-9 else 0.0
    swa_bad = abs(swa_eq) > max(ep.swa_threshold, ep.swa_relative * abs(swa))
    _count(es, E_TIMER + T_SWA, swa_on and swa_bad, ts)

    # --- each wheel speed against the median of the four (no wheel braked)
    lo = min(min(c0, c1), min(c2, c3))
    hi = max(max(c0, c1), max(c2, c3))
    med = 0.5 * (c0 + c1 + c2 + c3 - lo - hi)
    wheel_on = med > ep.monitor_speed and calm and not braking and util < 0.5 * mu
    thr = max(ep.wheel_threshold, ep.wheel_relative * med)
    front_driven = not rear_driven
    skip_front = front_driven and (driving_hard or drive_slip)
    skip_rear = rear_driven and (driving_hard or drive_slip)
    _count(es, E_TIMER + T_WHEEL, wheel_on and not skip_front and abs(c0 - med) > thr, ts)
    _count(es, E_TIMER + T_WHEEL + 1, wheel_on and not skip_front and abs(c1 - med) > thr, ts)
    _count(es, E_TIMER + T_WHEEL + 2, wheel_on and not skip_rear and abs(c2 - med) > thr, ts)
    _count(es, E_TIMER + T_WHEEL + 3, wheel_on and not skip_rear and abs(c3 - med) > thr, ts)

    # --- a_x against dv_x/dt = dv_ref/dt - r v_y while no wheel slips (filters: estimation_stage)
    f_ax = es[E_F_AX]
    f_vdot = es[E_F_VDOT]
    straight = abs(f_r) < ep.yaw_threshold and abs(f_ay) < ep.ay_threshold
    ax_on = moving and calm and straight and not braking and not driving_hard and not drive_slip and util < 0.5 * mu
    _count(es, E_TIMER + T_AX, ax_on and abs(f_ax - f_vdot) > ep.ax_threshold, ts)

    # --- master-cylinder pressure against the deceleration (a_x and the fastest wheel)
    vraw = max(max(c0, c1), max(c2, c3))
    f_wdot = _lowpass(es, E_F_WDOT, (vraw - es[E_VRAW_PREV]) / ts, ts, ep.ax_filter)
    es[E_VRAW_PREV] = vraw
    p_on = moving and calm and straight and pmc > ep.pressure_check and not any_abs
    no_decel = f_ax > -ep.pressure_deceleration and f_wdot > -ep.pressure_deceleration
    _count(es, E_TIMER + T_PMC, p_on and no_decel, ts)

    # --- latch the first confirmed fault
    if es[E_FAULT] == 0.0:
        code = 0
        for c in range(N_CHANNELS):
            if code == 0 and es[E_MISSING + c] >= ep.missing_time - 0.5 * ts:
                code = F_MISSING + c
        if code == 0:
            if es[E_TIMER + T_YAW] >= ep.yaw_time or es[E_TIMER + T_STILL] >= ep.standstill_time:
                code = F_YAW
            elif es[E_TIMER + T_AY] >= ep.ay_time:
                code = F_AY
            elif es[E_TIMER + T_AX] >= ep.ax_time:
                code = F_AX
            elif es[E_TIMER + T_SWA] >= ep.swa_time:
                code = F_SWA
            else:
                for i in range(4):
                    if code == 0 and es[E_TIMER + T_WHEEL + i] >= ep.wheel_time:
                        code = F_WHEEL + i
                if code == 0 and es[E_TIMER + T_PMC] >= ep.pressure_time:
                    code = F_PMC
        if code > 0:
            es[E_FAULT] = float(code)
            es[E_FAULT_T] = t
    return es[E_FAULT]


# --------------------------------------------------------------------------- the estimator


@hot(inline=True)
def estimation_stage(es, meas, ep, p_esp_fl, p_esp_fr, p_esp_rl, p_esp_rr, view) -> Estimate:
    """One sample of the estimator and the monitor (module docstring): reads the measured record
    ``meas`` (:data:`esp_cli.contract.N_MEAS` floats, never the plant's truth) and the ESP's own
    commanded pressures of the last sample (bar), updates the state ``es``
    (:func:`new_estimator_state`) and writes the view ``view`` (sensor-record layout) the
    controller's stages read. Allocates nothing."""
    ts = ep.sample_time
    first = es[E_INIT] < 0.5

    # --- inputs: each channel held at its last valid value; NaN time counted
    for c in range(N_CHANNELS):
        x = meas[c]
        if finite(x):
            es[E_HOLD + c] = x
            es[E_MISSING + c] = 0.0
        else:
            es[E_MISSING + c] += ts
    wheels_valid = (
        finite(meas[rec.M_OMEGA]) and finite(meas[rec.M_OMEGA + 1])
        and finite(meas[rec.M_OMEGA + 2]) and finite(meas[rec.M_OMEGA + 3])
    )  # fmt: skip
    t = meas[rec.M_T] if finite(meas[rec.M_T]) else es[E_T] + ts
    es[E_T] = t
    r = es[E_HOLD + rec.M_R]
    ax = es[E_HOLD + rec.M_AX]
    ay = _roll_corrected(es[E_HOLD + rec.M_AY], ep.roll_gradient)
    swa = es[E_HOLD + rec.M_SWA]
    pmc = es[E_HOLD + rec.M_P_MC]
    torque = es[E_HOLD + rec.M_ENGINE_TORQUE]
    delta = swa / ep.steer_ratio
    abs0 = meas[rec.M_ABS] > 0.5
    abs1 = meas[rec.M_ABS + 1] > 0.5
    abs2 = meas[rec.M_ABS + 2] > 0.5
    abs3 = meas[rec.M_ABS + 3] > 0.5
    any_abs = abs0 or abs1 or abs2 or abs3

    # --- wheel speeds corrected to the CoG (left y = +T/2)
    beta_prev = es[E_BETA]
    tan_b = math.tan(_clip(beta_prev, -0.2, 0.2))
    dc = _clip(delta, -0.6, 0.6)
    cd = math.cos(dc)
    sd = math.sin(dc)
    w0 = es[E_HOLD + rec.M_OMEGA] * ep.re_front
    w1 = es[E_HOLD + rec.M_OMEGA + 1] * ep.re_front
    w2 = es[E_HOLD + rec.M_OMEGA + 2] * ep.re_rear
    w3 = es[E_HOLD + rec.M_OMEGA + 3] * ep.re_rear
    yf = 0.5 * ep.track_front
    yr = 0.5 * ep.track_rear
    c0 = _front_speed(w0, yf, ep.lf, r, cd, sd, tan_b)
    c1 = _front_speed(w1, -yf, ep.lf, r, cd, sd, tan_b)
    c2 = w2 + r * yr
    c3 = w3 - r * yr

    # --- braking and driving
    driver = pmc > ep.brake_pressure_threshold
    pth = ep.esp_pressure_threshold
    bk0 = driver or abs0 or p_esp_fl > pth
    bk1 = driver or abs1 or p_esp_fr > pth
    bk2 = driver or abs2 or p_esp_rl > pth
    bk3 = driver or abs3 or p_esp_rr > pth
    braking = bk0 or bk1 or bk2 or bk3
    driving_hard = torque > ep.drive_torque_fraction * ep.torque_full
    front_driven = ep.driven_front > 0.5
    if front_driven:
        free_mean = 0.5 * (c2 + c3)
        driven_mean = 0.5 * (c0 + c1)
    else:
        free_mean = 0.5 * (c0 + c1)
        driven_mean = 0.5 * (c2 + c3)

    # --- reference speed
    ax_c = ax - es[E_AX_BIAS]  # a_x corrected by the learned offset (sensor bias and a slow slope)
    all_braked = bk0 and bk1 and bk2 and bk3  # every wheel braked: none is faster than the car
    if braking:
        fast = -1e9
        if not (driving_hard and front_driven):
            fast = max(fast, max(c0, c1))
        if not (driving_hard and not front_driven):
            fast = max(fast, max(c2, c3))
        raw = fast
        margin_up = ep.accel_margin
        # every wheel braked (and rolling): none is faster than the car, so the wheels bound v_ref
        # from below only; below the standstill speed the wheels are at rest or locked
        margin_down = 0.0 if all_braked and raw > ep.standstill_speed else ep.accel_margin
        if all_braked:
            # the fastest of four noisy wheels would ratchet v_ref up by its noise peaks, which
            # nothing pulls down again: the wheels bound it from below by a margin less
            raw -= ep.wheel_noise_margin
    else:
        raw = free_mean
        margin_up = ep.accel_margin_free
        margin_down = ep.accel_margin_free
    v_prev = es[E_VREF]
    if es[E_VINIT] < 0.5:
        v_ref = max(raw, 0.0) if wheels_valid else 0.0
        if wheels_valid:
            es[E_VINIT] = 1.0
    else:
        # dv_x/dt = a_x + r v_y, a_x averaged over the sample (trapezoid)
        vdot = 0.5 * (ax_c + es[E_AX_PREV]) + r * v_prev * math.tan(_clip(beta_prev, -0.3, 0.3))
        lo = v_prev + (vdot - margin_down) * ts
        if all_braked:
            lo = min(lo, v_prev)  # with every wheel braked the accelerometer alone never speeds v_ref up
        v_ref = max(_clip(raw, lo, max(lo, v_prev + (vdot + margin_up) * ts)), 0.0)
        # wheels at rest and quiet accelerometers: the car stands (locked wheels slide at |a| ~ mu g)
        a_f = math.sqrt(es[E_F_AX] ** 2 + es[E_F_AY] ** 2)
        if max(max(c0, c1), max(c2, c3)) < ep.standstill_speed and a_f < ep.standstill_accel:
            v_ref = max(raw, 0.0)
    drive_slip = torque > 0.0 and driven_mean - free_mean > ep.drive_slip_speed + ep.drive_slip_ratio * v_ref
    es[E_MODE] = 1.0 if braking else 0.0

    # --- linear single-track model (the yaw rate a linear car would have) and beta_m
    cosb = math.cos(_clip(beta_prev, -1.2, 1.2))
    v_ground = v_ref / cosb
    v_dyn = max(v_ground, ep.low_speed)
    if first or v_ref < ep.low_speed:
        gb, gr = _steady_gains(v_ground, ep)
        beta_lin = gb * delta
        r_lin = gr * delta
    else:
        a11, a12, a21, a22, b1, b2 = _linear_matrix(v_dyn, ep)
        bl = es[E_BETA_LIN]
        rl = es[E_R_LIN]
        beta_lin = bl + ts * (a11 * bl + a12 * rl + b1 * delta)
        r_lin = rl + ts * (a21 * bl + a22 * rl + b2 * delta)
    es[E_BETA_LIN] = beta_lin
    es[E_R_LIN] = r_lin

    if first:
        es[E_MU] = ep.mu_default
        es[E_UTIL] = math.sqrt(ax * ax + ay * ay) / G
        es[E_UPEAK] = es[E_UTIL]
        es[E_R_PREV] = r
        es[E_SWA_PREV] = swa
        es[E_F_R] = r
        es[E_F_RLIN] = r_lin
        es[E_F_RA] = ay / v_dyn
        es[E_F_AY] = ay
        es[E_F_VR] = v_dyn * r
        es[E_F_AX] = ax
        es[E_F_VDOT] = ax
        es[E_VRAW_PREV] = max(max(c0, c1), max(c2, c3))
        es[E_VREF] = v_ref  # no speed change on the first sample

    # --- a_x offset, learned while the wheels measure dv_x/dt (free rolling, straight, no slip)
    vdot_w = (v_ref - es[E_VREF]) / ts - r * v_ref * math.tan(_clip(beta_prev, -0.3, 0.3))
    f_ax = _lowpass(es, E_F_AX, ax, ts, ep.ax_filter)
    f_vdot = _lowpass(es, E_F_VDOT, vdot_w, ts, ep.ax_filter)
    quiet = (
        v_ref > ep.monitor_speed and not braking and not driving_hard and not drive_slip
        and abs(ay) < 0.1 * G and es[E_UTIL] < 0.3 * es[E_MU]
    )  # fmt: skip
    if quiet:
        bias = es[E_AX_BIAS] + (f_ax - f_vdot - es[E_AX_BIAS]) * ts / ep.ax_bias_time_constant
        es[E_AX_BIAS] = _clip(bias, -ep.ax_bias_max, ep.ax_bias_max)

    # --- yaw acceleration (filtered) and the axle side forces from the force and yaw balance
    l = ep.lf + ep.lr
    m = ep.mass
    rdot = _lowpass(es, E_RDOT, (r - es[E_R_PREV]) / ts, ts, ep.yaw_acceleration_filter)
    fy_f = (m * ep.lr * ay + ep.yaw_inertia * rdot) / l
    fy_r = (m * ep.lf * ay - ep.yaw_inertia * rdot) / l

    # --- beta_m: the linear axles solved for beta; an axle past the linear range is dropped
    # understeer e > 0 (the car yaws less than the linear car: the front saturates), oversteer e < 0
    # compared filtered (monitor_filter), so that sensor noise does not read as a deviation
    f_r = _lowpass(es, E_F_R, r, ts, ep.monitor_filter)
    f_rl = _lowpass(es, E_F_RLIN, r_lin, ts, ep.monitor_filter)
    band = ep.yaw_deviation_relative * abs(f_rl)
    if f_r * f_rl >= 0.0:
        e_us = abs(f_rl) - abs(f_r)
    else:
        e_us = -(abs(f_r) + abs(f_rl))
    span = ep.yaw_deviation_limit - ep.yaw_deviation_linear
    beyond = _clip((abs(e_us) - band - ep.yaw_deviation_linear) / span, 0.0, 1.0)
    s_f = 1.0 - beyond if e_us > 0.0 else 1.0
    s_r = 1.0 - beyond if e_us < 0.0 else 1.0
    beta_f = delta - ep.lf * r / v_dyn - fy_f / ep.c_front
    beta_r = ep.lr * r / v_dyn - fy_r / ep.c_rear
    k_f = s_f * ep.c_front
    k_r = s_r * ep.c_rear
    beta_m = (k_f * beta_f + k_r * beta_r) / (k_f + k_r)

    # --- utilisation and the model weight
    util_now = math.sqrt(ax_c * ax_c + ay * ay) / G
    util = _lowpass(es, E_UTIL, util_now, ts, ep.utilisation_filter)
    upeak = max(util, es[E_UPEAK] - ep.utilisation_peak_decay * ts)
    es[E_UPEAK] = upeak
    mu = es[E_MU]
    rho = util / mu
    w_u = _clip((ep.utilisation_limit - rho) / (ep.utilisation_limit - ep.utilisation_linear), 0.0, 1.0)
    w_r = 1.0 - beyond
    w = max(ep.beta_weight_min, w_u * w_r)

    # --- side slip: kinematic integral corrected towards beta_m
    if v_ref < ep.low_speed:
        beta = 0.0
    else:
        kin = (ay * math.cos(beta_prev) - ax_c * math.sin(beta_prev)) / v_dyn - r
        beta = _clip(beta_prev + ts * (kin + w * (beta_m - beta_prev) / ep.beta_time_constant), -1.5, 1.5)

    # --- friction: the utilised friction at the limit, never below it, back to the default away from it
    moving = v_ref > ep.low_speed and util > ep.limit_utilisation_min
    lim_yaw = moving and abs(e_us) > ep.limit_yaw_deviation + band
    lim_beta = moving and abs(beta - beta_m) > ep.limit_side_slip
    # wheel loads: static + longitudinal + lateral transfer by the roll-stiffness shares
    h = ep.cg_height
    fz_f = 0.5 * m * G * ep.lr / l
    fz_r = 0.5 * m * G * ep.lf / l
    dx = 0.5 * m * ax_c * h / l
    dy_f = m * ay * h * ep.roll_share_front / ep.track_front
    dy_r = m * ay * h * (1.0 - ep.roll_share_front) / ep.track_rear
    fz0 = max(fz_f - dx - dy_f, 0.0)
    fz1 = max(fz_f - dx + dy_f, 0.0)
    fz2 = max(fz_r + dx - dy_r, 0.0)
    fz3 = max(fz_r + dx + dy_r, 0.0)
    target = upeak
    if drive_slip:
        fz_driven = fz0 + fz1 if front_driven else fz2 + fz3
        if fz_driven > 0.0:
            target = max(target, m * ax_c / fz_driven)
    at_limit = lim_yaw or lim_beta or any_abs or drive_slip
    if at_limit:
        mu += (target - mu) * ts / max(ep.mu_time_constant, ts)
    else:
        step = ep.mu_return_rate * ts
        mu = mu + _clip(ep.mu_default - mu, -step, step)
        mu = max(mu, util)
    mu = _clip(mu, ep.mu_min, ep.mu_max)

    # --- side forces split in proportion to the wheel loads
    sf = fz0 + fz1
    sr = fz2 + fz3
    share0 = fz0 / sf if sf > 0.0 else 0.5
    share2 = fz2 / sr if sr > 0.0 else 0.5

    # --- the monitor (uses the state of the last sample for v_ref, beta and mu)
    fault = monitor_stage(
        es, ep, t, v_ref, v_dyn, r, ay, swa, delta, w0, w1, w2, w3, c0, c1, c2, c3,
        bk0, bk1, bk2, bk3, braking, any_abs, pmc, driving_hard, drive_slip,
    )  # fmt: skip

    # --- state
    es[E_VREF] = v_ref
    es[E_BETA] = beta
    es[E_MU] = mu
    es[E_R_PREV] = r
    es[E_BETA_M] = beta_m
    es[E_WEIGHT] = w
    es[E_LIMIT] = 1.0 if at_limit else 0.0
    es[E_AY_C] = ay
    es[E_AX_PREV] = ax_c
    es[E_INIT] = 1.0

    # --- the view
    v = v_ref / math.cos(_clip(beta, -1.2, 1.2))
    view[rec.S_T] = t
    view[rec.S_VX] = v_ref
    view[rec.S_VY] = v_ref * math.tan(_clip(beta, -1.2, 1.2))
    view[rec.S_V] = v
    view[rec.S_AX] = ax_c  # offset-corrected (section 7)
    view[rec.S_AY] = ay
    view[rec.S_R] = r
    view[rec.S_BETA] = beta
    view[rec.S_SWA] = swa
    view[rec.S_DELTA] = delta
    view[rec.S_DELTA + 1] = delta
    view[rec.S_DELTA + 2] = 0.0
    view[rec.S_DELTA + 3] = 0.0
    for i in range(4):
        view[rec.S_OMEGA + i] = es[E_HOLD + rec.M_OMEGA + i]
        view[rec.S_ABS + i] = 1.0 if meas[rec.M_ABS + i] > 0.5 else 0.0
    view[rec.S_FZ] = fz0
    view[rec.S_FZ + 1] = fz1
    view[rec.S_FZ + 2] = fz2
    view[rec.S_FZ + 3] = fz3
    view[rec.S_FMAX] = mu * fz0
    view[rec.S_FMAX + 1] = mu * fz1
    view[rec.S_FMAX + 2] = mu * fz2
    view[rec.S_FMAX + 3] = mu * fz3
    view[rec.S_FY] = fy_f * share0
    view[rec.S_FY + 1] = fy_f * (1.0 - share0)
    view[rec.S_FY + 2] = fy_r * share2
    view[rec.S_FY + 3] = fy_r * (1.0 - share2)
    view[rec.S_P_MC] = pmc
    view[rec.S_ENGINE_TORQUE] = torque
    return Estimate(v, v_ref, beta, mu, fault)


# --------------------------------------------------------------------------- a record at once


@hot
def _series(es, meas, ep, p_esp, views, out, states):
    keep = states.shape[0] == meas.shape[0]
    for k in range(meas.shape[0]):
        e = estimation_stage(es, meas[k], ep, p_esp[k, 0], p_esp[k, 1], p_esp[k, 2], p_esp[k, 3], views[k])
        out[k, 0] = e.v
        out[k, 1] = e.v_ref
        out[k, 2] = e.beta
        out[k, 3] = e.mu
        out[k, 4] = e.fault
        if keep:
            for j in range(es.shape[0]):
                states[k, j] = es[j]


def estimate_series(
    meas: np.ndarray,
    ep: EstimatorParams,
    p_esp: np.ndarray | None = None,
    state: np.ndarray | None = None,
    keep_states: bool = False,
):
    """Run the estimator over a measured record, one row per controller sample (n, N_MEAS), with
    the ESP's commanded pressures per row (n, 4) bar (default none) and an initial state (default
    :func:`new_estimator_state`, updated in place). Returns (views (n, N_SENSOR), estimates (n, 5)
    as v, v_ref, beta, mu, fault, states): ``states`` the state after each sample (n, N_EST) with
    ``keep_states``, else the final state (N_EST,). For offline evaluation and tests; the
    controller calls :func:`estimation_stage` itself."""
    meas = np.ascontiguousarray(meas, dtype=np.float64)
    if meas.ndim != 2 or meas.shape[1] != N_MEAS:
        raise ValueError(f"meas must be (n, {N_MEAS}), got {meas.shape}")
    n = meas.shape[0]
    p = np.zeros((n, 4)) if p_esp is None else np.ascontiguousarray(p_esp, dtype=np.float64)
    if p.shape != (n, 4):
        raise ValueError(f"p_esp must be ({n}, 4), got {p.shape}")
    es = new_estimator_state() if state is None else state
    views = np.zeros((n, N_SENSOR))
    out = np.zeros((n, 5))
    states = np.zeros((n if keep_states else 0, N_EST))
    _series(es, meas, ep, p, views, out, states)
    return views, out, (states if keep_states else es)
