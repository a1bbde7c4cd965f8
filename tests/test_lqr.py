"""The closed-form 2x2 CARE and the ESP's LQR gain (esp_cli/esp/lqr.py, DESIGN.md §4.2, §4.6).

Tolerances (relative, Frobenius norm):

- P against ``scipy.linalg.solve_continuous_are``: <= 1e-8. scipy itself is not that accurate on
  every random problem (the Hamiltonian Schur method loses digits when the Riccati terms are far
  apart in size, e.g. expensive control of an unstable A, P ~ 1e9): the reference is therefore
  scipy's solution polished by Newton-Kleinman steps in 50-digit decimal arithmetic, and the raw
  scipy solution is compared wherever scipy agrees with its own polished value to 1e-9 (97 % of
  the random cases, asserted >= 95 %, scipy is up to 4e-3 off on the rest; all of the ESP cases
  from 5 to 60 m/s). Measured: closed form against the polished reference 1e-14 at worst on these
  random problems (<= 1e-12 on 5000 more in development), ~5e-16 on the ESP model.
- Riccati residual Res = A^T P + P A - P B R^-1 B^T P + Q: ||Res|| / ||Q|| <= 1e-8 on the ESP
  model. On random problems that ratio is no criterion -- the exactly rounded solution itself
  reaches ||Res|| / ||Q|| ~ 10 when A^T P and P B R^-1 B^T P are 1e10 times Q -- so there the
  residual is scaled by the size of its terms, ||Q|| + 2 ||A|| ||P|| + ||P B||^2 / R: <= 1e-8.
- A - B K Hurwitz: every eigenvalue's real part < 0.
"""

from __future__ import annotations

import decimal
import math

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from esp_cli.esp.lqr import care_2x2, esp_gain, esp_model, lqr_gain

RTOL = 1e-8  # relative Frobenius error of P (and K) against scipy
RES_TOL = 1e-8  # Riccati residual, normalised as stated in the module docstring
SCIPY_TRUSTED = 1e-9  # scipy counts as right where it is this close to its polished solution
N_RANDOM = 1200

# BMW-like single-track data (the brief's E60 numbers)
MASS = 1655.0  # kg
YAW_INERTIA = 3380.0  # kg m^2
LF = LR = 1.444  # m
C1, C2 = 90e3, 113e3  # N/rad
G = 9.81
BETA_LIM = math.atan(0.02 * G)  # rad
M_LIM = 10e3  # N m
ESP_SPEEDS = np.arange(5.0, 60.5, 1.0)  # m/s
V_UNCONTROLLABLE = math.sqrt((C2 * LR - C1 * LF) / MASS)  # a12 = 0 here (~4.48 m/s)
_ROT = np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]])


# --- helpers -----------------------------------------------------------------------------------


def _rel(x: np.ndarray, ref: np.ndarray) -> float:
    return float(np.linalg.norm(x - ref) / np.linalg.norm(ref))


def _mat(p: tuple[float, float, float]) -> np.ndarray:
    return np.array([[p[0], p[1]], [p[1], p[2]]])


def _residual(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float, p: np.ndarray) -> np.ndarray:
    pb = p @ b
    return a.T @ p + p @ a - np.outer(pb, pb) / r + np.diag(q)


def _scaled_residual(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float, p: np.ndarray) -> float:
    """||Res|| / (||Q|| + 2 ||A|| ||P|| + ||P B||^2 / R), Frobenius norms."""
    scale = np.linalg.norm(q) + 2.0 * np.linalg.norm(a) * np.linalg.norm(p) + np.linalg.norm(p @ b) ** 2 / r
    return float(np.linalg.norm(_residual(a, b, q, r, p)) / scale)


def _scipy(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float) -> np.ndarray:
    return solve_continuous_are(a, b.reshape(2, 1), np.diag(q), np.array([[r]]))


def _solve3(m: list[list[decimal.Decimal]], rhs: list[decimal.Decimal]) -> list[decimal.Decimal]:
    """Cramer's rule for a 3x3 system."""

    def det(c: list[list[decimal.Decimal]]) -> decimal.Decimal:
        return (
            c[0][0] * (c[1][1] * c[2][2] - c[1][2] * c[2][1])
            - c[0][1] * (c[1][0] * c[2][2] - c[1][2] * c[2][0])
            + c[0][2] * (c[1][0] * c[2][1] - c[1][1] * c[2][0])
        )

    d = det(m)
    out = []
    for j in range(3):
        mj = [[rhs[i] if k == j else m[i][k] for k in range(3)] for i in range(3)]
        out.append(det(mj) / d)
    return out


def _polish(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float, p0: np.ndarray, steps: int = 10):
    """Newton-Kleinman from scipy's P0 in 50-digit decimals: K = R^-1 B^T P, F = A - B K,
    F^T P + P F + Q + K^T R K = 0, repeated; converges quadratically from a stabilising P0.
    Returns (P, K) rounded to float."""
    with decimal.localcontext() as ctx:
        ctx.prec = 50
        dec = decimal.Decimal
        a11, a12, a21, a22 = (dec(float(v)) for v in a.ravel())
        b1, b2 = dec(float(b[0])), dec(float(b[1]))
        q1, q2, rr = dec(float(q[0])), dec(float(q[1])), dec(float(r))
        x11, x12, x22 = dec(float(p0[0, 0])), dec(float(0.5 * (p0[0, 1] + p0[1, 0]))), dec(float(p0[1, 1]))
        for _ in range(steps):
            k1 = (b1 * x11 + b2 * x12) / rr
            k2 = (b1 * x12 + b2 * x22) / rr
            f11, f12, f21, f22 = a11 - b1 * k1, a12 - b1 * k2, a21 - b2 * k1, a22 - b2 * k2
            m = [[2 * f11, 2 * f21, dec(0)], [f12, f11 + f22, f21], [dec(0), 2 * f12, 2 * f22]]
            rhs = [-(q1 + rr * k1 * k1), -(rr * k1 * k2), -(q2 + rr * k2 * k2)]
            x11, x12, x22 = _solve3(m, rhs)
        k1 = (b1 * x11 + b2 * x12) / rr
        k2 = (b1 * x12 + b2 * x22) / rr
        return np.array([[float(x11), float(x12)], [float(x12), float(x22)]]), np.array([float(k1), float(k2)])


def _stabilisable_detectable(a: np.ndarray, b: np.ndarray, q: np.ndarray) -> bool:
    """PBH: every eigenvalue with Re >= 0 is controllable through B and observable through Q^1/2."""
    for lam in np.linalg.eigvals(a):
        if lam.real >= 0.0:
            shifted = a - lam * np.eye(2)
            if np.linalg.matrix_rank(np.hstack([shifted, b.reshape(2, 1)])) < 2:
                return False
            if np.linalg.matrix_rank(np.vstack([shifted, np.diag(np.sqrt(q))])) < 2:
                return False
    return True


def _random_problem(rng: np.random.Generator):
    """A: one of three magnitude ranges (1e-2, 1, 1e2) times per-entry factors in [0.1, 10],
    random signs; B: |B| in [1e-4, 1], sometimes along an axis; Q: diagonal in [1, 1e4], one
    entry zero in 2 of 5 cases; R in [1e-8, 1]; a few exactly uncontrollable (a12 = 0, B = e2)
    and unobserved (a12 = 0, q2 = 0) structures."""
    scale = 10.0 ** rng.choice([-2.0, 0.0, 2.0])
    a = scale * rng.standard_normal(4) * 10.0 ** rng.uniform(-1.0, 1.0, 4)
    b = rng.standard_normal(2) * 10.0 ** rng.uniform(-4.0, 0.0)
    kind = rng.integers(6)
    if kind == 0:
        b[0] = 0.0  # the ESP's structure
    elif kind == 1:
        b[1] = 0.0
    q = 10.0 ** rng.uniform(0.0, 4.0, 2)
    zero = rng.integers(5)
    if zero < 2:
        q[zero] = 0.0
    if rng.random() < 0.05:
        a[1] = 0.0
    r = 10.0 ** rng.uniform(-8.0, 0.0)
    return a.reshape(2, 2), b, q, r


@pytest.fixture(scope="module")
def random_cases():
    """N_RANDOM stabilisable-and-detectable problems with the closed form, scipy and the
    polished reference."""
    rng = np.random.default_rng(20240611)
    cases = []
    drawn = 0
    while len(cases) < N_RANDOM:
        a, b, q, r = _random_problem(rng)
        drawn += 1
        if not _stabilisable_detectable(a, b, q):
            continue
        args = (*a.ravel(), *b, *q, r)
        p = _mat(care_2x2(*args))
        k = np.array(lqr_gain(*args))
        p_scipy = _scipy(a, b, q, r)
        p_ref, k_ref = _polish(a, b, q, r, p_scipy)
        cases.append((a, b, q, r, p, k, p_scipy, p_ref, k_ref))
    assert drawn < 3 * N_RANDOM  # the filter keeps most draws
    return cases


def _bmw(v: float):
    """(A, B, q, r) of the ESP model with the DESIGN §4.6 weights at speed v."""
    a11, a12, a21, a22, e1, e2 = esp_model(v, MASS, YAW_INERTIA, LF, LR, C1, C2)
    r_lim = 0.8 * G / v
    q = np.array([1.0 / BETA_LIM**2, 1.0 / r_lim**2])
    return np.array([[a11, a12], [a21, a22]]), np.array([e1, e2]), q, 1.0 / M_LIM**2, r_lim


# --- random problems ---------------------------------------------------------------------------


def test_random_against_polished_scipy(random_cases):
    assert len(random_cases) >= 1000  # the draws the fixture promises (1200), not fewer
    errors = [_rel(p, p_ref) for _, _, _, _, p, _, _, p_ref, _ in random_cases]
    assert max(errors) <= RTOL, max(errors)
    gain_errors = [_rel(k, k_ref) for *_, k, _, _, k_ref in random_cases]
    assert max(gain_errors) <= RTOL, max(gain_errors)


def test_random_against_raw_scipy(random_cases):
    trusted = [c for c in random_cases if _rel(c[6], c[7]) <= SCIPY_TRUSTED]
    assert len(trusted) >= 0.95 * len(random_cases)
    errors = [_rel(p, p_scipy) for _, _, _, _, p, _, p_scipy, _, _ in trusted]
    assert max(errors) <= RTOL, max(errors)


def test_random_residual_and_hurwitz(random_cases):
    for a, b, q, r, p, k, *_ in random_cases:
        assert np.all(np.isfinite(p)) and np.all(np.isfinite(k))
        assert _scaled_residual(a, b, q, r, p) <= RES_TOL
        assert np.all(np.linalg.eigvals(a - np.outer(b, k)).real < 0.0)
        assert np.all(np.linalg.eigvalsh(p) >= -1e-12 * np.linalg.norm(p))  # P >= 0


def test_gain_is_r_inverse_b_transpose_p(random_cases):
    for _a, b, _q, r, p, k, *_ in random_cases[:200]:
        scale = np.linalg.norm(b) * np.linalg.norm(p) / r  # B^T P may cancel: absolute check
        assert np.linalg.norm(k - b @ p / r) <= 1e-12 * scale


# --- the ESP model -----------------------------------------------------------------------------


def test_esp_model_entries():
    """The matrix of DESIGN §4.2, and its determinant C1 C2 l^2 (1 + v^2/v_ch^2) / (m J_z v^2)."""
    v = 20.0
    a11, a12, a21, a22, e1, e2 = esp_model(v, MASS, YAW_INERTIA, LF, LR, C1, C2)
    assert a11 == pytest.approx(-(C1 + C2) / (MASS * v), rel=1e-15)
    assert a12 == pytest.approx(-1.0 + (C2 * LR - C1 * LF) / (MASS * v * v), rel=1e-15)
    assert a21 == pytest.approx((C2 * LR - C1 * LF) / YAW_INERTIA, rel=1e-15)
    assert a22 == pytest.approx(-(C1 * LF**2 + C2 * LR**2) / (YAW_INERTIA * v), rel=1e-15)
    assert (e1, e2) == (0.0, 1.0 / YAW_INERTIA)
    wheelbase = LF + LR
    v_ch2 = C1 * C2 * wheelbase**2 / (MASS * (C2 * LR - C1 * LF))
    det = C1 * C2 * wheelbase**2 * (1.0 + v * v / v_ch2) / (MASS * YAW_INERTIA * v * v)
    assert a11 * a22 - a12 * a21 == pytest.approx(det, rel=1e-13)


@pytest.mark.parametrize("v", ESP_SPEEDS)
def test_esp_against_scipy(v):
    a, b, q, r, r_lim = _bmw(v)
    p = _mat(care_2x2(*a.ravel(), *b, *q, r))
    p_scipy = _scipy(a, b, q, r)
    p_ref, k_ref = _polish(a, b, q, r, p_scipy)
    assert _rel(p, p_scipy) <= RTOL
    assert _rel(p, p_ref) <= 1e-12
    assert np.linalg.norm(_residual(a, b, q, r, p)) / np.linalg.norm(q) <= RES_TOL
    k = np.array(esp_gain(v, MASS, YAW_INERTIA, LF, LR, C1, C2, BETA_LIM, r_lim, M_LIM))
    assert _rel(k, k_ref) <= RTOL
    assert _rel(k, b @ p_scipy / r) <= RTOL
    assert np.all(np.linalg.eigvals(a - np.outer(b, k)).real < 0.0)
    assert np.all(np.linalg.eigvalsh(p) > 0.0)
    # e_r > 0 (yawing left faster than desired) commands a clockwise moment: M = -K e < 0
    assert k[1] > 0.0
    assert -(k @ np.array([0.0, 0.1])) < 0.0


def test_esp_gain_is_lqr_gain_of_the_model():
    v = 30.0
    a, b, q, r, r_lim = _bmw(v)
    assert esp_gain(v, MASS, YAW_INERTIA, LF, LR, C1, C2, BETA_LIM, r_lim, M_LIM) == lqr_gain(*a.ravel(), *b, *q, r)


@pytest.mark.parametrize("v", [0.5, 1.0, 2.0, 4.0, V_UNCONTROLLABLE, 4.6])
def test_esp_low_speed_and_uncontrollable_point(v):
    """Below 5 m/s the controller still asks for the gain (it runs from 0.5 m/s). At
    v = sqrt((C2 l_R - C1 l_F)/m) a12 = 0: the side-slip error is uncontrollable but stable,
    the gain stays finite and continuous (scipy is 4e-4 off there, its polished value is not)."""
    a, b, q, r, r_lim = _bmw(v)
    p = _mat(care_2x2(*a.ravel(), *b, *q, r))
    p_ref, k_ref = _polish(a, b, q, r, _scipy(a, b, q, r))
    assert _rel(p, p_ref) <= RTOL
    k = np.array(esp_gain(v, MASS, YAW_INERTIA, LF, LR, C1, C2, BETA_LIM, r_lim, M_LIM))
    assert _rel(k, k_ref) <= RTOL
    assert np.all(np.linalg.eigvals(a - np.outer(b, k)).real < 0.0)
    assert k[1] > 0.0


def test_esp_gain_continuous_through_a12_zero():
    gains = []
    for dv in (-1e-6, -1e-12, 0.0, 1e-12, 1e-6):
        v = V_UNCONTROLLABLE + dv
        gains.append(esp_gain(v, MASS, YAW_INERTIA, LF, LR, C1, C2, BETA_LIM, 0.8 * G / v, M_LIM))
    gains = np.array(gains)
    assert np.all(np.isfinite(gains))
    assert np.max(np.abs(gains - gains[2])) <= 1e-4 * np.abs(gains[2]).max()


# --- special structures and invalid input ------------------------------------------------------


def test_b_zero_stable_is_lyapunov():
    a = np.array([[-1.0, 2.0], [-3.0, -0.5]])
    q = np.array([2.0, 5.0])
    p = _mat(care_2x2(*a.ravel(), 0.0, 0.0, *q, 1.0))
    assert _rel(p, solve_continuous_lyapunov(a.T, -np.diag(q))) <= 1e-14
    assert lqr_gain(*a.ravel(), 0.0, 0.0, *q, 1.0) == (0.0, 0.0)


@pytest.mark.parametrize(
    "a, b, q",
    [
        # uncontrollable (a12 = 0, B = e2) but stable mode a11 < 0
        ([[-2.0, 0.0], [3.0, 1.0]], [0.0, 1.0], [1.0, 2.0]),
        # the same rotated by 0.7 rad: B is an eigenvector of A, the other mode (-2) is stable
        (_ROT @ np.array([[-2.0, 0.0], [3.0, 1.0]]) @ _ROT.T, _ROT @ np.array([0.0, -0.25]), [0.5, 2.0]),
        # unobserved (q2 = 0, a12 = 0) but stable mode a22 < 0: P singular
        ([[1.0, 0.0], [2.0, -3.0]], [1.0, 0.0], [4.0, 0.0]),
        # Q = 0 with A Hurwitz: P = 0
        ([[-1.0, 1.0], [0.0, -2.0]], [0.3, 0.7], [0.0, 0.0]),
    ],
)
def test_stabilisable_detectable_structures(a, b, q):
    a, b, q, r = np.array(a), np.array(b), np.array(q), 0.5
    p = _mat(care_2x2(*a.ravel(), *b, *q, r))
    k = np.array(lqr_gain(*a.ravel(), *b, *q, r))
    p_ref, _ = _polish(a, b, q, r, _scipy(a, b, q, r))
    if np.linalg.norm(p_ref) == 0.0:
        assert np.all(p == 0.0)
    else:
        assert _rel(p, p_ref) <= 1e-12
    assert np.all(np.linalg.eigvals(a - np.outer(b, k)).real < 0.0)


@pytest.mark.parametrize(
    "a, b, q, r",
    [
        ([[0.5, 1.0], [0.0, -1.0]], [0.0, 0.0], [1.0, 1.0], 1.0),  # A unstable, B = 0
        ([[1.0, 0.0], [0.0, -2.0]], [0.0, 1.0], [1.0, 1.0], 1.0),  # uncontrollable unstable mode
        ([[0.0, 0.0], [1.0, -1.0]], [0.0, 1.0], [1.0, 1.0], 1.0),  # uncontrollable integrator
        ([[1.0, 1.0], [0.0, 2.0]], [1.0, 1.0], [1.0, 1.0], 1.0),  # B eigenvector, other mode +1
        ([[1.0, 1.0], [0.0, -1.0]], [0.0, 1.0], [0.0, 1.0], 1.0),  # undetectable: mode +1 unseen
        ([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], [0.0, 0.0], 1.0),  # Q = 0, A not Hurwitz
        ([[-1.0, 0.0], [0.0, -1.0]], [0.0, 1.0], [1.0, 1.0], 0.0),  # R = 0
        ([[-1.0, 0.0], [0.0, -1.0]], [0.0, 1.0], [-1.0, 1.0], 1.0),  # Q not >= 0
        ([[math.nan, 0.0], [0.0, -1.0]], [0.0, 1.0], [1.0, 1.0], 1.0),  # NaN input
    ],
)
def test_no_stabilising_solution_is_nan(a, b, q, r):
    args = (*np.ravel(a), *b, *q, r)
    assert all(math.isnan(v) for v in care_2x2(*args))
    assert all(math.isnan(v) for v in lqr_gain(*args))


def test_plain_python_matches_compiled():
    """The functions are plain-Python compatible (NUMBA_DISABLE_JIT=1 runs them as such)."""
    rng = np.random.default_rng(7)
    for _ in range(50):
        a, b, q, r = _random_problem(rng)
        if not _stabilisable_detectable(a, b, q):
            continue
        args = (*a.ravel(), *b, *q, r)
        compiled = np.array(care_2x2(*args))
        python = np.array(getattr(care_2x2, "py_func", care_2x2)(*args))
        assert np.linalg.norm(python - compiled) <= 1e-13 * np.linalg.norm(compiled)
    v = 25.0
    args = (v, MASS, YAW_INERTIA, LF, LR, C1, C2, BETA_LIM, 0.8 * G / v, M_LIM)
    assert np.allclose(getattr(esp_gain, "py_func", esp_gain)(*args), esp_gain(*args), rtol=1e-13, atol=0.0)


def test_compiled_input_check_refuses_nan_and_inf():
    """Under the project's fast-math flags numba folded math.isfinite to true, so a NaN model
    reached the Riccati solution; the check is compiled here as the controller runs it."""
    from esp_cli.esp.lqr import _valid

    good = (0.0, 1.0, -1.0, -2.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    assert _valid(*good)
    for k in range(9):
        for bad in (math.nan, math.inf, -math.inf):
            args = list(good)
            args[k] = bad
            assert not _valid(*args), (k, bad)
