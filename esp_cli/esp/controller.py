"""The stand-alone ESP unit: sensor record in, actuation out, at its own sample time.

:func:`controller_step` is one sample (``sample_time``, default 5 ms), a chain of named stages,
each compiled inline into it (``@hot(inline=True)``: no call, no copy of the parameter tuple) and
each returning a named tuple, so every stage can also be called and checked on its own:

1. :func:`reference_stage` — the friction estimate mu_hat = sum F_max,i / sum F_z,i and the
   desired values (single-track reference, or the calibrated table for ``redesigned``; both
   clamped to r_max = k_r mu_hat g / v and beta_max = atan(0.02 mu_hat g), :mod:`.reference`);
   with ``esp.reference_dynamics: single_track`` passed through the car's own transient
   (:func:`dynamic_reference_stage`);
2. :func:`torque_stage` — the LQR control torque M = -K e, e = [beta - beta_des, r - r_des], with K
   re-solved from the closed-form CARE at the current speed (:mod:`.lqr`),
   Q = diag(1/beta_max^2, 1/r_max^2), R = 1/M_lim^2, saturated to
   |M| <= M_sat = max over the two sides of sum mu_hat F_z,i T/2 (or a given M_sat);
3. :func:`activation_stage` — the same rule for every variant: on while v > v_min and
   |M| > M_th,eff = M_th min(1, mu_hat / mu_dry), off when |M| < M_th,eff / 2 (hysteresis) or
   v <= v_min;
4. the variant's action (DESIGN.md §4.3-4.5):

   ``none``        nothing;
   ``direct``      M as an external yaw moment on the chassis;
   ``duisburg``    :func:`curve_rules_stage`: curve c = sign(delta_SW), oversteer when
                   sign(r - r_des) = c; oversteer brakes the outer front wheel, understeer the
                   inner rear; :func:`pressure_stepping_stage`: the selected wheel's pressure
                   rises at p_up to p_max while active, every other wheel's (and all once
                   inactive) falls at p_down;
   ``improved``    as duisburg, but c = sign(a_y) and oversteer when sign(M) = -c;
   ``redesigned``  table desired values; :func:`allocation_stage`: the per-wheel sensitivity
                   allocation with primary and secondary effect (:mod:`.allocation`),
                   pressures p = F_B R_w / k;

5. :func:`engine_cut_stage`, where the variant's engine-cut switch is on (default:
   ``redesigned``): the three-phase engine-torque cut, limit 0 at the start of an intervention
   (the engine's net torque held at zero, drag covered), held at least ``cut_hold`` (200 ms,
   counted from the start) and while active, then back to full linearly over ``cut_ramp``
   (0.5 s).

Inside the dead bands (|delta_SW| < 1 deg, |a_y| < 0.5 m/s^2) the last curve holds.
The controller sees only the sensor record (``esp.signals: ideal``, the report's oracle) or the
measured record of the car's sensors through its own estimator (``estimated``, DESIGN §4.7:
stage 0, :func:`.estimation.estimation_stage`, fills a view in the sensor record's layout that
stages 1-5 read instead), and writes only the actuation record (their layout is
:mod:`esp_cli.contract`): it never reaches into the plant. A sensor fault the estimator's
monitor detects switches the ESP off for the rest of the run.

Controller state (``N_CTRL`` floats, :func:`new_state`), the memory between samples:

==============  ==============================================================  =====
slot            meaning                                                         unit
==============  ==============================================================  =====
C_ACTIVE        1 while intervening (the hysteresis' memory)                    -
C_CURVE         last detected curve, +1 left, -1 right (held in the dead band)  -
C_P + i         commanded ESP pressure per wheel (FL, FR, RL, RR)               bar
C_PHASE         engine cut: 0 off, 2 cut and held, 3 ramp (1: its first sample) -
C_CUT_T         time since the cut started                                      s
C_RAMP_T        time into the ramp                                              s
C_LIMIT         commanded engine-torque limit (NO_TORQUE_LIMIT_NM: none)        N m
C_M             saturated LQR torque of the last sample                         N m
C_R_DES         desired yaw rate of the last sample                             rad/s
C_BETA_DES      desired side slip of the last sample                            rad
C_FAULT         the sensor fault that switched the ESP off (0: none), latched   -
C_DYN + 0..3    dynamic reference's model: beta, r, relaxed alpha_F, alpha_R    rad, rad/s
==============  ==============================================================  =====
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .. import contract as rec
from ..constants import VARIANTS
from ..contract import N_CTRL_OUT, O_ACTIVE, O_BETA_DES, O_BETA_EST, O_FAULT, O_M, O_MU_EST, O_R_DES, O_V_REF
from ..contract import NO_TORQUE_LIMIT_NM as LIMIT_OFF  # N m: "no engine-torque limit" (name kept for its importers)
from ..fastmath import finite, sign
from ..jit import hot
from .allocation import allocate, force_to_pressure
from .estimation import estimation_stage
from .lqr import esp_gain
from .reference import limits, single_track_reference, table_reference

__all__ = [
    "LIMIT_OFF",
    "N_CTRL",
    "N_CTRL_OUT",
    "O_ACTIVE",
    "O_BETA_DES",
    "O_M",
    "O_R_DES",
    "VARIANT_IDS",
    "Activation",
    "ControllerParams",
    "EngineCut",
    "Pressures",
    "Reference",
    "Rules",
    "Torque",
    "activation_stage",
    "allocation_stage",
    "controller_step",
    "curve_rules_stage",
    "engine_cut_stage",
    "new_state",
    "new_work",
    "pressure_stepping_stage",
    "reference_stage",
    "torque_stage",
]

# the variants' ids are their positions in the one variant list
VARIANT_IDS: dict[str, int] = {name: i for i, name in enumerate(VARIANTS)}
NONE = VARIANT_IDS["none"]
DIRECT = VARIANT_IDS["direct"]
DUISBURG = VARIANT_IDS["duisburg"]
IMPROVED = VARIANT_IDS["improved"]
REDESIGNED = VARIANT_IDS["redesigned"]

# controller state slots (table in the module docstring)
C_ACTIVE = 0
C_CURVE = 1
C_P = 2
C_PHASE = 6
C_CUT_T = 7
C_RAMP_T = 8
C_LIMIT = 9
C_M = 10
C_R_DES = 11
C_BETA_DES = 12
C_FAULT = 13
C_DYN = 14  # the dynamic reference's model state: beta, r, relaxed slip angles front and rear
N_CTRL = 18
# scratch rows of the redesigned allocation: x, y, delta, F_max, F_y, F_B per wheel
WORK_SHAPE = (6, 4)

# the wheel braked for (oversteer, understeer) in a left curve and in a right one (DESIGN §4.6)
LEFT_OUTER_FRONT, LEFT_INNER_REAR = 1, 2  # FR, RL
RIGHT_OUTER_FRONT, RIGHT_INNER_REAR = 0, 3  # FL, RR


class ControllerParams(NamedTuple):
    """Read-only ESP parameters (SI units, pressures in bar); built by :func:`esp_cli.esp.params.build_controller`.

    Flags are floats (0/1) so the tuple is homogeneous for the compiled loop.

    ============  ==========================================================  ==========
    field         meaning                                                     unit
    ============  ==========================================================  ==========
    variant       variant id, :data:`VARIANT_IDS`                             -
    sample_time   controller sample time T_s                                  s
    k_r           yaw-rate limit factor in r_max = k_r mu g / v               -
    beta_factor   side-slip limit factor in beta_max = atan(f mu g)           s^2/m
    m_lim         LQR torque weight, R = 1/M_lim^2 (not a bound)              N m
    m_th          activation threshold on a dry road (off below half of it)   N m
    mu_dry        friction at and above which M_th applies unscaled           -
    m_sat         torque saturation; <= 0: from the wheel loads each sample   N m
    v_min         activation speed                                            m/s
    p_up          pressure build rate of the stepping variants                bar/s
    p_down        pressure release rate                                       bar/s
    p_max         largest ESP pressure                                        bar
    v_ch          characteristic speed of the single-track reference          m/s
    engine_cut    1: the three-phase engine cut is on for this variant        -
    cut_hold      engine cut held at least this long                          s
    cut_ramp      engine-torque limit ramp back to full                       s
    torque_full   full-load engine torque (the ramp's end)                    N m
    deadband_swa  |SWA| below which duisburg's curve holds                    rad
    deadband_ay   |a_y| below which improved's curve holds                    m/s^2
    refined       1: refined secondary-effect form of the allocation          -
    mass          vehicle mass m                                              kg
    yaw_inertia   yaw moment of inertia J_z                                   kg m^2
    lf, lr        CoG to front / rear axle l_F, l_R                           m
    c_front       front axle cornering stiffness C_1                          N/rad
    c_rear        rear axle cornering stiffness C_2                           N/rad
    wheelbase     wheelbase l (of the reference)                              m
    steer_ratio   steering ratio i_L                                          -
    track_f/_r    front / rear track width T                                  m
    re_f, re_r    front / rear rolling radius R_w                             m
    gain_f/_r     front / rear brake torque gain k                            N m/bar
    signals       0: ``ideal`` (the plant's record), 1: ``estimated``         -
    w_n           LQR weight schedule's node count; 0: the report's form      -
    w_v0..w_v3    its node speeds, increasing                                  m/s
    w_k0..w_k3    r_tol v / g at each node (k_r's counterpart), mu = 1         -
    w_b0..w_b3    tan(beta_tol) / g at each node (beta_factor's), mu = 1       s^2/m
    w_m0..w_m3    torque budget at each node (M_lim's counterpart)             N m
    ref_dyn       1: the desired values through the single-track dynamics     -
    sigma_f/_r    front / rear slip-angle relaxation length of that model      m
    ============  ==========================================================  ==========
    """

    variant: float
    sample_time: float
    k_r: float
    beta_factor: float
    m_lim: float
    m_th: float
    mu_dry: float
    m_sat: float
    v_min: float
    p_up: float
    p_down: float
    p_max: float
    v_ch: float
    engine_cut: float
    cut_hold: float
    cut_ramp: float
    torque_full: float
    deadband_swa: float
    deadband_ay: float
    refined: float
    mass: float
    yaw_inertia: float
    lf: float
    lr: float
    c_front: float
    c_rear: float
    wheelbase: float
    steer_ratio: float
    track_f: float
    track_r: float
    re_f: float
    re_r: float
    gain_f: float
    gain_r: float
    signals: float
    w_n: float = 0.0
    w_v0: float = 0.0
    w_v1: float = 0.0
    w_v2: float = 0.0
    w_v3: float = 0.0
    w_k0: float = 0.0
    w_k1: float = 0.0
    w_k2: float = 0.0
    w_k3: float = 0.0
    w_b0: float = 0.0
    w_b1: float = 0.0
    w_b2: float = 0.0
    w_b3: float = 0.0
    w_m0: float = 0.0
    w_m1: float = 0.0
    w_m2: float = 0.0
    w_m3: float = 0.0
    ref_dyn: float = 0.0
    sigma_f: float = 0.0
    sigma_r: float = 0.0


def new_state() -> np.ndarray:
    """A fresh controller state: inactive, left curve, no pressure, no cut, no torque limit."""
    state = np.zeros(N_CTRL)
    state[C_CURVE] = 1.0
    state[C_LIMIT] = LIMIT_OFF
    return state


def new_work() -> np.ndarray:
    """The scratch array :func:`controller_step` needs (the caller owns it, so a sample allocates nothing)."""
    return np.zeros(WORK_SHAPE)


# --------------------------------------------------------------------------- stages


class Reference(NamedTuple):
    """Output of :func:`reference_stage`.

    ========  =====================================================  =====
    field     meaning                                                unit
    ========  =====================================================  =====
    mu        friction estimate mu_hat = sum F_max,i / sum F_z,i     -
    r_max     yaw-rate limit k_r mu_hat g / max(v, 0.1)              rad/s
    beta_max  side-slip limit atan(beta_factor mu_hat g)             rad
    r_des     desired yaw rate, |r_des| <= r_max                     rad/s
    beta_des  desired side slip, |beta_des| <= beta_max              rad
    ========  =====================================================  =====
    """

    mu: float
    r_max: float
    beta_max: float
    r_des: float
    beta_des: float


@hot(inline=True)
def reference_stage(sensor, c, speeds, swas, r_table, beta_table) -> Reference:
    """Stage 1: friction estimate and desired values (DESIGN §4.1, §4.6).

        mu_hat = sum F_max,i / sum F_z,i   (1 when no wheel carries load)

    ``redesigned`` reads (r_des, beta_des) from the calibrated table over (v, SWA) and clamps them
    to (r_max, beta_max); the others use the single-track reference
    r_des = v delta / (l (1 + v^2/v_ch^2)), beta_des = (r_des / v) (l_R - m l_F v^2 / (C_2 l)),
    delta = SWA / i_L, r_des clamped before beta_des is formed (:func:`.reference.single_track_reference`).
    """
    v = sensor[rec.S_V]
    swa = sensor[rec.S_SWA]
    sum_fz = 0.0
    sum_fmax = 0.0
    for i in range(4):
        sum_fz += sensor[rec.S_FZ + i]
        sum_fmax += sensor[rec.S_FMAX + i]
    mu = sum_fmax / sum_fz if sum_fz > 0.0 else 1.0
    r_max, beta_max = limits(v, mu, c.k_r, c.beta_factor)
    if int(c.variant) == REDESIGNED:
        r_des, beta_des = table_reference(v, swa, speeds, swas, r_table, beta_table)
        r_des = min(max(r_des, -r_max), r_max)
        beta_des = min(max(beta_des, -beta_max), beta_max)
    else:
        r_des, beta_des = single_track_reference(
            v, swa, mu, c.steer_ratio, c.wheelbase, c.lf, c.lr, c.mass, c.c_rear, c.v_ch, c.k_r, c.beta_factor
        )
    return Reference(mu, r_max, beta_max, r_des, beta_des)


@hot(inline=True)
def _single_track_rates(x0, x1, x2, x3, delta, v, c):
    """d/dt of the linear single-track model with first-order tyre lag (states beta, r, and the
    relaxed slip angles a_F, a_R; see :func:`dynamic_reference_stage`)."""
    alpha_f = delta - x0 - c.lf * x1 / v
    alpha_r = -x0 + c.lr * x1 / v
    d2 = v / c.sigma_f * (alpha_f - x2) if c.sigma_f > 0.0 else 0.0
    d3 = v / c.sigma_r * (alpha_r - x3) if c.sigma_r > 0.0 else 0.0
    a_f = x2 if c.sigma_f > 0.0 else alpha_f
    a_r = x3 if c.sigma_r > 0.0 else alpha_r
    d0 = (c.c_front * a_f + c.c_rear * a_r) / (c.mass * v) - x1
    d1 = (c.lf * c.c_front * a_f - c.lr * c.c_rear * a_r) / c.yaw_inertia
    return d0, d1, d2, d3


@hot(inline=True)
def dynamic_reference_stage(cs, v: float, ref: Reference, c) -> Reference:
    """Stage 1b (``esp.reference_dynamics: single_track``): the desired values with the car's own
    transient, the report's recommendation of "look-up tables that take dynamics into account".

    The static desired values (r_s, beta_s: the single-track formula or the calibrated table, already
    clamped) drive the linear single-track model with first-order tyre lag (relaxation lengths
    sigma_F, sigma_R of the tyres at static load; C_1, C_2 the axle cornering stiffnesses):

        m v (beta' + r) = C_1 a_F + C_2 a_R,   J r' = l_F C_1 a_F - l_R C_2 a_R,
        (sigma / v) a' + a = alpha,   alpha_F = delta* - beta - l_F r / v,   alpha_R = -beta + l_R r / v,

    through a virtual steering angle delta* = r_s / G_r(v) that makes its steady yaw rate r_s, with
    G_r = v / (l + EG v^2) and G_b = (l_R - m l_F v^2 / (l C_2)) / (l + EG v^2) its steady gains
    (EG = m (l_R C_2 - l_F C_1) / (l C_1 C_2)). Output:

        r_des = r,   beta_des = beta + (beta_s - G_b delta*),

    so in steady state r_des = r_s and beta_des = beta_s exactly (the table's nonlinearity is kept as
    a static correction), and for the unclamped single-track reference the response is the model's
    own transfer function. One RK4 step per sample (the input held over it; its fixed point is the
    continuous steady state), both outputs clamped to r_max, beta_max again. Below 1 m/s, or where
    l + EG v^2 <= 0.1 l, the model rests at the static values (returned unchanged).
    """
    l = c.lf + c.lr
    eg = c.mass * (c.lr * c.c_rear - c.lf * c.c_front) / (l * c.c_front * c.c_rear)
    den = l + eg * v * v
    x0, x1, x2, x3 = cs[C_DYN], cs[C_DYN + 1], cs[C_DYN + 2], cs[C_DYN + 3]
    if v < 1.0 or den <= 0.1 * l:
        delta = ref.r_des * l / max(v, 1.0)
        cs[C_DYN], cs[C_DYN + 1] = 0.0, ref.r_des
        cs[C_DYN + 2], cs[C_DYN + 3] = delta, 0.0
        return ref
    g_r = v / den
    g_b = (c.lr - c.mass * c.lf * v * v / (l * c.c_rear)) / den
    delta = ref.r_des / g_r
    h = c.sample_time
    k0 = _single_track_rates(x0, x1, x2, x3, delta, v, c)
    k1 = _single_track_rates(x0 + 0.5 * h * k0[0], x1 + 0.5 * h * k0[1], x2 + 0.5 * h * k0[2],
                             x3 + 0.5 * h * k0[3], delta, v, c)  # fmt: skip
    k2 = _single_track_rates(x0 + 0.5 * h * k1[0], x1 + 0.5 * h * k1[1], x2 + 0.5 * h * k1[2],
                             x3 + 0.5 * h * k1[3], delta, v, c)  # fmt: skip
    k3 = _single_track_rates(x0 + h * k2[0], x1 + h * k2[1], x2 + h * k2[2], x3 + h * k2[3], delta, v, c)
    x0 += h / 6.0 * (k0[0] + 2.0 * k1[0] + 2.0 * k2[0] + k3[0])
    x1 += h / 6.0 * (k0[1] + 2.0 * k1[1] + 2.0 * k2[1] + k3[1])
    x2 += h / 6.0 * (k0[2] + 2.0 * k1[2] + 2.0 * k2[2] + k3[2])
    x3 += h / 6.0 * (k0[3] + 2.0 * k1[3] + 2.0 * k2[3] + k3[3])
    cs[C_DYN], cs[C_DYN + 1], cs[C_DYN + 2], cs[C_DYN + 3] = x0, x1, x2, x3
    r_des = min(max(x1, -ref.r_max), ref.r_max)
    beta_des = min(max(x0 + ref.beta_des - g_b * delta, -ref.beta_max), ref.beta_max)
    return Reference(ref.mu, ref.r_max, ref.beta_max, r_des, beta_des)


class Torque(NamedTuple):
    """Output of :func:`torque_stage`.

    ======  =================================================================  =====
    field   meaning                                                            unit
    ======  =================================================================  =====
    e_beta  side-slip error beta - beta_des                                    rad
    e_r     yaw-rate error r - r_des                                           rad/s
    m_lqr   LQR torque -(k1 e_beta + k2 e_r); 0 at v <= 0.5 m/s or no gain     N m
    m_sat   saturation: c.m_sat, or max over sides of mu_hat sum F_z,i T/2     N m
    m       the control torque, m_lqr clamped to +-m_sat (> 0 turns left)      N m
    ======  =================================================================  =====
    """

    e_beta: float
    e_r: float
    m_lqr: float
    m_sat: float
    m: float


@hot(inline=True)
def _node(c, k: int) -> tuple[float, float, float, float]:
    """Node k of the weight schedule: (speed m/s, r_tol v / g, tan(beta_tol) / g s^2/m, budget N m)."""
    if k == 0:
        return c.w_v0, c.w_k0, c.w_b0, c.w_m0
    if k == 1:
        return c.w_v1, c.w_k1, c.w_b1, c.w_m1
    if k == 2:
        return c.w_v2, c.w_k2, c.w_b2, c.w_m2
    return c.w_v3, c.w_k3, c.w_b3, c.w_m3


@hot(inline=True)
def scheduled_weights(v: float, mu: float, c) -> tuple[float, float, float]:
    """(beta_lim rad, r_lim rad/s, M_lim N m) of the LQR at speed v and friction mu_hat from the
    vehicle file's weight schedule (``esp.weights``: nodes of beta_tol, r_tol and the torque budget
    over speed, at mu = 1):

        beta_lim = atan(mu g b(v)),   r_lim = k(v) mu g / v,   M_lim = m(v),
        b = tan(beta_tol) / g,   k = r_tol v_node / g,

    b, k and m linear in v between nodes and held beyond the end nodes. So r_tol v, the lateral-
    acceleration error tolerated, is what interpolates, and a single node is exactly the report's
    form with k_r = k, beta_factor = b, M_lim = m (:func:`.reference.limits`, same operations).
    """
    n = int(c.w_n)
    v0, k, b, m = _node(c, 0)
    if v > v0:
        for i in range(1, n):
            v1, k1, b1, m1 = _node(c, i)
            if v < v1:
                w = (v - v0) / (v1 - v0)
                k, b, m = k + w * (k1 - k), b + w * (b1 - b), m + w * (m1 - m)
                break
            v0, k, b, m = v1, k1, b1, m1
    r_lim, beta_lim = limits(v, mu, k, b)
    return beta_lim, r_lim, m


@hot(inline=True)
def torque_stage(sensor, c, ref: Reference) -> Torque:
    """Stage 2: the LQR control torque and its saturation (DESIGN §4.2, §4.6).

        M = -K e,   e = [beta - beta_des, r - r_des],   K = R^-1 E^T P   (:func:`.lqr.esp_gain` at v,
        Q = diag(1/beta_max^2, 1/r_max^2), R = 1/M_lim^2),   |M| <= M_sat.

    With a weight schedule (``esp.weights``, c.w_n > 0) Q and R come from :func:`scheduled_weights`
    instead of the reference's limits and M_lim.

    Default M_sat (c.m_sat <= 0): the moment one side's wheels can make,
    max(mu_hat (F_z,FL T_F/2 + F_z,RL T_R/2), mu_hat (F_z,FR T_F/2 + F_z,RR T_R/2)).
    """
    v = sensor[rec.S_V]
    e_beta = sensor[rec.S_BETA] - ref.beta_des
    e_r = sensor[rec.S_R] - ref.r_des
    m_lqr = 0.0
    if v > 0.5:
        beta_lim, r_lim, m_lim = ref.beta_max, ref.r_max, c.m_lim
        if c.w_n > 0.5:
            beta_lim, r_lim, m_lim = scheduled_weights(v, ref.mu, c)
        k1, k2 = esp_gain(v, c.mass, c.yaw_inertia, c.lf, c.lr, c.c_front, c.c_rear, beta_lim, r_lim, m_lim)
        if finite(k1) and finite(k2):  # not math.isfinite: folded to true under fastmath
            m_lqr = -(k1 * e_beta + k2 * e_r)
    m_sat = c.m_sat
    if m_sat <= 0.0:
        left = ref.mu * (sensor[rec.S_FZ] * 0.5 * c.track_f + sensor[rec.S_FZ + 2] * 0.5 * c.track_r)
        right = ref.mu * (sensor[rec.S_FZ + 1] * 0.5 * c.track_f + sensor[rec.S_FZ + 3] * 0.5 * c.track_r)
        m_sat = max(left, right)
    return Torque(e_beta, e_r, m_lqr, m_sat, min(max(m_lqr, -m_sat), m_sat))


class Activation(NamedTuple):
    """Output of :func:`activation_stage`.

    =======  ==========================================  =====
    field    meaning                                     unit
    =======  ==========================================  =====
    active   the ESP intervenes this sample              -
    started  it switched on at this sample               -
    =======  ==========================================  =====
    """

    active: bool
    started: bool


@hot(inline=True)
def activation_stage(was_active: bool, v: float, m: float, mu: float, c) -> Activation:
    """Stage 3: activation with hysteresis, the same for every variant (DESIGN §4.6).

        M_th,eff = M_th min(1, mu_hat / mu_dry)

    On when v > v_min and |M| > M_th,eff; once on, off when |M| < M_th,eff / 2 or v <= v_min;
    otherwise the previous state holds (v m/s, M N m, mu_hat the sample's friction estimate).
    The threshold scales with mu_hat because the saturation M_sat does: a fixed M_th would lie
    above M_sat on ice, where the ESP could then never act. At mu_hat >= mu_dry it is M_th.
    """
    m_th = c.m_th * min(1.0, mu / c.mu_dry)
    active = was_active
    if v > c.v_min and abs(m) > m_th:
        active = True
    elif active and (abs(m) < 0.5 * m_th or v <= c.v_min):
        active = False
    return Activation(active, active and not was_active)


class Rules(NamedTuple):
    """Output of :func:`curve_rules_stage`.

    =========  ==================================================  =====
    field      meaning                                             unit
    =========  ==================================================  =====
    curve      +1 left curve, -1 right (held inside the dead band) -
    oversteer  the car oversteers (else it understeers)            -
    wheel      the wheel to brake, 0..3 = FL, FR, RL, RR           -
    =========  ==================================================  =====
    """

    curve: float
    oversteer: bool
    wheel: int


@hot(inline=True)
def curve_rules_stage(
    variant: int, last_curve: float, swa: float, ay: float, r: float, r_des: float, m: float, c
) -> Rules:
    """Stage 4a (``duisburg``, ``improved``): curve and under/oversteer rules (DESIGN §4.3, §4.6).

    ``duisburg``: c = sign(SWA) when |SWA| >= deadband_swa (rad), oversteer when sign(r - r_des) = c.
    ``improved``: c = sign(a_y) when |a_y| >= deadband_ay (m/s^2), oversteer when sign(M) = -c.
    Otherwise the last curve holds. Oversteer brakes the outer front wheel, understeer the inner
    rear: left curve FR / RL, right curve FL / RR. Returns :class:`Rules`.
    """
    curve = last_curve
    if variant == DUISBURG:
        if abs(swa) >= c.deadband_swa:
            curve = sign(swa)
        oversteer = sign(r - r_des) == curve
    else:
        if abs(ay) >= c.deadband_ay:
            curve = sign(ay)
        oversteer = sign(m) == -curve
    if curve > 0.0:
        wheel = LEFT_OUTER_FRONT if oversteer else LEFT_INNER_REAR
    else:
        wheel = RIGHT_OUTER_FRONT if oversteer else RIGHT_INNER_REAR
    return Rules(curve, oversteer, wheel)


class Pressures(NamedTuple):
    """ESP pressure requests of one sample (bar, >= 0), FL, FR, RL, RR."""

    fl: float
    fr: float
    rl: float
    rr: float


@hot(inline=True)
def _stepped(p: float, selected: bool, c) -> float:
    """One wheel's pressure stepping: p + p_up T_s up to p_max if selected, else p - p_down T_s down to 0."""
    if selected:
        return min(p + c.p_up * c.sample_time, c.p_max)
    return max(p - c.p_down * c.sample_time, 0.0)


@hot(inline=True)
def pressure_stepping_stage(last: Pressures, wheel: int, active: bool, c) -> Pressures:
    """Stage 4b (``duisburg``, ``improved``): pressure stepping (DESIGN §4.6).

    While active the selected wheel's pressure rises at p_up (bar/s) to p_max (bar); every other
    wheel's, and all of them once inactive, falls at p_down (bar/s) to 0, per sample of T_s (s):

        p_k = min(p_{k-1} + p_up T_s, p_max)   (selected, active)
        p_k = max(p_{k-1} - p_down T_s, 0)     (otherwise)
    """
    return Pressures(
        _stepped(last.fl, active and wheel == 0, c),
        _stepped(last.fr, active and wheel == 1, c),
        _stepped(last.rl, active and wheel == 2, c),
        _stepped(last.rr, active and wheel == 3, c),
    )


@hot(inline=True)
def _brake_pressure(force: float, rolling_radius: float, gain: float, p_max: float) -> float:
    """p = F_B R_w / k (bar) clamped to [0, p_max]."""
    return min(max(force_to_pressure(force, rolling_radius, gain), 0.0), p_max)


@hot(inline=True)
def allocation_stage(sensor, c, m: float, active: bool, work) -> Pressures:
    """Stage 4c (``redesigned``): the sensitivity allocation of M and its pressures (DESIGN §4.4, §4.6).

    Wheel positions from the CoG (x forward, y left): x = l_F front, -l_R rear; y = +T/2 left,
    -T/2 right. With the sensor's toe angles, F_max,i and F_y,i, :func:`.allocation.allocate`
    gives the brake forces F_B,i (N) for M (N m) while active (none otherwise), and
    p_i = F_B,i R_w / k (:func:`.allocation.force_to_pressure`) clamped to [0, p_max] (bar).
    ``work`` is the caller's (6, 4) scratch: rows x, y, delta, F_max, F_y, F_B.
    """
    x, y, delta, fmax, fy, force = work[0], work[1], work[2], work[3], work[4], work[5]
    for i in range(4):
        force[i] = 0.0
        front = i < 2
        x[i] = c.lf if front else -c.lr
        y[i] = 0.5 * (c.track_f if front else c.track_r) * (1.0 if i % 2 == 0 else -1.0)
        delta[i] = sensor[rec.S_DELTA + i]
        fmax[i] = sensor[rec.S_FMAX + i]
        fy[i] = sensor[rec.S_FY + i]
    if active:
        allocate(m, x, y, delta, fmax, fy, c.refined > 0.5, force)
    return Pressures(
        _brake_pressure(force[0], c.re_f, c.gain_f, c.p_max),
        _brake_pressure(force[1], c.re_f, c.gain_f, c.p_max),
        _brake_pressure(force[2], c.re_r, c.gain_r, c.p_max),
        _brake_pressure(force[3], c.re_r, c.gain_r, c.p_max),
    )


class EngineCut(NamedTuple):
    """The engine cut's state, input and output of :func:`engine_cut_stage`.

    ======  ==============================================================  =====
    field   meaning                                                         unit
    ======  ==============================================================  =====
    phase   0 off, 1 cut started (within the sample), 2 cut and held, 3 ramp -
    cut_t   time since the cut started                                      s
    ramp_t  time into the ramp                                              s
    limit   engine-torque limit (NO_TORQUE_LIMIT_NM: none)                  N m
    ======  ==============================================================  =====
    """

    phase: float
    cut_t: float
    ramp_t: float
    limit: float


@hot(inline=True)
def engine_cut_stage(last: EngineCut, started: bool, active: bool, c) -> EngineCut:
    """Stage 5: the three-phase engine-torque cut (DESIGN §4.5, §4.6), one sample of T_s (s).

    Phase 1, when an intervention starts (from off or during the ramp): limit 0, cut_t = 0.
    Phase 2: limit 0 while cut_t < cut_hold (counted from the start, the sample of the start
    included) or the ESP is active. Phase 3: limit = torque_full min(ramp_t / cut_ramp, 1),
    then NO_TORQUE_LIMIT_NM once ramp_t >= cut_ramp (phase 0).
    """
    phase, cut_t, ramp_t, limit = last
    ts = c.sample_time
    if started and (phase == 0.0 or phase == 3.0):
        phase = 1.0
        cut_t = 0.0
    if phase == 1.0 or phase == 2.0:
        limit = 0.0
        cut_t += ts
        phase = 2.0
        if cut_t >= c.cut_hold and not active:
            phase = 3.0
            ramp_t = 0.0
    elif phase == 3.0:
        ramp_t += ts
        limit = c.torque_full * min(ramp_t / c.cut_ramp, 1.0)
        if ramp_t >= c.cut_ramp:
            phase = 0.0
            limit = LIMIT_OFF
    return EngineCut(phase, cut_t, ramp_t, limit)


# --------------------------------------------------------------------------- the sample


@hot(borrowed=True)  # its 12 arrays are the caller's: reference counting them cost 0.2 us a sample
def controller_step(cs, sensor, meas, c, ep, es, speeds, swas, r_table, beta_table, work, view, act, out):
    """One controller sample: update the state ``cs``, write P_ESP/TORQUE_LIMIT/M_EXT into
    ``act`` and the sample's desired values, torque, activity and estimates into ``out``
    (:mod:`esp_cli.contract`'s ``O_*`` slots).

    What the stages read depends on ``c.signals``: ``ideal`` (0) the plant's sensor record
    ``sensor``, the report's oracle; ``estimated`` (1) the view ``view`` (sensor-record layout)
    that :func:`.estimation.estimation_stage` fills from the measured record ``meas`` alone, with
    the estimator's parameters ``ep`` and state ``es``. A sensor fault the estimator's monitor has
    latched switches the ESP off for good: no intervention, pressures released, no engine-torque
    limit (the ABS, part of the plant's brakes, keeps working). ``work`` is a :func:`new_work`
    scratch array the caller owns, so the sample allocates nothing."""
    variant = int(c.variant)
    if c.signals > 0.5:
        est = estimation_stage(es, meas, ep, cs[C_P], cs[C_P + 1], cs[C_P + 2], cs[C_P + 3], view)
        if cs[C_FAULT] == 0.0 and est.fault > 0.0:
            cs[C_FAULT] = est.fault  # latched here too: off for good, whatever the estimator does next
        signals = view
    else:
        signals = sensor
    fault = cs[C_FAULT]
    ref = reference_stage(signals, c, speeds, swas, r_table, beta_table)
    if c.ref_dyn > 0.5:
        ref = dynamic_reference_stage(cs, signals[rec.S_V], ref, c)
    tq = torque_stage(signals, c, ref)
    on = activation_stage(cs[C_ACTIVE] > 0.5, signals[rec.S_V], tq.m, ref.mu, c)
    if fault > 0.0 or not (finite(tq.m) and finite(signals[rec.S_V]) and finite(ref.mu)):
        on = Activation(False, False)  # off: a fault, or a signal no comparison can judge
    cs[C_ACTIVE] = 1.0 if on.active else 0.0
    cs[C_M] = tq.m if fault == 0.0 else 0.0
    cs[C_R_DES] = ref.r_des
    cs[C_BETA_DES] = ref.beta_des

    # the variant's action
    m_ext = 0.0
    p = Pressures(0.0, 0.0, 0.0, 0.0)
    if variant == DIRECT:
        m_ext = tq.m if on.active else 0.0
    elif variant == DUISBURG or variant == IMPROVED:
        rules = curve_rules_stage(
            variant, cs[C_CURVE], signals[rec.S_SWA], signals[rec.S_AY], signals[rec.S_R], ref.r_des, tq.m, c
        )
        cs[C_CURVE] = rules.curve
        last = Pressures(cs[C_P], cs[C_P + 1], cs[C_P + 2], cs[C_P + 3])
        p = pressure_stepping_stage(last, rules.wheel, on.active, c)
    elif variant == REDESIGNED:
        p = allocation_stage(signals, c, tq.m, on.active, work)
    if fault > 0.0:  # off: release at once (the brakes' own release rate applies)
        p = Pressures(0.0, 0.0, 0.0, 0.0)
    if variant != NONE and variant != DIRECT:
        cs[C_P], cs[C_P + 1], cs[C_P + 2], cs[C_P + 3] = p.fl, p.fr, p.rl, p.rr
    act[rec.M_EXT] = m_ext
    act[rec.P_ESP], act[rec.P_ESP + 1], act[rec.P_ESP + 2], act[rec.P_ESP + 3] = p.fl, p.fr, p.rl, p.rr

    if fault > 0.0:
        cs[C_PHASE], cs[C_CUT_T], cs[C_RAMP_T], cs[C_LIMIT] = 0.0, 0.0, 0.0, LIMIT_OFF
    elif c.engine_cut > 0.5 and variant != NONE:
        cut = engine_cut_stage(EngineCut(cs[C_PHASE], cs[C_CUT_T], cs[C_RAMP_T], cs[C_LIMIT]), on.started, on.active, c)
        cs[C_PHASE], cs[C_CUT_T], cs[C_RAMP_T], cs[C_LIMIT] = cut.phase, cut.cut_t, cut.ramp_t, cut.limit
    act[rec.TORQUE_LIMIT] = cs[C_LIMIT]

    out[O_R_DES] = ref.r_des
    out[O_BETA_DES] = ref.beta_des
    out[O_M] = tq.m if fault == 0.0 else 0.0
    out[O_ACTIVE] = cs[C_ACTIVE]
    out[O_V_REF] = signals[rec.S_VX]
    out[O_BETA_EST] = signals[rec.S_BETA]
    out[O_MU_EST] = ref.mu
    out[O_FAULT] = fault
