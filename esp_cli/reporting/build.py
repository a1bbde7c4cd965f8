"""Build the HTML report of a results store: which variant is best and by how much, then per
maneuver the figures with the variants overlaid, and a page of its own for every sweep or
Monte Carlo group.

Reads only the store (never re-simulates). Writes into the output folder, with relative links
only, so the folder opens offline wherever it is copied:

=========================  ======================================================================
file                       content
=========================  ======================================================================
``index.html``             the comparison table (first screen), then a section per maneuver and
                           vehicle: figures, comparison, KPI table (or a link to its sweep page)
``sweep_<key>.html``       a sweep or Monte Carlo group: figures against the swept parameters or
                           distributions with paired differences, statistics, every run's KPIs
``explore.html``           the interactive time-series view (:mod:`.explore`)
``figures/<key>_*.png``    figures; ``<key>`` is a hash of the section and the runs it shows, so
                           no two sections share a file
=========================  ======================================================================

Grouping, order and the comparison are :mod:`.compare`'s; figures :mod:`.figures` and
:mod:`.sweeps`. Every name from YAML is cleaned of control and bidirectional characters
(:func:`.text.clean`), HTML-escaped, and in figures drawn as plain text (no mathtext).

Hostile stores and folders (issue 19):

* a run whose timeseries is missing, empty, unreadable or another run's (:func:`damaged_runs`) is
  listed in a "damaged runs" note on the first screen and left out of everything else; the rest
  renders;
* the report never writes through a symbolic link: when ``out_dir``, a folder in it or a file it
  would write (or remove) is a link, it refuses before writing anything (InputError naming each
  link), and every file is opened with ``O_NOFOLLOW`` (:mod:`.text`).
"""

from __future__ import annotations

import html
import json
import math
import multiprocessing
import os
import shutil
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from .. import __version__, store
from ..errors import InputError, require_text_path
from ..kpi import VARIANT_ORDER, false_activations, header, judges_false_activations, variant_rank
from ..processes import die_with_parent
from . import compare
from .compare import Group, Summary
from .text import LINK_REASON, clean, links_among, write_text

STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.2em auto; max-width: 1360px; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 2em; border-bottom: 1px solid #ccc; }
.scroll { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; font-size: 0.82em; margin: 0.5em 0 1.2em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.45em; text-align: right; vertical-align: top; }
th { background: #f2f2f2; font-weight: 600; } td.name, th.name { text-align: left; }
tr.group th { background: #e4e9f0; text-align: left; }
.best { font-weight: 700; } .star { color: #b58900; }
.d { display: block; font-size: 0.85em; color: #555; white-space: nowrap; }
.better { color: #0a6e31; } .worse { color: #b3261e; }
.pass { color: #0a6e31; } .fail { color: #b3261e; }
img { max-width: 100%; height: auto; border: 1px solid #ddd; margin: 0.4em 0; }
.swatch { display: inline-block; width: 0.8em; height: 0.8em; margin-right: 0.3em; vertical-align: middle; }
.note { color: #555; font-size: 0.9em; }
.damaged { border: 2px solid #b3261e; background: #fdf1f0; padding: 0.3em 0.8em; margin: 0.8em 0; }
.damaged h2 { margin-top: 0.3em; border: none; color: #b3261e; }
"""
PASS, FAIL = "&#10004;", "&#10008;"
PROGRESS = Callable[[int, int, str], None]  # (done, total, what)


def _e(text) -> str:
    """HTML-escaped text with control and bidirectional characters removed (:func:`.text.clean`)."""
    return html.escape(clean(text))


def _num(value: float, unit: str = "") -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    value = float(value)
    text = f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return text


def _fmt(value) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool | np.bool_):
        return f'<span class="{"pass" if value else "fail"}">{PASS if value else FAIL}</span>'
    if isinstance(value, float | np.floating):
        return _num(float(value))
    return _e(value)


def _select(runs: pd.DataFrame, column: str, wanted: list[str] | None) -> pd.DataFrame:
    """Rows whose ``column`` equals one of ``wanted`` or contains it (a part of a name)."""
    if not wanted:
        return runs
    text = runs[column].astype(str)
    keep = text.isin(wanted)
    for w in wanted:
        keep |= text.str.contains(w, regex=False)
    return runs[keep]


# --------------------------------------------------------------------------- figure tasks


def _task_run_figure(store_dir: str, runs: pd.DataFrame, title: str, note: str, path: str) -> str:
    from .figures import run_figure

    series = {rid: _timeseries_or_empty(store_dir, rid) for rid in runs["run_id"]}
    return str(run_figure(runs, series, title, Path(path), note=note))


def _timeseries_or_empty(store_dir: str, run_id: str) -> pd.DataFrame:
    """The run's own timeseries, or an empty frame (drawn as "no time series") when it cannot be
    read or holds another run's samples: damage found after :func:`damaged_runs` looked."""
    import pyarrow as pa

    try:
        frame = store.read_timeseries(store_dir, [run_id])
    except (InputError, OSError, ValueError, pa.ArrowException):
        return pd.DataFrame()
    if "run_id" in frame and not (frame["run_id"] == run_id).all():
        return pd.DataFrame()
    return frame


def _task_swd_figure(runs: pd.DataFrame, title: str, path: str) -> str:
    from .figures import swd_figure

    return str(swd_figure(runs, title, Path(path)))


def _task(name: str, kwargs: dict) -> str:
    from . import sweeps

    tasks = {
        "run": _task_run_figure,
        "swd": _task_swd_figure,
        "sweep": sweeps.sweep_figure,
        "heatmap": sweeps.heatmap_figure,
        "distribution": sweeps.distribution_figure,
    }
    return str(tasks[name](**kwargs))


def _start_figure_worker(parent: int) -> None:
    """A figure process: Ctrl-C is the parent's to handle (the terminal sends SIGINT to the whole
    group; an idle worker would print its own traceback), and it ends with the parent."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


@contextmanager
def _rendering(tasks: list[tuple[str, dict]], jobs: int, progress: PROGRESS | None) -> Iterator[Callable]:
    """Render the figure tasks, in ``jobs`` forked processes when there are several, while the body of
    the ``with`` runs; it gets a ``map(function, *lists)`` over the same processes (the built-in map
    where the figures are drawn here), for the interactive view's run files: about a third of a
    641-run store's report (10 of 29-34 s) when written after the figures in this process. The figures
    are all drawn on leaving. ``progress`` hears of each figure as it is drawn."""
    total = len(tasks)
    if progress:
        progress(0, total, "figures")
    # a pool pays off from a handful of figures (forking and importing cost about a figure each)
    if jobs <= 1 or total <= 4 or "fork" not in multiprocessing.get_all_start_methods():
        for k, (name, kwargs) in enumerate(tasks, 1):
            _task(name, kwargs)
            if progress:
                progress(k, total, "figures")
        yield map
        return
    context = multiprocessing.get_context("fork")
    workers = min(jobs, total)
    drawn, lock = [0], threading.Lock()

    def tick(_future) -> None:  # on the pool's own thread, as each figure ends (rich's bar is thread-safe)
        with lock:
            drawn[0] += 1
            if progress:
                progress(drawn[0], total, "figures")

    def run_map(function: Callable, *lists: list):  # queued behind the figures
        chunk = max(1, min(16, len(lists[0]) // (4 * workers)))  # at least four chunks a worker
        return pool.map(function, *lists, chunksize=chunk)

    # the workers end with the report (kill -9 of it alone included), as a suite's do; they are all
    # forked at the first submit (the fork context spawns them at once), before the body allocates
    with ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_start_figure_worker, initargs=(os.getpid(),)
    ) as pool:
        futures = [pool.submit(_task, name, kwargs) for name, kwargs in tasks]
        for future in futures:
            future.add_done_callback(tick)
        try:
            yield run_map
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)  # the figures and the view's queued chunks
            raise
        for future in futures:
            future.result()


def _counted(run_map: Callable, progress: PROGRESS | None, what: str) -> Callable:
    """``run_map`` telling ``progress`` of each result as it arrives (in order)."""
    if progress is None:
        return run_map

    def counted(function: Callable, *lists: list):
        total = len(lists[0])
        progress(0, total, what)
        for k, result in enumerate(run_map(function, *lists), 1):
            progress(k, total, what)
            yield result

    return counted


# --------------------------------------------------------------------------- damaged runs


def damaged_runs(store_dir: Path | str, runs: pd.DataFrame) -> dict[str, str]:
    """run_id -> what is wrong with its timeseries, for the runs of ``runs`` the report cannot draw.

    A run is damaged when its timeseries file (``timeseries/<run_id>.parquet``) is missing, empty
    (0 bytes), unreadable (truncated or corrupt: no Parquet footer), has no ``run_id`` column, holds
    no sample although the run did not fail (a failed run is stored with an empty timeseries), or
    holds another run's samples (its ``run_id`` column differs: a file copied over another). Where
    the row records the file's size and sha256 (``timeseries_bytes``, ``timeseries_sha256``; rows
    written before esp recorded them have none) a file that differs is damaged too. Otherwise
    only the footer and the ``run_id`` column are read: about a millisecond a run, plus the hash."""
    import hashlib

    import pyarrow as pa
    import pyarrow.parquet as pq

    folder = Path(store_dir) / store.TIMESERIES_DIR
    found: dict[str, str] = {}
    size = runs["timeseries_bytes"] if "timeseries_bytes" in runs else pd.Series(pd.NA, index=runs.index)
    digest = runs["timeseries_sha256"] if "timeseries_sha256" in runs else pd.Series(pd.NA, index=runs.index)
    for run_id, status, recorded_size, recorded_digest in zip(
        runs["run_id"].astype(str), runs["status"].astype(str), size, digest, strict=True
    ):
        path = folder / f"{run_id}.parquet"
        if not path.is_file():
            found[run_id] = "its timeseries file is missing"
            continue
        try:
            actual = path.stat().st_size
            if actual == 0:
                found[run_id] = "its timeseries file is empty (0 bytes)"
                continue
            if pd.notna(recorded_size) and int(recorded_size) != actual:
                found[run_id] = f"its timeseries file has {actual} bytes, its row records {int(recorded_size)}"
                continue
            if isinstance(recorded_digest, str) and recorded_digest:
                with open(path, "rb") as fh:
                    if hashlib.file_digest(fh, "sha256").hexdigest() != recorded_digest:
                        found[run_id] = "its timeseries file's sha256 differs from the one its row records"
                        continue
            if "run_id" not in pq.read_schema(path).names:
                found[run_id] = "its timeseries has no run_id column"
                continue
            ids = pq.read_table(path, columns=["run_id"]).column("run_id").unique().to_pylist()
        except (OSError, ValueError, pa.ArrowException) as exc:
            reason = clean(str(exc).splitlines()[0] if str(exc) else type(exc).__name__)[:160]
            found[run_id] = f"its timeseries file is unreadable (truncated or corrupt: {reason})"
            continue
        others = sorted(str(i) for i in ids if i != run_id)
        if others:
            shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
            found[run_id] = f"its timeseries holds the samples of another run ({shown})"
        elif not ids and status != "failed":
            found[run_id] = f"its timeseries holds no sample although the run's status is {status}"
    return found


def _damaged_note(runs: pd.DataFrame, damaged: dict[str, str], unreadable: list | None = None) -> str:
    """The first screen's note listing the damaged runs (run id, maneuver, vehicle, variant, what is
    wrong): those with a damaged timeseries, and ``unreadable`` runs rows (the store's
    :class:`~esp_cli.store.Damage` records of kind ``row``, which are in no frame)."""
    unreadable = unreadable or []
    if not damaged and not unreadable:
        return ""
    cells = [(r.run_id, r.maneuver, r.vehicle, r.variant, damaged[r.run_id])
             for r in runs[runs["run_id"].isin(list(damaged))].itertuples()]  # fmt: skip
    cells += [(d.run_id or d.path.name, d.maneuver or "-", d.vehicle or "-", d.variant or "-", f"runs row: {d.problem}")
              for d in unreadable]  # fmt: skip
    rows = "".join(
        f'<tr class="damaged-run"><td class="name"><code>{_e(run_id)}</code></td><td class="name">{_e(maneuver)}'
        f'</td><td class="name">{_e(vehicle)}</td><td class="name">{_e(variant)}</td>'
        f'<td class="name">{_e(problem)}</td></tr>'
        for run_id, maneuver, vehicle, variant, problem in cells
    )
    n = len(cells)
    return (
        f'<div class="damaged" id="damaged"><h2>{n} damaged run{"s" if n != 1 else ""}, left out of this report</h2>'
        '<p class="note">Their timeseries cannot be trusted, so they are in no comparison, figure or table below. '
        "Run the suite again to replace them (a forced re-run, <code>esp run --force</code>, if resuming keeps them)."
        '</p><div class="scroll"><table><tr><th class="name">run id</th><th class="name">maneuver</th>'
        '<th class="name">vehicle</th><th class="name">variant</th><th class="name">what is wrong</th></tr>'
        f"{rows}</table></div></div>"
    )


# --------------------------------------------------------------------------- writing


def _written_paths(out_dir: Path, explore: bool) -> list[Path]:
    """Every folder the report writes in and every file it writes or removes, as far as known before
    rendering (figure names are new hashes; existing PNGs, sweep pages and run files are listed)."""
    figures, assets = out_dir / "figures", out_dir / "explore"
    paths = [out_dir, figures, out_dir / "index.html", out_dir / "explore.html", assets]
    if not os.path.islink(figures):
        paths += sorted(figures.glob("*.png"))
    paths += sorted(out_dir.glob("sweep_*.html")) if not os.path.islink(out_dir) else []
    if explore and not os.path.islink(assets):
        paths += [assets / "plotly.min.js", assets / "runs"]
        if not os.path.islink(assets / "runs"):
            paths += sorted((assets / "runs").glob("*.js"))
    return paths


def _refuse_links(out_dir: Path, explore: bool) -> None:
    """InputError naming every symbolic link among the report's folders and files (nothing written yet).

    The report refuses rather than replacing a link: a link in the output folder is the user's, and
    writing through it would overwrite its target (issue 19). Links above ``out_dir`` (such as a
    /tmp that is a link) are the user's choice of place and are followed."""
    links = links_among(_written_paths(out_dir, explore))
    if links:
        first, *rest = links
        raise InputError(first, "--out", LINK_REASON, tuple((f"--out ({p})", LINK_REASON) for p in rest))


# --------------------------------------------------------------------------- what each section shows


def _one_direction(runs: pd.DataFrame) -> tuple[pd.DataFrame, str | None]:
    """The runs of one direction, left first: the same for every variant, so overlays are not mirrored."""
    directions = runs["direction"].dropna().unique()
    if len(directions) == 0:
        return runs, None
    for wanted in ("left", "right", *sorted(directions)):
        per_variant = runs.groupby("variant")["direction"].apply(lambda d, w=wanted: (d == w).any())
        if per_variant.all():
            return runs[runs["direction"] == wanted], wanted
    return runs[runs["direction"] == directions[0]], str(directions[0])


def _representative(group: Group) -> tuple[pd.DataFrame, str]:
    """One run per variant for the time-series figure, and the sentence that says which.

    Monte Carlo: the first sample. A sweep: the point nearest the middle of every swept
    parameter that every variant ran (a leaf a variant does not have, such as `none`'s ESP
    parameters, matches any value). Then one direction (left first) for all, and for the sine
    with dwell each variant's largest amplitude."""
    main = group.main
    notes = []
    if group.monte_carlo:
        first = main["sample_key"][main["sample_key"] >= 0].min()
        main = main[main["sample_key"] == first]
        notes.append(f"Monte Carlo sample {int(first)}")
    if group.swept:
        main, point, missing = _middle_point(group, main)
        notes.append(
            ", ".join(f"{compare.parameter_label(p)} {compare.parameter_value(p, v):g}" for p, v in point.items())
        )
        if missing:
            notes.append(f"not run there: {', '.join(missing)}")
    main, direction = _one_direction(main)
    if direction:
        notes.append(f"{direction}-hand runs")
    if group.comparison == "sine_with_dwell":
        main = main.sort_values("amplitude_deg", kind="stable").groupby("variant", sort=False).tail(1)
        notes.append("each variant's largest amplitude")
    main = main.drop_duplicates("variant", keep="first")
    main = main.iloc[np.argsort([variant_rank(v) for v in main["variant"]], kind="stable")]
    return main, "; ".join(notes)


def _middle_point(group: Group, main: pd.DataFrame) -> tuple[pd.DataFrame, dict[str, float], list[str]]:
    """(the runs at the chosen point, the point, the variants that have no run there)."""
    params = group.swept
    lv = group.leaves.loc[main.index, params].astype(float)
    levels = {p: np.sort(lv[p].dropna().unique()) for p in params}
    candidates = lv.dropna().drop_duplicates()
    if candidates.empty:
        candidates = lv.drop_duplicates()
    variants = list(dict.fromkeys(main["variant"]))
    best = None
    for _, point in candidates.iterrows():
        hit = np.ones(len(lv), dtype=bool)
        for p in params:
            if np.isfinite(point[p]):
                hit &= np.isclose(lv[p].to_numpy(), point[p]) | lv[p].isna().to_numpy()
        covered = set(main.loc[hit, "variant"])
        distance = sum(
            abs(int(np.argmin(np.abs(levels[p] - point[p]))) - (len(levels[p]) - 1) / 2)
            for p in params
            if np.isfinite(point[p]) and levels[p].size
        )
        score = (len(variants) - len(covered), distance)
        if best is None or score < best[0]:
            best = (score, hit, point, [v for v in variants if v not in covered])
    _, hit, point, missing = best
    return main[hit], {p: float(point[p]) for p in params if np.isfinite(point[p])}, missing


def _figure_path(out_dir: Path, group: Group, purpose: str, run_ids) -> Path:
    return out_dir / "figures" / f"{group.key}_{purpose}_{compare.key_of(*run_ids)[:8]}.png"


# --------------------------------------------------------------------------- tables


def _range(table: pd.DataFrame, variant: str, name: str) -> str:
    lo, hi = table.at[variant, f"{name}_lo"], table.at[variant, f"{name}_hi"]
    if not (math.isfinite(lo) and math.isfinite(hi)) or np.isclose(lo, hi):
        return ""
    return f'<span class="d">range {_num(lo)} to {_num(hi)}</span>'


def _delta(value: float, col: compare.Column, against: str) -> str:
    if not math.isfinite(value):
        return ""
    if col.share:
        text = f"{value:+.0f} run{'s' if abs(value) != 1 else ''}"
    else:
        text = f"{value:+.3g}" if abs(value) < 1000 else f"{value:+.0f}"
    text = text.replace("-", "−")
    verdict = ""
    if col.better and abs(value) > 1e-12:
        good = (value < 0) == (col.better == "lower")
        verdict = " better" if good else " worse"
    return f'<span class="d{verdict}">Δ {text} vs {_e(against)}</span>'


# Columns that also show their paired change against the report's starting point (DESIGN §8's claims).
VS_START = frozenset({"max_abs_beta_deg", "max_brake_pressure_bar", "stabilisation_time_s"})


def _cell(summary: Summary, variant: str, col: compare.Column, spread: bool) -> str:
    t = summary.table
    value = t.at[variant, col.name]
    if col.share:
        n = t.at[variant, "n"]
        text = f"{t.at[variant, f'{col.name}_count']:.0f}/{n:.0f}" if math.isfinite(value) else "–"
    else:
        text = _num(value)
        if col.name == "stabilisation_time_s" and not math.isfinite(value):
            text = "never"
    best_values = t[col.name].astype(float)
    best = ""
    if col.better and len(t) > 1 and math.isfinite(value) and best_values.notna().sum() > 1:
        target = best_values.max() if col.better == "higher" else best_values.min()
        if np.isclose(value, target, rtol=1e-9, atol=1e-12):
            best = ' class="best"'
    parts = [f"<span{best}>{text}</span>"]
    if spread and not col.share:
        parts.append(_range(t, variant, col.name))
    if variant != summary.baseline:
        parts.append(_delta(t.at[variant, f"{col.name}_delta"], col, summary.baseline))
    start = compare.STARTING_POINT
    if col.name in VS_START and variant not in (start, summary.baseline) and start in t.index:
        parts.append(_delta(t.at[variant, f"{col.name}_vs_start"], col, start))
        reference = t.at[start, col.name]
        if col.name == "max_brake_pressure_bar" and math.isfinite(value) and value > 0 and reference > 0:
            parts.append(f'<span class="d">{100 * value / reference:.0f} % of {start}</span>')
    return "<td>" + "".join(parts) + "</td>"


def _summary_rows(summary: Summary, link: str | None, with_group: bool) -> str:
    g = summary.group
    spread = g.monte_carlo or bool(g.swept)
    agg = " (median)" if spread else ""
    heads = "".join(
        f"<th>{_e(c.label)}{agg if not c.share else ''}{f' ({_e(c.unit)})' if c.unit else ''}</th>"
        for c in summary.columns
    )
    title = (
        f'<a href="{_e(link)}">{_e(g.maneuver)} — {_e(g.vehicle)}</a>'
        if link
        else f"{_e(g.maneuver)} — {_e(g.vehicle)}"
    )
    what = _group_kind(g)
    rows = []
    if with_group:
        rows.append(
            f'<tr class="group"><th colspan="{len(summary.columns) + 3}">{title}'
            f'<span class="note"> · {_e(what)}</span></th></tr>'
        )
    counted = "series" if g.comparison == "sine_with_dwell" else "runs"  # a series: one direction at one point
    rows.append(f'<tr><th class="name">variant</th><th>{counted}</th>{heads}<th>best</th></tr>')
    for variant in summary.table.index:
        cells = "".join(_cell(summary, variant, c, spread) for c in summary.columns)
        star = '<span class="star">&#9733; best</span>' if variant in summary.best else ""
        rows.append(
            f'<tr class="cmp" data-variant="{_e(variant)}"><td class="name">{_swatch(variant)}{_e(variant)}'
            f"</td><td>{summary.table.at[variant, 'n']:.0f}</td>{cells}<td>{star}</td></tr>"
        )
    return "".join(rows)


def _group_kind(g: Group) -> str:
    parts = [f"{len(g.runs)} runs"]
    if g.swept:
        parts.append("sweep over " + ", ".join(compare.parameter_label(p) for p in g.swept))
    if g.monte_carlo:
        parts.append(
            f"Monte Carlo, {int((g.main['sample_key'] >= 0).sum() and g.main['sample_key'].nunique())} samples"
        )
    if g.comparison == "sine_with_dwell":
        parts.append("per series: direction × point")
    return ", ".join(parts)


_COLOURS: dict[str, str] = {}


def _swatch(variant: str) -> str:
    return f'<span class="swatch" style="background:{_COLOURS.get(variant, "#888888")}"></span>'


def _kpi_table(g: Group) -> str:
    runs = g.runs
    metrics = g.kpi_columns  # as the maneuver types named them when the runs were stored
    params = [p for p in g.swept]
    head = ["variant", *(["sample"] if g.monte_carlo else []), "direction", "amplitude_deg", "status", *metrics]
    cells_head = (
        "".join(f"<th>{_e(header(h))}</th>" for h in head[:1])
        + "".join(f"<th>{_e(compare.parameter_label(p))}</th>" for p in params)
        + "".join(f"<th>{_e(header(h))}</th>" for h in head[1:])
        + "<th>stable</th><th>verdict</th>"
    )
    judged = _false_activations(runs)
    if judged:
        cells_head += "<th>false activation</th>"
    rows = []
    stable = compare.is_stable(runs)  # the summary's criterion, run by run
    for idx, r in runs.iterrows():
        cells = [f'<td class="name">{_e(r["variant"])}</td>']
        for p in params:
            v = g.leaves.at[idx, p]
            cells.append(f"<td>{_num(compare.parameter_value(p, v)) if pd.notna(v) else '–'}</td>")
        cells += [f"<td>{_fmt(r.get(k))}</td>" for k in head[1:]]
        cells.append(f"<td>{_fmt(bool(stable[idx]))}</td><td>{_fmt(_verdict(r))}</td>")
        if judged:
            verdict = judged.get(r["run_id"])
            cells.append(f"<td>{'yes' if verdict else 'no' if verdict is False else '–'}</td>")
        rows.append("<tr class='kpi'>" + "".join(cells) + "</tr>")
    return f"<div class='scroll'><table class='kpi-table'><tr>{cells_head}</tr>{''.join(rows)}</table></div>"


def _false_activations(runs: pd.DataFrame) -> dict:
    """run_id -> whether that ESP run false-activates (None: not judged), for a group of a maneuver in
    which a good ESP stays silent (``metrics.false_activations``; :func:`esp_cli.kpi.false_activations`,
    against the group's run without ESP at the same point); {} for any other group."""
    rows = runs.to_dict("records")
    if not any(judges_false_activations(r) for r in rows):
        return {}
    judged = false_activations(rows)
    return dict(zip(judged["run_id"], judged["false_activation"], strict=True))


def _verdict(r: pd.Series):
    """The standard's verdict where there is one: the FMVSS 126 run, the course without cone hits."""
    if pd.notna(r.get("swd_pass")):
        return bool(r["swd_pass"])
    if pd.notna(r.get("course_passed")):
        return bool(r["course_passed"])
    if pd.notna(r.get("series_verdict")):
        return str(r["series_verdict"])
    return None


# --------------------------------------------------------------------------- pages


def _page(title: str, body: str) -> str:
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><meta name="viewport" '
        f'content="width=device-width, initial-scale=1"><title>{_e(title)}</title><style>{STYLE}</style></head>'
        f"<body>\n{body}\n</body></html>\n"
    )


def _img(path: Path, out_dir: Path, alt: str) -> str:
    return f'<img src="{_e(path.relative_to(out_dir).as_posix())}" alt="{_e(alt)}" loading="lazy">'


def _stats_table(summary: Summary) -> str:
    """Median, 90 % interval and the paired difference's median and 90 % interval per column."""
    g = summary.group
    values = compare.values_for(g)
    base = compare._reference(values, summary.baseline)
    rows = []
    for col in summary.columns:
        if col.share:
            continue
        for variant in summary.table.index:
            mine = values[values["variant"] == variant]
            v = mine[col.name].astype(float).dropna().to_numpy()
            cell = [
                f'<td class="name">{_e(col.label)}{f" ({_e(col.unit)})" if col.unit else ""}</td>',
                f'<td class="name">{_e(variant)}</td>',
            ]
            cell += [f"<td>{_num(x)}</td>" for x in (_q(v, 50), _q(v, 5), _q(v, 95))]
            if variant != summary.baseline and not base.empty:
                keys = mine[base["_key"].iloc[0]].to_numpy()
                d = mine[col.name].astype(float).to_numpy() - base[col.name].astype(float).reindex(keys).to_numpy()
                d = d[np.isfinite(d)]
                cell += [f"<td>{_num(x)}</td>" for x in (_q(d, 50), _q(d, 5), _q(d, 95))]
            else:
                cell += ["<td>–</td>"] * 3
            rows.append("<tr class='stat'>" + "".join(cell) + "</tr>")
    head = (
        f"<tr><th class='name'>figure</th><th class='name'>variant</th><th>median</th><th>5th pct</th>"
        f"<th>95th pct</th><th>Δ median vs {_e(summary.baseline)}</th><th>Δ 5th pct</th><th>Δ 95th pct</th></tr>"
    )
    return f"<div class='scroll'><table class='stats'>{head}{''.join(rows)}</table></div>"


def _q(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if values.size else math.nan


def build_report(
    store_dir: Path,
    out_dir: Path,
    maneuvers: list[str] | None = None,
    vehicles: list[str] | None = None,
    variants: list[str] | None = None,
    baseline: str | None = None,
    jobs: int | None = None,
    progress: PROGRESS | None = None,
    explore: bool = True,
    explore_extras: bool = False,
) -> Path:
    """Render the report of ``store_dir`` into ``out_dir``; returns the path of ``index.html``.

    ``maneuvers``/``vehicles``/``variants`` keep the runs whose name equals or contains one of
    the given; ``baseline`` is the variant the deltas are taken against (default ``none``, or the
    first variant of the selection when it has no ``none``); figures render in
    ``jobs`` processes (default: all cores). ``explore`` writes the interactive view, with the
    store's extra signals (wheel speeds, forces, slips; about 3x the size) when ``explore_extras``.
    Raises InputError for an unknown baseline, a baseline the selection does not hold, filters
    that leave nothing, or a symbolic link where the report writes (:func:`_refuse_links`). Runs
    with a damaged timeseries (:func:`damaged_runs`) are listed on the first screen and left out.
    """
    from .figures import VARIANT_COLOURS

    _COLOURS.update(VARIANT_COLOURS)
    store_dir, out_dir = Path(store_dir), Path(out_dir)
    for folder in (store_dir, out_dir):  # pyarrow opens UTF-8 paths only (realpath, not resolve, which
        require_text_path(os.path.realpath(folder))  # raises on a link loop: the write names the link)
    if baseline is not None and baseline not in VARIANT_ORDER:
        raise InputError("--baseline", None, f"unknown variant {baseline!r}; known: {', '.join(VARIANT_ORDER)}")
    # rows that do not read (or are not their file's run) are left out here and listed in the note
    all_runs, store_damage = store.readable_runs(store_dir, exclude=("row",))
    unreadable = [d for d in store_damage if d.kind == "row"]
    if all_runs.empty:
        why = "; ".join(d.line() for d in unreadable) or "its runs/ holds only files esp did not write"
        raise InputError(store_dir, None, f"no runs row of this store reads: {why}")
    runs = _select(_select(_select(all_runs, "maneuver", maneuvers), "vehicle", vehicles), "variant", variants)
    if runs.empty:
        raise InputError(
            store_dir,
            "--maneuver/--vehicle/--variant",
            "the filters select no run of this store; it holds maneuvers "
            + "; ".join(sorted(all_runs["maneuver"].map(compare.base_name).map(clean).unique()))
            + f"; vehicles {', '.join(sorted(all_runs['vehicle'].map(clean).unique()))}"
            + f"; variants {', '.join(clean(v) for v in sorted(all_runs['variant'].unique(), key=variant_rank))}",
        )
    present = sorted(runs["variant"].unique(), key=variant_rank)
    if baseline is None:  # the default: no ESP where the selection has it, else the first variant it has
        baseline = "none" if "none" in present else present[0]
    elif baseline not in present:
        raise InputError(
            store_dir,
            "--baseline",
            f"the selected runs hold no {baseline!r} run to compare against; they hold "
            f"{', '.join(present)} (choose one with --baseline)",
        )
    _refuse_links(out_dir, explore)
    damaged = damaged_runs(store_dir, runs)
    selected, runs = runs, runs[~runs["run_id"].isin(list(damaged))]
    figures = out_dir / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    # a re-render leaves nothing of an earlier one behind (figures, sweep pages, the explorer)
    for old in [*figures.glob("*.png"), *out_dir.glob("sweep_*.html")]:
        old.unlink()
    if not explore or runs.empty:  # nothing to explore: no stale view of an earlier render either
        (out_dir / "explore.html").unlink(missing_ok=True)
        shutil.rmtree(out_dir / "explore", ignore_errors=True)
    jobs = jobs or max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)

    all_groups = compare.groups(runs) if not runs.empty else []
    tasks: list[tuple[str, dict]] = []
    sections, summary_rows, pages = [], [], {}
    for g in all_groups:
        summary = compare.summarise(g, baseline)
        title = f"{g.maneuver} — {g.vehicle}"
        shown, note = _representative(g)
        images = []
        run_png = _figure_path(out_dir, g, "runs", shown["run_id"])
        tasks.append(
            ("run", {"store_dir": str(store_dir), "runs": shown, "title": title, "note": note, "path": str(run_png)})
        )
        images.append(run_png)
        if g.comparison == "sine_with_dwell":
            swd_runs = (
                g.main if not (g.swept or g.monte_carlo) else g.main.loc[g.main.index.isin(_point_runs(g, shown))]
            )
            swd_png = _figure_path(out_dir, g, "swd", swd_runs["run_id"])
            tasks.append(("swd", {"runs": swd_runs, "title": title, "path": str(swd_png)}))
            images.insert(0, swd_png)
        link = None
        if g.swept or g.monte_carlo:
            link = f"sweep_{g.key}.html"
            pages[link] = _sweep_page(g, summary, out_dir, tasks, link)
        sections.append(_section(g, summary, images, note, out_dir, link))
        summary_rows.append(_summary_rows(summary, f"#{g.key}", with_group=True))

    explore_link = ""
    with _rendering(tasks, jobs, progress) as run_map:  # the interactive view beside the figures
        if explore and all_groups:
            from .explore import write_explorer

            ordered = pd.concat([g.runs for g in all_groups]).drop_duplicates("run_id")  # none: every case's
            labels: dict[str, str] = {}
            for g in all_groups:
                for r in g.runs.itertuples():
                    labels.setdefault(r.run_id, _run_label(r, g))
            colours = {r.run_id: _COLOURS.get(r.variant, "#888888") for r in ordered.itertuples()}
            initial = [rid for g in all_groups[:1] for rid in _representative(g)[0]["run_id"]]
            write_explorer(
                store_dir,
                ordered,
                out_dir,
                labels,
                colours,
                initial=initial,
                extras=explore_extras,
                run_map=_counted(run_map, progress, "time-series view"),
            )
            explore_link = ' · <a href="explore.html">interactive time-series view</a>'
    for name, body in pages.items():
        write_text(out_dir / name, body)
    store_text = os.path.relpath(store_dir.resolve(), out_dir.resolve())  # never a machine's absolute path
    legend = " ".join(f"{_swatch(v)}{_e(v)}" for v in VARIANT_ORDER)
    rule = (
        "Best: the first variant by larger stable share, larger FMVSS 126 pass share, fewer cone lines hit, "
        "larger settled share, shorter settling time, smaller max |β|, larger worst margin, lower peak pressure. "
        "Stable: not spun and, in a lane change, |β| &lt; 5° inside the course (cone lines hit, i.e. gate "
        "boundaries a body corner crossed, are counted apart). "
        "Settles: |β| &lt; 2° "
        "and yaw-rate error &lt; 3 deg/s from then on, at least 1 s before the run ends. Sweeps and Monte Carlo: "
        "medians (range below); Δ: median of the differences paired by point and sample."
    )
    shown_damaged = f" ({len(damaged)} more damaged: listed below, left out)" if damaged else ""
    body = f"""<h1>ESP comparison report</h1>
<p>Store <code>{_e(store_text)}</code> (relative to this report), {len(runs)} runs{shown_damaged},
esp {_e(__version__)}.
Baseline: <b>{_e(baseline)}</b>; the report's starting point <b>{compare.STARTING_POINT}</b> is shown beside it
for max |β|, settling time and peak pressure. Variants: {legend}{explore_link}.</p>
{_damaged_note(selected, damaged, unreadable)}
<h2 id="summary">Which variant, by how much</h2>
<div class="scroll"><table id="summary">{"".join(summary_rows)}</table></div>
<p class="note">{rule}</p>
{"".join(sections)}"""
    index = out_dir / "index.html"
    write_text(index, _page("esp report", body))
    return index


def _point_runs(g: Group, shown: pd.DataFrame) -> pd.Index:
    """The runs of the same point (and sample) as the shown ones, every direction and amplitude."""
    points = compare._points(g, g.main.index)
    wanted = set()
    for idx in shown.index:
        wanted.add(points.loc[idx].rsplit("|", 1)[0])
    return g.main.index[[p.rsplit("|", 1)[0] in wanted for p in points]]


def _run_label(r, g: Group) -> str:
    # a run without ESP is the baseline of every case's section: named by its maneuver alone
    parts = [r.base if r.variant == "none" else g.maneuver, g.vehicle, r.variant]
    extra = [
        compare.parameter_label(p) + f" {compare.parameter_value(p, g.leaves.at[r.Index, p]):g}"
        for p in g.swept
        if pd.notna(g.leaves.at[r.Index, p])
    ]
    if r.sample_key >= 0:
        extra.append(f"sample {int(r.sample_key)}")
    if isinstance(r.direction, str):
        extra.append(r.direction)
    if pd.notna(r.amplitude_deg):
        extra.append(f"{r.amplitude_deg:.1f} deg")
    if r.role == "helper":
        extra.append(r.maneuver_type)
    return " — ".join(parts) + (f" [{', '.join(extra)}]" if extra else "") + f" ({r.status})"


def _section(g: Group, summary: Summary, images: list[Path], note: str, out_dir: Path, link: str | None) -> str:
    title = f"{g.maneuver} — {g.vehicle}"
    if summary.best:
        best = f"Best: <b>{_e(', '.join(summary.best))}</b>{' (tied)' if len(summary.best) > 1 else ''}."
    else:
        best = "No variant is best: nothing in the comparison tells them apart (or none is stable)."
    if summary.baseline not in summary.table.index:
        best += f" This maneuver has no {_e(summary.baseline)} run: no deltas against it."
    imgs = "".join(_img(p, out_dir, title) for p in images)
    shown = f'<p class="note">Time series: {_e(note)}.</p>' if note else ""
    if link:
        detail = (
            f'<p><a href="{_e(link)}">Sweep page: figures against the parameters, distributions, '
            f"every run's KPIs</a></p>"
        )
    else:
        detail = _kpi_table(g)
    return (
        f'<section id="{g.key}" class="group"><h2>{_e(title)}</h2><p class="note">{_e(_group_kind(g))}. {best}</p>'
        f'<div class="scroll"><table class="cmp-table">{_summary_rows(summary, None, with_group=False)}</table></div>'
        f"{shown}{imgs}{detail}</section>"
    )


def _sweep_page(g: Group, summary: Summary, out_dir: Path, tasks: list, link: str) -> str:
    """The page of a sweep or Monte Carlo group; adds its figure tasks."""
    title = f"{g.maneuver} — {g.vehicle}"
    values = compare.values_for(g)
    columns = [c for c in summary.columns if c.name in values]
    variants = g.variants
    images = []
    if g.swept:
        first = values.merge(_point_frame(g), left_on="point", right_index=True, how="left") if len(values) else values
        labels = [compare.parameter_label(p) for p in g.swept]
        png = _figure_path(out_dir, g, "sweep", g.runs["run_id"])
        kind = "heatmap" if len(g.swept) == 2 else "sweep"
        cols = (
            [
                c
                for c in columns
                if c.name
                in ("stable", "swd_passed", "max_abs_beta_deg", "max_brake_pressure_bar", "cone_hits", "margin_1000_pp")
            ]
            if kind == "heatmap"
            else columns
        )
        tasks.append(
            (
                kind,
                {
                    "values": first,
                    "parameters": list(g.swept),
                    "labels": labels,
                    "columns": cols,
                    "variants": variants,
                    "title": title,
                    "path": png,
                },
            )
        )
        images.append(png)
    if g.monte_carlo:
        png = _figure_path(out_dir, g, "distribution", g.runs["run_id"])
        reference = compare._reference(values, summary.baseline)
        pair = reference["_key"].iloc[0] if not reference.empty else "point"  # as the summary's deltas pair
        tasks.append(
            (
                "distribution",
                {
                    "values": values,
                    "columns": [c for c in columns if not c.share],
                    "variants": variants,
                    "baseline": summary.baseline,
                    "pair": pair,
                    "title": title,
                    "path": png,
                },
            )
        )
        images.append(png)
    swept = "".join(
        f"<li>{_e(compare.parameter_label(p))}: "
        + ", ".join(f"{compare.parameter_value(p, v):g}" for v in np.sort(g.leaves[p].dropna().unique()))
        + "</li>"
        for p in g.swept
    )
    mc = _sampled(g) if g.monte_carlo else ""
    imgs = "".join(_img(p, out_dir, title) for p in images)
    body = f"""<p><a href="index.html#{g.key}">&larr; back to the report</a></p>
<h1>{_e(title)}</h1><p class="note">{_e(_group_kind(g))}</p><ul>{swept}{mc}</ul>
<h2>Comparison against {_e(summary.baseline)}</h2>
<div class="scroll"><table class="cmp-table">{_summary_rows(summary, None, with_group=False)}</table></div>
<h2>Figures</h2>{imgs}
<h2>Statistics</h2>{_stats_table(summary)}
<h2>Every run</h2>{_kpi_table(g)}"""
    return _page(f"esp report: {title}", body)


def _sampled(g: Group) -> str:
    """The list items naming what a Monte Carlo group samples, with the range drawn."""
    main = g.main
    n = main.loc[main["sample_key"] >= 0, "sample_key"].nunique()
    items = [f"<li>Monte Carlo samples: {n} (the same car and road for every variant)</li>"]
    for c in g.leaves.columns:
        values = g.leaves.loc[main.index, c].dropna()
        if c not in g.swept and values.nunique() > 1:
            lo, hi = compare.parameter_value(c, values.min()), compare.parameter_value(c, values.max())
            items.append(f"<li>sampled {_e(compare.parameter_label(c))}: {lo:.4g} to {hi:.4g}</li>")
    vehicle: dict[str, list[float]] = {}
    for text in main["config_json"]:
        try:
            drawn = json.loads(text).get("monte_carlo", {}).get("vehicle", {})
        except (json.JSONDecodeError, AttributeError):
            continue
        for k, v in drawn.items():
            if isinstance(v, int | float):
                vehicle.setdefault(k, []).append(float(v))
    for k, vs in vehicle.items():
        items.append(f"<li>sampled vehicle.{_e(k)} (SI): {min(vs):.4g} to {max(vs):.4g}</li>")
    return "".join(items)


def _point_frame(g: Group) -> pd.DataFrame:
    """The swept values (display units) of each point key, to put the per-series values on axes."""
    points = compare._points(g, g.main.index)
    frame = pd.DataFrame({p: compare.parameter_value(p, 1.0) * g.leaves.loc[g.main.index, p] for p in g.swept})
    frame.index = points.to_numpy()
    return frame[~frame.index.duplicated()]
