"""Report figures built from synthetic runs: what the panels show, not only that a PNG appears."""

from __future__ import annotations

import json
import time

import matplotlib
import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from esp_cli.maneuvers import courses
from esp_cli.reporting import figures
from esp_cli.reporting.figures import (
    CONE_OFFSET,
    VARIANT_ORDER,
    build_run_figure,
    build_swd_figure,
    colour,
    cone_positions,
    linestyle,
    plain,
    run_figure,
    swd_figure,
)

COURSE = courses.iso3888_1(1.85)
GATES = [[g.x_start, g.x_end, g.y_min, g.y_max] for g in COURSE.gates]
PATH_END = 260.0  # m: the path runs 150 m beyond the last gate (x_end = 110 m)
ACTIVE = (1.0, 1.5)  # s: ESP active span of every ESP variant in the synthetic series


def timeseries(n: int = 2000, offset: float = 0.0, lateral: bool = True) -> pd.DataFrame:
    """A smooth synthetic lane change at 27.8 m/s with every store column, ESP active over ACTIVE."""
    t = np.linspace(0.0, 10.0, n)
    x = np.linspace(-20.0, PATH_END, n)
    y = COURSE.centre_line(x) + offset if lateral else 0.01 * x
    r = np.gradient(COURSE.heading(x), t)
    active = (t >= ACTIVE[0]) & (t < ACTIVE[1])
    return pd.DataFrame(
        {
            "t": t,
            "x": x,
            "y": y,
            "psi": COURSE.heading(x),
            "vx": 27.8,
            "vy": 0.0,
            "v": 27.8,
            "yaw_rate": r,
            "beta": 0.02 * np.sin(t),
            "ax": 0.0,
            "ay": 27.8 * r,
            "delta_sw": 15 * r,
            "yaw_rate_des": 1.1 * r,
            "beta_des": 0.0,
            "m_control": np.where(active, 2000.0, 0.0),
            "p_fl_bar": np.where(active, 40.0, 0.0),
            "p_fr_bar": 0.0,
            "p_rl_bar": np.where(active, 10.0, 0.0),
            "p_rr_bar": 0.0,
            "engine_torque": 150.0,
            "engine_torque_limit": np.where(active, 50.0, np.inf),
            "esp_active": active,
        }
    )


def runs_table(variants=VARIANT_ORDER, gates=GATES, hits: dict | None = None) -> pd.DataFrame:
    """Runs rows; ``hits`` maps a variant to its cone_hits annotation (absent: an old store's row)."""
    rows = []
    for v in variants:
        config: dict = {"details": {"course": COURSE.name, "gates": gates} if gates else {}}
        if hits and v in hits:
            config["annotations"] = {"cone_hits": hits[v]}
        rows.append(
            {
                "run_id": f"run-{v}",
                "variant": v,
                "status": "ok",
                "cone_hits": len(hits.get(v, [])) if hits else 0,
                "config_json": json.dumps(config),
            }
        )
    return pd.DataFrame(rows)


def series_for(runs: pd.DataFrame, n: int = 2000, lateral: bool = True) -> dict[str, pd.DataFrame]:
    out = {}
    for k, (rid, variant) in enumerate(zip(runs["run_id"], runs["variant"], strict=True)):
        ts = timeseries(n, offset=0.05 * k, lateral=lateral)
        if variant == "none":  # no ESP: never active, no torque, no limit
            ts = ts.assign(
                esp_active=False,
                m_control=np.nan,
                yaw_rate_des=np.nan,
                engine_torque_limit=np.inf,
                p_fl_bar=0.0,
                p_rl_bar=0.0,
            )
        out[rid] = ts
    return out


def axes_by_label(fig: Figure) -> dict:
    return {ax.get_label(): ax for ax in fig.axes}


@pytest.fixture(scope="module")
def course_figure() -> Figure:
    runs = runs_table(hits={"direct": [[3, "right", 52.0, 55.5]]})
    return build_run_figure(runs, series_for(runs), "ISO 3888-1 — BMW", note="left-hand runs")


def test_okabe_ito_palette_and_five_distinct_styles():
    assert [colour(v) for v in VARIANT_ORDER] == ["#000000", "#0072B2", "#E69F00", "#009E73", "#D55E00"]
    assert len({colour(v) for v in VARIANT_ORDER}) == 5
    assert len({str(linestyle(v)) for v in VARIANT_ORDER}) == 5
    assert colour("made-up") not in {colour(v) for v in VARIANT_ORDER}
    assert mcolors.to_rgb(colour("made-up"))[0] == pytest.approx(mcolors.to_rgb(colour("made-up"))[2])  # a grey
    assert figures.VARIANT_COLOURS == {v: colour(v) for v in VARIANT_ORDER}


def test_course_panel_is_limited_to_the_course(course_figure):
    ax = axes_by_label(course_figure)["course"]
    x0, x1 = ax.get_xlim()
    assert x0 <= GATES[0][0] and x1 >= GATES[-1][1]  # covers the gates
    assert x1 <= GATES[-1][1] + 10.0 + 1e-9 < PATH_END  # not the 150 m after them
    y0, y1 = ax.get_ylim()
    low, high = min(g[2] for g in GATES), max(g[3] for g in GATES)
    assert low - 3.0 <= y0 < low and high < y1 <= high + 3.0


def test_after_course_panel_shows_the_whole_path(course_figure):
    ax = axes_by_label(course_figure)["after_course"]
    x0, x1 = ax.get_xlim()
    assert x0 <= -20.0 and x1 >= PATH_END


def test_cones_on_every_boundary_at_most_3_m_apart_just_outside_the_lane(course_figure):
    ax = axes_by_label(course_figure)["course"]
    (cones,) = [c for c in ax.collections if c.get_gid() == "cones"]
    xy = np.asarray(cones.get_offsets())
    for x_start, x_end, y_min, y_max in GATES:
        for y in (y_min - CONE_OFFSET, y_max + CONE_OFFSET):
            xs = np.sort(xy[np.isclose(xy[:, 1], y) & (xy[:, 0] >= x_start) & (xy[:, 0] <= x_end), 0])
            assert xs[0] == pytest.approx(x_start) and xs[-1] == pytest.approx(x_end)
            assert np.diff(xs).max() <= 3.0 + 1e-9
    assert np.diff(cone_positions(0.0, 15.0)) == pytest.approx([3.0] * 5)


def test_a_hit_marks_the_cones_of_that_boundary_in_the_runs_colour(course_figure):
    ax = axes_by_label(course_figure)["course"]
    marks = {c.get_gid(): c for c in ax.collections if str(c.get_gid()).startswith("cone-hits:")}
    assert set(marks) == {"cone-hits:run-direct"}  # only the run with an annotation
    xy = np.asarray(marks["cone-hits:run-direct"].get_offsets())
    gate3 = GATES[1]
    assert np.allclose(xy[:, 1], gate3[2] - CONE_OFFSET)  # section 3, right = y_min boundary
    spacing = np.diff(cone_positions(gate3[0], gate3[1]))[0]
    assert xy[:, 0].min() >= 52.0 - spacing / 2 - 1e-9 and xy[:, 0].max() <= 55.5 + spacing / 2 + 1e-9
    assert len(xy) >= 1
    face = marks["cone-hits:run-direct"].get_facecolor()[0]
    assert mcolors.to_hex(face) == colour("direct").lower()


def test_a_short_hit_marks_at_least_the_nearest_cone():
    runs = runs_table(("improved",), hits={"improved": [[5, "left", 101.2, 101.3]]})
    fig = build_run_figure(runs, series_for(runs, 200), "t")
    ax = axes_by_label(fig)["course"]
    (mark,) = [c for c in ax.collections if c.get_gid() == "cone-hits:run-improved"]
    xs = cone_positions(GATES[2][0], GATES[2][1])
    xy = np.asarray(mark.get_offsets())
    assert xy[:, 0] == pytest.approx([xs[np.argmin(np.abs(xs - 101.25))]])
    assert xy[0, 1] == pytest.approx(GATES[2][3] + CONE_OFFSET)


def test_no_annotation_no_hit_marks():
    runs = runs_table()
    fig = build_run_figure(runs, series_for(runs, 200), "t")
    ax = axes_by_label(fig)["course"]
    assert not [c for c in ax.collections if str(c.get_gid()).startswith("cone-hits:")]


def test_legend_names_variant_status_and_cone_hits(course_figure):
    (legend,) = course_figure.legends
    texts = [t.get_text() for t in legend.get_texts()]
    assert texts[1] == "direct (ok), 1 cone line hit"
    assert texts[0] == "none (ok), 0 cone lines hit"
    assert len(texts) == 5


def test_every_brake_panel_has_one_line_per_run(course_figure):
    axes = axes_by_label(course_figure)
    for wheel in ("fl", "fr", "rl", "rr"):
        lines = axes[f"brake_{wheel}"].get_lines()
        assert len(lines) == 5
        assert {mcolors.to_hex(line.get_color()) for line in lines} == {colour(v).lower() for v in VARIANT_ORDER}
    assert max(axes["brake_fl"].get_lines()[1].get_ydata()) == 40.0


def test_esp_activity_one_strip_per_run_at_the_right_times(course_figure):
    ax = axes_by_label(course_figure)["esp_active"]
    strips = {c.get_gid(): c for c in ax.collections if isinstance(c, PolyCollection)}
    assert set(strips) == {f"esp-active:run-{v}" for v in VARIANT_ORDER[1:]}  # 'none' is never active
    dt = 10.0 / 1999
    for k, v in enumerate(VARIANT_ORDER[1:], start=1):
        (path,) = strips[f"esp-active:run-{v}"].get_paths()
        xs, ys = path.vertices[:, 0], path.vertices[:, 1]
        assert xs.min() == pytest.approx(ACTIVE[0], abs=dt) and xs.max() == pytest.approx(ACTIVE[1], abs=dt)
        assert (ys.min() + ys.max()) / 2 == pytest.approx(len(VARIANT_ORDER) - 1 - k)  # first run on top
    labels = [t.get_text() for t in ax.get_yticklabels()]
    ticks = list(ax.get_yticks())
    assert dict(zip(ticks, labels, strict=True)) == {4 - k: v for k, v in enumerate(VARIANT_ORDER)}
    for other in ("beta", "steering", "yaw_rate", "control_torque"):  # no shading stacked elsewhere
        assert not axes_by_label(course_figure)[other].patches


def test_yaw_rate_desired_dashed_and_no_infinite_limit(course_figure):
    axes = axes_by_label(course_figure)
    desired = {line.get_gid(): line for line in axes["yaw_rate"].get_lines() if line.get_gid()}
    assert set(desired) == {f"yaw_rate_des:run-{v}" for v in VARIANT_ORDER[1:]}  # 'none' has no desired value
    assert len(axes["yaw_rate"].get_lines()) == 5 + 4
    for v in VARIANT_ORDER[1:]:
        line = desired[f"yaw_rate_des:run-{v}"]
        assert line.get_linestyle() == "--" and line.get_linewidth() < 1.0
        assert mcolors.to_hex(line.get_color()) == colour(v).lower()
    limits = [line for line in axes["engine_torque"].get_lines() if str(line.get_gid()).startswith("torque_limit:")]
    assert len(limits) == 4  # 'none' has an infinite limit: not drawn
    assert all(np.nanmax(line.get_ydata()) == 50.0 for line in limits)


def test_spin_clips_beta_and_says_so():
    runs = runs_table(("none", "redesigned"))
    series = series_for(runs, 300)
    series["run-none"]["beta"] = np.linspace(0, 3.0, 300)  # 172 deg: a spin
    fig = build_run_figure(runs, series, "t")
    ax = axes_by_label(fig)["beta"]
    assert ax.get_ylim() == (-30.0, 30.0) and "clipped" in ax.get_title()
    assert "clipped" not in axes_by_label(build_run_figure(runs, series_for(runs, 300), "t"))["beta"].get_title()


def test_open_loop_runs_show_path_and_lateral_acceleration():
    runs = runs_table(("none", "direct"), gates=None)
    fig = build_run_figure(runs, series_for(runs, 300, lateral=False), "step steer")
    axes = axes_by_label(fig)
    assert "course" not in axes and "after_course" not in axes
    assert axes["path"].get_xlim()[1] >= PATH_END
    assert axes["lateral_acceleration"].get_xlabel() == "t (s)" and "a_y" in axes["lateral_acceleration"].get_ylabel()
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["none (ok)", "direct (ok)"]


def test_empty_series_is_skipped():
    runs = runs_table(("none", "direct"))
    series = series_for(runs, 200) | {"run-none": pd.DataFrame()}
    fig = build_run_figure(runs, series, "t")
    assert len(axes_by_label(fig)["brake_fl"].get_lines()) == 1


def test_names_with_dollars_render_as_plain_text(tmp_path):
    name = r"cost $x$ and $\alpha^$"  # invalid mathtext: parsing it would fail at savefig
    runs = runs_table(("none",)).assign(variant=name)
    series = series_for(runs, 200)
    path = run_figure(runs, series, name, tmp_path / "f.png", note=name)
    assert path.stat().st_size > 10_000
    fig = build_run_figure(runs, series, name, note=name)
    shown = [fig._suptitle, *[t for t in fig.texts if t.get_gid() == "note"], *fig.legends[0].get_texts()]
    for text in shown:
        rendered, is_math = text._preprocess_math(text.get_text())
        assert not is_math
        assert rendered.startswith(name)
    (strip_label,) = axes_by_label(fig)["esp_active"].get_yticklabels()  # cut to fit beside the strip
    rendered, is_math = strip_label._preprocess_math(strip_label.get_text())
    assert not is_math and rendered.endswith("…") and name.startswith(rendered[:-1])
    assert plain("a $b$") == r"a \$b\$"
    with matplotlib.rc_context({"text.usetex": True}):  # a TeX setting elsewhere must not reach the figures
        run_figure(runs, series, name, tmp_path / "tex.png", note=name)
    swd = runs_table(("none",)).assign(
        variant=name, direction="left", amplitude_deg=90.0, ratio_cos_1000=0.1, ratio_cos_1750=0.05, y_bos_1070_m=2.0
    )
    assert swd_figure(swd, name, tmp_path / "swd.png").stat().st_size > 10_000


def test_swd_figure_colours_by_variant_and_one_legend_entry_each(tmp_path):
    rows = []
    for v in VARIANT_ORDER:
        for direction in ("left", "right"):
            for amp in (90.0, 180.0, 270.0):
                rows.append(
                    {
                        "variant": v,
                        "direction": direction,
                        "amplitude_deg": amp,
                        "ratio_cos_1000": 0.2,
                        "ratio_cos_1750": 0.1,
                        "y_bos_1070_m": 2.0,
                    }
                )
    assert swd_figure(pd.DataFrame(rows), "SWD", tmp_path / "swd.png").is_file()
    fig = build_swd_figure(pd.DataFrame(rows), "SWD")
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [*VARIANT_ORDER, "left-hand (filled)", "right-hand (hollow)"]
    lines = fig.axes[0].get_lines()
    data = [line for line in lines if len(line.get_xdata()) == 3]
    assert len(data) == 10
    right = [line for line in data if line.get_markerfacecolor() == "none"]
    assert len(right) == 5
    assert {mcolors.to_hex(line.get_color()) for line in right} == {colour(v).lower() for v in VARIANT_ORDER}


def test_one_figure_renders_fast(tmp_path):
    runs = runs_table(hits={"direct": [[3, "right", 52.0, 55.5]]})
    series = series_for(runs)
    run_figure(runs, series, "warm-up", tmp_path / "warm.png")  # first call loads fonts
    # CPU time of this thread, not wall time (on a shared 2-core machine the wall clock measured 2.2 s
    # under load), against a plain matplotlib figure rendered here too: late in a full test run every
    # render is slower (the plain one 0.21 s alone, 0.82 s there; this one 0.95 and 1.70 s), the ratio
    # is not (4.5 and 2.1). The bound catches gross regressions, not noise.
    reference(tmp_path / "r.png")
    start = time.thread_time()
    run_figure(runs, series, "ISO 3888-1", tmp_path / "f.png", note="left-hand runs")
    seconds = time.thread_time() - start
    start = time.thread_time()
    reference(tmp_path / "r.png")
    assert seconds < 10.0 * (time.thread_time() - start), seconds


def reference(path) -> None:
    """A plain figure of fixed size: four axes of six 2000-point lines, saved at 100 dpi."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 6))
    FigureCanvasAgg(fig)
    x = np.linspace(0.0, 10.0, 2000)
    for k in range(4):
        ax = fig.add_subplot(2, 2, k + 1)
        for j in range(6):
            ax.plot(x, np.sin(j * x))
    fig.savefig(path, dpi=100)
