"""``esp run``: plan, execute into the store on the chosen back end, and the KPI table."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from .. import store
from ..errors import InputError, require_text_path
from ..kpi import judges_false_activations
from ..maneuvers import registry
from .backends import Progress, run_all
from .plan import plan
from .spec import RunSpec
from .stored import Index, spec_key

# The simulation's modules (esp_cli.suites.execute: numba, pandas, the metrics) load only when a
# specification has runs to compute: a re-run of stored runs reads the store's index alone.


def _fmt(value) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, float | np.floating):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def kpi_table(rows: list[dict]) -> list[str]:
    """One block per maneuver type: a header line and one line per run."""
    lines: list[str] = []
    by_type: dict[str, list[dict]] = {}
    for row in rows:
        by_type.setdefault(row["maneuver_type"], []).append(row)
    for kind, group in by_type.items():
        metric_names = stored_kpi_columns(group) or registry.kpi_columns(kind)
        sampled = any(r.get("sample") is not None for r in group)  # a Monte Carlo suite: which car, which road
        extra = ("sample", "mu", "speed_mps") if sampled else ()
        head = ["maneuver", "vehicle", "variant", *extra, "dir", "amp_deg", "status", *metric_names, "verdict"]
        body = [
            [
                str(r["maneuver"])[:40],
                str(r["vehicle"])[:24],
                r["variant"],
                *(_fmt(r.get(k)) for k in extra),
                _fmt(r.get("direction")),
                _fmt(r.get("amplitude_deg")),
                r["status"],
                *(_fmt(r.get(k)) for k in metric_names),
                _fmt(r.get("series_verdict")),
            ]
            for r in group
        ]
        widths = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
        lines.append("")
        lines.append("  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True)))
        lines.extend("  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)) for b in body)
    return lines


def stored_kpi_columns(rows: list[dict]) -> tuple[str, ...]:
    """The KPI columns the runs stored with them (their type's, and a maneuver's own additions such
    as the ESP's interventions of ``metrics.false_activations``), in order; () when none did."""
    names: list[str] = []
    for row in rows:
        try:
            columns = json.loads(row.get("config_json") or "{}").get("kpi_columns")
        except (json.JSONDecodeError, AttributeError):
            continue
        names += [c for c in columns or () if isinstance(c, str) and c not in names]
    return tuple(names)


def _shorten(text: str, width: int) -> str:
    """``text`` in ``width`` characters; a name's suite tags (the brackets at its end, which tell two
    runs of one maneuver apart) are kept whole where they fit, the name before them gives way."""
    if len(text) <= width:
        return text
    head, sep, tags = text.partition(" [")
    tags = sep.lstrip() + tags
    if sep and len(tags) + 2 <= width:
        return head[: width - len(tags) - 2] + "… " + tags
    return text[: max(width - 1, 1)] + "…"


def kpi_summary(rows: list[dict], width: int = 100) -> list[str]:
    """One line per maneuver (with its suite tags), vehicle and variant, in plan order, fitted to
    ``width`` characters: how many runs ended ok, spun and failed (or diverged), the largest max |beta|
    (deg) and peak brake pressure (bar, ``p_max``) over them, and for a sine-with-dwell series how many
    series (direction x grid point) pass FMVSS 126 (``SWD``)."""
    groups: dict[tuple, list[dict]] = {}
    for row in rows:
        if row.get("maneuver_type") == "sis":
            continue  # a series' helper run: its series' line says what counts
        in_series = isinstance(row.get("series"), str) and row["series"] != ""
        name = str(row["maneuver"]).rsplit(": ", 1)[0] if in_series else str(row["maneuver"])
        groups.setdefault((name, str(row["vehicle"]), str(row["variant"])), []).append(row)

    def worst(group: list[dict], key: str) -> str:
        values = [float(r[key]) for r in group if r.get(key) is not None and not math.isnan(float(r[key]))]
        return f"{max(values):.1f}" if values else "-"

    body = []
    for (name, vehicle, variant), group in groups.items():
        statuses = [r["status"] for r in group]
        series = {r["series"]: r["series_verdict"] for r in group if isinstance(r.get("series_verdict"), str)}
        swd = f"{sum(v == 'pass' for v in series.values())}/{len(series)}" if series else "-"
        failed = sum(s in ("failed", "diverged") for s in statuses)
        body.append([name, vehicle.split(" (")[0], variant,
                     f"{statuses.count('ok')}/{statuses.count('spun')}/{failed}",
                     worst(group, "max_abs_beta_deg"), worst(group, "max_brake_pressure_bar"), swd])  # fmt: skip
    head = ["maneuver", "vehicle", "variant", "ok/spun/fail", "|β|max°", "p_max", "SWD"]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]
    spare = width - 1 - (sum(widths) + 2 * (len(widths) - 1))
    if spare < 0:  # the maneuver's name gives way first, down to 20 characters, then the vehicle's, to 10
        cut = min(-spare, widths[0] - 20)
        widths[0] -= max(cut, 0)
        spare += max(cut, 0)
    if spare < 0:
        widths[1] = max(10, widths[1] + spare)
    fit = [[_shorten(c, w) for c, w in zip(b, widths, strict=True)] for b in body]
    lines = ["", "  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(b, widths, strict=True)).rstrip() for b in fit]
    return lines


class _Rows(list):
    """A worker's rows, with ``entries``: the store-index entries of the runs it wrote (run id ->
    entry), so the suite indexes them without reading their files again."""

    entries: dict


def execute_rows(args: tuple) -> list[tuple[dict, bool]]:
    """Worker of a suite: one spec's rows (the timeseries stay in the store), each with
    whether it was already stored."""
    from .execute import execute

    spec, store_dir, force = args
    rows = _Rows((result.row, result.skipped) for result in execute(spec, store_dir, force))
    if store_dir is not None:
        found = {row["run_id"]: store.written_entry(store_dir, row["run_id"]) for row, _ in rows}
        rows.entries = {run_id: entry for run_id, entry in found.items() if entry is not None}
    return rows


def _absolute(spec: RunSpec, resolved: dict | None = None) -> RunSpec:
    """Paths a worker on another machine (or in another folder) can open (``resolved``: the paths
    already resolved, by name)."""
    resolved = {} if resolved is None else resolved

    def absolute(path) -> Path:
        key = str(path)
        if key not in resolved:
            resolved[key] = Path(path).resolve()
            require_text_path(resolved[key])  # a folder's name that is not UTF-8 (the store's columns are)
        return resolved[key]

    maneuver_file = absolute(spec.maneuver_file) if spec.maneuver_file is not None else None
    return replace(spec, vehicle_file=absolute(spec.vehicle_file), maneuver_file=maneuver_file)


def prepare_step_loop(specs: list[RunSpec], stream=None) -> float:
    """Compile or load the step loop (:func:`esp_cli.suites.execute.warm_up`) on a thread, so that
    Ctrl-C stops the wait at once (a compilation runs in LLVM for seconds without returning to
    Python); on a terminal (``stream``) a spinner says what is happening and, if it compiled, a
    line says how long it took. Returns the seconds it took."""
    import threading
    import time

    from .execute import warm_up

    spec = next((s for s in specs if s.variant != "none"), specs[0])
    outcome: dict = {}

    def work() -> None:
        try:
            outcome["compiled"] = warm_up(spec)
        except Exception:  # noqa: BLE001 - the run itself reports what is wrong with the spec
            outcome["compiled"] = False

    started = time.perf_counter()
    thread = threading.Thread(target=work, name="esp-warm-up", daemon=True)
    thread.start()
    status = None
    if stream is not None:
        from rich.console import Console

        console = Console(file=stream)
        status = console.status("loading the step loop (the first run after install compiles it: ~30 s on 2 cores)")
        status.start()
    try:
        while thread.is_alive():
            thread.join(0.1)
    finally:
        if status is not None:
            status.stop()
    seconds = time.perf_counter() - started
    if stream is not None and outcome.get("compiled"):
        stream.write(f"compiled the step loop in {seconds:.0f} s (once: later runs load it from numba's cache)\n")
        stream.flush()
    return seconds


def run_suite(
    target: Path,
    vehicle: str | None,
    variant: str | list[str] | None,
    store_dir: Path,
    force: bool,
    jobs: int = 1,
    progress=None,
    scheduler: str | None = None,
    esp_overrides: tuple = (),
    overrides_file: Path | None = None,
) -> list[tuple[dict, bool]]:
    """Plan ``target`` and execute it into ``store_dir``: every run's row, with whether it was
    already stored, in plan order.

    ``jobs > 1`` runs the specifications in that many processes, ``scheduler`` (a Dask
    scheduler address) on a cluster; each run is written atomically by whoever ran it, so
    the store is the same as a serial run's (same run ids, same metrics). ``progress`` is
    a text stream for the progress bar, or None. ``esp_overrides`` ((name, value), ...) set
    fields of every ESP run's esp section (``esp run --esp-params``: :func:`esp_cli.tune.read_esp_params`;
    ``overrides_file`` names where they come from, for the messages); they are part of the run ids.

    One writer at a time: the store's lock (:func:`esp_cli.store.writer_lock`, ``<store>/.lock``)
    is held from the clean-up of temporaries to the last write; a second suite on the same
    store waits for it up to ``ESP_STORE_LOCK_WAIT`` seconds (10 by default, saying so on
    ``progress``), then fails with an InputError naming the holder.
    """
    resolved: dict = {}
    specs = [_absolute(spec, resolved) for spec in plan(target, vehicle, variant)]
    if esp_overrides:
        specs = [with_esp_overrides(spec, esp_overrides, overrides_file or target) for spec in specs]
    blocks = run_specs(specs, store_dir, force, jobs, progress, scheduler)
    return [pair for block in blocks for pair in block]


def with_esp_overrides(spec: RunSpec, overrides: tuple, where: Path) -> RunSpec:
    """``spec`` with ``overrides`` added to its esp overrides (an ESP variant's; ``none`` has no
    controller), checked by the esp section's schema; a field the suite's grid sets already is
    refused (which of the two would hold is not for the tool to guess)."""
    if spec.variant == "none" or not overrides:
        return spec
    from .plan import _check_esp

    swept = {name for name, _ in spec.esp_overrides} & {name for name, _ in overrides}
    if swept:
        raise InputError(where, f"esp.{sorted(swept)[0]}", "is swept by the suite as well; keep one")
    combined = spec.esp_overrides + tuple(overrides)
    _check_esp(Path(where), Path(spec.vehicle_file), combined)
    from ..tune import check_esp
    from ..vehicle.model import read_vehicle

    vehicle = read_vehicle(spec.vehicle_file)[0]
    try:  # the vehicle's rules across sections too (esp.p_max against brakes.max_pressure ...)
        check_esp(vehicle.esp, combined, vehicle)
    except ValueError as exc:
        reason = str(exc).removeprefix("Value error, ")
        raise InputError(where, "esp", f"refused by the vehicle {Path(spec.vehicle_file).name}: {reason}") from None
    return replace(spec, esp_overrides=combined)


def run_specs(
    specs: list[RunSpec],
    store_dir: Path,
    force: bool,
    jobs: int = 1,
    progress=None,
    scheduler: str | None = None,
) -> list[list[tuple[dict, bool]]]:
    """Execute planned specifications into ``store_dir`` (:func:`run_suite`'s work after planning):
    each specification's rows, with whether each was already stored, in the order given."""
    if store_dir.exists() and not store_dir.is_dir():
        raise InputError(store_dir, "--store", "exists and is not a folder")
    store_dir = store_dir.resolve()
    require_text_path(store_dir, "--store")
    resolved: dict = {}  # each file resolved once, not once per specification
    specs = [_absolute(spec, resolved) for spec in specs]

    def waiting(message: str) -> None:
        if progress is not None:
            progress.write(message + "\n")
            progress.flush()

    with store.writer_lock(store_dir, on_wait=waiting):
        store.clean_temporaries(store_dir)  # under the lock: only a dead writer's are removed
        # Specifications whose runs the store's index knows, all stored whole: their rows, read
        # from the index alone (esp_cli.suites.stored); the others run (or skip run by run) as ever.
        index = Index(store_dir)
        fingerprints: dict = {}  # each car's files looked at once (spec_key)
        keys = [None if force else spec_key(spec, fingerprints) for spec in specs]
        found = {} if force else index.rows(specs, keys)
        todo = [k for k in range(len(specs)) if k not in found]
        outcomes: dict[int, list[tuple[dict, bool]]] = {}
        if todo:
            from .execute import shared_preparation, table_digest

            for k in todo:  # read-only table files are made before the workers start
                table_digest(specs[k])
            for k in todo:  # known now that its table exists (and after --force, for the next run)
                keys[k] = keys[k] or spec_key(specs[k], fingerprints)
            with shared_preparation():  # each car and controller built once (per worker), not per spec
                if scheduler is None:
                    prepare_step_loop([specs[k] for k in todo], progress)  # before the workers fork: they inherit it
                bar = Progress([registry.expected_runs(specs[k]) for k in todo], progress)
                blocks = run_all(execute_rows, [(specs[k], store_dir, force) for k in todo], jobs, scheduler, bar)
            outcomes = dict(zip(todo, blocks, strict=True))
            for k, block in outcomes.items():  # every run returned is stored whole (written or checked)
                index.learn([row["run_id"] for row, _ in block], keys[k], getattr(block, "entries", None))
        index.save()
    return [list(outcomes.get(k) or [(row, True) for row in found.get(k, [])]) for k in range(len(specs))]


def run_target(
    target: Path,
    vehicle: str | None,
    variant: str | list[str] | None,
    store_dir: Path,
    force: bool,
    jobs: int = 1,
    progress=None,
    scheduler: str | None = None,
    kpi: str = "full",
    width: int = 100,
    esp_overrides: tuple = (),
    overrides_file: Path | None = None,
) -> list[str]:
    """``esp run``: :func:`run_suite`, then the KPI lines: every run's (``kpi="full"``) or one line
    per maneuver, vehicle and variant fitted to ``width`` (``"summary"``), and the next step."""
    pairs = run_suite(
        target, vehicle, variant, store_dir, force, jobs, progress, scheduler, esp_overrides, overrides_file
    )
    rows = [row for row, _ in pairs]
    skipped = sum(flag for _, flag in pairs)
    failures = sum(row["status"] in ("failed", "diverged") for row in rows)
    header = f"{len(rows)} runs ({skipped} already in the store, {failures} failed or diverged) -> {store_dir}"
    table = kpi_table(rows) if kpi == "full" else kpi_summary(rows, width)
    if any(judges_false_activations(row) for row in rows):  # pandas only for the suites that ask
        from .false_activations import false_activation_lines

        table += false_activation_lines(rows, width)
    where = str(store_dir)
    hint = [] if kpi == "full" else ["(every run's figures: the same command with --kpi full)"]
    return [header, *table, "", f"next, the comparison report: esp report {where} --out report", *hint]
