"""The report's interactive page: run files hold the converted, downsampled signals; names are
escaped; the folder works offline when copied; headless Chromium draws the initial selection."""

from __future__ import annotations

import json
import math
import re
import shutil
import subprocess
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest

from esp_cli import store
from esp_cli.reporting.explore import PANELS, _decimals, _numbers, write_explorer

STORE_HZ, PAGE_HZ, DURATION = 100.0, 50.0, 16.0
HOSTILE = '</script><script>alert(1)</script> "quoted" $x$ — ü'
ODD_COLUMN = "$m$ <i>x</i> &amp;"
DEFAULT_SERIES = sum(len(p.signals) for p in PANELS if p.default)


def synthetic_timeseries(n: int, phase: float = 0.0) -> pd.DataFrame:
    """Known signals at the store's 100 Hz: beta = 0.01 sin(t) rad, the others smooth and finite."""
    t = np.arange(n) / STORE_HZ
    s = np.sin(t + phase)
    frame = pd.DataFrame({c: 0.1 * s for c in store.TIMESERIES_REQUIRED})
    frame["t"] = t
    frame["beta"] = 0.01 * np.sin(t)
    frame["yaw_rate"] = 0.2 * np.cos(t)
    frame["v"] = 25.0 + 0.1 * t
    frame["m_control"] = 1500.0 * s
    frame["p_fl_bar"] = 50.0 * (1 + s)
    frame["engine_torque_limit"] = np.where(t < 5.0, 1e6, 120.0)  # "no limit", then a limit
    frame["esp_active"] = s > 0.5
    frame["roll_rate"] = 0.05 * s  # an extra column, offered as it is
    frame[ODD_COLUMN] = s  # a column name is text too
    return frame


def row(run_id: str, variant: str, status: str = "ok") -> dict:
    return {"run_id": run_id, "maneuver": "synthetic", "vehicle": "test car", "variant": variant, "status": status}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """A store of six runs with data, one with an empty and one with a missing timeseries, and its page."""
    folder = tmp_path_factory.mktemp("store")
    n = int(DURATION * STORE_HZ)
    ids = [f"run{i}" for i in range(6)]
    for i, run_id in enumerate(ids):
        store.write_run(folder, row(run_id, ("direct", "duisburg", "improved", "redesigned")[i % 4]),
                        synthetic_timeseries(n, phase=0.3 * i))  # fmt: skip
    store.write_run(folder, row("empty", "none", "failed"), synthetic_timeseries(0))
    store.write_run(folder, row("missing", "none"), synthetic_timeseries(n))
    (folder / "timeseries" / "missing.parquet").unlink()
    runs = store.read_runs(folder).set_index("run_id").loc[["empty", *ids, "missing"]].reset_index()
    labels = {r: f"synthetic — test car — {r}" for r in runs["run_id"]}
    labels["run1"] = HOSTILE
    labels["run3"] = "unbroken" * 60  # must wrap, not widen the page
    colours = dict.fromkeys(runs["run_id"], "#1f77b4") | {"run2": "red; background: url(x)"}
    out = tmp_path_factory.mktemp("report")
    page = write_explorer(folder, runs, out, labels, colours)
    return {"page": page, "ids": ids, "runs": runs}


def page_data(page) -> dict:
    match = re.search(r'<script type="application/json" id="esp-data">(.*?)</script>', page.read_text(), re.S)
    assert match
    return json.loads(match.group(1))


def run_file(page, run_id: str) -> dict:
    text = (page.parent / "explore" / "runs" / f"{run_id}.js").read_text()
    match = re.fullmatch(r'window\.espRun\("([^"]+)",(.*)\);\n', text, re.S)
    assert match and match.group(1) == run_id

    def no_constants(name):
        raise ValueError(f"{name} is not JSON")

    return json.loads(match.group(2), parse_constant=no_constants)


def test_run_file_holds_downsampled_signals_in_display_units(report):
    data = run_file(report["page"], "run0")
    t_expected = np.arange(int(DURATION * PAGE_HZ)) / PAGE_HZ
    t = np.array(data["t"])
    np.testing.assert_allclose(t, t_expected, atol=1e-9)
    signals = data["signals"]

    def close(name, expected):
        # about 4 significant digits of the signal's peak
        values = np.array([np.nan if v is None else v for v in signals[name]], dtype=float)
        finite = np.isfinite(expected)
        assert np.array_equal(np.isfinite(values), finite), name
        tolerance = 5e-4 * np.abs(expected[finite]).max() + 1e-12
        assert np.abs(values[finite] - expected[finite]).max() <= tolerance, name
        digits = [len(re.sub(r"^[-0.]+|\.", "", repr(v))) for v in signals[name] if v is not None]
        assert max(digits) <= 5, name  # rounded, to keep the file small

    close("beta", np.degrees(0.01 * np.sin(t_expected)))
    close("yaw_rate", np.degrees(0.2 * np.cos(t_expected)))
    close("v", 3.6 * (25.0 + 0.1 * t_expected))
    close("m_control", 1.5 * np.sin(t_expected))  # kN·m
    close("p_fl_bar", 50.0 * (1 + np.sin(t_expected)))
    close("engine_torque_limit", np.where(t_expected < 5.0, np.nan, 120.0))
    close("esp_active", (np.sin(t_expected) > 0.5).astype(float))
    close("roll_rate", 0.05 * np.sin(t_expected))
    assert "roll_rate" in {p["key"] for p in page_data(report["page"])["panels"] for p in p["signals"]}


def test_run_files_are_strict_json_and_small(report, capsys):
    for run_id in report["ids"]:
        data = run_file(report["page"], run_id)
        size = (report["page"].parent / "explore" / "runs" / f"{run_id}.js").stat().st_size
        values = len(data["t"]) * (len(data["signals"]) + 1)
        assert size < 8 * values  # rounded: at most a sign, "0.", 4 digits and a comma a value
    with capsys.disabled():
        print(f"\nexplore: {DURATION:.0f} s at {PAGE_HZ:.0f} Hz, {len(data['signals'])} signals: {size} bytes a run")


def test_runs_without_data_are_listed_and_not_ticked(report):
    data = page_data(report["page"])
    files = {r["id"]: r["file"] for r in data["runs"]}
    assert list(files) == list(report["runs"]["run_id"])
    assert files["empty"] is None and files["missing"] is None
    assert data["initialRuns"] == report["ids"][:5]
    assert {p.name for p in (report["page"].parent / "explore" / "runs").iterdir()} == {
        f"{r}.js" for r in report["ids"]
    }


def test_initial_selection_and_stale_run_files(report, tmp_path):
    runs = report["runs"]
    store_dir = tmp_path / "st"
    store.write_run(store_dir, row("run5", "direct"), synthetic_timeseries(200))
    page = write_explorer(store_dir, runs[runs["run_id"] == "run5"], tmp_path / "out", {}, {}, initial=["run5", "x"])
    assert page_data(page)["initialRuns"] == ["run5"]
    (tmp_path / "out" / "explore" / "runs" / "old.js").write_text("stale")
    write_explorer(store_dir, runs[runs["run_id"] == "run5"], tmp_path / "out", {}, {})
    assert [p.name for p in (tmp_path / "out" / "explore" / "runs").iterdir()] == ["run5.js"]


class Tags(HTMLParser):
    def __init__(self):
        super().__init__()
        self.tags: list[tuple[str, dict]] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))


def test_names_are_escaped(report):
    text = report["page"].read_text()
    assert HOSTILE not in text and "</script><script>" not in text and "alert(1)</script>" not in text
    parser = Tags()
    parser.feed(text)
    scripts = [attrs for tag, attrs in parser.tags if tag == "script"]
    assert len(scripts) == 3  # plotly.min.js, the run list, the page's code: nothing injected
    block = re.search(r'<script type="application/json" id="esp-data">(.*?)</script>', text, re.S).group(1)
    assert not re.search(r"[<>&]", block)  # no '</script', '<!--' or entity can form in the run list
    runs = {r["id"]: r for r in page_data(report["page"])["runs"]}
    assert runs["run1"]["label"] == HOSTILE  # the exact text, to be shown with textContent
    assert runs["run2"]["colour"] == "#7f7f7f"  # not a colour: not passed on to CSS


def test_copied_folder_is_self_contained(report, tmp_path):
    copy = tmp_path / "elsewhere" / "copied"
    shutil.copytree(report["page"].parent, copy)
    text = (copy / "explore.html").read_text()
    parser = Tags()
    parser.feed(text)
    links = [attrs[key] for _, attrs in parser.tags for key in ("src", "href") if key in attrs]
    assert links and not [u for u in links if re.match(r"(?i)[a-z][a-z0-9+.-]*:", u) and not u.startswith("data:")]
    assert not re.search(r"https?://", text)  # not even in the page's own code
    for link in links:
        if not link.startswith("data:") and link != "index.html":  # index.html is the report beside it
            assert (copy / link).is_file(), link
    for run in page_data(copy / "explore.html")["runs"]:
        assert run["file"] is None or ((copy / run["file"]).is_file() and not run["file"].startswith(("/", "..")))


PROBE = """<script>
(() => {
  const errors = [], warnings = [], alerts = [];
  window.addEventListener('error', e => errors.push(String(e.message || (e.target && e.target.src) || 'error')), true);
  window.addEventListener('unhandledrejection', e => errors.push('rejection: ' + e.reason));
  const wrap = (name, into) => {
    const original = console[name];
    console[name] = (...a) => { into.push(name + ': ' + a.join(' ')); original.apply(console, a); };
  };
  wrap('error', errors); wrap('warn', warnings); wrap('trace', warnings);
  window.alert = message => alerts.push(String(message));
  const traces = id => (document.getElementById(id).data || []).length;
  const report = {};
  window.addEventListener('load', () => setTimeout(() => {
    report.traces = traces('plot');
    report.scripts = [...document.querySelectorAll('script[data-run]')].map(s => s.getAttribute('src'));
    report.scrollWidth = document.documentElement.scrollWidth;
    report.legend = document.querySelectorAll('#legend li').length;
    report.modebar = [...document.querySelectorAll('.modebar-btn')].map(b => b.getAttribute('data-title'));
    report.labels = [...document.querySelectorAll('.run-label')].map(s => s.firstChild.textContent);
    report.notes = [...document.querySelectorAll('.run-label .note')].map(s => s.textContent.trim());
    document.querySelector('input[data-run="RUN_TO_ADD"]').click();
    document.querySelector('input[data-panel="trajectory"]').click();
    document.querySelector('input[data-panel="extra:ODD_COLUMN"]').click();
    const filter = document.getElementById('run-filter');
    filter.value = 'quoted';
    filter.dispatchEvent(new Event('input'));
    report.visible = [...document.querySelectorAll('#run-list li')].filter(li => !li.hidden).length;
    setTimeout(() => {
      report.tracesAfter = traces('plot');
      report.trajectory = traces('trajectory');
      report.titles = [...document.querySelectorAll('#plot .annotation-text')].map(a => a.textContent);
      report.scrollWidthAfter = document.documentElement.scrollWidth;
      Object.assign(report, {errors, warnings, alerts});
      const out = document.createElement('pre');
      out.id = 'esp-check';
      out.textContent = JSON.stringify(report);
      document.body.appendChild(out);
    }, 1500);
  }, 1500));
})();
</script>"""


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_headless_chromium_draws_the_initial_runs_without_errors(report, tmp_path):
    copy = tmp_path / "copied"
    shutil.copytree(report["page"].parent, copy)
    probe = copy / "explore_check.html"
    probe.write_text((copy / "explore.html").read_text().replace("<head>", "<head>" + PROBE.replace(
        "RUN_TO_ADD", "run5").replace("ODD_COLUMN", ODD_COLUMN), 1))  # fmt: skip
    result = subprocess.run(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1400,900",
         "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    match = re.search(r'<pre id="esp-check">(.*?)</pre>', result.stdout, re.S)
    assert match, result.stderr[-2000:]
    check = json.loads(match.group(1).replace("&quot;", '"').replace("&lt;", "<").replace("&gt;", ">")
                       .replace("&amp;", "&"))  # fmt: skip
    initial = report["ids"][:5]
    assert check["errors"] == [] and check["warnings"] == [] and check["alerts"] == []
    assert check["traces"] == len(initial) * DEFAULT_SERIES
    assert sorted(check["scripts"][: len(initial)]) == sorted(f"explore/runs/{r}.js" for r in initial)
    assert check["tracesAfter"] == (len(initial) + 1) * (DEFAULT_SERIES + 1)
    assert check["titles"][-1] == ODD_COLUMN  # shown as text by plotly too, not as markup or TeX
    assert check["trajectory"] == len(initial) + 1
    assert check["scrollWidth"] <= 1400 and check["scrollWidthAfter"] <= 1400
    assert check["legend"] == len(initial)
    assert "Zoom" in check["modebar"] and not [b for b in check["modebar"] if "share" in b.lower()]  # no upload
    assert HOSTILE in check["labels"] and check["visible"] == 1
    assert check["notes"][0] == "no data" and check["notes"][-1] == "no data"


def test_rate_must_be_positive(report, tmp_path):
    with pytest.raises(ValueError, match="rate_hz"):
        write_explorer(tmp_path, report["runs"], tmp_path / "out", {}, {}, rate_hz=0.0)


def test_rounding_keeps_four_digits_at_the_peak():
    values = np.array([123.456789, -0.000012, math.nan, math.inf, -0.0])
    assert json.loads(_numbers(values, _decimals(values))) == [123.5, 0, None, None, 0]
    assert _numbers(np.array([math.nan]), 3) == "null"
