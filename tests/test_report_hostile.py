"""The report against hostile input (issue 19, "The report"): names that are TeX or carry control
and bidirectional characters, symbolic links in the output folder, a store whose timeseries are
damaged, and a sine-with-dwell series whose every run fails.

The stores of the report tests are written with ``store.write_run`` from rows made here (no
simulation); only the failing series runs the simulator, with the series' metric made to raise.
"""

from __future__ import annotations

import html
import json
import os
import re
from datetime import UTC, datetime, timedelta
from pathlib import Path

import matplotlib.figure
import numpy as np
import pandas as pd
import pytest
import yaml
from PIL import Image
from typer.testing import CliRunner

import esp_cli
from esp_cli import metrics, store
from esp_cli.cli import app
from esp_cli.errors import InputError
from esp_cli.reporting import explore, text
from esp_cli.reporting.build import build_report, damaged_runs

T0 = datetime(2026, 1, 1, tzinfo=UTC)
TEX = r"a $\frac{x"  # one unescaped dollar and an unfinished \frac: mathtext would fail to parse it
# Characters that must never reach the page or a figure, written out by code point (not taken from
# the production table): C0 controls, DEL, C1 controls, bidirectional marks/embeddings/overrides/isolates.
FORBIDDEN = [0x00, 0x07, 0x08, 0x0D, 0x1B, 0x7F, 0x85, 0x9B, 0x061C, 0x200E, 0x200F]
FORBIDDEN += [0x202A, 0x202B, 0x202C, 0x202D, 0x202E, 0x2066, 0x2067, 0x2068, 0x2069]
HOSTILE = "".join(chr(c) for c in FORBIDDEN)
MANEUVER = f"lane {TEX} {HOSTILE}evil"
VEHICLE = f"car {HOSTILE}{TEX}"
SHOWN_MANEUVER = f"lane {TEX} evil"  # what a reader must see: the name without the forbidden characters
SHOWN_VEHICLE = f"car {TEX}"
GATES = [[0.0, 15.0, -1.1, 1.1], [45.0, 70.0, 2.4, 4.7], [95.0, 110.0, -1.1, 1.3]]


def trace(seed: int, run_id: str | None = None, n: int = 300) -> pd.DataFrame:
    """A 3 s trace at 100 Hz with every required column (arbitrary finite values)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    data = {c: 0.01 * rng.normal(size=n) for c in store.TIMESERIES_REQUIRED}
    data.update(t=t, x=25.0 * t, y=0.5 * np.sin(t), v=np.full(n, 25.0), engine_torque_limit=np.full(n, 1e6))
    data["esp_active"] = (t > 1.0) & (t < 2.0)
    frame = pd.DataFrame(data)
    return frame if run_id is None else frame.assign(run_id=run_id)


def row(run_id: str, variant: str, maneuver: str, vehicle: str = "BMW 530i (E60)", status: str = "ok", **more) -> dict:
    config = {
        "maneuver": {"name": maneuver, "speed": 27.8, "road": {"mu": 1.0}},
        "esp": None if variant == "none" else {"m_lim": 10000.0, "m_th": 1500.0},
        "details": {"gates": GATES},
    }
    return {
        "run_id": run_id, "suite": f"suite {HOSTILE}{TEX}", "maneuver": maneuver, "maneuver_type": "iso3888_1",
        "vehicle": vehicle, "variant": variant, "mu": 1.0, "speed_mps": 27.8, "status": status,
        "config_json": json.dumps(config), "max_abs_beta_deg": 3.0, "max_abs_beta_course_deg": 3.0,
        "max_brake_pressure_bar": 50.0, "cone_hits": 0, "duration_s": 3.0, "course_passed": status == "ok",
        **more,
    }  # fmt: skip


def write(folder: Path, rows: list[dict]) -> Path:
    for k, r in enumerate(rows):
        frame = trace(k) if r["status"] != "failed" else trace(k).iloc[:0]  # a failed run stores no sample
        store.write_run(folder, dict(r, created_utc=T0 + timedelta(seconds=k)), frame)
    return folder


def timeseries_file(folder: Path, run_id: str) -> Path:
    return folder / "timeseries" / f"{run_id}.parquet"


def png_runs(path: Path) -> set[str]:
    """The run ids a report PNG says it draws (its Description text chunk)."""
    description = Image.open(path).info["Description"]
    return set(description.removeprefix("esp runs: ").split())


def images(index: Path) -> list[Path]:
    return [index.parent / src for src in re.findall(r'<img src="([^"]+)"', index.read_text())]


def forbidden_in(page: str) -> list[str]:
    """Forbidden characters in a page, raw or as JSON escapes (the explorer's data block is ASCII JSON)."""
    found = [f"U+{c:04X}" for c in FORBIDDEN if chr(c) in page]
    found += [f"\\u{c:04x}" for c in FORBIDDEN if f"\\u{c:04x}" in page.lower()]
    return found


# --------------------------------------------------------------------------- names


@pytest.fixture
def figure_texts(monkeypatch) -> list[tuple[str, str, bool]]:
    """(raw text, text as drawn, parsed as math) of every Text of every figure the report saves."""
    seen: list[tuple[str, str, bool]] = []
    original = matplotlib.figure.Figure.savefig

    def savefig(fig, *args, **kwargs):
        for t in fig.findobj(matplotlib.text.Text):
            raw = t.get_text()
            drawn, is_math = t._preprocess_math(raw)
            seen.append((raw, drawn, bool(is_math)))
        return original(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return seen


def test_tex_and_control_characters_in_names_render_as_plain_text(tmp_path, figure_texts):
    """`a $\\frac{x` (which crashes mathtext) in the maneuver and vehicle names, with every C0/C1
    control and bidirectional character around it: the figures are drawn, the page shows the name
    literally (HTML-escaped), and no forbidden character reaches the page, the explorer or a figure."""
    rows = [row("r-none", "none", MANEUVER, VEHICLE), row("r-direct", "direct", MANEUVER, VEHICLE)]
    folder = write(tmp_path / "st", rows)
    index = build_report(folder, tmp_path / "out", jobs=1)
    page = index.read_text(encoding="utf-8")
    assert html.escape(f"{SHOWN_MANEUVER} — {SHOWN_VEHICLE}") in page
    shown = images(index)
    assert shown and all(p.is_file() and p.stat().st_size > 10_000 for p in shown)
    assert forbidden_in(page) == []
    explorer = (index.parent / "explore.html").read_text(encoding="utf-8")
    assert forbidden_in(explorer) == []
    assert json.dumps(SHOWN_MANEUVER)[1:-1] in explorer  # the run labels, cleaned (JSON: the backslash doubled)
    assert figure_texts, "no figure was saved"
    assert [raw for raw, _, _ in figure_texts if forbidden_in(raw)] == []
    assert [raw for raw, _, math in figure_texts if math] == []  # no text is parsed as mathtext
    titles = [drawn for _, drawn, _ in figure_texts if SHOWN_MANEUVER in drawn]
    assert titles and all(f"{SHOWN_MANEUVER} — {SHOWN_VEHICLE}" in d for d in titles)  # drawn as written


def test_clean_and_plain_on_single_characters():
    for c in FORBIDDEN:
        assert text.clean(f"a{chr(c)}b") == "ab", f"U+{c:04X}"
    assert text.clean("tab\there\nnewline é ß 中 ‐ ü") == "tab\there\nnewline é ß 中 ‐ ü"  # the rest stays
    assert text.plain(TEX + "\u202e") == r"a \$\frac{x"


# --------------------------------------------------------------------------- links


def small_store(folder: Path) -> Path:
    return write(folder, [row("r-none", "none", "lane"), row("r-direct", "direct", "lane")])


def report_cli(*args) -> object:
    return CliRunner().invoke(app, ["report", *map(str, args)])


def test_text_that_does_not_encode_leaves_the_earlier_file_whole(tmp_path):
    page = tmp_path / "index.html"
    text.write_text(page, "earlier")
    with pytest.raises(UnicodeEncodeError):
        text.write_text(page, "x\ud800")
    assert page.read_text() == "earlier"  # not emptied by an open before the encoding


def test_a_store_or_report_folder_whose_name_is_not_utf8_is_refused_before_anything_is_read(tmp_path):
    folder = tmp_path / os.fsdecode(b"runs\xff")
    for store_dir, out_dir in ((folder / "store", tmp_path / "out"), (tmp_path / "store", folder / "out")):
        with pytest.raises(InputError, match=r"runs\\xff.*is not UTF-8 text"):
            build_report(store_dir, out_dir)
    loop = tmp_path / "loop"
    loop.symlink_to(loop)  # realpath, not resolve(): a loop is not the name check's error (resolve raises)
    with pytest.raises(InputError, match="symbolic link"):
        build_report(small_store(tmp_path / "st"), loop, explore=False)
    with pytest.raises(InputError, match="not a results store"):  # the API's reader: no RuntimeError either
        esp_cli.read_store(loop)


def test_a_linked_index_html_is_refused_and_its_target_unchanged(tmp_path):
    folder = small_store(tmp_path / "st")
    outside = tmp_path / "precious.html"
    outside.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / "index.html").symlink_to(outside)
    result = report_cli(folder, "--out", out, "--no-explore")
    assert result.exit_code == 2 and isinstance(result.exception, SystemExit), result.output
    assert "symbolic link" in result.output and str(out / "index.html") in result.output
    assert outside.read_text() == "keep me"
    assert (out / "index.html").is_symlink() and not (out / "figures").exists()  # refused before writing anything


def test_linked_folders_and_files_are_refused(tmp_path):
    folder = small_store(tmp_path / "st")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.js").write_text("keep")
    cases = {
        "out": lambda out: out.symlink_to(elsewhere, target_is_directory=True),
        "figures": lambda out: (out.mkdir(), (out / "figures").symlink_to(elsewhere)),
        "explore runs": lambda out: (
            out.mkdir(), (out / "explore").mkdir(), (out / "explore" / "runs").symlink_to(elsewhere),
        ),
        "run file": lambda out: (
            out.mkdir(), (out / "explore" / "runs").mkdir(parents=True),
            (out / "explore" / "runs" / "r-none.js").symlink_to(elsewhere / "keep.js"),
        ),
        "dangling": lambda out: (out.mkdir(), (out / "explore.html").symlink_to(tmp_path / "nowhere.html")),
    }  # fmt: skip
    for name, make in cases.items():
        out = tmp_path / f"out {name}"
        make(out)
        result = report_cli(folder, "--out", out)
        assert result.exit_code == 2 and "symbolic link" in result.output, (name, result.output)
        assert sorted(p.name for p in elsewhere.iterdir()) == ["keep.js"], name
        assert (elsewhere / "keep.js").read_text() == "keep" and not (tmp_path / "nowhere.html").exists()


def test_a_link_planted_after_the_check_is_not_written_through(tmp_path):
    """O_NOFOLLOW, independent of the check before rendering: a link at the final path fails."""
    outside = tmp_path / "target"
    outside.write_text("keep")
    link = tmp_path / "link.png"
    link.symlink_to(outside)
    with pytest.raises(InputError, match="symbolic link"):
        text.write_text(link, "overwritten")
    with pytest.raises(InputError, match="symbolic link"):
        text.open_for_writing(link)
    assert outside.read_text() == "keep"
    text.write_text(tmp_path / "plain.txt", "x")  # a normal file is written
    assert (tmp_path / "plain.txt").read_text() == "x"


# --------------------------------------------------------------------------- damaged stores


def test_damaged_timeseries_are_listed_and_the_rest_renders(tmp_path):
    rows = [
        row("a-none", "none", "lane A"), row("a-direct", "direct", "lane A"), row("a-improved", "improved", "lane A"),
        row("b-none", "none", "lane B"), row("b-direct", "direct", "lane B"),
        row("b-failed", "improved", "lane B", status="failed"),  # a failed run: its empty timeseries is no damage
    ]  # fmt: skip
    folder = write(tmp_path / "st", rows)
    truncated = timeseries_file(folder, "a-direct")
    truncated.write_bytes(truncated.read_bytes()[: truncated.stat().st_size // 2])
    timeseries_file(folder, "b-direct").unlink()
    timeseries_file(folder, "a-improved").write_bytes(timeseries_file(folder, "a-none").read_bytes())  # copied over
    # its row rewritten without a recorded size and checksum (as an older store's): the run_id column must tell
    store.rewrite_row(folder, dict(rows[2], created_utc=T0 + timedelta(seconds=2)))
    result = report_cli(folder, "--out", tmp_path / "out", "--jobs", "1")
    assert result.exit_code == 0, result.output
    page = (tmp_path / "out" / "index.html").read_text()
    note = page[page.index('<div class="damaged"') : page.index('<h2 id="summary">')]  # before the summary
    listed = re.findall(r'<tr class="damaged-run"><td class="name"><code>([^<]+)</code></td>(.*?)</tr>', note)
    assert {rid for rid, _ in listed} == {"a-direct", "b-direct", "a-improved"}
    reasons = {rid: cells for rid, cells in listed}
    # truncated: the footer is gone, or (a store recording sizes) the size differs from the row's
    assert re.search(r"unreadable|bytes, its row records", reasons["a-direct"]) and "missing" in reasons["b-direct"]
    assert "another run" in reasons["a-improved"] and "a-none" in reasons["a-improved"]
    assert "lane A" in reasons["a-direct"] and ">direct<" in reasons["a-direct"]  # maneuver and variant named
    assert page.count("<tr class='kpi'>") == 3  # the three sound runs, the failed one included
    drawn = set().union(*(png_runs(p) for p in images(tmp_path / "out" / "index.html")))
    assert drawn == {"a-none", "b-none", "b-failed"}  # every group drawn, no damaged run in a figure
    explorer = (tmp_path / "out" / "explore.html").read_text()
    assert "a-none" in explorer and not {"a-direct", "b-direct", "a-improved"} & set(re.findall(r"[ab]-\w+", explorer))


def test_a_store_whose_every_timeseries_is_damaged_still_renders_its_note(tmp_path):
    folder = small_store(tmp_path / "st")
    for rid in ("r-none", "r-direct"):
        timeseries_file(folder, rid).write_bytes(b"")
    index = build_report(folder, tmp_path / "out", jobs=1)
    page = index.read_text()
    assert page.count('<tr class="damaged-run">') == 2 and "empty (0 bytes)" in page
    assert images(index) == [] and not (tmp_path / "out" / "explore.html").exists()


def test_an_unreadable_runs_row_is_listed_and_the_rest_renders(tmp_path):
    """A runs file cut in half (a power cut without --durable): the report lists it from the store's
    own check and renders the other runs, instead of refusing the whole store."""
    rows = [row("a-none", "none", "lane A"), row("a-direct", "direct", "lane A"), row("b-none", "none", "lane B")]
    folder = write(tmp_path / "st", rows)
    cut = folder / "runs" / "a-direct.parquet"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    result = report_cli(folder, "--out", tmp_path / "out", "--jobs", "1", "--no-explore")
    assert result.exit_code == 0, result.output
    page = (tmp_path / "out" / "index.html").read_text()
    note = page[page.index('<div class="damaged"') : page.index('<h2 id="summary">')]
    listed = re.findall(r'<tr class="damaged-run"><td class="name"><code>([^<]+)</code></td>(.*?)</tr>', note)
    assert [rid for rid, _ in listed] == ["a-direct"] and "runs row" in listed[0][1]
    drawn = set().union(*(png_runs(p) for p in images(tmp_path / "out" / "index.html")))
    assert drawn == {"a-none", "b-none"}


# --------------------------------------------------------------------------- a series that fails


def test_series_verdict_of_failed_runs():
    failed = {"status": "failed"}  # a failed run's row has no metric at all
    assert metrics.swd_series_verdict([failed, failed]).startswith("not judged")
    assert metrics.swd_series_verdict([{"status": "diverged", "swd_pass": True}]).startswith("not judged")
    assert metrics.swd_series_verdict([failed, {"status": "ok", "swd_pass": True}]) == "fail"
    unknown = {"status": "ok", "swd_pass": pd.NA}  # as a stored row reads back: NA, not None
    assert metrics.swd_series_verdict([unknown, {"status": "ok", "swd_pass": True}]) == "fail"
    frame = pd.DataFrame({"status": ["failed", "failed"], "swd_pass": pd.array([None, None], dtype="boolean")})
    assert metrics.swd_series_verdict(frame).startswith("not judged")
    assert metrics.swd_series_verdict([{"status": "ok", "swd_pass": True}] * 2) == "pass"


def test_a_series_whose_every_run_fails_is_stored_with_its_verdict_and_the_suite_goes_on(tmp_path, monkeypatch):
    """Every sine-with-dwell run fails (its metric raises, as a run that cannot be evaluated does):
    the series is stored with a 'not judged' verdict, the next maneuver of the suite still runs, and
    the report renders the store."""

    def broken(*args, **kwargs):
        raise ValueError("the metric cannot be evaluated")

    monkeypatch.setattr(metrics, "swd_metrics", broken)
    swd = yaml.safe_load((Path(__file__).parents[1] / "maneuvers" / "swd_fmvss126.yaml").read_text())
    swd.update(direction="left", amplitudes=["1.5 A", "2 A"], sis={**swd["sis"], "direction": "left"})
    (tmp_path / "swd.yaml").write_text(yaml.safe_dump(swd))
    suite = tmp_path / "suite.yaml"
    suite.write_text(yaml.safe_dump({"name": "hostile", "vehicles": ["bmw_530i_e60"], "variants": ["none"],
                                     "maneuvers": [str(tmp_path / "swd.yaml"), "step_steer_iso7401"]}))  # fmt: skip
    result = CliRunner().invoke(app, ["run", str(suite), "--store", str(tmp_path / "st"), "--jobs", "1"])
    assert not isinstance(result.exception, KeyError) and "Traceback" not in result.output, result.output
    runs = store.read_runs(tmp_path / "st")
    series = runs[runs["maneuver_type"] == "sine_with_dwell"]
    assert len(series) == 2 and set(series["status"]) == {"failed"}
    assert set(series["series_verdict"]) == {metrics.SWD_NOT_JUDGED} and "not judged" in metrics.SWD_NOT_JUDGED
    step = runs[runs["maneuver_type"] == "step_steer"]
    assert len(step) >= 1 and set(step["status"]) == {"ok"}  # the suite went on
    index = build_report(tmp_path / "st", tmp_path / "out", jobs=1, explore=False)
    assert html.escape(metrics.SWD_NOT_JUDGED) in index.read_text()
    assert os.path.getsize(index) > 0


def test_a_rewritten_timeseries_of_the_right_run_is_caught_by_the_recorded_checksum(tmp_path):
    """A file that reads and names its run but is not the one written (its beta doubled)."""
    if "timeseries_sha256" not in store.RUN_COLUMNS:
        pytest.skip("this store records no checksum of its timeseries")
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    folder = small_store(tmp_path / "st")
    path = timeseries_file(folder, "r-direct")
    table = pq.read_table(path)
    beta = table.schema.get_field_index("beta")
    table = table.set_column(beta, "beta", pc.multiply(table.column("beta"), 2.0))
    pq.write_table(table, path)
    damaged = damaged_runs(folder, store.read_runs(folder))
    assert list(damaged) == ["r-direct"] and re.search(r"sha256|bytes", damaged["r-direct"])


def test_a_stored_run_takes_its_series_new_verdict_and_keeps_its_timeseries(tmp_path, monkeypatch):
    """A series resumed after one of its runs failed: the failed run is tried again and passes, and
    the run stored before (skipped now) gets the series' new verdict in its row while its
    timeseries file is not rewritten."""
    from esp_cli import suites
    from esp_cli.bundled import bundled_dir

    real = metrics.swd_metrics
    amplitudes: list[float] = []  # as the metric is called: the series' first amplitude first
    failing = True

    def second_fails(ts, bos, cos, amplitude, *args, **kwargs):
        amplitudes.append(amplitude)
        if failing and amplitude != amplitudes[0]:
            raise ValueError("the metric cannot be evaluated")
        return {**real(ts, bos, cos, amplitude, *args, **kwargs), "swd_pass": True}

    monkeypatch.setattr(metrics, "swd_metrics", second_fails)
    swd = suites.load_maneuver(bundled_dir("maneuvers") / "swd_fmvss126.yaml")
    sis = swd.sis.model_copy(update={"direction": "left"})
    two = swd.model_copy(update={"direction": "left", "amplitudes": [("A", 1.5), ("A", 2.0)], "sis": sis})
    spec = suites.RunSpec(bundled_dir("vehicles") / "bmw_530i_e60.yaml", two, None, "none")

    def series(results):
        return [r for r in results if r.row["maneuver_type"] == "sine_with_dwell"]

    first = series(suites.execute(spec, tmp_path))
    assert [r.row["status"] == "failed" for r in first] == [False, True]
    assert {r.row["series_verdict"] for r in first} == {"fail"}
    kept = timeseries_file(tmp_path, first[0].row["run_id"])
    before = (kept.read_bytes(), kept.stat().st_mtime_ns)

    failing = False  # the retried run passes now
    again = series(suites.execute(spec, tmp_path))
    assert [r.skipped for r in again] == [True, False] and again[1].row["status"] != "failed"
    stored = store.read_runs(tmp_path, maneuver_type="sine_with_dwell")
    assert set(stored["series_verdict"]) == {"pass"}  # the skipped run's row too
    assert (kept.read_bytes(), kept.stat().st_mtime_ns) == before


def test_a_parallel_report_writes_the_same_files_as_a_serial_one(tmp_path, monkeypatch):
    """Six maneuvers: six figures, so the figures and the interactive view's run files are spread over
    two processes (the view's files behind the figures); one process gives the same bytes, file by
    file, with each run's own extra signals (their first-seen order sets the view's extra panels)."""
    rows = [row(f"r{k}-{v}", v, f"lane {k}") for k in range(6) for v in ("none", "direct")]
    rows[3] = row("r1-direct", "direct", "lane 1", status="failed")  # no samples: "no data" in the view
    folder = tmp_path / "st"
    for k, r in enumerate(rows):
        frame = trace(k) if r["status"] != "failed" else trace(k).iloc[:0]
        frame = frame.assign(**{f"extra_{(k * 7) % 5}": 0.5 * k, f"zz_{k % 3}": 1.0})
        store.write_run(folder, dict(r, created_utc=T0 + timedelta(seconds=k)), frame)
    pids = tmp_path / "pids"
    original = explore.run_script

    def spy(*args, **kwargs):  # which process wrote a run's file (forked workers inherit the spy)
        with open(pids, "a") as fh:
            fh.write(f"{os.getpid()}\n")
        return original(*args, **kwargs)

    monkeypatch.setattr(explore, "run_script", spy)
    outputs, writers = {}, {}
    for jobs in (1, 2):
        pids.unlink(missing_ok=True)
        out = tmp_path / f"out{jobs}"
        build_report(folder, out, jobs=jobs, explore_extras=True)
        outputs[jobs] = {p.relative_to(out): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
        writers[jobs] = set(pids.read_text().split())
    assert writers[1] == {str(os.getpid())} and str(os.getpid()) not in writers[2]  # the pool wrote them
    assert len([p for p in outputs[2] if p.parts[0] == "figures"]) >= 6
    scripts = {p.name for p in outputs[2] if p.parts[:2] == ("explore", "runs")}
    assert scripts == {f"{r['run_id']}.js" for r in rows if r["status"] != "failed"}
    page = outputs[2][Path("explore.html")].decode()
    assert page.index("extra:extra_0") < page.index("extra:zz_0") < page.index("extra:extra_2")  # first seen
    assert outputs[1] == outputs[2]
