"""Trigonometric helpers of the hot path, exact to rounding (within 2 ulp), cheaper than libm."""

from __future__ import annotations

import math

from ..jit import hot

# Cephes (S. L. Moshier; the library behind scipy.special) atan: a rational approximation
# on |z| <= 0.66 after reduction by pi/4 or pi/2, _MOREBITS the low part of pi/4.
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_MOREBITS = 6.123233995736765886130e-17
_P0, _P1, _P2, _P3, _P4 = (
    -8.750608600031904122785e-1, -1.615753718733365076637e1, -7.500855792314704667340e1,
    -1.228866684490136173410e2, -6.485021904942025371773e1,
)  # fmt: skip
_Q0, _Q1, _Q2, _Q3, _Q4 = (
    2.485846490142306297962e1, 1.650270098316988542046e2, 4.328810604912902668951e2,
    4.853903996359136964868e2, 1.945506571482613964425e2,
)  # fmt: skip


@hot
def atan(x: float) -> float:
    """atan x to within 2 ulp (1 ulp without fast-math), in a third of libm's time.

    |x| > tan(3 pi / 8): atan x = pi/2 - atan(1/x); |x| > 0.66: atan x = pi/4 +
    atan((x - 1) / (x + 1)); then atan z = z + z^3 P(z^2) / Q(z^2). glibc's atan is
    correctly rounded and pays for it: at 12 calls per tyre and step it was the largest
    single cost of the plant.
    """
    ax = abs(x)
    if ax > _T3P8:
        base, low, z = 0.5 * math.pi, _MOREBITS, -1.0 / ax
    elif ax > 0.66:
        base, low, z = 0.25 * math.pi, 0.5 * _MOREBITS, (ax - 1.0) / (ax + 1.0)
    else:
        base, low, z = 0.0, 0.0, ax
    z2 = z * z
    p = (((_P0 * z2 + _P1) * z2 + _P2) * z2 + _P3) * z2 + _P4
    q = ((((z2 + _Q0) * z2 + _Q1) * z2 + _Q2) * z2 + _Q3) * z2 + _Q4
    return math.copysign(base + (z + z * (z2 * p / q) + low), x)


# Cephes sin and cos polynomials on |r| <= pi/4
_S1, _S2, _S3, _S4, _S5, _S6 = (
    -1.66666666666666307295e-1, 8.33333333332211858878e-3, -1.98412698295895385996e-4,
    2.75573136213857245213e-6, -2.50507477628578072866e-8, 1.58962301576546568060e-10,
)  # fmt: skip
_C1, _C2, _C3, _C4, _C5, _C6 = (
    4.16666666666665929218e-2, -1.38888888888730564116e-3, 2.48015872888517045348e-5,
    -2.75573141792967388112e-7, 2.08757008419747316778e-9, -1.13585365213876817300e-11,
)  # fmt: skip
_PIO2_HI = 1.5707963267341256  # pi/2 to 33 bits: x - _PIO2_HI is exact for pi/4 <= x <= pi
_PIO2_LO = 6.0771005065061922e-11  # pi/2 - _PIO2_HI


@hot
def sin(x: float) -> float:
    """sin x to within 1.5 ulp for |x| <= 3 pi / 4 (libm beyond), in half of libm's time.

    |x| <= pi/4: sin x = x + x^3 S(x^2); up to 3 pi / 4: sin x = cos r = 1 - r^2 / 2 +
    r^4 C(r^2) with r = |x| - pi/2. The Magic Formula's sin(C atan y) stays in this range
    except deep in longitudinal slip (C_x atan y > 3 pi / 4), where libm takes over.
    """
    ax = abs(x)
    if ax <= 0.25 * math.pi:
        z = ax * ax
        v = ax + ax * z * (((((_S6 * z + _S5) * z + _S4) * z + _S3) * z + _S2) * z + _S1)
    elif ax <= 0.75 * math.pi:
        r = (ax - _PIO2_HI) - _PIO2_LO
        z = r * r
        v = 1.0 - 0.5 * z + z * z * (((((_C6 * z + _C5) * z + _C4) * z + _C3) * z + _C2) * z + _C1)
    else:
        return math.sin(x)
    return math.copysign(v, x)


@hot
def cos_sin(angle: float):
    """(cos, sin) of an angle; Taylor series to rounding precision for |angle| <= 0.05 rad.

    Toe angles are mostly small (rear compliance steer, straight running); the series
    (cos to angle^8, sin to angle^7, omitted terms < 1e-17) saves two libm calls.
    """
    if abs(angle) <= 0.05:
        a2 = angle * angle
        c = 1.0 - a2 * (0.5 - a2 * (1.0 / 24.0 - a2 * (1.0 / 720.0 - a2 / 40320.0)))
        sn = angle * (1.0 - a2 * (1.0 / 6.0 - a2 * (1.0 / 120.0 - a2 / 5040.0)))
        return c, sn
    return math.cos(angle), math.sin(angle)


@hot
def sin_n_atan(n: float, x: float) -> float:
    """sin(n atan x) for x >= 0.

    With theta = atan x, cos theta = 1 / sqrt(1 + x^2) and sin theta = x cos theta, the
    integer part m of n (1..4) is done by angle addition and the rest e = n - m by
    :func:`cos_sin` when |e theta| <= 0.05; otherwise plain libm. MF load-stiffness
    terms use n near 2 (PKY4), where this saves a sine per tyre and step.
    """
    theta = atan(x)
    m = int(n + 0.5)
    rest = (n - m) * theta
    if m < 1 or m > 4 or abs(rest) > 0.05:
        return math.sin(n * theta)
    c1 = 1.0 / math.sqrt(1.0 + x * x)
    s1 = x * c1
    cm, sm = c1, s1
    for _ in range(m - 1):
        cm, sm = cm * c1 - sm * s1, sm * c1 + cm * s1
    ce, se = cos_sin(rest)
    return sm * ce + cm * se


@hot
def cos_c_atan(c: float, y: float) -> float:
    """cos(c atan y): with theta = atan y, cos theta = 1/sqrt(1 + y^2), sin theta = y cos theta,
    cos(c theta) = cos theta cos((c-1) theta) - sin theta sin((c-1) theta), the small angle
    (c - 1) theta by :func:`cos_sin` (libm when it is not small)."""
    theta = atan(y)
    rest = (c - 1.0) * theta
    if abs(rest) > 0.05:
        return math.cos(c * theta)
    c1 = 1.0 / math.sqrt(1.0 + y * y)
    s1 = y * c1
    cr, sr = cos_sin(rest)
    return c1 * cr - s1 * sr
