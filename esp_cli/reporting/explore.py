"""The report's interactive time-series page: ``explore.html`` beside ``index.html``.

Layout of the output folder::

    explore.html                 the page: run list (inline JSON), signal list, plots
    explore/plotly.min.js        plotly.js, written once, shared by every run
    explore/runs/<run_id>.js     one run's signals: ``window.espRun("<run_id>", {...})``

Design, and why:

* plotly.js comes from the maintained ``plotly`` Python package (``plotly.offline.get_plotlyjs()``)
  and is written next to the page, never linked from a CDN, so the folder opens with no network,
  from file:// or wherever it is copied. It gives zoom, linked axes and a unified hover read-out;
  the page around it is small and hand-written, so there is no build step and no other dependency.
* Chromium refuses ``fetch`` of local JSON from a file:// page, but it runs ``<script src>``
  files. Each run's data is therefore a script that hands its data to ``window.espRun``; the page
  inserts that script only when the run is ticked, so a 250-run report loads only what is shown.
* The run list (ids, labels, colours) is inline JSON in a ``<script type="application/json">``
  block with ``<``, ``>`` and ``&`` written as ``\\u003c`` etc., so no name can end the block
  (``</script>``) or open markup; the page puts names into the DOM with ``textContent`` only and
  into plotly (which reads a few HTML tags and ``$...$`` in its text) with those characters
  written as entities; control and bidirectional characters are removed first (:func:`.text.clean`).
  Files are written without following symbolic links (:func:`.text.write_text`). The legend is
  HTML beside the plot, so long labels wrap instead of covering the plot, and plotly's "Share
  chart" button (an upload to Plotly Cloud) is switched off.
* One plot per ticked signal, stacked, each with its own time axis ``matches``-linked to the first:
  zooming one zooms all, and every panel keeps its tick labels, which matters when the stack is
  taller than the window.
* Signals are converted for people (degrees, deg/s, km/h, kN·m), taken at about ``rate_hz``
  (every k-th stored sample, so peaks keep their stored values) and rounded to a fixed absolute
  resolution of 4 significant digits of each signal's peak, which keeps near-zero values short
  ("0", not "1.234e-17"). Non-finite values and an engine-torque limit >= 1e5 N·m (no limit)
  are written as null, which plotly draws as a gap.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote

import numpy as np
import pandas as pd
import pyarrow as pa
from plotly.offline import get_plotlyjs

from .. import store
from ..errors import InputError
from .text import clean, write_text

DEG = 180.0 / math.pi
SIGNIFICANT_DIGITS = 4  # at each signal's peak: 0.01-0.1 % of full scale, ample for a plot and a read-out
TIME_DECIMALS = 4  # the store's t accumulates float error (13.509999999997952)
NO_LIMIT_NM = 1e5  # an engine-torque limit at or above this means "no limit"
DEFAULT_COLOUR = "#7f7f7f"
INITIAL_RUNS = 5
ASSETS = "explore"


@dataclass(frozen=True)
class Signal:
    """One stored column drawn in a panel, in display units (SI value × scale)."""

    column: str
    scale: float = 1.0
    name: str = ""  # after the run label in the read-out, for a panel's second signal
    dash: str = "solid"


@dataclass(frozen=True)
class Panel:
    """One entry of the page's signal list: a plot with its unit in the title."""

    key: str
    title: str
    signals: tuple[Signal, ...]
    default: bool = False
    step: bool = False  # flags are drawn as steps


PANELS: tuple[Panel, ...] = (
    Panel("beta", "β side-slip angle [deg]", (Signal("beta", DEG),), default=True),
    Panel("beta_des", "β_des desired side-slip angle [deg]", (Signal("beta_des", DEG),)),
    Panel(
        "yaw_rate",
        "r yaw rate, r_des desired dashed [deg/s]",
        (Signal("yaw_rate", DEG), Signal("yaw_rate_des", DEG, "r_des", "dash")),
        default=True,
    ),
    Panel("ay", "a_y lateral acceleration [m/s²]", (Signal("ay"),)),
    Panel("ax", "a_x longitudinal acceleration [m/s²]", (Signal("ax"),)),
    Panel("v", "v speed [km/h]", (Signal("v", 3.6),)),
    Panel("delta_sw", "δ_sw steering-wheel angle [deg]", (Signal("delta_sw", DEG),), default=True),
    Panel(
        "delta_wheels",
        "δ_FL, δ_FR road-wheel angles, FR dotted [deg]",
        (Signal("delta_fl", DEG, "δ_FL"), Signal("delta_fr", DEG, "δ_FR", "dot")),
    ),
    Panel("m_control", "M control yaw moment [kN·m]", (Signal("m_control", 1e-3),)),
    Panel("p_fl", "p_FL brake pressure front left [bar]", (Signal("p_fl_bar"),), default=True),
    Panel("p_fr", "p_FR brake pressure front right [bar]", (Signal("p_fr_bar"),), default=True),
    Panel("p_rl", "p_RL brake pressure rear left [bar]", (Signal("p_rl_bar"),), default=True),
    Panel("p_rr", "p_RR brake pressure rear right [bar]", (Signal("p_rr_bar"),), default=True),
    Panel(
        "engine_torque",
        "engine torque, its limit dashed [N·m]",
        (Signal("engine_torque"), Signal("engine_torque_limit", 1.0, "limit", "dash")),
    ),
    Panel("esp_active", "ESP active [0/1]", (Signal("esp_active"),), step=True),
    Panel("x", "x position [m]", (Signal("x"),)),
    Panel("y", "y position [m]", (Signal("y"),)),
)
TRAJECTORY = "trajectory"  # the x-y plot: not a time panel, its own plot below the stack
BUILT_IN_COLUMNS: frozenset[str] = frozenset(s.column for p in PANELS for s in p.signals)
NOT_OFFERED: frozenset[str] = frozenset({"run_id", "t", *store.TIMESERIES_REQUIRED})
_HEX_COLOUR = re.compile(r"#(?:[0-9a-fA-F]{3}){1,2}")
_TRAILING_ZERO = re.compile(r"\.0(?=[,\]])")


# --------------------------------------------------------------------------- data files


def _script_json(value: object) -> str:
    """JSON that is also safe inside a <script> element: ASCII only, no '<', '>' or '&'."""
    text = json.dumps(value, ensure_ascii=True, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _numbers(values: np.ndarray, decimals: int) -> str:
    """A JSON array of ``values`` rounded to ``decimals``; NaN and inf as null, integers without '.0'.

    A signal with no finite value is one null (variant 'none' has no r_des, beta_des, M control).
    """
    finite = np.isfinite(values)
    if not finite.any():
        return "null"
    # rint(x·10^d)/10^d is the double nearest the decimal, so json writes it in its short form;
    # adding 0.0 turns -0.0 into 0.0.
    rounded = np.round(np.where(finite, values, 0.0), decimals) + 0.0
    items = rounded.astype(object)
    items[~finite] = None
    return _TRAILING_ZERO.sub("", json.dumps(items.tolist(), allow_nan=False, separators=(",", ":")))


def _decimals(values: np.ndarray) -> int:
    """Decimals for SIGNIFICANT_DIGITS at the signal's peak (one absolute resolution per signal)."""
    finite = values[np.isfinite(values)]
    peak = float(np.abs(finite).max()) if finite.size else 0.0
    if peak == 0.0:
        return 0
    return int(min(12, max(0, SIGNIFICANT_DIGITS - 1 - math.floor(math.log10(peak)))))


def _column(frame: pd.DataFrame, name: str) -> np.ndarray:
    if name == "v" and "v" not in frame:  # older stores: the speed from its components
        return np.hypot(_column(frame, "vx"), _column(frame, "vy"))
    return frame[name].to_numpy(dtype=float, na_value=np.nan)


def _display_values(frame: pd.DataFrame, column: str, scale: float) -> np.ndarray:
    values = _column(frame, column) * scale
    if column == "engine_torque_limit":
        values = np.where(values >= NO_LIMIT_NM, np.nan, values)
    return values


def _decimation(t: np.ndarray, rate_hz: float) -> int:
    """Every how many stored samples one is kept to come near ``rate_hz`` (the store is at 100 Hz)."""
    if t.size < 2:
        return 1
    dt = float(np.median(np.diff(t)))
    return max(1, round(1.0 / (dt * rate_hz))) if dt > 0 else 1


def extra_columns(frame: pd.DataFrame) -> list[str]:
    """Float columns beyond the ones the page converts, offered as they are."""
    return [
        c
        for c in frame.columns
        if isinstance(c, str)
        and c not in NOT_OFFERED
        and c not in BUILT_IN_COLUMNS
        and pd.api.types.is_float_dtype(frame[c])
    ]


def run_script(run_id: str, frame: pd.DataFrame, rate_hz: float, extras: bool = True) -> str:
    """The text of ``explore/runs/<run_id>.js``: t [s] and every offered signal in display units
    (the extra columns too with ``extras``)."""
    frame = frame.sort_values("t", kind="stable")
    t = frame["t"].to_numpy(dtype=float)
    keep = slice(None, None, _decimation(t, rate_hz))
    signals: dict[str, str] = {}
    for panel in PANELS:
        for signal in panel.signals:
            values = _display_values(frame, signal.column, signal.scale)[keep]
            signals[signal.column] = _numbers(values, _decimals(values))
    for name in extra_columns(frame) if extras else []:
        values = _column(frame, name)[keep]
        signals[name] = _numbers(values, _decimals(values))
    body = ",".join(f"{_script_json(name)}:{numbers}" for name, numbers in signals.items())
    t_json = _numbers(t[keep], TIME_DECIMALS)
    return f'window.espRun({_script_json(run_id)},{{"t":{t_json},"signals":{{{body}}}}});\n'


def write_run_script(store_dir: str, run_id: str, path: str, rate_hz: float, extras: bool) -> list[str] | None:
    """Write one run's script to ``path`` (its extra columns returned), or nothing and None when the
    run has no readable timeseries: :func:`write_explorer`'s work per run, which a report spreads
    over its figure processes."""
    frame = _read(Path(store_dir), run_id)
    if frame is None:
        return None
    write_text(path, run_script(run_id, frame, rate_hz, extras), encoding="ascii")
    return extra_columns(frame) if extras else []


def _read(store_dir: Path, run_id: str) -> pd.DataFrame | None:
    """The run's timeseries, or None when the store has none for it, an unreadable one, or one
    holding another run's samples (its run_id column differs)."""
    try:
        frame = store.read_timeseries(store_dir, [run_id])
    except (InputError, ValueError, OSError, pa.ArrowException):
        return None
    if frame.empty or ("run_id" in frame and not (frame["run_id"] == run_id).all()):
        return None
    return frame


# --------------------------------------------------------------------------- the page


def _colour(value: object) -> str:
    # The colour reaches plotly and a CSS property: accept only what it claims to be.
    return value if isinstance(value, str) and _HEX_COLOUR.fullmatch(value) else DEFAULT_COLOUR


def _fallback_label(row: Mapping) -> str:
    return " — ".join(str(row.get(k)) for k in ("maneuver", "vehicle", "variant"))


def write_explorer(
    store_dir: Path,
    runs: pd.DataFrame,
    out_dir: Path,
    labels: Mapping[str, str],
    colours: Mapping[str, str],
    rate_hz: float = 50.0,
    initial: Sequence[str] | None = None,
    extras: bool = True,
    run_map: Callable = map,
) -> Path:
    """Write out_dir/explore.html and out_dir/explore/...; return the page's path.

    ``extras`` offers the store's extra columns too (wheel speeds, forces, slips: about 70 % of
    each run file's size); without them only the signals converted for people.
    ``runs`` are runs rows in display order; ``labels[run_id]`` and ``colours[run_id]`` (hex) are
    shown for each run (a missing label falls back to maneuver — vehicle — variant, a missing or
    malformed colour to grey). ``initial`` are the run ids ticked on opening (default: the first
    INITIAL_RUNS with data). A run without a readable, non-empty timeseries is listed as "no data".
    Run files in ``explore/runs/`` of runs no longer listed are removed. ``run_map(function, *iterables)``
    maps :func:`write_run_script` over the runs in order (a process pool's map spreads them).
    """
    if rate_hz <= 0:
        raise ValueError(f"rate_hz must be positive, not {rate_hz}")
    store_dir, out_dir = Path(store_dir), Path(out_dir)
    run_folder = out_dir / ASSETS / "runs"
    run_folder.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / ASSETS / "plotly.min.js", get_plotlyjs())

    entries: list[dict] = []
    extra_names: dict[str, None] = {}  # ordered set: first seen first
    written: set[str] = set()
    rows = runs.drop_duplicates("run_id").to_dict("records")
    ids = [str(row["run_id"]) for row in rows]
    found = run_map(
        write_run_script,
        [str(store_dir)] * len(ids),
        ids,
        [str(run_folder / f"{run_id}.js") for run_id in ids],
        [rate_hz] * len(ids),
        [extras] * len(ids),
    )
    for row, run_id, extra in zip(rows, ids, found, strict=True):
        file = None
        if extra is not None:
            written.add(f"{run_id}.js")
            file = f"{ASSETS}/runs/{quote(run_id)}.js"
            extra_names.update(dict.fromkeys(extra))
        entries.append(
            {
                "id": run_id,
                "label": clean(labels.get(run_id) or _fallback_label(row)),
                "colour": _colour(colours.get(run_id)),
                "status": clean(row.get("status") or ""),
                "file": file,
            }
        )
    for stale in run_folder.glob("*.js"):
        if stale.name not in written:
            stale.unlink()

    with_data = [e["id"] for e in entries if e["file"]]
    if initial is None:
        ticked = with_data[:INITIAL_RUNS]
    else:
        wanted = set(initial)
        ticked = [r for r in with_data if r in wanted]
    panels = [
        {
            "key": p.key,
            "title": p.title,
            "step": p.step,
            "extra": False,
            "signals": [{"key": s.column, "name": s.name, "dash": s.dash} for s in p.signals],
        }
        for p in PANELS
    ]
    panels += [
        {
            "key": f"extra:{name}",
            "title": clean(name),
            "step": False,
            "extra": True,
            "signals": [{"key": name, "name": "", "dash": "solid"}],
        }
        for name in extra_names
    ]
    # Before the extras, which can be many (the runner stores ~40: wheel speeds, forces, slips ...).
    trajectory = {"key": TRAJECTORY, "title": "trajectory y over x [m]", "step": False, "extra": False, "signals": []}
    panels.insert(len(PANELS), trajectory)
    data = {
        "runs": entries,
        "panels": panels,
        "initialRuns": ticked,
        "initialPanels": [p.key for p in PANELS if p.default],
        "rateHz": rate_hz,
    }
    page = out_dir / "explore.html"
    write_text(page, PAGE.replace("@@DATA@@", _script_json(data), 1))
    return page


STYLE = """
* { box-sizing: border-box; }
body { font-family: system-ui, sans-serif; margin: 0; color: #222; }
header { padding: 0.6em 1em; border-bottom: 1px solid #ddd; display: flex; gap: 1em; align-items: baseline; }
header h1 { font-size: 1.2em; margin: 0; }
#layout { display: flex; align-items: flex-start; }
aside { flex: 0 0 22rem; position: sticky; top: 0; max-height: 100vh; overflow-y: auto; padding: 0.5em 1em;
        border-right: 1px solid #ddd; font-size: 0.85em; }
aside h2 { font-size: 1em; margin: 0.8em 0 0.3em; }
aside ul { list-style: none; padding: 0; margin: 0; }
aside li { margin: 0.15em 0; }
aside label { display: flex; gap: 0.35em; align-items: flex-start; cursor: pointer; }
aside label input { margin: 0.15em 0 0; flex: none; }
#run-list { max-height: 50vh; overflow-y: auto; border: 1px solid #eee; padding: 0.2em; }
#run-filter { width: 100%; margin-bottom: 0.3em; }
.buttons { display: flex; gap: 0.4em; margin-bottom: 0.3em; }
.run-label, .signal-title { overflow-wrap: anywhere; min-width: 0; }
.swatch { flex: none; width: 0.8em; height: 0.8em; margin-top: 0.2em; }
.note { color: #8a6d00; }
#signal-list .group { color: #555; margin-top: 0.6em; }
main { flex: 1 1 auto; min-width: 0; padding: 0.5em 1em; }
#status { color: #555; font-size: 0.85em; min-height: 1.2em; }
#legend { list-style: none; padding: 0; margin: 0.4em 0 0; display: flex; flex-wrap: wrap; gap: 0.2em 1.2em;
          font-size: 0.85em; }
#legend li { display: flex; gap: 0.35em; overflow-wrap: anywhere; min-width: 0; }
#plot, #trajectory { width: 100%; }
"""

# Runs in the browser; names go into the DOM through textContent and into plotly as entities.
SCRIPT = r"""
(() => {
  'use strict';
  const DATA = JSON.parse(document.getElementById('esp-data').textContent);
  const runs = DATA.runs, panels = DATA.panels;
  const byId = new Map(runs.map(r => [r.id, r]));
  const loaded = new Map(), loading = new Set(), failed = new Set();
  const selectedRuns = new Set(DATA.initialRuns), selectedPanels = new Set(DATA.initialPanels);
  const notes = new Map();
  const plotDiv = document.getElementById('plot'), trajDiv = document.getElementById('trajectory');
  const status = document.getElementById('status');
  const PANEL_PX = 190, GAP_PX = 46, TOP_PX = 40, BOTTOM_PX = 50;
  // plotly.js 4 shows a "Share chart" button that uploads the data to Plotly Cloud: an offline report
  // must not offer that. No MathJax either: '$' in names is text.
  const CONFIG = {responsive: true, displaylogo: false, showSendToCloud: false, typesetMath: false,
                  modeBarButtonsToRemove: ['select2d', 'lasso2d', 'sendChartToCloud']};

  // plotly reads <b>, <a href> ... and $...$ (TeX) in its text: hand it entities instead.
  const plotText = s => String(s).replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;')
    .replace(/\$/g, '&#36;');

  window.espRun = (id, data) => {
    if (!byId.has(id)) return;
    loaded.set(id, data);
    loading.delete(id);
    schedule();
  };

  function load(id) {
    const run = byId.get(id);
    if (!run || !run.file || loaded.has(id) || loading.has(id) || failed.has(id)) return;
    loading.add(id);
    const tag = document.createElement('script');
    tag.src = run.file;
    tag.dataset.run = id;
    tag.onerror = () => { loading.delete(id); failed.add(id); schedule(); };
    document.head.appendChild(tag);
  }

  let pending = false;
  function schedule() {
    if (pending) return;
    pending = true;
    setTimeout(() => { pending = false; render(); }, 0);
  }

  function item(list, text, checked, disabled, onChange, colour) {
    const li = document.createElement('li');
    const label = document.createElement('label');
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = checked;
    box.disabled = disabled;
    box.addEventListener('change', () => onChange(box.checked));
    label.appendChild(box);
    if (colour) {
      const swatch = document.createElement('span');
      swatch.className = 'swatch';
      swatch.style.background = colour;
      label.appendChild(swatch);
    }
    const span = document.createElement('span');
    span.className = colour ? 'run-label' : 'signal-title';
    span.textContent = text;
    label.appendChild(span);
    li.appendChild(label);
    list.appendChild(li);
    return {li, box, label};
  }

  const runList = document.getElementById('run-list');
  const runItems = runs.map(run => {
    const it = item(runList, run.label, selectedRuns.has(run.id), !run.file, on => {
      if (on) { selectedRuns.add(run.id); load(run.id); } else selectedRuns.delete(run.id);
      schedule();
    }, run.colour);
    it.box.dataset.run = run.id;
    const note = document.createElement('span');
    note.className = 'note';
    it.label.lastChild.appendChild(note);  // after the label's text, wrapping with it
    notes.set(run.id, note);
    it.search = (run.label + ' ' + run.id + ' ' + run.status).toLowerCase();
    it.run = run;
    return it;
  });

  const signalList = document.getElementById('signal-list');
  for (const panel of panels) {
    if (panel.extra && !signalList.querySelector('.group')) {
      const heading = document.createElement('li');
      heading.className = 'group';
      heading.textContent = 'other stored signals, as stored (SI)';
      signalList.appendChild(heading);
    }
    const it = item(signalList, panel.title, selectedPanels.has(panel.key), false, on => {
      if (on) selectedPanels.add(panel.key); else selectedPanels.delete(panel.key);
      schedule();
    });
    it.box.dataset.panel = panel.key;
  }

  const filter = document.getElementById('run-filter');
  filter.addEventListener('input', () => {
    const terms = filter.value.toLowerCase().split(/\s+/).filter(Boolean);
    for (const it of runItems) it.li.hidden = !terms.every(term => it.search.includes(term));
  });
  document.getElementById('select-shown').addEventListener('click', () => {
    for (const it of runItems) {
      if (it.li.hidden || !it.run.file) continue;
      it.box.checked = true;
      selectedRuns.add(it.run.id);
      load(it.run.id);
    }
    schedule();
  });
  document.getElementById('clear-runs').addEventListener('click', () => {
    for (const it of runItems) it.box.checked = false;
    selectedRuns.clear();
    schedule();
  });

  function updateNotes() {
    for (const run of runs) {
      let text = '';
      if (!run.file) text = 'no data';
      else if (failed.has(run.id)) text = 'failed to load';
      else if (loading.has(run.id)) text = 'loading…';
      else if (run.status && run.status !== 'ok') text = run.status;
      notes.get(run.id).textContent = text ? ' ' + text : '';
    }
  }

  function timeTraces(shown, timePanels) {
    const traces = [];
    timePanels.forEach((panel, i) => {
      const axis = i === 0 ? '' : String(i + 1);
      for (const run of shown) {
        const data = loaded.get(run.id);
        for (const signal of panel.signals) {
          const y = data.signals[signal.key];
          if (!y) continue;
          traces.push({
            type: 'scatter', mode: 'lines', x: data.t, y, xaxis: 'x' + axis, yaxis: 'y' + axis,
            name: plotText(signal.name ? run.label + ' · ' + signal.name : run.label),
            line: {color: run.colour, width: 1.5, dash: signal.dash, shape: panel.step ? 'hv' : 'linear'},
          });
        }
      }
    });
    return traces;
  }

  function timeLayout(timePanels) {
    const n = timePanels.length;
    const height = TOP_PX + BOTTOM_PX + n * PANEL_PX + (n - 1) * GAP_PX;
    const plotHeight = height - TOP_PX - BOTTOM_PX;
    const layout = {
      height, margin: {l: 70, r: 20, t: TOP_PX, b: BOTTOM_PX}, hovermode: 'x unified', uirevision: 'keep',
      showlegend: false, annotations: [], font: {size: 12},
      hoverlabel: {namelength: -1},  // labels often share a long prefix: never cut them
    };
    timePanels.forEach((panel, i) => {
      const axis = i === 0 ? '' : String(i + 1);
      const top = 1 - (i * (PANEL_PX + GAP_PX)) / plotHeight;
      const bottom = Math.max(0, top - PANEL_PX / plotHeight);
      layout['yaxis' + axis] = {domain: [bottom, top], anchor: 'x' + axis, hoverformat: '.4~g', zeroline: false};
      layout['xaxis' + axis] = {
        anchor: 'y' + axis, matches: i === 0 ? undefined : 'x', hoverformat: '.2f', ticksuffix: ' s', showspikes: true,
        spikemode: 'across', spikethickness: 1, spikecolor: '#999', spikedash: 'solid',
      };
      layout.annotations.push({
        text: '<b>' + plotText(panel.title) + '</b>', xref: 'paper', yref: 'paper', x: 0, y: top,
        xanchor: 'left', yanchor: 'bottom', showarrow: false,
      });
    });
    return layout;
  }

  function renderTrajectory(shown) {
    if (!selectedPanels.has('trajectory') || !shown.length) { Plotly.purge(trajDiv); trajDiv.hidden = true; return; }
    trajDiv.hidden = false;
    const traces = shown.map(run => {
      const data = loaded.get(run.id);
      return {
        type: 'scatter', mode: 'lines', x: data.signals.x, y: data.signals.y, customdata: data.t,
        name: plotText(run.label), line: {color: run.colour, width: 1.5},
        hovertemplate: 'x %{x:.2f} m<br>y %{y:.2f} m<br>t %{customdata:.2f} s',
      };
    });
    Plotly.react(trajDiv, traces, {
      height: 420, margin: {l: 70, r: 20, t: 40, b: 50}, hovermode: 'closest', uirevision: 'keep',
      showlegend: false, title: {text: '<b>trajectory y over x [m]</b>', x: 0, xanchor: 'left', font: {size: 12}},
      hoverlabel: {namelength: -1},
      xaxis: {title: {text: 'x [m]'}}, yaxis: {title: {text: 'y [m]'}}, font: {size: 12},
    }, CONFIG);
  }

  function render() {
    updateNotes();
    if (!window.Plotly) { status.textContent = 'explore/plotly.min.js did not load.'; return; }
    const shown = runs.filter(r => selectedRuns.has(r.id) && loaded.has(r.id));
    const timePanels = panels.filter(p => p.key !== 'trajectory' && selectedPanels.has(p.key));
    const waiting = [...selectedRuns].filter(id => loading.has(id)).length;
    const parts = [shown.length + ' of ' + runs.length + ' runs shown'];
    if (waiting) parts.push(waiting + ' loading');
    if (failed.size) parts.push(failed.size + ' failed to load');
    if (!shown.length || !timePanels.length) parts.push('tick a run and a signal to plot');
    else parts.push('drag to zoom, double-click to reset');
    status.textContent = parts.join(' · ');
    if (shown.length && timePanels.length) {
      plotDiv.hidden = false;
      Plotly.react(plotDiv, timeTraces(shown, timePanels), timeLayout(timePanels), CONFIG);
    } else {
      Plotly.purge(plotDiv);
      plotDiv.hidden = true;
    }
    renderTrajectory(shown);
    document.getElementById('run-count').textContent = '(' + selectedRuns.size + ' ticked)';
    renderLegend(shown);
  }

  // An HTML legend rather than plotly's: long labels wrap, and it cannot cover the mode bar.
  function renderLegend(shown) {
    const legend = document.getElementById('legend');
    legend.replaceChildren(...shown.map(run => {
      const li = document.createElement('li');
      const swatch = document.createElement('span');
      swatch.className = 'swatch';
      swatch.style.background = run.colour;
      const text = document.createElement('span');
      text.textContent = run.label;
      li.append(swatch, text);
      return li;
    }));
  }

  for (const id of selectedRuns) load(id);
  render();
})();
"""

PAGE = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>esp report — explore time series</title>
<link rel="icon" href="data:,">
<style>{STYLE}</style>
<script src="{ASSETS}/plotly.min.js"></script>
</head>
<body>
<header><h1>Explore time series</h1><a href="index.html">back to the report</a></header>
<div id="layout">
<aside>
<h2>Runs <span id="run-count"></span></h2>
<input id="run-filter" type="search" placeholder="filter: words in the label" aria-label="filter runs">
<div class="buttons"><button id="select-shown" type="button">tick shown</button>
<button id="clear-runs" type="button">untick all</button></div>
<ul id="run-list"></ul>
<h2>Signals</h2>
<ul id="signal-list"></ul>
</aside>
<main><div id="status"></div><ul id="legend"></ul><div id="plot"></div><div id="trajectory" hidden></div></main>
</div>
<script type="application/json" id="esp-data">@@DATA@@</script>
<script>{SCRIPT}</script>
</body></html>
"""
