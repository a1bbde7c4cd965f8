"""Redesigned brake allocation: which wheel to brake, and how hard, for a yaw moment M.

Source: DESIGN.md §4.4 (the report's §3.3, eqs. (3.1)–(3.7), cleaned) and §4.6
("Redesigned allocation", "Force and pressure"). Conventions (DESIGN §2): ISO 8855 axes,
x forward, y left, z up; a yaw moment M > 0 turns the car left; wheels in the order FL, FR,
RL, RR; a brake force F_B >= 0 acts along the wheel's negative heading. Units: m, rad, N,
N·m, bar.

Per wheel i, at body position (x_i, y_i) from the CoG with toe angle δ_i:

    primary lever    h_i = y_i cos δ_i − x_i sin δ_i        M_PC,i = h_i F_B,i
    lateral lever    g_i = x_i cos δ_i + y_i sin δ_i        (moment of the side force: g_i F_y,i)
    side-force loss  ΔF_y,i = F_max,i − √(F_max,i² − F_B,i²)                  (at-limit, default)
                     ΔF_y,i = max(0, |F_y,i| − √(F_max,i² − F_B,i²))          (refined option)
    secondary moment M_SC,i = −sign(F_y,i) g_i ΔF_y,i = b_i ΔF_y,i,   b_i = −sign(F_y,i) g_i
    total            M_i(F_B) = h_i F_B + b_i ΔF_y,i(F_B)

The at-limit form is the refined one with |F_y| = F_max, and the code uses that identity:
every function below works with the "effective side force" |F_y|_eff = F_max (at-limit) or
min(|F_y|, F_max) (refined), so that ΔF_y(0) = 0 and an unbraked wheel makes no moment.
Below F_0 = √(F_max² − |F_y|_eff²) the braked tyre is still inside its friction circle
(ΔF_y = 0, M linear); above it M is convex (b > 0) or concave (b < 0), with at most one
stationary point, at the force F* = F_max |h| / √(h² + b²) (when h b < 0).

Sign handling: every solver works on the sign-normalised problem (h, b, m) → (s h, s b, |m|)
with s = sign(m), so a mirrored car (y → −y, δ → −δ, F_y → −F_y, hence h → −h, b → −b)
asked for −m runs bit-for-bit the same arithmetic and mirrors the wheel choice exactly.

All functions are ``@hot`` (numba ``njit``; plain Python with ``NUMBA_DISABLE_JIT=1``) and
allocate nothing: :func:`allocate` writes into the caller's ``out_force`` array of 4.
"""

from __future__ import annotations

import math

import numpy as np

from .. import fastmath
from ..jit import hot

ROOT_RTOL = 1e-9
"""A candidate F_B is a root of M(F_B) = m when |M(F_B) − m| <= ROOT_RTOL · S, with the
problem's moment scale S = |m| + (|h| + |b|) F_max. A spurious root of the squared
quadratic misses by 2 |b| √(F_max² − F_B²), far above this except within rounding of F_max,
where both roots coincide; genuine roots found in closed form or by bisection miss by
rounding only (≈ 1e-15 S; ≈ 1e-8 |b| F_max within a few ulp of F_max, where √ is steep)."""

FORCE_RTOL = 1e-12
"""Roots outside [0, F_cap] by at most FORCE_RTOL · F_max (rounding) are clipped into it."""

BISECTION_MAX = 200
"""Halvings at most; the bisection stops earlier, when the midpoint equals an end (≈ 55)."""


@hot
def _fy_eff(f_max: float, f_y: float, refined: bool) -> float:
    """Effective side-force magnitude |F_y|_eff (N): F_max (at-limit) or min(|F_y|, F_max) (refined)."""
    if f_max <= 0.0:
        return 0.0
    if refined:
        return min(abs(f_y), f_max)
    return f_max


@hot
def _loss(f_b: float, f_max: float, fy_eff: float) -> float:
    """ΔF_y = max(0, |F_y|_eff − √(F_max² − F_B²)) (N), F_B clipped to [0, F_max].

    F_max² − F_B² is evaluated as (F_max − F_B)(F_max + F_B): exactly 0 at F_B = F_max and
    accurate near it, where an FMA-contracted F_max·F_max − F_B·F_B leaves the rounding error
    of F_B² (≈ 1e-16 F_max², whose root is ≈ 1e-8 F_max).
    """
    if f_max <= 0.0:
        return 0.0
    f = min(max(f_b, 0.0), f_max)
    return max(0.0, fy_eff - math.sqrt((f_max - f) * (f_max + f)))


@hot
def _moment(f_b: float, h: float, b: float, f_max: float, fy_eff: float) -> float:
    """M(F_B) = h F_B + b ΔF_y(F_B) (N·m)."""
    return h * f_b + b * _loss(f_b, f_max, fy_eff)


@hot
def _peak_force(h: float, b: float, f_max: float) -> float:
    """F* = F_max |h| / √(h² + b²) (N); F_max when h = b = 0."""
    r = math.sqrt(h * h + b * b)
    if r == 0.0:
        return f_max
    return f_max * abs(h) / r


@hot
def lever_arms(x: float, y: float, delta: float):
    """Lever arms (h, g) in m of one wheel at body position (x, y) with toe angle δ (DESIGN §4.4).

    h = y cos δ − x sin δ (primary lever), g = x cos δ + y sin δ (lever of the side force).

    From first principles: the brake force F_B >= 0 points along the wheel's negative heading,
    F = −F_B (cos δ, sin δ), applied at r = (x, y); its yaw moment is the z-component of r × F,

        M_PC = x F_y − y F_x = x (−F_B sin δ) − y (−F_B cos δ) = (y cos δ − x sin δ) F_B = h F_B,

    so braking a left wheel (y > 0, δ = 0) gives M_PC = y F_B > 0: it turns the car left.
    The side force F_y acts along the wheel's lateral axis (−sin δ, cos δ); its moment is
    x (F_y cos δ) − y (−F_y sin δ) = (x cos δ + y sin δ) F_y = g F_y.

    Args:
        x: longitudinal position from the CoG (m); l_F for a front wheel, −l_R for a rear one.
        y: lateral position (m, left positive); ±T/2.
        delta: toe angle (rad, > 0 steers left).
    """
    c = math.cos(delta)
    s = math.sin(delta)
    return y * c - x * s, x * c + y * s


@hot
def report_arms(lf: float, track: float, delta: float):
    """The report's lever arms (p_x, p_y) in m of the front-left wheel (report §3.3, fig. 3.3–3.4).

        a = √(T²/4 + l_F²),   γ = atan(T / (2 l_F)),   p_x = a sin(γ − δ),   p_y = a cos(γ − δ).

    Correspondence with :func:`lever_arms` at (x, y) = (l_F, T/2): a sin γ = T/2 and
    a cos γ = l_F, so p_x = a sin γ cos δ − a cos γ sin δ = (T/2) cos δ − l_F sin δ = h and
    p_y = a cos γ cos δ + a sin γ sin δ = l_F cos δ + (T/2) sin δ = g. (The report's
    p_x multiplies the brake force, its p_y the side force, hence the names.) γ is computed
    as atan2(T, 2 l_F), which equals atan(T / (2 l_F)) for l_F > 0.

    Args:
        lf: CoG to front axle (m). track: front track width T_F (m). delta: toe angle δ_L (rad).
    """
    a = math.sqrt(0.25 * track * track + lf * lf)
    gamma = math.atan2(track, 2.0 * lf)
    return a * math.sin(gamma - delta), a * math.cos(gamma - delta)


@hot
def secondary_loss(f_b: float, f_max: float, f_y: float, refined: bool = False) -> float:
    """Side-force loss ΔF_y (N) of a tyre braked with F_B (DESIGN §4.4, report eq. (3.3)).

    At-limit (report, default):  ΔF_y = F_max − √(F_max² − F_B²)           (friction circle)
    refined:                     ΔF_y = max(0, |F_y| − √(F_max² − F_B²))

    F_B is clipped to [0, F_max]. In the refined form |F_y| is clipped to F_max (a tyre cannot
    carry more; this keeps ΔF_y(0) = 0). A wheel with F_max <= 0 (lifted) loses nothing.

    Args:
        f_b: brake force (N, >= 0). f_max: maximum transferable force F_max ≈ μ F_z (N).
        f_y: current side force (N, signed; used by the refined form only). refined: form switch.
    """
    return _loss(f_b, f_max, _fy_eff(f_max, f_y, refined))


@hot
def yaw_moment(f_b: float, h: float, g: float, f_max: float, f_y: float, refined: bool = False) -> float:
    """Total yaw moment (N·m) of braking one wheel with F_B (DESIGN §4.4, report eq. (3.4)).

        M(F_B) = M_PC + M_SC = h F_B + b ΔF_y(F_B),   b = −sign(F_y) g.

    The secondary term: braking reduces |F_y| by ΔF_y, i.e. changes the side force by
    −sign(F_y) ΔF_y, whose moment is g times that. With F_y = 0, b = 0 (no secondary effect).
    F_B is expected in [0, F_max]; the loss clips it there, the primary term uses it as given.
    """
    b = -fastmath.sign(f_y) * g
    return _moment(f_b, h, b, f_max, _fy_eff(f_max, f_y, refined))


@hot
def _root_at_limit(t: float, hs: float, bs: float, f_max: float, cap: float) -> float:
    """Smallest F_B in [0, cap] with hs F_B + bs (F_max − √(F_max² − F_B²)) = t > 0, else inf.

    The report's quadratic (3.7) multiplied by b² (same roots, no 1/b blow-up as b → 0):

        (b² + h²) F² + 2 h (F_max b − m) F + m (m − 2 F_max b) = 0,

    with discriminant/4 = b² E, E = F_max² (h² + b²) − (m − b F_max)² (E < 0: the level m is
    beyond the peak of M). Roots by the cancellation-free form q = −(B/2 + sign(B/2) |b| √E),
    F = q / A and C / q; each root in [0, cap] (to FORCE_RTOL) is checked against the
    unsquared equation (to ROOT_RTOL · S), smallest first. The sign-normalised coefficients
    are those of (3.7) exactly, since (h, b, m) → (s h, s b, s m) leaves them unchanged.
    """
    scale = t + (abs(hs) + abs(bs)) * f_max
    tol_f = FORCE_RTOL * f_max
    if bs == 0.0:  # no side force: M = h F_B
        if hs <= 0.0:
            return math.inf
        f = t / hs
        if f > cap + tol_f:
            return math.inf
        return min(f, cap)
    a = bs * bs + hs * hs
    half_b = hs * (f_max * bs - t)
    c = t * (t - 2.0 * f_max * bs)
    e = f_max * f_max * (hs * hs + bs * bs) - (t - bs * f_max) ** 2
    root_d = abs(bs) * math.sqrt(max(e, 0.0))
    q = -(half_b + (root_d if half_b >= 0.0 else -root_d))
    if q == 0.0:
        r1 = 0.0
        r2 = 0.0
    else:
        r1 = q / a
        r2 = c / q
    lo = min(r1, r2)
    hi = max(r1, r2)
    fy_eff = f_max
    for r in (lo, hi):
        if r < -tol_f or r > cap + tol_f:
            continue
        f = min(max(r, 0.0), cap)
        if abs(_moment(f, hs, bs, f_max, fy_eff) - t) <= ROOT_RTOL * scale:
            return f
    return math.inf


@hot
def _bisect(t: float, hs: float, bs: float, f_max: float, fy_eff: float, lo: float, hi: float) -> float:
    """Bisection on [lo, hi] where M − t is non-decreasing, M(lo) < t: the least F with M(F) >= t.

    Halves until the midpoint equals an end (machine precision, ≈ 55 halvings from a span of
    F_max) or BISECTION_MAX halvings; returns the upper end (M(hi) >= t, or hi itself if M
    never reached t but was accepted within tolerance by the caller).
    """
    for _ in range(BISECTION_MAX):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _moment(mid, hs, bs, f_max, fy_eff) >= t:
            hi = mid
        else:
            lo = mid
    return hi


@hot
def _root_refined(t: float, hs: float, bs: float, f_max: float, fy_eff: float, cap: float) -> float:
    """Smallest F_B in [0, cap] with M(F_B) = t > 0 for the refined loss, numerically; else inf.

    M is split into pieces on which it is monotone: [0, F_0] (ΔF_y = 0, M = h F_B linear,
    solved exactly F_B = t / h), then [F_0, cap], cut at F* when h b < 0 and F_0 < F* < cap
    (dM/dF_B = h + b F_B / √(F_max² − F_B²) is monotone in F_B there, so it changes sign at most
    once, at F*). M(0) = 0 < t, so the first piece whose right end reaches t (to ROOT_RTOL · S)
    holds the smallest crossing, which bisection then finds to machine precision.
    """
    scale = t + (abs(hs) + abs(bs)) * f_max
    tol_f = FORCE_RTOL * f_max
    tol_m = ROOT_RTOL * scale
    f0 = math.sqrt((f_max - fy_eff) * (f_max + fy_eff))
    c1 = min(f0, cap)
    if hs > 0.0:
        f = t / hs
        if f <= c1:
            return f
        if hs * c1 >= t - tol_m:  # reached at the end of the linear piece, to tolerance
            return c1
        if c1 >= cap:
            return cap if f <= cap + tol_f else math.inf
    elif c1 >= cap:
        return math.inf
    f_star = _peak_force(hs, bs, f_max)
    ends = (f_star if hs * bs < 0.0 and c1 < f_star < cap else cap, cap)
    lo = c1
    for hi in ends:
        if hi <= lo:
            continue
        if _moment(hi, hs, bs, f_max, fy_eff) >= t - tol_m:
            return _bisect(t, hs, bs, f_max, fy_eff, lo, hi)
        lo = hi
    return math.inf


@hot
def required_force(
    m: float, h: float, g: float, f_max: float, f_y: float, f_cap: float, refined: bool = False
) -> float:
    """Brake force F_B (N) this wheel alone needs for the yaw moment m (DESIGN §4.4/§4.6, report (3.6)–(3.7)).

    The smallest root in [0, F_cap] of M(F_B) = h F_B + b ΔF_y(F_B) = m, b = −sign(F_y) g;
    +inf when there is none (the wheel cannot produce m's sign, or not within its cap, or m is
    not finite). m = 0 needs 0.

    At-limit form: the report's quadratic (3.7), from squaring
    √(F_max² − F_B²) = F_max − (m − h F_B) / b,

        (1 + h²/b²) F_B² + (2 h F_max / b − 2 m h / b²) F_B + m²/b² − 2 m F_max / b = 0,

    solved in its b²-scaled form; a root counts only if it satisfies the unsquared equation to
    ROOT_RTOL · (|m| + (|h| + |b|) F_max). b = 0 (no side force): F_B = m / h.

    Refined form: numerically, by splitting [0, F_cap] into pieces on which M is monotone
    (the linear part below F_0 = √(F_max² − F_y²), and the curved part cut at its stationary
    point F*) and bisecting in the first piece that reaches m (see :func:`_root_refined`).

    Args:
        m: requested yaw moment (N·m, signed). h, g: lever arms (m) from :func:`lever_arms`.
        f_max: maximum transferable force (N). f_y: side force (N, signed). f_cap: allowed
        maximum brake force (N), e.g. :func:`force_cap`; clipped to F_max. refined: loss form.
    """
    if m == 0.0:
        return 0.0
    if not abs(m) < math.inf:  # inf or NaN: no finite force makes it
        return math.inf
    cap = min(f_cap, f_max)
    if not cap > 0.0:
        return math.inf
    s = fastmath.sign(m)
    t = abs(m)
    hs = s * h
    bs = -s * fastmath.sign(f_y) * g
    if refined:
        return _root_refined(t, hs, bs, f_max, _fy_eff(f_max, f_y, True), cap)
    return _root_at_limit(t, hs, bs, f_max, cap)


@hot
def _best_force(h: float, b: float, f_max: float, fy_eff: float, cap: float, s: float):
    """(F_B, M(F_B)) maximising s·M over [0, cap]; (0, 0) when no force helps.

    The maximum of the piecewise-smooth M lies at an end (0, cap), at the kink F_0, or at the
    stationary point F*: those are evaluated, the first strictly better one wins.
    """
    best_f = 0.0
    best_v = 0.0
    if not cap > 0.0:
        return best_f, best_v
    f0 = math.sqrt((f_max - fy_eff) * (f_max + fy_eff))
    f_star = _peak_force(h, b, f_max)
    for c in (min(f0, cap), min(f_star, cap), cap):
        v = s * _moment(c, h, b, f_max, fy_eff)
        if v > best_v:
            best_v = v
            best_f = c
    return best_f, s * best_v


@hot
def reachable_moment(
    h: float, g: float, f_max: float, f_y: float, f_cap: float, refined: bool = False, sign: float = 1.0
) -> float:
    """The largest yaw moment (N·m) of the sign ``sign`` this wheel makes with F_B in [0, F_cap].

    max over F_B in [0, F_cap] of sign·M(F_B), returned signed (sign · max, >= 0 times sign);
    0 when braking only makes the opposite sign. Used for the "closest wheel" rule of §4.6.
    """
    cap = min(f_cap, f_max)
    b = -fastmath.sign(f_y) * g
    return _best_force(h, b, f_max, _fy_eff(f_max, f_y, refined), cap, fastmath.sign(sign))[1]


@hot
def force_cap(h: float, g: float, f_max: float, f_y: float, m: float, refined: bool = False) -> float:
    """Allowed maximum brake force F_cap (N) of a wheel for the moment m (DESIGN §4.6, report §3.3).

    Helping secondary effect (b ΔF_y has m's sign, i.e. sign(b) = sign(m)), or none (b = 0,
    m = 0): F_cap = F_max — the wheel may be braked into the sliding region, the ABS bounds
    the slip. Opposing (sign(b) = −sign(m)): the safety threshold

        F* = F_max |h| / √(h² + b²),

    where that wheel's moment peaks. At-limit form, for F_B < F_max:
    dM/dF_B = h + b F_B / √(F_max² − F_B²), and at F* the root is
    √(F_max² − F*²) = F_max |b| / √(h² + b²), so dM/dF_B = h + b |h| / |b| = h − h = 0 when
    sign(b) = −sign(h) (the primary effect serves m, the secondary opposes it); M'' =
    b F_max² / (F_max² − F_B²)^{3/2} has the sign of b, i.e. opposite to h: a maximum of
    sign(h)·M. The refined moment is linear up to F_0 = √(F_max² − F_y²) (no side force lost),
    so with ``refined`` its peak, and the cap, is max(F*, F_0) (an extension of §4.6: F* alone
    would forbid forces that cost no side force). A wheel with F_max <= 0 gets 0.
    """
    if f_max <= 0.0:
        return 0.0
    b = -fastmath.sign(f_y) * g
    if m == 0.0 or b == 0.0 or fastmath.sign(b) == fastmath.sign(m):
        return f_max
    f_star = _peak_force(h, b, f_max)
    if refined:
        fy_eff = _fy_eff(f_max, f_y, True)
        f_star = max(f_star, math.sqrt((f_max - fy_eff) * (f_max + fy_eff)))
    return min(f_star, f_max)


@hot
def allocate(
    m: float,
    x: np.ndarray,
    y: np.ndarray,
    delta: np.ndarray,
    f_max: np.ndarray,
    f_y: np.ndarray,
    refined: bool,
    out_force: np.ndarray,
) -> float:
    """Redesigned brake allocation (DESIGN §4.4/§4.6, report §3.3): brake forces for the yaw moment m.

    Rounds (at most four, one wheel each), with the remainder m_k (m_0 = m):

    1. for every wheel not yet braked: h, g (:func:`lever_arms`), F_cap (:func:`force_cap`
       for m_k) and the force it alone needs, F_req (:func:`required_force`, inf if none);
    2. the wheel needing least force brakes with F_req: done (ties: the first in the order
       FL, FR, RL, RR — a mirror-consistent rule, since mirroring maps FL, FR, RL, RR to
       FR, FL, RR, RL and keeps front before rear);
    3. if every need is infinite, the wheel that gets closest — the largest reachable moment
       of m's sign (:func:`reachable_moment`) — brakes at the force reaching it (its cap in
       every case §4.6 names: F* is the opposing wheel's peak, a helping wheel's moment grows
       up to F_max); the remainder m_{k+1} = m_k − M_reached (same sign, smaller) goes to the
       next round. No wheel making m's sign at all: stop.

    Args:
        m: requested yaw moment (N·m, > 0 turns left). x, y: wheel positions from the CoG (m),
        arrays of 4 (FL, FR, RL, RR). delta: toe angles (rad). f_max: maximum transferable
        forces (N). f_y: side forces (N, signed, in the wheel frame). refined: secondary-loss
        form. out_force: output, brake forces (N, >= 0), zero for wheels not braked.

    Returns:
        The yaw moment Σ M_i(F_B,i) (N·m) the forces produce (= m to rounding when reachable).
    """
    for i in range(4):
        out_force[i] = 0.0
    if m == 0.0 or m != m:
        return 0.0
    remaining = m
    used = 0
    for _ in range(4):
        s = fastmath.sign(remaining)
        if s == 0.0:
            break
        best_need = math.inf
        best_i = -1
        for i in range(4):
            if used & (1 << i):
                continue
            h, g = lever_arms(x[i], y[i], delta[i])
            cap = force_cap(h, g, f_max[i], f_y[i], remaining, refined)
            need = required_force(remaining, h, g, f_max[i], f_y[i], cap, refined)
            if need < best_need:
                best_need = need
                best_i = i
        if best_i >= 0:
            out_force[best_i] = best_need
            break
        best_reach = 0.0
        best_j = -1
        best_f = 0.0
        best_m = 0.0
        for i in range(4):
            if used & (1 << i):
                continue
            h, g = lever_arms(x[i], y[i], delta[i])
            cap = force_cap(h, g, f_max[i], f_y[i], remaining, refined)
            b = -fastmath.sign(f_y[i]) * g
            f, mm = _best_force(h, b, f_max[i], _fy_eff(f_max[i], f_y[i], refined), min(cap, f_max[i]), s)
            if s * mm > best_reach:
                best_reach = s * mm
                best_j = i
                best_f = f
                best_m = mm
        if best_j < 0:
            break
        out_force[best_j] = best_f
        used |= 1 << best_j
        remaining -= best_m
    total = 0.0
    for i in range(4):
        if out_force[i] > 0.0:
            h, g = lever_arms(x[i], y[i], delta[i])
            total += yaw_moment(out_force[i], h, g, f_max[i], f_y[i], refined)
    return total


@hot
def force_to_pressure(f_b: float, rolling_radius: float, gain_n_m_per_bar: float) -> float:
    """Brake pressure p (bar) for the brake force F_B (DESIGN §4.4, §4.6 "Force and pressure").

        p = F_B R_w / k,   from F_B = k p / R_w (brake torque k p, N·m, over the rolling radius).

    Args:
        f_b: brake force (N). rolling_radius: effective rolling radius R_w (m).
        gain_n_m_per_bar: the wheel's brake gain k_i (N·m per bar).
    Works element-wise on arrays too.
    """
    return f_b * rolling_radius / gain_n_m_per_bar
