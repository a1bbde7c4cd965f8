"""Metrics on synthetic traces whose answers are known by hand.

Each trace is built from a formula; each expected value is worked out from that formula
(the arithmetic is in the comments), never taken from the code under test. Tolerances are
stated with the bound they come from. Most traces use a 1 kHz grid (DT = 1 ms); the only
errors are then linear interpolation between samples (<= dt^2/8 · |f''| for a value,
that divided by |f'| for a crossing instant) and floating point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest
from scipy.optimize import brentq

from esp_cli import metrics as m

DT = 1e-3
G = 9.81
COLUMNS = ("t", "x", "y", "psi", "vx", "vy", "v", "yaw_rate", "beta", "ay", "delta_sw", "phi")
COLUMNS += ("p_fl_bar", "p_fr_bar", "p_rl_bar", "p_rr_bar")


def grid(t_end: float, dt: float = DT) -> np.ndarray:
    """0, dt, …, t_end (inclusive): integer multiples of dt, so t = 1.0 is a sample."""
    return np.arange(int(round(t_end / dt)) + 1) * dt


def frame(t: np.ndarray, **cols) -> pd.DataFrame:
    """A run's time series with every required column; those not given are zero, except the
    speed v, which defaults to a moving car's 20 m/s."""
    data = {"t": t}
    for name in COLUMNS[1:]:
        value = cols.pop(name, 20.0 if name == "v" else 0.0)
        data[name] = np.broadcast_to(np.asarray(value, dtype=float), t.shape).copy()
    assert not cols, f"unknown columns {sorted(cols)}"
    return pd.DataFrame(data)


# ---------------------------------------------------------------------------------------
# status (DESIGN §4.6)
# ---------------------------------------------------------------------------------------


def test_status_spun_when_beta_ramps_past_20_deg():
    t = grid(3.0)
    # beta = 10 deg/s · t: 20 deg at t = 2 s, 30 deg at the end -> spun
    assert m.status(frame(t, beta=np.radians(10.0 * t))) == "spun"
    # the same ramp stopped at 19.9 deg never exceeds 20 deg -> ok
    assert m.status(frame(t, beta=np.radians(np.minimum(10.0 * t, 19.9)))) == "ok"
    # negative side counts too: -30 deg at the end
    assert m.status(frame(t, beta=np.radians(-10.0 * t))) == "spun"
    # a custom limit: 30 deg ramp against a 35 deg limit -> ok
    assert m.status(frame(t, beta=np.radians(10.0 * t)), beta_limit_deg=35.0) == "ok"


def test_status_ignores_side_slip_at_rest():
    """Below 2 m/s side slip means nothing (atan2 of two near-zero speeds): not judged."""
    t = grid(3.0)
    v = np.where(t < 2.0, 20.0, 0.5)  # stops at 2 s
    beta = np.where(t < 2.0, 0.0, np.radians(90.0))  # a wild beta only once stopped
    assert m.status(frame(t, v=v, beta=beta)) == "ok"
    assert m.general_metrics(frame(t, v=v, beta=beta))["max_abs_beta_deg"] == 0.0
    assert m.status(frame(t, v=np.full_like(t, 9.0), beta=beta)) == "spun"


def test_status_judges_side_slip_above_30_kmh_only():
    """DESIGN §4.6: a car crawling at full lock (large geometric beta) has not spun; the side-slip
    test applies above 30 km/h (8.33 m/s), the heading test at any speed above 2 m/s."""
    t = grid(3.0)
    beta = np.radians(np.full_like(t, 40.0))
    assert m.status(frame(t, v=np.full_like(t, 8.3), beta=beta)) == "ok"
    assert m.status(frame(t, v=np.full_like(t, 8.4), beta=beta)) == "spun"
    assert m.status(frame(t, v=np.full_like(t, 5.0), x=5.0 * t, psi=math.radians(91.0))) == "spun"


def test_status_heading_against_path():
    t = grid(1.0)
    x = 20.0 * t
    # straight path (default heading 0): 91 deg off -> spun, 89 deg -> ok
    assert m.status(frame(t, x=x, psi=math.radians(91.0))) == "spun"
    assert m.status(frame(t, x=x, psi=math.radians(89.0))) == "ok"
    # path heading 60 deg: psi 140 deg differs by 80 deg -> ok; psi -40 deg by 100 deg -> spun
    assert m.status(frame(t, x=x, psi=math.radians(140.0)), path_heading=lambda _: math.radians(60.0)) == "ok"
    assert m.status(frame(t, x=x, psi=math.radians(-40.0)), path_heading=lambda _: math.radians(60.0)) == "spun"
    # an unwrapped heading 2 pi + 0.1 rad is 0.1 rad (5.7 deg) off a straight path -> ok
    assert m.status(frame(t, x=x, psi=2 * math.pi + 0.1)) == "ok"
    # a path heading function that only takes scalars (math.atan): heading atan(0.01 x);
    # psi = that heading + 95 deg everywhere -> spun; + 85 deg -> ok
    heading = np.arctan(0.01 * x)
    assert m.status(frame(t, x=x, psi=heading + math.radians(95)), lambda xi: math.atan(0.01 * xi)) == "spun"
    assert m.status(frame(t, x=x, psi=heading + math.radians(85)), lambda xi: math.atan(0.01 * xi)) == "ok"


# ---------------------------------------------------------------------------------------
# general
# ---------------------------------------------------------------------------------------


def test_general_metrics():
    t = grid(2.0)
    ts = frame(
        t,
        ay=4.0 * np.sin(2 * np.pi * t),  # |a_y| max 4 at t = 0.25 s (a sample)
        phi=-0.05 * np.sin(2 * np.pi * t),  # |phi| max 0.05 rad = 2.864789 deg
        beta=np.radians(7.0) * np.sin(np.pi * t),  # max 7 deg at t = 0.5 s
        yaw_rate=-np.radians(30.0) * np.sin(np.pi * t),  # |r| max 30 deg/s at t = 0.5 s
        p_rl_bar=80.0 * t,  # 160 bar at the end, the largest of the four
        p_fl_bar=50.0,
    )
    out = m.general_metrics(ts)
    assert out["max_abs_ay_mps2"] == pytest.approx(4.0, rel=1e-12)
    assert out["max_roll_deg"] == pytest.approx(0.05 * 180 / math.pi, rel=1e-12)
    assert out["max_abs_beta_deg"] == pytest.approx(7.0, rel=1e-12)
    assert out["max_abs_yaw_rate_degps"] == pytest.approx(30.0, rel=1e-12)
    assert out["duration_s"] == pytest.approx(2.0, rel=1e-12)
    assert out["max_brake_pressure_bar"] == pytest.approx(160.0, rel=1e-12)


# ---------------------------------------------------------------------------------------
# lane change (ISO 3888)
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Gate:
    section: int
    x_start: float
    x_end: float
    y_min: float
    y_max: float


# Two gates on a straight course; the course is x in [0, 40].
GATES = (Gate(1, 0.0, 15.0, -1.2, 1.2), Gate(3, 30.0, 40.0, -1.5, 1.5))
# Body 4.8 m × 1.8 m, centre 0.3 m ahead of the CoG: corners at 0.3 ± 2.4 = +2.7 / -2.1 m
# along the heading and ±0.9 m across it.
BODY = {"body_length": 4.8, "body_width": 1.8, "body_centre_ahead": 0.3}


def straight_run(y: float | np.ndarray = 0.0, psi: float = 0.0, dt: float = 0.01, beta: float = 0.0):
    """CoG at x = -20 + 20 t (m), t in [0, 5] s: the course end x = 40 is passed at t = 3 s."""
    t = grid(5.0, dt)
    x = -20.0 + 20.0 * t
    return frame(t, x=x, y=y, psi=psi, v=20.0, vx=20.0, beta=beta)


def test_lane_change_straight_run_clears_the_gates():
    # y = 0.25: corners at y = 0.25 ± 0.9 = [-0.65, 1.15], inside [-1.2, 1.2] and [-1.5, 1.5]
    out = m.lane_change_metrics(straight_run(0.25), GATES, lambda x: 0.0 * x, **BODY)
    assert out["cone_hits"] == 0
    assert out["course_passed"] is True
    assert out["max_lateral_deviation_m"] == pytest.approx(0.25, rel=1e-12)  # |0.25 - 0|
    assert out["exit_speed_mps"] == pytest.approx(20.0, rel=1e-12)
    assert out["max_abs_beta_deg"] == 0.0
    assert out["max_abs_yaw_rate_degps"] == 0.0


def test_lane_change_shifted_run_hits_one_boundary():
    # y = 0.35: left corners at 1.25 > 1.2 (gate 1 left) but < 1.5 (gate 3); right corners at -0.55
    ts = straight_run(0.35)
    assert m.cone_hit_boundaries(ts, GATES, **BODY) == [(1, "left")]
    out = m.lane_change_metrics(ts, GATES, lambda x: 0.0 * x, **BODY)
    assert out["cone_hits"] == 1
    assert out["course_passed"] is False
    # the mirror: y = -0.35 hits gate 1's right boundary only
    assert m.cone_hit_boundaries(straight_run(-0.35), GATES, **BODY) == [(1, "right")]


def test_lane_change_rotated_body_hits_one_boundary():
    # CoG on y = 0, body turned psi = 0.12 rad (crabbing, beta = -0.12 rad = 6.9 deg: still ok).
    # sin 0.12 = 0.119712, cos 0.12 = 0.992809; corner y = along · sin psi + across · cos psi:
    #   front left  2.7 · 0.119712 + 0.9 · 0.992809 = 0.323222 + 0.893528 = 1.216750 > 1.2  hit
    #   front right 0.323222 - 0.893528 = -0.570306                                    clear
    #   rear left  -2.1 · 0.119712 + 0.893528 = -0.251395 + 0.893528 = 0.642133          clear
    #   rear right -0.251395 - 0.893528 = -1.144923 > -1.2                                clear
    # and 1.216750 < 1.5 clears gate 3: exactly one hit, gate 1 left.
    ts = straight_run(0.0, psi=0.12, beta=-0.12)
    assert m.cone_hit_boundaries(ts, GATES, **BODY) == [(1, "left")]
    out = m.lane_change_metrics(ts, GATES, lambda x: 0.0 * x, **BODY)
    assert out["cone_hits"] == 1
    assert out["course_passed"] is False
    assert out["max_abs_beta_deg"] == pytest.approx(math.degrees(0.12), rel=1e-12)
    # 0.10 rad clears: 2.7 · 0.099833 + 0.9 · 0.995004 = 0.269550 + 0.895504 = 1.165054 < 1.2
    assert m.lane_change_metrics(straight_run(0.0, psi=0.10), GATES, lambda x: 0.0 * x, **BODY)["cone_hits"] == 0


def test_lane_change_counts_each_gate_side_once():
    # y = 1.0: left corners at 1.9 > 1.2 and > 1.5, in both gates, at many samples and by two
    # corners each: 2 hits (one per gate); right corners at 0.1 are clear.
    ts = straight_run(1.0)
    assert m.cone_hit_boundaries(ts, GATES, **BODY) == [(1, "left"), (3, "left")]
    assert m.lane_change_metrics(ts, GATES, lambda x: 0.0 * x, **BODY)["cone_hits"] == 2


def test_lane_change_only_counts_corners_within_a_gate():
    # The CoG leaves the lane (y = 2) only for 18 < x < 27: then the corners' x lies in
    # [18 - 2.1, 27 + 2.7] = [15.9, 29.7], between gate 1 (ends at 15) and gate 3 (starts at 30):
    # no hit, and the run passes; the deviation from the centre line y = 0 is 2 m.
    t = grid(5.0, 0.01)
    x = -20.0 + 20.0 * t
    y = np.where((x > 18.0) & (x < 27.0), 2.0, 0.0)
    ts = frame(t, x=x, y=y, v=20.0)
    out = m.lane_change_metrics(ts, GATES, lambda x: 0.0 * x, **BODY)
    assert out["cone_hits"] == 0
    assert out["course_passed"] is True
    assert out["max_lateral_deviation_m"] == pytest.approx(2.0, rel=1e-12)


def test_lane_change_gate_shorter_than_a_sample_step():
    # dt = 0.05 s at 20 m/s: x steps 1 m. A 0.1 m gate at x in [10.0, 10.1]: the corner samples
    # (x_cg + 2.7, x_cg - 2.1 at integer x_cg) are at …, 9.7, 10.7, … and 9.9, 10.9, …, never
    # inside it; the corner paths still cross it between samples. y = 0.35: left corners at
    # y = 1.25 > 1.2 -> one hit, found only from the crossings of x_start / x_end.
    gate = (Gate(1, 10.0, 10.1, -1.2, 1.2),)
    assert m.cone_hit_boundaries(straight_run(0.35, dt=0.05), gate, **BODY) == [(1, "left")]
    assert m.cone_hit_boundaries(straight_run(0.25, dt=0.05), gate, **BODY) == []


def test_cone_hit_spans_of_a_car_that_backs_out_and_re_enters_match_a_dense_resampling():
    # The CoG runs x = 10 + 25 sin(0.9 t) (through gate 1 [0, 15], out past it, back in, out
    # below it, ...) while weaving y = 1.3 sin(1.7 t) and yawing psi = 0.4 sin(0.6 t), sampled
    # at 0.1 s. Oracle, independent of the code: each corner path linearly interpolated at 400
    # points per sample step; a hit is a point with x in the gate and y beyond a boundary; its
    # span the min/max of those points' x. The code reads the span at the samples and at the
    # gate edges' crossings, so its span lies inside the oracle's, by less than one sample's
    # x step of a corner: 25 * 0.9 * 0.1 + |(2.7, 0.9)| * 0.4 * 0.6 * 0.1 = 2.318 m (the dense step,
    # 6 mm, is the oracle's own error).
    t = grid(30.0, 0.1)
    x = 10.0 + 25.0 * np.sin(0.9 * t)
    y = 1.3 * np.sin(1.7 * t)
    psi = 0.4 * np.sin(0.6 * t)
    ts = frame(t, x=x, y=y, psi=psi)
    along, across = (0.3 + 2.4, 0.3 - 2.4), (0.9, -0.9)
    fine = np.linspace(0.0, t[-1], (t.size - 1) * 400 + 1)
    expected = []
    for gate in GATES:
        xs, ys = [], []
        for a in along:
            for b in across:
                cx = x + a * np.cos(psi) - b * np.sin(psi)
                cy = y + a * np.sin(psi) + b * np.cos(psi)
                fx, fy = np.interp(fine, t, cx), np.interp(fine, t, cy)
                inside = (fx >= gate.x_start) & (fx <= gate.x_end)
                xs.append(fx[inside])
                ys.append(fy[inside])
        xs, ys = np.concatenate(xs), np.concatenate(ys)
        for side, beyond in (("left", ys > gate.y_max), ("right", ys < gate.y_min)):
            if beyond.any():
                expected.append((gate.section, side, xs[beyond].min(), xs[beyond].max()))
    spans = m.cone_hit_spans(ts, GATES, **BODY)
    assert [(g, side) for g, side, _, _ in spans] == [(g, side) for g, side, _, _ in expected]
    assert len(spans) == 4  # both sides of both gates
    for (_, _, lo, hi), (_, _, lo_ref, hi_ref) in zip(spans, expected, strict=True):
        assert lo_ref - 6e-3 <= lo <= lo_ref + 2.32, (lo, lo_ref)
        assert hi_ref - 2.32 <= hi <= hi_ref + 6e-3, (hi, hi_ref)


def _spans_by_loop(x, y, psi, gates):
    """The documented rule point by point (a plain loop, for the test): per corner, every sample
    with its x in the gate, and every segment's crossing of x_start / x_end (interpolated)."""
    out = []
    for gate in gates:
        points = []
        for a in (0.3 + 2.4, 0.3 - 2.4):
            for b in (0.9, -0.9):
                cx = [xi + a * math.cos(p) - b * math.sin(p) for xi, p in zip(x, psi, strict=True)]
                cy = [yi + a * math.sin(p) + b * math.cos(p) for yi, p in zip(y, psi, strict=True)]
                points += [(u, v) for u, v in zip(cx, cy, strict=True) if gate.x_start <= u <= gate.x_end]
                for k in range(len(cx) - 1):
                    for level in (gate.x_start, gate.x_end):
                        u0, u1 = cx[k], cx[k + 1]
                        if (u0 - level) * (u1 - level) <= 0 and u0 != u1:
                            points.append((level, cy[k] + (level - u0) / (u1 - u0) * (cy[k + 1] - cy[k])))
        for side, sign, bound in (("left", 1.0, gate.y_max), ("right", -1.0, gate.y_min)):
            xs = [u for u, v in points if sign * v > sign * bound]
            if xs:
                out.append((gate.section, side, min(xs), max(xs)))
    return out


def test_cone_hit_spans_are_the_rule_applied_point_by_point():
    # Reversing and weaving cars, short and NaN-glitched traces: the spans are those of the rule
    # applied sample by sample and crossing by crossing (a loop), to rounding (1e-9 m). A glitched
    # row (NaN x or psi) hides only its own corners' points, not a neighbour's.
    rng = np.random.default_rng(7)
    cases = [
        (np.array([np.nan, 0.0]), np.array([0.0, 1.9]), np.zeros(2)),  # the finite sample hits (x 2.7)
        (np.array([-30.0, 2.0, 5.0, 8.0]), np.array([0.0, 0.0, 0.0, 1.9]), np.array([0.0, 0.0, np.nan, 0.0])),
    ]
    for n in (1, 2, 3, 40, 400):
        t = np.arange(n) * 0.1
        x = 10.0 + 25.0 * np.sin(rng.uniform(0.2, 2.0) * t + rng.uniform(0, 6))
        cases.append((x, rng.normal(0.0, 1.5, n), rng.normal(0.0, 0.5, n)))
    for x, y, psi in cases:
        ts = frame(np.arange(x.size) * 0.1, x=x, y=y, psi=psi)
        got, expected = m.cone_hit_spans(ts, GATES, **BODY), _spans_by_loop(x, y, psi, GATES)
        assert [h[:2] for h in got] == [h[:2] for h in expected], (x, got, expected)
        for (_, _, lo, hi), (_, _, lo_ref, hi_ref) in zip(got, expected, strict=True):
            assert lo == pytest.approx(lo_ref, abs=1e-9) and hi == pytest.approx(hi_ref, abs=1e-9)
    assert m.cone_hit_spans(frame(np.arange(2) * 0.1, x=cases[0][0], y=cases[0][1]), GATES, **BODY) == [
        (1, "left", pytest.approx(2.7, abs=1e-12), pytest.approx(2.7, abs=1e-12))  # front left: 0 + 2.7, 1.9 + 0.9
    ]


def test_lane_change_deviation_exit_speed_and_status():
    # Decelerating at 0.1 m/s^2 from 20 m/s: x = -20 + 20 t - 0.05 t^2, v = 20 - 0.1 t.
    # The last gate's end x = 40 is 60 m on: v^2 = 20^2 - 2 · 0.1 · 60 = 388 -> v = 19.697716 m/s.
    # Interpolation error: x'' = -0.1 m/s^2, dt = 0.01 s -> |dx| <= 0.1 · 1e-4 / 8 = 1.25e-6 m,
    # t off by 1.25e-6 / 19.7 = 6.3e-8 s, v off by 6.3e-9 m/s: abs 1e-7 is safe.
    t = grid(5.0, 0.01)
    x = -20.0 + 20.0 * t - 0.05 * t**2
    # y = 0.3 sin(2 pi x / 80) against the centre line y = 0.1 sin(2 pi x / 80): deviation
    # 0.2 |sin(2 pi x / 80)|, at most 0.2 at x = 20 in the course [0, 40]; away from x = 20 the
    # nearest sample is within 0.2 m, so the sampled max is >= 0.2 cos(2 pi · 0.2 / 80) = 0.2 (1 - 1.2e-4).
    y = 0.3 * np.sin(2 * np.pi * x / 80)
    v = 20.0 - 0.1 * t
    ts = frame(t, x=x, y=y, v=v, psi=np.arctan(0.3 * 2 * np.pi / 80 * np.cos(2 * np.pi * x / 80)))
    wide = (Gate(1, 0.0, 15.0, -5.0, 5.0), Gate(3, 30.0, 40.0, -5.0, 5.0))

    def centre(xs):
        return 0.1 * np.sin(2 * np.pi * np.asarray(xs) / 80)

    out = m.lane_change_metrics(ts, wide, centre, **BODY)
    assert out["exit_speed_mps"] == pytest.approx(math.sqrt(388.0), abs=1e-7)
    assert out["max_lateral_deviation_m"] == pytest.approx(0.2, rel=1.5e-4)
    assert out["cone_hits"] == 0 and out["course_passed"] is True
    # the heading follows the path here; 100 deg off the path's tangent (the corners still
    # within the wide gates, |y| <= 0.3 + 2.7 + 0.9 < 5) is a spin: no cone hit, not passed
    spun = m.lane_change_metrics(ts.assign(psi=ts["psi"] + math.radians(100)), wide, centre, **BODY)
    assert spun["cone_hits"] == 0 and spun["course_passed"] is False
    # a run that stops before x = 40 has no exit speed
    short = ts[ts["x"] < 39.0]
    assert math.isnan(m.lane_change_metrics(short, GATES, centre, **BODY)["exit_speed_mps"])


# ---------------------------------------------------------------------------------------
# sine with dwell (FMVSS 126)
# ---------------------------------------------------------------------------------------

F = 0.7  # Hz
T = 1 / F  # 1.428571 s
DWELL = 0.5  # s
T_S = 1.0  # s, steer start
A_SIS = math.radians(20.0)
T_PEAK = 2.2  # s, the second half-cycle's yaw-rate peak (a sample of the 1 kHz grid)
R_PEAK = 0.5  # rad/s


def swd_swa(t: np.ndarray, amplitude: float, s: float) -> np.ndarray:
    """The SWD steering input of STANDARDS §1 from T_S."""
    u = t - T_S
    swa = np.zeros_like(t)
    first = (u >= 0) & (u < 0.75 * T)
    dwell = (u >= 0.75 * T) & (u < 0.75 * T + DWELL)
    last = (u >= 0.75 * T + DWELL) & (u < T + DWELL)
    swa[first] = s * amplitude * np.sin(2 * np.pi * F * u[first])
    swa[dwell] = -s * amplitude
    swa[last] = s * amplitude * np.sin(2 * np.pi * F * (u[last] - DWELL))
    return swa


def swd_times(amplitude: float) -> tuple[float, float]:
    # BOS: A sin(2 pi f u) = 5 deg -> u = asin(5 deg / A) / (2 pi f); COS = T_S + T + D = 2.928571 s
    return T_S + math.asin(math.radians(5.0) / amplitude) / (2 * np.pi * F), T_S + T + DWELL


REVERSAL = T_S + T / 2  # 1.714286 s: the first zero crossing of SWA after BOS


def swd_yaw_rate(t: np.ndarray, s: float, tau: float) -> np.ndarray:
    """First half-cycle: s · 0.4 sin(2 pi f (t - T_S)); from the reversal a quarter sine rising
    to -s · R_PEAK at T_PEAK; then -s · R_PEAK exp(-(t - T_PEAK)/tau). Decoys of sign -s and
    larger magnitude (2 R_PEAK) before the reversal (t < 0.5 s) and after COS + 1.75 s (t >= 5 s)
    must not be taken as the peak."""
    r = np.zeros_like(t)
    first = (t >= T_S) & (t < REVERSAL)
    rise = (t >= REVERSAL) & (t < T_PEAK)
    decay = t >= T_PEAK
    r[first] = s * 0.4 * np.sin(2 * np.pi * F * (t[first] - T_S))
    r[rise] = -s * R_PEAK * np.sin(0.5 * np.pi * (t[rise] - REVERSAL) / (T_PEAK - REVERSAL))
    r[decay] = -s * R_PEAK * np.exp(-(t[decay] - T_PEAK) / tau)
    r[(t > 0.2) & (t < 0.5)] = -s * 2 * R_PEAK
    r[t >= 5.0] = -s * 2 * R_PEAK
    return r


def swd_run(s: float, tau: float, ay: float, amplitude: float) -> pd.DataFrame:
    t = grid(8.0)
    return frame(t, delta_sw=swd_swa(t, amplitude, s), yaw_rate=swd_yaw_rate(t, s, tau), ay=s * ay, v=22.2)


@pytest.mark.parametrize("s", [1.0, -1.0])
def test_swd_ratios_and_peak(s):
    amplitude = math.radians(80.0)  # 80 deg < 5 A = 100 deg: no lateral criterion
    bos, cos = swd_times(amplitude)
    out = m.swd_metrics(swd_run(s, 1.5, 1.0, amplitude), bos, cos, amplitude, A_SIS, 1800.0)
    # r_peak = -s · 0.5 rad/s = -s · 28.647890 deg/s (at T_PEAK, a sample: exact)
    assert out["r_peak_degps"] == pytest.approx(-s * math.degrees(R_PEAK), rel=1e-12)
    # COS + 1 = 3.928571 s: ratio = exp(-(3.928571 - 2.2) / 1.5) = exp(-1.152381) = 0.315884
    # COS + 1.75 = 4.678571 s: ratio = exp(-(4.678571 - 2.2) / 1.5) = exp(-1.652381) = 0.191593
    # Linear interpolation of an exponential: relative error <= dt^2 / (8 tau^2) = 5.6e-8.
    assert out["ratio_cos_1000"] == pytest.approx(math.exp(-(cos + 1.0 - T_PEAK) / 1.5), rel=1e-6)
    assert out["ratio_cos_1750"] == pytest.approx(math.exp(-(cos + 1.75 - T_PEAK) / 1.5), rel=1e-6)
    assert out["ratio_cos_1000"] == pytest.approx(0.315884, abs=1e-6)
    assert out["ratio_cos_1750"] == pytest.approx(0.191593, abs=1e-6)
    assert out["swd_pass"] is True  # 0.316 <= 0.35 and 0.192 <= 0.20
    # tau = 2 s: r(COS + 1)/r_peak = exp(-1.728571 / 2) = exp(-0.864286) = 0.421352 > 0.35 -> fail
    slow = m.swd_metrics(swd_run(s, 2.0, 1.0, amplitude), bos, cos, amplitude, A_SIS, 1800.0)
    assert slow["ratio_cos_1000"] == pytest.approx(0.421352, abs=1e-6)
    assert slow["swd_pass"] is False


def test_swd_yaw_rate_that_crossed_zero_passes():
    # The trace of test_swd_ratios_and_peak (s = +1, r_peak = -0.5 rad/s at 2.2 s), but from
    # COS + 0.5 s to 5 s r = +0.05 rad/s (the yaw rate has crossed zero): both ratios are
    # 0.05 / -0.5 = -0.1 <= 0.35, 0.20 -> pass.
    amplitude = math.radians(80.0)
    bos, cos = swd_times(amplitude)
    ts = swd_run(1.0, 1.5, 1.0, amplitude)
    r = ts["yaw_rate"].to_numpy().copy()
    r[(ts["t"] >= cos + 0.5) & (ts["t"] < 5.0)] = 0.05
    out = m.swd_metrics(ts.assign(yaw_rate=r), bos, cos, amplitude, A_SIS, 1800.0)
    assert out["ratio_cos_1000"] == pytest.approx(-0.1, rel=1e-12)
    assert out["ratio_cos_1750"] == pytest.approx(-0.1, rel=1e-12)
    assert out["swd_pass"] is True


def test_swd_lateral_displacement_and_threshold():
    amplitude = math.radians(100.0)  # = 5 A: the lateral criterion applies
    bos, cos = swd_times(amplitude)
    # constant a_y = 3.5 m/s^2 from BOS: Y = a tau^2 / 2 = 3.5 · 1.07^2 / 2 = 3.5 · 1.1449 / 2 = 2.003575 m.
    # Trapezoidal integration of a constant and then of a linear function is exact.
    out = m.swd_metrics(swd_run(1.0, 1.5, 3.5, amplitude), bos, cos, amplitude, A_SIS, 1800.0)
    assert out["y_bos_1070_m"] == pytest.approx(2.003575, rel=1e-9)
    assert out["swd_pass"] is True  # 2.004 >= 1.83
    # a_y = 3.0: Y = 3 · 1.1449 / 2 = 1.71735 m < 1.83 -> fail at 1800 kg; >= 1.52 -> pass at 4000 kg
    light = m.swd_metrics(swd_run(-1.0, 1.5, 3.0, amplitude), bos, cos, amplitude, A_SIS, 1800.0)
    heavy = m.swd_metrics(swd_run(-1.0, 1.5, 3.0, amplitude), bos, cos, amplitude, A_SIS, 4000.0)
    assert light["y_bos_1070_m"] == pytest.approx(1.71735, rel=1e-9)
    assert light["swd_pass"] is False
    assert heavy["swd_pass"] is True
    # below 5 A (4.5 A = 90 deg) the lateral figure is not judged: passes with Y = 1.717 m
    low = math.radians(90.0)
    bos_low, cos_low = swd_times(low)
    assert m.swd_metrics(swd_run(1.0, 1.5, 3.0, low), bos_low, cos_low, low, A_SIS, 1800.0)["swd_pass"] is True
    # 5 A reached by the series' arithmetic (1.5 A + 7 · 0.5 A) counts as 5 A
    stepped = 1.5 * A_SIS + 7 * 0.5 * A_SIS
    assert m.swd_metrics(swd_run(1.0, 1.5, 3.0, stepped), bos, cos, stepped, A_SIS, 1800.0)["swd_pass"] is False


def test_swd_inertial_lateral_offset():
    # Heading psi0 = 0.3 rad throughout; the CoG moves at 20 m/s along the heading and, from BOS,
    # w = (c/2)(t - BOS)^2 across it, c = 2.5 m/s^2: offset at BOS + 1.07 = 1.25 · 1.1449 = 1.431125 m.
    # Interpolating the quadratic w: <= (c/2) dt^2 at BOS (the kink) + c dt^2 / 8 = 1.6e-6 m -> abs 2e-6.
    amplitude = math.radians(80.0)
    bos, cos = swd_times(amplitude)
    ts = swd_run(1.0, 1.5, 0.0, amplitude)
    t = ts["t"].to_numpy()
    w = np.where(t >= bos, 1.25 * (t - bos) ** 2, 0.0)
    psi0 = 0.3
    x = 20 * t * math.cos(psi0) - w * math.sin(psi0)
    y = 20 * t * math.sin(psi0) + w * math.cos(psi0)
    out = m.swd_metrics(ts.assign(x=x, y=y, psi=psi0), bos, cos, amplitude, A_SIS, 1800.0)
    assert out["y_inertial_bos_1070_m"] == pytest.approx(1.431125, abs=2e-6)
    assert out["y_bos_1070_m"] == pytest.approx(0.0, abs=1e-12)  # a_y = 0 in this trace


def test_swd_filter_removes_noise():
    # r = -0.5 sin(omega (t - reversal)) with omega = pi / (2 (2.2 - 1.714286)) = 3.233999 rad/s:
    # peaks -0.5 at t = 2.2 s (a sample) and 4.142857 s, both inside the window, and +0.5 before the
    # reversal (excluded). Plus 45 Hz noise of 0.05 rad/s on r and 1 m/s^2 on a_y = 3.5 m/s^2.
    # 12-pole zero-phase Butterworth at 6 Hz: gain 1/(1 + (f/6)^12): 1 - 2e-12 at 0.51 Hz,
    # 3e-11 at 45 Hz; the end transients have decayed 1.7 s from the ends. What remains is
    # linear interpolation of the sine at COS + 1 / 1.75 s: r'' = -omega^2 r, so the relative
    # error is <= dt^2 omega^2 / 8 = 1.3e-6 -> rel 1e-5 (the peak is a sample).
    amplitude = math.radians(80.0)
    bos, cos = swd_times(amplitude)
    t = grid(8.0)
    omega = np.pi / (2 * (T_PEAK - REVERSAL))
    r = -0.5 * np.sin(omega * (t - REVERSAL))
    noise = np.sin(2 * np.pi * 45.0 * t)
    ts = frame(t, delta_sw=swd_swa(t, amplitude, 1.0), yaw_rate=r + 0.05 * noise, ay=3.5 + noise)
    expected_1000 = math.sin(omega * (cos + 1.0 - REVERSAL)) / 1.0  # r / r_peak = sin(...) · (-0.5) / (-0.5)
    expected_1750 = math.sin(omega * (cos + 1.75 - REVERSAL))
    out = m.swd_metrics(ts, bos, cos, amplitude, A_SIS, 1800.0, filter=True)
    assert out["r_peak_degps"] == pytest.approx(-math.degrees(0.5), rel=1e-5)
    assert out["ratio_cos_1000"] == pytest.approx(expected_1000, rel=1e-5)
    assert out["ratio_cos_1750"] == pytest.approx(expected_1750, rel=1e-5)
    # Y = 3.5 · 1.07^2 / 2 = 2.003575 m as above: the filtered noise is < 3e-11 m/s^2 -> abs 1e-5
    assert out["y_bos_1070_m"] == pytest.approx(2.003575, abs=1e-5)
    # unfiltered, the noise shows in the peak: -0.5 - 0.05 · noise(t) at the sampled maximum
    raw = m.swd_metrics(ts, bos, cos, amplitude, A_SIS, 1800.0)
    assert abs(raw["r_peak_degps"]) > math.degrees(0.5) + 1.0  # at least ~0.04 rad/s = 2.3 deg/s more


def test_swd_series_verdict():
    assert m.swd_series_verdict([{"swd_pass": True}, {"swd_pass": True}]) == "pass"
    assert m.swd_series_verdict([{"swd_pass": True}, {"swd_pass": False}]) == "fail"
    assert m.swd_series_verdict(pd.DataFrame({"swd_pass": [True, True, True]})) == "pass"
    assert m.swd_series_verdict([]) == "fail"


# ---------------------------------------------------------------------------------------
# slowly increasing steer
# ---------------------------------------------------------------------------------------


def sis_run(offset_deg: float, side: float) -> pd.DataFrame:
    """a_y = side · 0.05 g/s · t for 12 s (to 0.6 g); SWA (deg) = offset + 12 a_y / g in the
    window 0.1–0.5 g, bent outside it (a different slope below 0.1 g, a quadratic above 0.5 g)
    so that a wrong window would show."""
    t = grid(12.0)
    ay = side * 0.05 * G * t
    n = np.abs(ay) / G  # a_y in g, >= 0
    swa_deg = offset_deg + 12.0 * ay / G
    swa_deg += side * np.where(n < 0.1, 5.0 * (0.1 - n), 0.0) + side * np.where(n > 0.5, 30.0 * (n - 0.5) ** 2, 0.0)
    return frame(t, ay=ay, delta_sw=np.radians(swa_deg))


@pytest.mark.parametrize(
    ("offset_deg", "side", "expected_deg"),
    [
        (0.53, 1.0, 4.1),  # 0.53 + 12 · 0.3 = 4.13 -> 4.1
        (0.56, 1.0, 4.2),  # 0.56 + 3.6 = 4.16 -> 4.2
        (-0.53, -1.0, 4.1),  # the mirror: -0.53 - 3.6 = -4.13 -> |A| = 4.1
        (0.2, 1.0, 3.8),  # a steering offset of 0.2 deg, left: 0.2 + 3.6 = 3.8
        (0.2, -1.0, 3.4),  # the same offset, right: 0.2 - 3.6 = -3.4 -> 3.4
    ],
)
def test_sis_a(offset_deg, side, expected_deg):
    ts = sis_run(offset_deg, side)
    assert m.sis_metrics(ts)["sis_a_deg"] == pytest.approx(expected_deg, abs=1e-9)
    assert m.sis_a(ts) == pytest.approx(math.radians(expected_deg), rel=1e-9)


def test_sis_mean():
    # (4.1 + 4.1 + 4.2 + 4.0 + 4.1 + 4.3) / 6 = 24.8 / 6 = 4.133333
    assert m.sis_mean([4.1, -4.1, 4.2, -4.0, 4.1, -4.3]) == pytest.approx(24.8 / 6, rel=1e-12)
    with pytest.raises(ValueError):
        m.sis_mean([4.1, 4.2])
    assert m.sis_mean([4.1, -4.3], n_runs=None) == pytest.approx(4.2, rel=1e-12)


# ---------------------------------------------------------------------------------------
# step steer (ISO 7401)
# ---------------------------------------------------------------------------------------

T0 = 1.0  # s, response start


def step_run(sign: float, yaw_rate: np.ndarray, ay: np.ndarray, beta: np.ndarray, t: np.ndarray) -> pd.DataFrame:
    # SWA ramps linearly from 0 at 0.95 s to 0.5 rad at 1.05 s (both samples): 50 % at t50 = 1.0 s exactly.
    swa = 0.5 * np.clip((t - 0.95) / 0.1, 0.0, 1.0)
    return frame(t, delta_sw=sign * swa, yaw_rate=sign * yaw_rate, ay=sign * ay, beta=sign * beta)


def second_order(u: np.ndarray | float, sigma: float, omega: float) -> np.ndarray | float:
    """Unit step response of an underdamped second-order system, 0 for u < 0."""
    u = np.maximum(u, 0.0)
    return 1.0 - np.exp(-sigma * u) * (np.cos(omega * u) + sigma / omega * np.sin(omega * u))


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_step_steer_first_order(sign):
    # r = 0.3 (1 - exp(-(t - t0)/0.15)), a_y = 4 (1 - exp(-(t - t0)/0.2)), t0 = t50 = 1.0 s, 5 s record.
    # T_R = tau ln 10: 0.15 · 2.302585 = 0.345388 s; a_y: 0.2 · 2.302585 = 0.460517 s.
    # Interpolated crossing: error <= dt^2 / 8 · |r''| / |r'| = 1e-6 / 8 / tau <= 8.3e-7 s -> abs 1e-6.
    # r_ss (mean over 4..5 s) differs from 0.3 by < exp(-3/0.15) = 2e-9 relative.
    # No peak before the steady state: T_P and the TB factor are nan; the overshoot is
    # (h(4) - mean of h over u in [3, 4]) < ∫_3^4 exp(-u/tau) du = tau exp(-3/tau):
    # r: 0.15 exp(-20) = 3e-10; a_y: 0.2 exp(-15) = 6.1e-8 -> abs 1e-9 and 1e-7.
    t = grid(5.0)
    u = np.maximum(t - T0, 0.0)
    ts = step_run(sign, 0.3 * (1 - np.exp(-u / 0.15)), 4.0 * (1 - np.exp(-u / 0.2)), -0.02 * (1 - np.exp(-u / 0.1)), t)
    out = m.step_steer_metrics(ts)
    assert out["t_response_s"] == pytest.approx(0.15 * math.log(10), abs=1e-6)
    assert out["ay_t_response_s"] == pytest.approx(0.2 * math.log(10), abs=1e-6)
    assert math.isnan(out["t_peak_s"]) and math.isnan(out["tb_factor"])
    assert out["overshoot"] == pytest.approx(0.0, abs=1e-9)
    assert out["ay_overshoot"] == pytest.approx(0.0, abs=1e-7)


def test_step_steer_response_delay():
    # The same first-order r starting at t0 = 1.1 s while t50 = 1.0 s:
    # T_R = tau ln 10 + (t0 - t50) = 0.345388 + 0.1 = 0.445388 s.
    t = grid(5.0)
    u = np.maximum(t - 1.1, 0.0)
    ts = step_run(1.0, 0.3 * (1 - np.exp(-u / 0.15)), 4.0 * (1 - np.exp(-u / 0.2)), 0.0 * t, t)
    assert m.step_steer_metrics(ts)["t_response_s"] == pytest.approx(0.15 * math.log(10) + 0.1, abs=1e-6)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_step_steer_second_order(sign):
    # r = 0.3 · h(t - 1), h the unit step response with sigma = 8 1/s, omega_d = 4 pi rad/s:
    #   peak at u = pi / omega_d = 0.25 s -> t = 1.25 s (a sample) -> T_P = 1.25 - 1.0 = 0.25 s;
    #   overshoot = exp(-sigma pi / omega_d) = exp(-2) = 0.135335.
    # a_y = 4 · h(t - 1) with sigma = 6, omega_d = 2 pi: overshoot exp(-6 pi / 2 pi) = exp(-3) = 0.049787.
    # T_R: the root of h(u) = 0.9 found here with brentq (r: u = 0.147909 s); interpolation error
    # <= dt^2 / 8 · max|h''| / h' = 1e-6 / 8 · 61 / 5.19 = 1.5e-6 s (r) -> abs 3e-6.
    # beta_ss = -0.02 rad (sign · -0.02): TB = T_P |beta_ss| = 0.25 · 0.02 = 0.005 s·rad.
    # Steady means over 4..5 s: envelope exp(-8 · 3) = 4e-11, exp(-6 · 3) = 1.5e-8 (a_y) -> abs 1e-7.
    t = grid(5.0)
    u = t - T0
    ts = step_run(sign, 0.3 * second_order(u, 8.0, 4 * np.pi), 4.0 * second_order(u, 6.0, 2 * np.pi),
                  -0.02 * second_order(u, 8.0, 4 * np.pi), t)  # fmt: skip
    out = m.step_steer_metrics(ts)
    t_r = brentq(lambda x: second_order(x, 8.0, 4 * np.pi) - 0.9, 1e-6, 0.25)
    t_r_ay = brentq(lambda x: second_order(x, 6.0, 2 * np.pi) - 0.9, 1e-6, 0.5)
    assert t_r == pytest.approx(0.147909, abs=1e-6)
    assert out["t_response_s"] == pytest.approx(t_r, abs=3e-6)
    assert out["t_peak_s"] == pytest.approx(0.25, abs=1e-9)
    assert out["overshoot"] == pytest.approx(math.exp(-2.0), abs=1e-7)
    assert out["tb_factor"] == pytest.approx(0.005, abs=1e-9)
    assert out["ay_t_response_s"] == pytest.approx(t_r_ay, abs=3e-6)
    assert out["ay_overshoot"] == pytest.approx(math.exp(-3.0), abs=1e-7)


# ---------------------------------------------------------------------------------------
# steady-state circle (ISO 4138)
# ---------------------------------------------------------------------------------------

WHEELBASE = 2.9  # m
RATIO = 16.0  # steering ratio
SPEED = 20.0  # m/s


def swa_for(ay: np.ndarray, k_deg_per_g: float) -> np.ndarray:
    """SWA = i_s (l / v^2 + K) a_y (rad), K = k deg/g in rad per m/s^2, bent (+0.01 (|a_y| - 4)^3)
    above 4 m/s^2 so that the fit range shows."""
    k = math.radians(k_deg_per_g) / G
    bend = 0.01 * np.sign(ay) * np.maximum(np.abs(ay) - 4.0, 0.0) ** 3
    return RATIO * ((WHEELBASE / SPEED**2 + k) * ay + bend)


@pytest.mark.parametrize("k_deg_per_g", [2.0, -0.5])
def test_understeer_gradient_from_points(k_deg_per_g):
    # points from -6 to 6 m/s^2 in 0.5 m/s^2 steps; the fit over |a_y| <= 4 sees the exact line:
    # d(SWA/i_s)/d a_y = l/v^2 + K -> K = k (rounding only: rel 1e-9)
    ay = np.arange(-12, 13) * 0.5
    assert m.understeer_gradient(ay, swa_for(ay, k_deg_per_g), SPEED, RATIO, WHEELBASE) == pytest.approx(
        k_deg_per_g, rel=1e-9
    )
    # per-point speeds (all 20 m/s) give the same
    speeds = np.full_like(ay, SPEED)
    assert m.understeer_gradient(ay, swa_for(ay, k_deg_per_g), speeds, RATIO, WHEELBASE) == pytest.approx(
        k_deg_per_g, rel=1e-9
    )
    # fitting up to 6 m/s^2 takes the bend in: no longer k
    bent = m.understeer_gradient(ay, swa_for(ay, k_deg_per_g), SPEED, RATIO, WHEELBASE, ay_max=6.0)
    assert abs(bent - k_deg_per_g) > 0.1


def test_circle_metrics_from_a_ramp():
    # a slow ramp of a_y from 0 to 6 m/s^2 at a constant 20 m/s: every sample is a steady point
    t = grid(60.0)
    ay = 0.1 * t
    ts = frame(t, ay=ay, delta_sw=swa_for(ay, 2.0), v=SPEED)
    out = m.circle_metrics(ts, RATIO, WHEELBASE)
    assert out["understeer_gradient_deg_per_g"] == pytest.approx(2.0, rel=1e-9)


# ---------------------------------------------------------------------------------------
# braking
# ---------------------------------------------------------------------------------------


def braking_run(v0: float, decel: float, t_end: float, t_brake: float = 1.0) -> pd.DataFrame:
    """v = v0 until t_brake, then v0 - decel (t - t_brake), clipped at 0 (kinks on samples).
    psi = 0.1 + 0.03 sin(pi (t - t_brake) / 2) from t_brake; y = 2 + 0.1 (t - t_brake) from t_brake."""
    t = grid(t_end)
    u = np.maximum(t - t_brake, 0.0)
    v = np.maximum(v0 - decel * u, 0.0)
    psi = 0.1 + 0.03 * np.sin(np.pi * u / 2)
    y = 2.0 + 0.1 * u
    return frame(t, v=v, vx=v, psi=psi, y=y)


def test_braking_constant_deceleration():
    # v0 = 25 m/s, a = 8 m/s^2, brake at 1.0 s, stopped at 1 + 25/8 = 4.125 s (a sample).
    # Stopping distance to v = 0.05 m/s: (v0^2 - 0.05^2) / (2 a) = (625 - 0.0025) / 16 = 39.06234375 m
    # (v0^2 / (2 a) = 39.0625 m to rest). MFDD: (0.64 - 0.01) v0^2 / (2 · 0.63 v0^2 / (2 a)) = a = 8.
    # v is linear between samples, so crossings and trapezoids are exact: rel 1e-9.
    ts = braking_run(25.0, 8.0, 5.5)
    out = m.braking_metrics(ts, 1.0)
    assert out["stopping_distance_m"] == pytest.approx(39.06234375, rel=1e-9)
    assert out["mean_deceleration_mps2"] == pytest.approx(8.0, rel=1e-9)
    # psi - psi0 = 0.03 sin(pi u / 2): max |.| 0.03 rad = 1.718873 deg (u = 1 s, 3 s);
    # at the end u = 4.5 s: 0.03 sin(2.25 pi) = 0.03 · 0.707107 = 0.0212132 rad = 1.215427 deg
    assert out["yaw_deviation_deg"] == pytest.approx(math.degrees(0.03), rel=1e-9)
    assert out["heading_change_deg"] == pytest.approx(math.degrees(0.03 * math.sin(2.25 * math.pi)), rel=1e-9)
    assert out["heading_change_deg"] == pytest.approx(1.215427, abs=1e-6)
    # y: 2 + 0.1 · 4.5 - 2 = 0.45 m
    assert out["lateral_drift_m"] == pytest.approx(0.45, rel=1e-9)


def test_braking_that_never_stops():
    # 25 - 2 (t - 1) ends at 17 m/s (t = 5 s): no stop, never below 0.1 v0 = 2.5 m/s -> nan, nan
    out = m.braking_metrics(braking_run(25.0, 2.0, 5.0), 1.0)
    assert math.isnan(out["stopping_distance_m"])
    assert math.isnan(out["mean_deceleration_mps2"])
    assert out["lateral_drift_m"] == pytest.approx(0.4, rel=1e-9)  # 0.1 · 4
