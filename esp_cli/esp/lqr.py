"""The ESP's LQR: single-track error model and a closed-form 2x2 CARE (DESIGN.md §4.2, §4.6).

Error model (report eq. 2.3, DESIGN §4.2), state e = [beta - beta_des, r - r_des] (rad, rad/s),
input the yaw moment M (N m), re-linearised at the current speed v:

    de/dt = A e + E M,   M = -K e,   J = int (e^T Q e + R M^2) dt

    A = [ -(C1 + C2)/(m v)            -1 + (C2 l_R - C1 l_F)/(m v^2) ]      E = [ 0     ]
        [ (C2 l_R - C1 l_F)/J_z       -(C1 l_F^2 + C2 l_R^2)/(J_z v)  ]          [ 1/J_z ]

Weights (DESIGN §4.6): Q = diag(1/beta_lim^2, 1/r_lim^2), R = 1/M_lim^2, recomputed every
controller step. K = R^-1 E^T P with P the stabilising solution of the continuous algebraic
Riccati equation (CARE), solved here in closed form (:func:`care_2x2`), so the gain can be
re-solved inside the compiled step loop every controller sample without allocating.

Sources: the report's eq. 2.3; the closed form is derived in :func:`care_2x2` from the
return-difference (Kalman) identity, the Riccati equation's entries and the 2x2 Lyapunov
equation; it agrees with ``scipy.linalg.solve_continuous_are`` (tests/test_lqr.py).
"""

from __future__ import annotations

import math

from ..fastmath import finite
from ..jit import hot

# |a12| below this times the size of A counts as zero when deciding stabilisability: an
# uncontrollable direction that rounding of the frame rotation leaves at ~1e-16.
_UNCONTROLLABLE_TOL = 8.0 * 2.220446049250313e-16


@hot
def esp_model(
    v: float, mass: float, yaw_inertia: float, lf: float, lr: float, c_front: float, c_rear: float
) -> tuple[float, float, float, float, float, float]:
    """(a11, a12, a21, a22, e1, e2): the single-track error model of DESIGN §4.2.

    v speed (m/s, > 0), mass m (kg), yaw_inertia J_z (kg m^2), lf/lr the distances l_F, l_R
    of the front/rear axle from the centre of gravity (m), c_front/c_rear the axle cornering
    stiffnesses C1, C2 (N/rad):

        a11 = -(C1 + C2) / (m v)                a12 = -1 + (C2 l_R - C1 l_F) / (m v^2)
        a21 = (C2 l_R - C1 l_F) / J_z           a22 = -(C1 l_F^2 + C2 l_R^2) / (J_z v)
        e1 = 0,  e2 = 1 / J_z

    (units: a11, a22 in 1/s; a12 dimensionless; a21 in 1/s^2; e2 in 1/(kg m^2)).
    det A = C1 C2 l^2 (1 + v^2 / v_ch^2) / (m J_z v^2), with v_ch the characteristic speed.
    """
    stab = c_rear * lr - c_front * lf
    a11 = -(c_front + c_rear) / (mass * v)
    a12 = -1.0 + stab / (mass * v * v)
    a21 = stab / yaw_inertia
    a22 = -(c_front * lf * lf + c_rear * lr * lr) / (yaw_inertia * v)
    return a11, a12, a21, a22, 0.0, 1.0 / yaw_inertia


@hot
def _care_frame(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, q1: float, q2: float, r: float
) -> tuple[float, float, float, float, float, float, float]:
    """(x, y, z, n1, n2, beta, g): the scaled CARE solution P' = [[x, y], [y, z]] in the frame
    where B points along the second axis (see :func:`care_2x2`); NaNs where no stabilising
    solution exists. beta = |B| > 0 is assumed (the caller handles B = 0)."""
    nan = math.nan
    beta = math.hypot(b1, b2)
    n1 = b1 / beta
    n2 = b2 / beta
    sg = beta / math.sqrt(r)
    g = sg * sg

    # step 1: the rotated frame, t1 = (n2, -n1), t2 = (n1, n2); At = T^T A T, Q' = g T^T Q T
    u1 = a11 * n2 - a12 * n1  # A t1
    u2 = a21 * n2 - a22 * n1
    w1 = a11 * n1 + a12 * n2  # A t2
    w2 = a21 * n1 + a22 * n2
    t11 = n2 * u1 - n1 * u2
    t12 = n2 * w1 - n1 * w2
    t21 = n1 * u1 + n2 * u2
    t22 = n1 * w1 + n2 * w2
    qq11 = g * (q1 * n2 * n2 + q2 * n1 * n1)
    qq12 = g * n1 * n2 * (q1 - q2)

    # stabilisable: the direction t1 is uncontrollable iff t12 = 0, its mode t11 must be stable
    size = abs(t11) + abs(t12) + abs(t21) + abs(t22)
    if abs(t12) <= _UNCONTROLLABLE_TOL * size and t11 >= -_UNCONTROLLABLE_TOL * size:
        return nan, nan, nan, nan, nan, nan, nan

    # step 2: closed-loop characteristic polynomial s^2 + al1 s + al0 (return difference)
    d1 = -(a11 + a22)
    d0 = a11 * a22 - a12 * a21
    c1 = a12 * n2 - a22 * n1  # adj(-A) B / beta
    c2 = a21 * n1 - a11 * n2
    s0 = g * (q1 * c1 * c1 + q2 * c2 * c2)
    s1 = g * (q1 * n1 * n1 + q2 * n2 * n2)
    al0 = math.hypot(d0, math.sqrt(s0))
    dl0 = s0 / (al0 + d0) if d0 > 0.0 else al0 - d0  # al0 - d0 without cancellation
    al1 = math.sqrt(d1 * d1 + 2.0 * dl0 + s1)
    if not (al0 > 0.0 and al1 > 0.0):  # a closed-loop pole on the imaginary axis (or NaN input)
        return nan, nan, nan, nan, nan, nan, nan

    # step 3: z from the trace, y from the determinant (or its division-free twin)
    z = (2.0 * dl0 + s1) / (al1 + d1) if d1 > 0.0 else al1 - d1
    if t11 < 0.0:
        y = (t21 * (dl0 - z * t11) + t12 * qq11 - 2.0 * t11 * qq12) / (t11 * t11 - al1 * t11 + al0)
    else:
        y = (dl0 + z * t11) / t12

    # step 4: x from the closed-loop Lyapunov equation, a sum of non-negative terms
    m1 = z - t22 if (t22 <= 0.0 or t11 < 0.0) else t11 + al1  # N11 = t11 + al1 = z - t22
    m2 = t21 - y  # N21
    v1 = n2 * m1 + n1 * m2  # T (m1, m2): back in the original frame, where Q is diagonal
    v2 = n2 * m2 - n1 * m1
    kn = y * m1 + z * m2
    x = (al0 * (qq11 + y * y) + g * (q1 * v1 * v1 + q2 * v2 * v2) + kn * kn) / (2.0 * al0 * al1)
    return x, y, z, n1, n2, beta, g


@hot
def _detectable(a11: float, a12: float, a21: float, a22: float, q1: float, q2: float) -> bool:
    """Detectability of (Q^1/2, A) for Q = diag(q1, q2) >= 0 (PBH): with q1, q2 > 0 every mode
    is observed; q2 = 0 leaves e2 unobserved iff a12 = 0 (mode a22), q1 = 0 leaves e1 unobserved
    iff a21 = 0 (mode a11); Q = 0 needs A Hurwitz. An unobserved mode must be stable."""
    if q1 > 0.0 and q2 > 0.0:
        return True
    if q1 > 0.0:
        return a12 != 0.0 or a22 < 0.0
    if q2 > 0.0:
        return a21 != 0.0 or a11 < 0.0
    return a11 + a22 < 0.0 and a11 * a22 - a12 * a21 > 0.0


@hot
def _valid(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, q1: float, q2: float, r: float
) -> bool:
    """Finite inputs, Q >= 0, R > 0."""
    total = a11 + a12 + a21 + a22 + b1 + b2 + q1 + q2 + r
    return finite(total) and q1 >= 0.0 and q2 >= 0.0 and r > 0.0  # finite(): isfinite folds (fastmath)


@hot
def care_2x2(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, q1: float, q2: float, r: float
) -> tuple[float, float, float]:
    """(p11, p12, p22): the stabilising solution P = P^T of the 2-state, single-input CARE

        A^T P + P A - P B R^-1 B^T P + Q = 0,   A = [[a11, a12], [a21, a22]], B = [b1, b2]^T,
        Q = diag(q1, q2) >= 0,  R = r > 0,

    the one that makes A - B K Hurwitz, K = R^-1 B^T P. P >= 0; P > 0 when (Q^1/2, A) is
    observable (q1, q2 > 0 always is). Units: [P] = [Q] s (A^T P has the units of Q).

    Derivation (closed form, every step division- and cancellation-aware):

    1. Scale and rotate. With beta = |B|, g = beta^2 / r, the orthonormal T = [t1, t2],
       t2 = B / beta = (n1, n2), t1 = (n2, -n1), T^T B = beta e2. In At = T^T A T, Q' = g T^T Q T,
       P' = g T^T P T the CARE reads At^T P' + P' At - P' e2 e2^T P' + Q' = 0: r and |B| are
       gone (the ESP's b2 ~ 3e-4 and r ~ 1e-8 only enter through g ~ 9), so the remaining
       arithmetic runs on numbers of the size of A and Q.
    2. Closed-loop polynomial. By the return-difference (Kalman) identity
       r d_cl(s) d_cl(-s) = r d(s) d(-s) + n(-s)^T Q n(s), with d(s) = det(sI - A) = s^2 + d1 s + d0,
       d_cl(s) = det(sI - A + B K) = s^2 + al1 s + al0 and n(s) = adj(sI - A) B = B s + adj(-A) B;
       comparing the coefficients of s^0 and s^2 (d_cl has the stable roots: al0, al1 > 0):
           al0 = sqrt(d0^2 + S0),                 S0 = g c^T Q c,  c = adj(-A) B / beta,
           al1 = sqrt(d1^2 + 2 (al0 - d0) + S1),  S1 = g n^T Q n,
       with al0 - d0 = S0 / (al0 + d0) when d0 > 0 (no cancellation).
    3. Gain. Write P' = [[x, y], [y, z]]; the scaled gain is e2^T P' = (y, z) and the closed loop
       F = At - e2 (y, z) = [[t11, t12], [t21 - y, t22 - z]]. Its trace -al1 gives
           z = al1 - d1 = (2 (al0 - d0) + S1) / (al1 + d1)     (second form when d1 > 0),
       its determinant al0 gives t12 y = (al0 - d0) + z t11. When t11 < 0 (and always when the
       direction t1 is uncontrollable, t12 = 0: the ESP model near v = sqrt((C2 l_R - C1 l_F)/m)
       ~ 4.5 m/s) the (1,1) and (1,2) entries of the CARE, with x eliminated, give a quadratic
       in y whose roots are this y and t21 - d_cl(-t11) / t12; Vieta's product then yields
           y = [t21 (al0 - d0 - z t11) + t12 q'11 - 2 t11 q'12] / d_cl(-t11),
       d_cl(-t11) = t11^2 - al1 t11 + al0 >= al0 > 0, with no division by t12.
    4. x. With the optimal gain the CARE is the Lyapunov equation F^T P' + P' F + W = 0,
       W = Q' + (y, z)^T (y, z). For 2x2, Cayley-Hamilton (al0 F^-1 = -N, N = F + al1 I)
       solves it as P' = (al0 W + N^T W N) / (2 al0 al1); its (1,1) entry, a sum of
       non-negative terms with N's first column (t11 + al1, t21 - y), is
           x = [al0 (q'11 + y^2) + (N e1)^T Q' (N e1) + ((y, z) . N e1)^2] / (2 al0 al1).
    5. Back: P = T P' T^T / g (and K = (y, z) T^T / beta, :func:`lqr_gain`).

    B = 0: P is the Lyapunov solution of A^T P + P A + Q = 0 when A is Hurwitz (step 4 with
    F = A, W = Q), K = 0.

    Returns NaNs when no such solution exists or the inputs are invalid: (A, B) not
    stabilisable (B = 0 and A not Hurwitz; or an uncontrollable mode -- t12 = 0 within
    rounding, mode t11 -- with t11 >= 0), (Q^1/2, A) not detectable (an unobserved mode
    with Re >= 0, e.g. q1 = 0, a21 = 0, a11 >= 0), non-finite input, q < 0 or r <= 0.
    (An undetectable pair without unobserved modes on the imaginary axis does have a
    stabilising solution, which scipy returns; it is not the unique P >= 0, and this function
    treats that case as invalid input.)

    Accuracy (tests/test_lqr.py): relative Frobenius error against a Newton-polished scipy
    solution <= 1e-12 over random problems (A ~ 1e-3..1e3, |B| ~ 1e-4..1, R ~ 1e-8..1), ~5e-16 on
    the ESP model from 5 to 60 m/s (where scipy itself is within 3e-11).
    """
    nan = math.nan
    if not _valid(a11, a12, a21, a22, b1, b2, q1, q2, r) or not _detectable(a11, a12, a21, a22, q1, q2):
        return nan, nan, nan
    if b1 == 0.0 and b2 == 0.0:
        d1 = -(a11 + a22)
        d0 = a11 * a22 - a12 * a21
        if not (d1 > 0.0 and d0 > 0.0):
            return nan, nan, nan
        den = 2.0 * d0 * d1
        return (
            (d0 * q1 + q1 * a22 * a22 + q2 * a21 * a21) / den,
            -(q1 * a12 * a22 + q2 * a11 * a21) / den,
            (d0 * q2 + q1 * a12 * a12 + q2 * a11 * a11) / den,
        )
    x, y, z, n1, n2, _, g = _care_frame(a11, a12, a21, a22, b1, b2, q1, q2, r)
    p11 = (n2 * n2 * x + 2.0 * n1 * n2 * y + n1 * n1 * z) / g
    p12 = (-n1 * n2 * x + (n2 * n2 - n1 * n1) * y + n1 * n2 * z) / g
    p22 = (n1 * n1 * x - 2.0 * n1 * n2 * y + n2 * n2 * z) / g
    return p11, p12, p22


@hot
def lqr_gain(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, q1: float, q2: float, r: float
) -> tuple[float, float]:
    """(k1, k2): the LQR gain K = R^-1 B^T P of :func:`care_2x2`, u = -K x.

    Evaluated in the rotated frame of :func:`care_2x2` as K = (y, z) T^T / |B|, i.e.
    k1 = (n2 y + n1 z) / |B|, k2 = (n2 z - n1 y) / |B| (same values as R^-1 B^T P, without
    the round trip through P). B = 0 with A Hurwitz gives K = 0; NaNs where care_2x2 has them.
    """
    nan = math.nan
    if not _valid(a11, a12, a21, a22, b1, b2, q1, q2, r) or not _detectable(a11, a12, a21, a22, q1, q2):
        return nan, nan
    if b1 == 0.0 and b2 == 0.0:
        p11, _, _ = care_2x2(a11, a12, a21, a22, b1, b2, q1, q2, r)
        return (nan, nan) if math.isnan(p11) else (0.0, 0.0)
    _, y, z, n1, n2, beta, _ = _care_frame(a11, a12, a21, a22, b1, b2, q1, q2, r)
    return (n2 * y + n1 * z) / beta, (n2 * z - n1 * y) / beta


@hot
def esp_gain(
    v: float,
    mass: float,
    yaw_inertia: float,
    lf: float,
    lr: float,
    c_front: float,
    c_rear: float,
    beta_lim: float,
    r_lim: float,
    m_lim: float,
) -> tuple[float, float]:
    """(k1, k2): the ESP's LQR gain at speed v, so that M = -(k1 e_beta + k2 e_r) (N m).

    Model :func:`esp_model` (v m/s > 0, SI vehicle data); weights of DESIGN §4.6:

        Q = diag(1 / beta_lim^2, 1 / r_lim^2),   R = 1 / M_lim^2,

    beta_lim in rad (atan(0.02 mu g)), r_lim in rad/s (k_r mu g / v), M_lim in N m (a weight,
    default 10 kN m, not a bound). k1 in N m/rad, k2 in N m s/rad; k2 > 0: a yaw rate above
    the desired one (e_r > 0, too far left) commands a clockwise moment M < 0.
    Finite for every v > 0, including the speed where a12 = 0 (the sideslip is then
    uncontrollable but stable); NaNs for invalid input.
    """
    a11, a12, a21, a22, e1, e2 = esp_model(v, mass, yaw_inertia, lf, lr, c_front, c_rear)
    q1 = 1.0 / (beta_lim * beta_lim)
    q2 = 1.0 / (r_lim * r_lim)
    r = 1.0 / (m_lim * m_lim)
    return lqr_gain(a11, a12, a21, a22, e1, e2, q1, q2, r)
