"""Scalar metrics of one run, computed from its time series.

Every metric function takes ``ts``, the pandas DataFrame of one run with the columns of
DESIGN.md §7 (at least ``t`` (s), ``x, y`` (m, road frame, CoG), ``psi`` (rad), ``vx, vy``
(m/s, body frame), ``v`` (m/s, speed over ground), ``yaw_rate`` (rad/s), ``beta`` (rad),
``ay`` (m/s^2, body frame), ``delta_sw`` (rad), ``phi`` (rad, roll), ``p_fl_bar`` …
``p_rr_bar`` (bar)), and returns a ``dict[str, float | int | bool]`` whose keys are columns
of the results store. Conventions are DESIGN.md §2: SI units, angles in rad inside the code,
ISO 8855 axes (x forward, y left, yaw rate > 0 turning left); degrees appear only in the key
names that say so (``*_deg``, ``*_degps``, ``*_deg_per_g``).

The sample rate is never assumed: instants are taken from ``t``, values between samples are
interpolated linearly in t, integrals are trapezoidal over the samples (with the
interpolated end points), so a signal that is piecewise linear between samples is
integrated exactly. Missing values of a metric are ``nan`` (never an exception), so that a
run that ends early still gets a row.

Sources and tags (STANDARDS.md): [C] confirmed from the public text of the procedure,
[3P] third-party implementations, [U] a choice made here (a named parameter with its
default, documented where it is used).

* :func:`status` — DESIGN.md §4.6 run status ('ok' / 'spun').
* :func:`general_metrics` — peaks of every run.
* :func:`lane_change_metrics` — ISO 3888-1/-2 cone hits and path figures (STANDARDS §2).
* :func:`swd_metrics`, :func:`swd_series_verdict` — FMVSS 126 / UN GTR 8 / UN R140 sine
  with dwell (STANDARDS §1).
* :func:`sis_a`, :func:`sis_metrics`, :func:`sis_mean` — slowly increasing steer (STANDARDS §1).
* :func:`step_steer_metrics` — ISO 7401 step steer (STANDARDS §3).
* :func:`understeer_gradient`, :func:`circle_metrics` — ISO 4138 steady-state circle
  (STANDARDS §3).
* :func:`braking_metrics` — straight-line stop; MFDD of UN R13-H.
* :func:`esp_interventions`, :func:`active_time`, :func:`max_esp_pressure_bar`,
  :func:`intervention_metrics` — how often, how long and how hard the ESP intervened (whether an
  intervention is a false activation is judged across runs: :func:`esp_cli.kpi.false_activations`).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

if TYPE_CHECKING:  # a run's frame is pandas; the module loads without it (esp check loads the maneuver types)
    from typing import TypeAlias

    import pandas as pd

    # a run's trace: the timeseries frame, or its columns as a mapping of name to 1-D array (column())
    Trace: TypeAlias = pd.DataFrame | Mapping[str, np.ndarray]

from .constants import G  # the g of every "x g" figure here (STANDARDS §1 uses 0.3 g = 2.943 m/s^2)

RUN_OK = "ok"
RUN_SPUN = "spun"

Metrics = dict[str, float | int | bool]
PathFunction = Callable[[Any], Any]  # x (m, scalar or array) -> y (m) or heading (rad)

# --- sine with dwell, FMVSS 126 S5.2 / UN GTR 8 [C] ---
SWD_RATIO_1000_MAX = 0.35  # r(COS + 1.000 s) / r_peak
SWD_RATIO_1750_MAX = 0.20  # r(COS + 1.750 s) / r_peak
SWD_LATERAL_MIN_M = 1.83  # |Y(BOS + 1.07 s)|, vehicles of <= 3500 kg
SWD_LATERAL_MIN_HEAVY_M = 1.52  # above 3500 kg
SWD_HEAVY_MASS_KG = 3500.0
SWD_LATERAL_AMPLITUDE_FACTOR = 5.0  # the lateral criterion applies when A_k >= 5 A
SWD_LATERAL_TIME_S = 1.07  # after BOS
SWD_RATIO_TIMES_S = (1.000, 1.750)  # after COS
SWD_SWA_CUTOFF_HZ = 10.0  # [C] SWA filter
SWD_RESPONSE_CUTOFF_HZ = 6.0  # [C] yaw-rate and lateral-acceleration filter
# Amplitudes of the series are computed as 1.5A + k 0.5A; one computed as 5A must count as
# 5A although floating point may make it 4.9999999999999996 A.
_AMPLITUDE_RTOL = 1e-9


class Gate(Protocol):
    """One gated section of a lane-change course (road frame).

    ``x_start <= x <= x_end`` (m) is its extent along the road; ``y_min`` (right) and
    ``y_max`` (left) its boundaries (m), the lines tangential to the cone bases (ISO 3888).
    ``section`` is a label (e.g. the section number of STANDARDS §2)."""

    @property
    def section(self) -> Any: ...
    @property
    def x_start(self) -> float: ...
    @property
    def x_end(self) -> float: ...
    @property
    def y_min(self) -> float: ...
    @property
    def y_max(self) -> float: ...


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------


def column(ts: Trace, name: str) -> np.ndarray:
    """Column ``name`` of ``ts`` as a float array; a KeyError names the missing column.

    ``ts`` is the timeseries frame, or its columns as a mapping of name to 1-D array (what the suite
    builds the frame from: a pandas column lookup costs about 50 us, some 40 of them a run)."""
    if name not in ts:
        names = ts.columns if hasattr(ts, "columns") else ts.keys()
        raise KeyError(f"time series has no column {name!r} (columns: {', '.join(map(str, names))})")
    if hasattr(ts, "columns"):  # a frame: pandas' conversion, as ever (nullable columns included)
        return ts[name].to_numpy(dtype=float)
    return np.asarray(ts[name], dtype=float)


_col = column


def _rows(ts: Trace) -> int:
    """The number of samples of a frame or of a mapping of columns."""
    return len(ts) if hasattr(ts, "columns") else len(next(iter(ts.values()), ()))


def _evaluate(fn: PathFunction, x: np.ndarray) -> np.ndarray:
    """``fn`` at every ``x``: called once on the array if it is vectorised, else point by point."""
    try:
        out = np.asarray(fn(x), dtype=float)
    except (TypeError, ValueError):
        out = None
    if out is None or out.shape not in ((), x.shape):
        out = np.array([float(fn(xi)) for xi in x], dtype=float)
    return np.broadcast_to(out, x.shape).astype(float)


def _at(t: np.ndarray, y: np.ndarray, when: float) -> float:
    """y(when) interpolated linearly in t; nan outside [t[0], t[-1]] or for a nan instant."""
    if not np.isfinite(when) or when < t[0] or when > t[-1]:
        return math.nan
    return float(np.interp(when, t, y))


def _first_crossing(
    t: np.ndarray, y: np.ndarray, level: float, direction: float = 1.0, t_from: float | None = None
) -> float:
    """First instant (interpolated linearly) at which ``direction * (y - level) >= 0``.

    With ``t_from`` the search starts at that instant (its value interpolated); if the
    condition already holds there, ``t_from`` is returned. nan if it never holds."""
    d = direction * (y - level)
    if t_from is None:
        start = 0
        t_prev, d_prev = None, None
    else:
        if t_from > t[-1]:
            return math.nan
        t_from = max(t_from, float(t[0]))
        d_from = float(np.interp(t_from, t, d))
        if d_from >= 0:
            return t_from
        start = int(np.searchsorted(t, t_from, side="right"))
        t_prev, d_prev = t_from, d_from
    hits = np.flatnonzero(d[start:] >= 0)
    if hits.size == 0:
        return math.nan
    i = start + int(hits[0])
    if i == 0:
        return float(t[0])
    if i > start or t_prev is None:
        t_prev, d_prev = float(t[i - 1]), float(d[i - 1])
    return t_prev + (float(t[i]) - t_prev) * (-d_prev) / (float(d[i]) - d_prev)


def _segment(t: np.ndarray, y: np.ndarray, t_a: float, t_b: float) -> tuple[np.ndarray, np.ndarray]:
    """The samples of y on [t_a, t_b] with both end points interpolated: (times, values)."""
    inner = (t > t_a) & (t < t_b)
    times = np.concatenate([[t_a], t[inner], [t_b]])
    return times, np.interp(times, t, y)


def _integral(t: np.ndarray, y: np.ndarray, t_a: float, t_b: float) -> float:
    """Trapezoidal ∫ y dt from t_a to t_b (interpolated end points); nan if out of the record."""
    if not (np.isfinite(t_a) and np.isfinite(t_b)) or t_a < t[0] or t_b > t[-1] or t_b < t_a:
        return math.nan
    times, values = _segment(t, y, t_a, t_b)
    from scipy.integrate import trapezoid  # lazily: scipy.integrate costs ~0.3 s of start-up

    return float(trapezoid(values, times))


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped to [-pi, pi)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def sample_rate(ts: Trace, rtol: float = 1e-3) -> float:
    """Sample rate (Hz) of ``ts`` from its ``t`` column; ValueError if the steps differ by more than ``rtol``."""
    dt = np.diff(_col(ts, "t"))
    step = float(np.median(dt))
    if step <= 0 or np.max(np.abs(dt - step)) > rtol * step:
        raise ValueError("time series is not sampled at a fixed rate")
    return 1.0 / step


def zero_phase_lowpass(y: np.ndarray, fs: float, cutoff_hz: float, order: int = 12) -> np.ndarray:
    """Zero-phase (phaseless) Butterworth low pass of ``y`` sampled at ``fs`` Hz.

    ``order`` is the order (number of poles) of the zero-phase filter as a whole [U: the
    reading of FMVSS 126 S7.11's "12-pole phaseless Butterworth"]: a Butterworth of order
    ``order / 2`` at ``cutoff_hz`` run forward and backward (``scipy.signal.sosfiltfilt``),
    which is the usual way to make a phaseless filter, has ``order`` poles and a gain of
    |H(f)|^2 (-6 dB at the cutoff). Pass ``order=24`` for a 12th-order design run both ways.
    The record is padded at both ends by odd reflection over min(3 fs / cutoff, n - 1) samples
    [U] (three cutoff periods, so the end transients have decayed before the data starts)."""
    if order < 2 or order % 2:
        raise ValueError("order of a zero-phase filter must be even and >= 2")
    from scipy import signal  # here, not at import: scipy.signal costs about 0.9 s of every start-up

    sos = signal.butter(order // 2, cutoff_hz, btype="low", fs=fs, output="sos")
    padlen = min(int(round(3.0 * fs / cutoff_hz)), y.size - 1)
    return signal.sosfiltfilt(sos, y, padlen=padlen)


# ---------------------------------------------------------------------------------------
# status and general
# ---------------------------------------------------------------------------------------


def status(
    ts: Trace,
    path_heading: PathFunction | None = None,
    beta_limit_deg: float = 20.0,
    heading_limit_deg: float = 90.0,
    min_speed: float = 2.0,
    beta_min_speed: float = 30.0 / 3.6,
) -> str:
    """Run status of DESIGN.md §4.6: ``'spun'`` or ``'ok'``.

    ``'spun'`` when, above ``beta_min_speed`` (30 km/h), |beta| > ``beta_limit_deg`` (default
    20°) at any sample (a car crawling at full lock has a large geometric beta and has not
    spun), or when the heading psi differs from the path's heading by more than
    ``heading_limit_deg`` (default 90°) at any sample faster than ``min_speed`` (m/s); the
    difference is wrapped to [-180°, 180°) so that an unwrapped psi (a full turn, 2π) compares
    correctly. ``path_heading`` maps x (m, road frame) to the path's heading (rad); None is a
    straight path along +x (heading 0). Leaving the course is not a status: it is counted by
    cone hits (:func:`lane_change_metrics`). ('diverged' and 'failed' come from the
    simulation, not from the trace.) Open-loop maneuvers that turn the car on purpose (J-turn,
    circle) pass ``heading_limit_deg=inf``."""
    beta = _col(ts, "beta")[_moving(ts, beta_min_speed)]
    if np.any(np.abs(beta) > math.radians(beta_limit_deg)):
        return RUN_SPUN
    moving = _moving(ts, min_speed)
    psi = _col(ts, "psi")[moving]
    x = _col(ts, "x")[moving]
    reference = np.zeros_like(psi) if path_heading is None else _evaluate(path_heading, x)
    if psi.size and np.any(np.abs(_wrap(psi - reference)) > math.radians(heading_limit_deg)):
        return RUN_SPUN
    return RUN_OK


def _moving(ts: Trace, min_speed: float) -> np.ndarray:
    """Mask of the samples at which the car moves faster than ``min_speed`` (m/s)."""
    if "v" in ts:
        return _col(ts, "v") > min_speed
    return np.hypot(_col(ts, "vx"), _col(ts, "vy")) > min_speed


def _max_abs_beta_deg(ts: Trace, min_speed: float = 2.0) -> float:
    """max |beta| (deg) while the car moves faster than ``min_speed`` (m/s); 0 if it never does."""
    beta = _col(ts, "beta")[_moving(ts, min_speed)]
    return math.degrees(float(np.nanmax(np.abs(beta)))) if beta.size else 0.0


def general_metrics(ts: Trace) -> Metrics:
    """Peaks of a run, over the whole record.

    * ``max_abs_ay_mps2`` — max |a_y| (m/s^2, body frame);
    * ``max_roll_deg`` — max |phi| (deg; the magnitude, either side);
    * ``max_abs_beta_deg`` — max |beta| (deg) while faster than 2 m/s (no side slip at rest);
    * ``max_abs_yaw_rate_degps`` — max |r| (deg/s);
    * ``duration_s`` — t[-1] - t[0] (s);
    * ``max_brake_pressure_bar`` — the largest of the four wheel pressures (bar)."""
    t = _col(ts, "t")
    pressures = np.column_stack([_col(ts, f"p_{w}_bar") for w in ("fl", "fr", "rl", "rr")])
    return {
        "max_abs_ay_mps2": float(np.nanmax(np.abs(_col(ts, "ay")))),
        "max_roll_deg": math.degrees(float(np.nanmax(np.abs(_col(ts, "phi"))))),
        "max_abs_beta_deg": _max_abs_beta_deg(ts),
        "max_abs_yaw_rate_degps": math.degrees(float(np.nanmax(np.abs(_col(ts, "yaw_rate"))))),
        "duration_s": float(t[-1] - t[0]),
        "max_brake_pressure_bar": float(np.nanmax(pressures)),
    }


# ---------------------------------------------------------------------------------------
# lane changes, ISO 3888
# ---------------------------------------------------------------------------------------


def body_corners(
    ts: Trace, body_length: float, body_width: float, body_centre_ahead: float
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Road-frame paths (x, y) (m) of the four corners of the body rectangle.

    The body is a rectangle ``body_length`` × ``body_width`` (m) whose centre lies
    ``body_centre_ahead`` (m, > 0 forward) ahead of the CoG along the heading psi, its long
    side along the heading. Order: front left, front right, rear left, rear right."""
    x, y, psi = _col(ts, "x"), _col(ts, "y"), _col(ts, "psi")
    c, s = np.cos(psi), np.sin(psi)
    corners = []
    for along in (body_centre_ahead + body_length / 2, body_centre_ahead - body_length / 2):
        for across in (body_width / 2, -body_width / 2):
            corners.append((x + along * c - across * s, y + along * s + across * c))
    return corners


def _xy_within(cx: np.ndarray, cy: np.ndarray, x_start: float, x_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of piecewise-linear corner paths at every point where their x lies in [x_start, x_end].

    The samples inside and the points where a segment crosses x_start or x_end
    (interpolated): on each linear piece inside the gate the extreme y lies at one of these,
    so a boundary crossed between samples is found too. ``cx``, ``cy``: one path (1-D) or a
    path per row (2-D: the four corners at once, a quarter of the numpy calls; the same points)."""
    inside = (cx >= x_start) & (cx <= x_end)
    xs, ys = [cx[inside]], [cy[inside]]
    a, b = cx[..., :-1], cx[..., 1:]
    for level in (x_start, x_end):
        across = ((a - level) * (b - level) <= 0) & (a != b)
        frac = (level - a[across]) / (b[across] - a[across])
        xs.append(np.full(int(across.sum()), level))
        ys.append(cy[..., :-1][across] + frac * (cy[..., 1:][across] - cy[..., :-1][across]))
    return np.concatenate(xs), np.concatenate(ys)


def cone_hit_spans(
    ts: Trace, gates: Sequence[Gate], body_length: float, body_width: float, body_centre_ahead: float
) -> list[tuple[Any, str, float, float]]:
    """The gate boundaries the body crosses, with where: ``(gate.section, 'left' | 'right',
    x_first, x_last)`` per hit, x_first..x_last (m) the road-frame x range over which a body
    corner lay beyond that boundary (the report marks the cones there).

    A boundary is hit when any of the four body corners (:func:`body_corners`) lies beyond it
    (y > y_max: 'left'; y < y_min: 'right'; strictly, since the boundaries are tangential to
    the cone bases) at an instant when that corner's x lies in [x_start, x_end]. The corner
    paths are taken as linear between samples. Each (gate, side) counts once however many
    corners or samples cross it."""
    corners = body_corners(ts, body_length, body_width, body_centre_ahead)
    cx = np.stack([c[0] for c in corners])  # the four corners' paths, one row each
    cy = np.stack([c[1] for c in corners])
    # each segment's x range, so that each gate looks only at the samples from the first to the last
    # segment reaching into it: every sample inside and every crossing lies there (about 40 of a lane
    # change's 2000 samples a gate; a segment between that never reaches in adds no point)
    # (fmin/fmax: a segment with one NaN end still reaches in with its finite end, as that sample does)
    lo, hi = np.fmin(cx[:, :-1], cx[:, 1:]), np.fmax(cx[:, :-1], cx[:, 1:])
    hits: list[tuple[Any, str, float, float]] = []
    for gate in gates:
        if cx.shape[1] >= 2:
            reaching = np.flatnonzero(((hi >= gate.x_start) & (lo <= gate.x_end)).any(axis=0))
            if reaching.size == 0:
                continue
            window = slice(int(reaching[0]), int(reaching[-1]) + 2)
            xs, ys = _xy_within(cx[:, window], cy[:, window], gate.x_start, gate.x_end)
        else:
            xs, ys = _xy_within(cx, cy, gate.x_start, gate.x_end)
        for side, beyond in (("left", ys > gate.y_max), ("right", ys < gate.y_min)):
            if np.any(beyond):
                hits.append((gate.section, side, float(xs[beyond].min()), float(xs[beyond].max())))
    return hits


def cone_hit_boundaries(
    ts: Trace, gates: Sequence[Gate], body_length: float, body_width: float, body_centre_ahead: float
) -> list[tuple[Any, str]]:
    """The gate boundaries the body crosses: one ``(gate.section, 'left' | 'right')`` per hit
    (:func:`cone_hit_spans` without the where)."""
    return [
        (section, side) for section, side, _, _ in cone_hit_spans(ts, gates, body_length, body_width, body_centre_ahead)
    ]


def centre_line_heading(centre_line: PathFunction, h: float = 1e-3) -> Callable[[Any], np.ndarray]:
    """The heading (rad) of a path y = centre_line(x): atan(dy/dx) by a central difference over ±``h`` (m)."""

    def heading(xs: Any) -> np.ndarray:
        xs = np.atleast_1d(np.asarray(xs, dtype=float))
        return np.arctan((_evaluate(centre_line, xs + h) - _evaluate(centre_line, xs - h)) / (2 * h))

    return heading


def lane_change_metrics(
    ts: Trace,
    gates: Sequence[Gate],
    centre_line: PathFunction,
    body_length: float,
    body_width: float,
    body_centre_ahead: float,
    path_heading: PathFunction | None = None,
    hit_spans: Sequence[tuple[Any, str, float, float]] | None = None,
) -> Metrics:
    """ISO 3888-1/-2 lane-change metrics (STANDARDS §2).

    * ``cone_hits`` (int) — boundaries crossed by a body corner, each (gate, side) once
      (:func:`cone_hit_boundaries`);
    * ``course_passed`` (bool) — no cone hit and :func:`status` 'ok';
    * ``max_lateral_deviation_m`` — max |y - centre_line(x)| (m, CoG) over the samples with x
      in the course [min x_start, max x_end] of the gates; nan if the CoG never is in it;
    * ``exit_speed_mps`` — v (m/s) at the first instant the CoG's x reaches the end of the
      last gate (the largest x_end), interpolated; nan if it never does;
    * ``max_abs_beta_deg``, ``max_abs_yaw_rate_degps`` — over the whole run (deg, deg/s), the
      same figures as :func:`general_metrics` so that the two dicts merge without conflict.

    ``centre_line`` maps x (m) to the reference path's y (m). The status uses
    ``path_heading`` (x -> rad); None [U] takes the centre line's tangent,
    atan(d centre_line / dx) by a central difference over ±1 mm. ``hit_spans``: the
    :func:`cone_hit_spans` of the same arguments where the caller has them (not computed twice)."""
    x, y, t, v = _col(ts, "x"), _col(ts, "y"), _col(ts, "t"), _col(ts, "v")
    heading = centre_line_heading(centre_line) if path_heading is None else path_heading
    if hit_spans is None:
        hit_spans = cone_hit_spans(ts, gates, body_length, body_width, body_centre_ahead)
    hits = len(hit_spans)
    course_start = min(g.x_start for g in gates)
    course_end = max(g.x_end for g in gates)
    inside = (x >= course_start) & (x <= course_end)
    deviation = np.abs(y[inside] - _evaluate(centre_line, x[inside])) if inside.any() else np.array([])
    exit_time = _first_crossing(t, x, course_end)
    return {
        "cone_hits": int(hits),
        "course_passed": bool(hits == 0 and status(ts, heading) == RUN_OK),
        "max_lateral_deviation_m": float(deviation.max()) if deviation.size else math.nan,
        "exit_speed_mps": _at(t, v, exit_time),
        "max_abs_beta_deg": _max_abs_beta_deg(ts),
        "max_abs_yaw_rate_degps": math.degrees(float(np.nanmax(np.abs(_col(ts, "yaw_rate"))))),
    }


# ---------------------------------------------------------------------------------------
# sine with dwell, FMVSS 126 / UN GTR 8 / UN R140
# ---------------------------------------------------------------------------------------


def swa_reversal(t: np.ndarray, swa: np.ndarray, bos: float) -> tuple[float, float]:
    """(instant (s), s) of the steering reversal of a sine with dwell: the first zero crossing
    of SWA after BOS (interpolated), and s = ±1 the direction of the first half-cycle, the sign
    of SWA at BOS (+1 left)."""
    at_bos = _at(t, swa, bos)
    if not np.isfinite(at_bos) or at_bos == 0:
        raise ValueError("SWA at BOS is zero or outside the record: BOS is where SWA reaches 5 deg")
    s = math.copysign(1.0, at_bos)
    return _first_crossing(t, swa, 0.0, direction=-s, t_from=bos), s


def swd_metrics(
    ts: Trace,
    bos: float,
    cos: float,
    amplitude: float,
    a_sis: float,
    mass: float,
    filter: bool = False,
    filter_order: int = 12,
) -> Metrics:
    """Sine-with-dwell figures of one run and its pass/fail (STANDARDS §1, FMVSS 126 S5.2, S7.11) [C].

    ``bos``, ``cos`` (s): beginning and completion of steer, computed from the input signal
    by the caller (BOS: SWA first reaches 5° in the initial direction; COS: SWA back at zero
    after the last half-cycle). ``amplitude`` A_k and ``a_sis`` A (rad) from SIS; ``mass``
    (kg) selects the lateral threshold.

    * ``r_peak_degps`` — yaw-rate peak of the second half-cycle's response (deg/s, signed).
      Reading [U] of "the first local peak of yaw rate after the steering reversal": the
      sample with the largest |r| among those whose sign is that of the second half-cycle's
      response, -s with s the direction of the first half-cycle (sign of SWA at BOS), in the
      window from the SWA reversal (first zero crossing of SWA after BOS, interpolated) to
      COS + 1.75 s. Sample values only (no sub-sample refinement). nan when r never takes the
      sign -s in the window.
    * ``ratio_cos_1000``, ``ratio_cos_1750`` — r(COS + 1.000 s) / r_peak and
      r(COS + 1.750 s) / r_peak, signed (a yaw rate that has crossed zero gives a negative
      ratio, which passes), r interpolated linearly in t; nan if the instant is beyond the
      record or r_peak is nan.
    * ``y_bos_1070_m`` — |Y(BOS + 1.07 s)| (m): v_y = ∫ a_y dt and Y = ∫ v_y dt, trapezoidal,
      both zero at BOS (a_y the body-frame lateral acceleration, as the standard's
      accelerometer measures it).
    * ``y_inertial_bos_1070_m`` — the magnitude (like ``y_bos_1070_m``) of the inertial
      lateral offset of the CoG at BOS + 1.07 s from its position at BOS, measured
      perpendicular to the heading psi at BOS (m; positions interpolated linearly).
    * ``swd_pass`` (bool) — ratio_cos_1000 <= 0.35 and ratio_cos_1750 <= 0.20 and, if
      amplitude >= 5 a_sis, |Y| >= 1.83 m (>= 1.52 m above 3500 kg). A nan figure fails.

    ``filter=True`` first filters SWA at 10 Hz and r, a_y at 6 Hz with the zero-phase
    Butterworth of :func:`zero_phase_lowpass` of order ``filter_order`` [C: 12-pole
    phaseless; the reading of "order" is documented there]. By default the simulation output
    is used unfiltered, which STANDARDS §1 allows. No zero-offset correction is applied
    (a simulation starts from straight running)."""
    t = _col(ts, "t")
    swa, r, ay = _col(ts, "delta_sw"), _col(ts, "yaw_rate"), _col(ts, "ay")
    if filter:
        fs = sample_rate(ts)
        swa = zero_phase_lowpass(swa, fs, SWD_SWA_CUTOFF_HZ, filter_order)
        r = zero_phase_lowpass(r, fs, SWD_RESPONSE_CUTOFF_HZ, filter_order)
        ay = zero_phase_lowpass(ay, fs, SWD_RESPONSE_CUTOFF_HZ, filter_order)

    reversal, s = swa_reversal(t, swa, bos)
    window_end = cos + SWD_RATIO_TIMES_S[1]
    r_peak = math.nan
    if np.isfinite(reversal):
        in_window = (t >= reversal) & (t <= window_end)
        response = -s * r[in_window]
        if response.size and np.nanmax(response) > 0:
            r_peak = -s * float(np.nanmax(response))
    ratio_1000 = _at(t, r, cos + SWD_RATIO_TIMES_S[0]) / r_peak
    ratio_1750 = _at(t, r, window_end) / r_peak

    t_lateral = bos + SWD_LATERAL_TIME_S
    if bos >= t[0] and t_lateral <= t[-1]:
        times, a_seg = _segment(t, ay, bos, t_lateral)
        from scipy.integrate import cumulative_trapezoid, trapezoid  # lazily (start-up)

        v_y = cumulative_trapezoid(a_seg, times, initial=0.0)
        lateral = abs(float(trapezoid(v_y, times)))
        x, y, psi = _col(ts, "x"), _col(ts, "y"), _col(ts, "psi")
        psi0 = _at(t, psi, bos)
        dx, dy = _at(t, x, t_lateral) - _at(t, x, bos), _at(t, y, t_lateral) - _at(t, y, bos)
        inertial = abs(-math.sin(psi0) * dx + math.cos(psi0) * dy)
    else:
        lateral = inertial = math.nan

    passed = bool(ratio_1000 <= SWD_RATIO_1000_MAX and ratio_1750 <= SWD_RATIO_1750_MAX)
    if amplitude >= SWD_LATERAL_AMPLITUDE_FACTOR * a_sis * (1.0 - _AMPLITUDE_RTOL):
        threshold = SWD_LATERAL_MIN_HEAVY_M if mass > SWD_HEAVY_MASS_KG else SWD_LATERAL_MIN_M
        passed = passed and bool(lateral >= threshold)
    return {
        "r_peak_degps": math.degrees(r_peak),
        "ratio_cos_1000": float(ratio_1000),
        "ratio_cos_1750": float(ratio_1750),
        "y_bos_1070_m": float(lateral),
        "y_inertial_bos_1070_m": float(inertial),
        "swd_pass": passed,
    }


SWD_NOT_JUDGED = "not judged: every run of the series failed or diverged (no figure to judge)"
_UNJUDGED_STATUSES = frozenset({"failed", "diverged"})


def _swd_flag(row: Mapping[str, Any]) -> bool | None:
    """The run's ``swd_pass`` as a bool; None when it has none (missing, null, NA or NaN) or the run
    failed or diverged (a diverged trace's figures mean nothing)."""
    if row.get("status") in _UNJUDGED_STATUSES:
        return None
    flag = row.get("swd_pass")
    pd = sys.modules.get("pandas")  # pandas' NA exists only where pandas is loaded
    if flag is None or (pd is not None and flag is pd.NA) or (isinstance(flag, float) and math.isnan(flag)):
        return None
    return bool(flag)


def swd_series_verdict(rows: Iterable[Mapping[str, Any]] | pd.DataFrame) -> str:
    """Verdict of a sine-with-dwell series [C]: 'pass' if every run has ``swd_pass`` true, else 'fail'.

    ``rows``: the runs' rows (dicts, or a DataFrame) with ``swd_pass`` and, where known,
    ``status``; ESC-on runs only (ESC-off runs have no criterion). A run that failed or diverged
    (``status``), or has no ``swd_pass`` (a failed run stores no metric), shows nothing: it does not
    pass. When no run of a non-empty series shows anything the verdict is :data:`SWD_NOT_JUDGED`
    (the suite goes on, the series is stored with it); an empty series is 'fail' [U]: nothing was
    shown."""
    pd = sys.modules.get("pandas")  # a DataFrame exists only where pandas is loaded
    records = rows.to_dict("records") if pd is not None and isinstance(rows, pd.DataFrame) else list(rows)
    flags = [_swd_flag(row) for row in records]
    if flags and all(f is None for f in flags):
        return SWD_NOT_JUDGED
    return "pass" if flags and all(f is True for f in flags) else "fail"


# ---------------------------------------------------------------------------------------
# slowly increasing steer
# ---------------------------------------------------------------------------------------


def _round_half_up(value: float, step: float) -> float:
    return math.floor(value / step + 0.5) * step


def _sis_a_deg(ts: Trace, window: tuple[float, float], target: float, resolution_deg: float) -> float:
    ay, swa = _col(ts, "ay"), _col(ts, "delta_sw")
    used = (np.abs(ay) >= window[0]) & (np.abs(ay) <= window[1]) & np.isfinite(swa)
    if np.count_nonzero(used) < 2 or np.ptp(ay[used]) == 0:
        return math.nan
    side = math.copysign(1.0, float(np.mean(ay[used])))
    c1, c0 = np.polyfit(ay[used], swa[used], 1)
    a = abs(c0 + c1 * side * target)
    return round(_round_half_up(math.degrees(a), resolution_deg), 10)


def sis_a(
    ts: Trace,
    window: tuple[float, float] = (0.1 * G, 0.5 * G),
    target: float = 0.3 * G,
    resolution_deg: float = 0.1,
) -> float:
    """A of one slowly-increasing-steer run (rad, >= 0) (STANDARDS §1) [C, window U].

    SWA (rad) is regressed linearly on a_y (m/s^2), SWA = c0 + c1 a_y, over the samples with
    ``window[0] <= |a_y| <= window[1]`` (default 0.1–0.5 g [U]); the line is evaluated at
    ``target`` (default 0.3 g = 2.943 m/s^2 with g = 9.81) with the sign of the run (the sign of
    the mean a_y of the fitted samples); A is its magnitude, rounded to ``resolution_deg``
    (0.1°, half up) and returned in rad. nan with fewer than two distinct points."""
    return math.radians(_sis_a_deg(ts, window, target, resolution_deg))


def sis_metrics(
    ts: Trace,
    window: tuple[float, float] = (0.1 * G, 0.5 * G),
    target: float = 0.3 * G,
    resolution_deg: float = 0.1,
) -> Metrics:
    """``{'sis_a_deg': A}``: :func:`sis_a` of the run in degrees (the rounded value, e.g. 4.1)."""
    return {"sis_a_deg": _sis_a_deg(ts, window, target, resolution_deg)}


def sis_mean(a_values: Iterable[float], n_runs: int | None = 6) -> float:
    """The final A of SIS: the mean of the |A| of its runs (same unit as given) [C].

    The procedure has six runs (three each direction); ``n_runs`` (default 6) is checked,
    None accepts any number. The mean is not rounded again."""
    values = np.abs(np.asarray(list(a_values), dtype=float))
    if n_runs is not None and values.size != n_runs:
        raise ValueError(f"SIS has {n_runs} runs, got {values.size} values of A")
    if values.size == 0:
        raise ValueError("no values of A")
    return float(values.mean())


# ---------------------------------------------------------------------------------------
# step steer, ISO 7401
# ---------------------------------------------------------------------------------------


def _step_response(t: np.ndarray, y: np.ndarray, t50: float, steady: np.ndarray) -> tuple[float, float, float, float]:
    """(steady value, response time, peak response time, overshoot) of a step response."""
    y_ss = float(np.mean(y[steady]))
    s = math.copysign(1.0, y_ss)
    t_response = _first_crossing(t, s * y, 0.9 * abs(y_ss)) - t50
    i_max = int(np.nanargmax(s * y))
    t_peak = float(t[i_max]) - t50 if not steady[i_max] else math.nan
    overshoot = (float(y[i_max]) - y_ss) / y_ss if y_ss != 0 else math.nan
    return y_ss, t_response, t_peak, overshoot


def step_steer_metrics(ts: Trace, steady_window_s: float = 1.0) -> Metrics:
    """ISO 7401 step-steer figures (STANDARDS §3) [C for the method].

    Steady values are the means over the last ``steady_window_s`` (default 1 s [U]) of the
    record: SWA_ss, r_ss, a_y,ss, beta_ss. t50 is the first instant SWA reaches
    0.5 SWA_ss (interpolated). For r (and the same for a_y), signs taken from the steady value
    so that left and right steps give the same figures:

    * ``t_response_s`` — T_R = t(0.9 r_ss) - t50 (s), the first crossing of 0.9 r_ss from the
      start of the record, interpolated;
    * ``t_peak_s`` — T_P = t(r_max) - t50 (s), r_max the largest sample of r (in the direction
      of r_ss, the first if repeated); nan [U] when r_max lies in the steady window (a
      response without a peak before its steady state);
    * ``overshoot`` — (r_max - r_ss) / r_ss (-, 0.043 = 4.3 %);
    * ``tb_factor`` — T_P · |beta_ss| in s·rad (not s·deg) [U: magnitude, so left and right
      compare]; nan with T_P;
    * ``ay_t_response_s``, ``ay_overshoot`` — the same for a_y."""
    t = _col(ts, "t")
    steady = t >= t[-1] - steady_window_s
    swa = _col(ts, "delta_sw")
    swa_ss = float(np.mean(swa[steady]))
    t50 = _first_crossing(t, math.copysign(1.0, swa_ss) * swa, 0.5 * abs(swa_ss))
    _, t_r, t_p, overshoot = _step_response(t, _col(ts, "yaw_rate"), t50, steady)
    _, ay_t_r, _, ay_overshoot = _step_response(t, _col(ts, "ay"), t50, steady)
    beta_ss = float(np.mean(_col(ts, "beta")[steady]))
    return {
        "t_response_s": float(t_r),
        "t_peak_s": float(t_p),
        "overshoot": float(overshoot),
        "tb_factor": float(t_p * abs(beta_ss)),
        "ay_t_response_s": float(ay_t_r),
        "ay_overshoot": float(ay_overshoot),
    }


# ---------------------------------------------------------------------------------------
# steady-state circle, ISO 4138
# ---------------------------------------------------------------------------------------


def understeer_gradient(
    ay: Any, swa: Any, speed: Any, steering_ratio: float, wheelbase: float, ay_max: float = 4.0
) -> float:
    """ISO 4138 constant-speed understeer gradient K (deg/g) from steady-state points [C, fit range U].

    K = d(SWA / i_s) / d a_y - l / v^2 (rad per m/s^2), converted to deg/g with g = 9.81 m/s^2:
    the slope of a least-squares line of SWA / i_s (rad, mean road-wheel angle) on a_y (m/s^2)
    over the points with |a_y| <= ``ay_max`` (default 4 m/s^2 [U], the linear range), left
    and right points in one fit; v the mean ``speed`` (m/s, scalar or per point) of those
    points; l = ``wheelbase`` (m). K > 0 understeer."""
    ay = np.asarray(ay, dtype=float)
    swa = np.asarray(swa, dtype=float)
    speed = np.broadcast_to(np.asarray(speed, dtype=float), ay.shape)
    used = (np.abs(ay) <= ay_max) & np.isfinite(ay) & np.isfinite(swa)
    if np.count_nonzero(used) < 2 or np.ptp(ay[used]) == 0:
        return math.nan
    slope = np.polyfit(ay[used], swa[used] / steering_ratio, 1)[0]
    v = float(np.mean(speed[used]))
    if v <= 0:
        return math.nan
    return math.degrees(slope - wheelbase / v**2) * G


def circle_metrics(ts: Trace, steering_ratio: float, wheelbase: float, ay_max: float = 4.0) -> Metrics:
    """``{'understeer_gradient_deg_per_g': K}`` of a constant-speed circle run (ISO 4138).

    Every sample of ``ts`` (columns ay, delta_sw, v) is taken as a steady-state point — the
    method with continuously (slowly) increasing SWA; for stepped SWA pass a frame holding
    only the steady points (e.g. the mean of each step). See :func:`understeer_gradient`."""
    k = understeer_gradient(
        _col(ts, "ay"), _col(ts, "delta_sw"), _col(ts, "v"), steering_ratio, wheelbase, ay_max=ay_max
    )
    return {"understeer_gradient_deg_per_g": k}


# ---------------------------------------------------------------------------------------
# braking
# ---------------------------------------------------------------------------------------


def braking_metrics(ts: Trace, brake_start_time: float, stop_speed: float = 0.05) -> Metrics:
    """Figures of a straight-line stop from ``brake_start_time`` (s).

    v0 = v(brake start), interpolated. Distances are path lengths ∫ v dt (trapezoidal, v the
    speed over ground), between interpolated instants.

    * ``stopping_distance_m`` — from brake start to the first instant v <= ``stop_speed``
      (default 0.05 m/s [U]); nan if the car never gets that slow;
    * ``mean_deceleration_mps2`` — MFDD of UN R13-H [C]: (v_b^2 - v_e^2) / (2 (s_e - s_b)),
      v_b = 0.8 v0, v_e = 0.1 v0, s_b, s_e the distances at the first instants v reaches
      them; nan if v never reaches 0.1 v0;
    * ``yaw_deviation_deg`` — max |psi - psi(brake start)| from brake start to the end of the
      record (deg);
    * ``heading_change_deg`` — psi(end) - psi(brake start) (deg, > 0 left);
    * ``lateral_drift_m`` — y(end) - y(brake start) (m, road frame, > 0 left).

    "The end" is the last sample of the record (after a stop the car stands still)."""
    t, v, psi, y = _col(ts, "t"), _col(ts, "v"), _col(ts, "psi"), _col(ts, "y")
    v0 = _at(t, v, brake_start_time)
    nan_result: Metrics = {
        "stopping_distance_m": math.nan,
        "mean_deceleration_mps2": math.nan,
        "yaw_deviation_deg": math.nan,
        "heading_change_deg": math.nan,
        "lateral_drift_m": math.nan,
    }
    if not np.isfinite(v0):
        return nan_result
    t_stop = _first_crossing(t, v, stop_speed, direction=-1.0, t_from=brake_start_time)
    t_b = _first_crossing(t, v, 0.8 * v0, direction=-1.0, t_from=brake_start_time)
    t_e = _first_crossing(t, v, 0.1 * v0, direction=-1.0, t_from=brake_start_time)
    v_b, v_e = _at(t, v, t_b), _at(t, v, t_e)
    s_be = _integral(t, v, t_b, t_e)
    mfdd = (v_b**2 - v_e**2) / (2.0 * s_be) if np.isfinite(s_be) and s_be > 0 else math.nan

    psi0, y0 = _at(t, psi, brake_start_time), _at(t, y, brake_start_time)
    _, psi_after = _segment(t, psi, brake_start_time, float(t[-1]))
    return {
        "stopping_distance_m": _integral(t, v, brake_start_time, t_stop),
        "mean_deceleration_mps2": float(mfdd),
        "yaw_deviation_deg": math.degrees(float(np.max(np.abs(psi_after - psi0)))),
        "heading_change_deg": math.degrees(float(psi[-1] - psi0)),
        "lateral_drift_m": float(y[-1] - y0),
    }


def steady_values(ts: Trace, window_s: float = 1.0) -> Metrics:
    """Means over the last ``window_s`` seconds: ``steady_yaw_rate_degps``,
    ``steady_side_slip_deg``, ``steady_ay_mps2`` (a constant-steer run's steady state)."""
    t = _col(ts, "t")
    last = t >= t[-1] - window_s
    return {
        "steady_yaw_rate_degps": math.degrees(float(np.mean(_col(ts, "yaw_rate")[last]))),
        "steady_side_slip_deg": math.degrees(float(np.mean(_col(ts, "beta")[last]))),
        "steady_ay_mps2": float(np.mean(_col(ts, "ay")[last])),
    }


# ---------------------------------------------------------------------------------------
# ESP interventions and false activations (normal driving)
# ---------------------------------------------------------------------------------------

#: Two active spans of ``esp_active`` less than this apart (s) are one intervention [U]. The
#: gap is the time an intervention takes to wind down (DESIGN §4.5-4.6): the engine torque
#: returns over 500 ms after the ESP switches off (phase 3 of the cut), and the stepped brake
#: pressure falls from its 150 bar maximum at 600 bar/s in 250 ms; an ESP that switches on again
#: inside that time is still in the same intervention as the car feels it, so a controller
#: chattering about its threshold counts once, not at every sample.
INTERVENTION_GAP_S = 0.5
_NO_DRIVER_BAR = 1e-3  # bar: master-cylinder pressure read as "the driver does not brake"


def _sample_step(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if t.size > 1 else 0.0


def esp_interventions(
    t: np.ndarray, active: np.ndarray, gap_s: float = INTERVENTION_GAP_S
) -> list[tuple[float, float]]:
    """The ESP's interventions as (start, end) instants (s).

    Each recorded sample stands for the interval [t_i, t_i + dt) up to the next one (the
    record is sample-and-hold; dt the median step), so an active span of samples i..j covers
    [t_i, t_j + dt). Spans separated by an inactive gap shorter than ``gap_s`` (the start of
    one minus the end of the one before; default :data:`INTERVENTION_GAP_S`) are merged into
    one intervention; a gap of exactly ``gap_s`` or more separates two. No minimum duration:
    every intervention counts however short (a false activation is one the driver did not need;
    its length and pressure are :func:`active_time` and :func:`max_esp_pressure_bar`). ``active``
    is read as a truth value (NaN: not active)."""
    t = np.asarray(t, dtype=float)
    on = np.nan_to_num(np.asarray(active, dtype=float)) > 0.5
    if t.size == 0 or not on.any():
        return []
    dt = _sample_step(t)
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1  # first, last active sample
    spans: list[tuple[float, float]] = []
    for i, j in zip(starts, stops, strict=True):
        begin, end = float(t[i]), float(t[j]) + dt
        if spans and begin - spans[-1][1] < gap_s:
            spans[-1] = (spans[-1][0], end)
        else:
            spans.append((begin, end))
    return spans


def active_time(t: np.ndarray, active: np.ndarray) -> float:
    """Time (s) the ESP was active: the active samples times the median step dt (each sample
    holds for dt, as in :func:`esp_interventions`); the store's ``esp_active_s``."""
    t = np.asarray(t, dtype=float)
    on = np.nan_to_num(np.asarray(active, dtype=float)) > 0.5
    return float(on.sum() * _sample_step(t))


def max_esp_pressure_bar(ts: Trace, rear_pressure_ratio: float = 1.0) -> float:
    """The largest brake pressure (bar) the ESP put on any wheel: over the samples and wheels,
    max(0, p_i - p_driver,i), with p_driver,i the master-cylinder pressure ``p_mc_bar`` at the
    front wheels and ``rear_pressure_ratio`` times it at the rear (the plant brakes each wheel with
    the larger of the driver's and the ESP's pressure). While the driver does not brake this is
    the wheel pressure itself; after a driver's release the hydraulics' lag is counted too (a
    bound from above, exact in every maneuver where the driver keeps off the pedal). A record
    without ``p_mc_bar`` (a store written before it) is read as a driver who does not brake; 0
    for a run without ESP (``m_control`` all missing)."""
    if "m_control" in ts and not np.isfinite(_col(ts, "m_control")).any():
        return 0.0
    driver = _col(ts, "p_mc_bar") if "p_mc_bar" in ts else np.zeros(_rows(ts))
    driver = np.where(driver > _NO_DRIVER_BAR, driver, 0.0)
    excess = [
        _col(ts, f"p_{w}_bar") - driver * (1.0 if w in ("fl", "fr") else rear_pressure_ratio)
        for w in ("fl", "fr", "rl", "rr")
    ]
    peak = float(np.nanmax(np.column_stack(excess))) if _rows(ts) else 0.0
    return max(peak, 0.0) if math.isfinite(peak) else 0.0


def intervention_metrics(ts: Trace, rear_pressure_ratio: float = 1.0) -> Metrics:
    """``esp_activations`` (int, :func:`esp_interventions`), ``esp_active_s`` (:func:`active_time`)
    and ``max_esp_pressure_bar`` (:func:`max_esp_pressure_bar`) of a run (none: 0, 0 s, 0 bar)."""
    t = _col(ts, "t")
    active = _col(ts, "esp_active") if "esp_active" in ts else np.zeros_like(t)
    return {
        "esp_activations": len(esp_interventions(t, active)),
        "esp_active_s": active_time(t, active),
        "max_esp_pressure_bar": max_esp_pressure_bar(ts, rear_pressure_ratio),
    }
