"""esp report: a small store rendered to HTML, checked as a page and in headless Chromium."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys

import pytest
import yaml

from conftest import BMW
from esp_cli import store, suites
from esp_cli.bundled import bundled_dir
from esp_cli.reporting.build import build_report

MANEUVERS = bundled_dir("maneuvers")
HOSTILE = "<script>alert(1)</script>"


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    folder = tmp_path_factory.mktemp("store")
    dlc = suites.load_maneuver(MANEUVERS / "iso3888_1_100kmh.yaml")
    for variant in ("none", "redesigned"):
        suites.execute(suites.RunSpec(BMW, dlc, None, variant), folder)
    swd = suites.load_maneuver(MANEUVERS / "swd_fmvss126.yaml").model_copy(
        update={"direction": "left", "amplitudes": [("A", 1.5), ("A", 6.5)]}
    )
    suites.execute(suites.RunSpec(BMW, swd, None, "direct"), folder)
    hostile = suites.load_maneuver(MANEUVERS / "step_steer_iso7401.yaml").model_copy(update={"name": HOSTILE})
    suites.execute(suites.RunSpec(BMW, hostile, None, "none"), folder)
    return folder


@pytest.fixture(scope="module")
def report(small_store, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return build_report(small_store, out)


def test_every_image_exists_and_every_run_has_a_row(small_store, report):
    page = report.read_text()
    images = re.findall(r'<img src="([^"]+)"', page)
    assert images and all((report.parent / src).is_file() for src in images)
    assert page.count("<tr class='kpi'>") == len(store.read_runs(small_store))


def test_names_from_yaml_are_escaped(report):
    page = report.read_text()
    assert HOSTILE not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page


def test_report_opens_offline_from_a_copied_folder(report, tmp_path):
    copy = tmp_path / "copied"
    shutil.copytree(report.parent, copy)
    page = (copy / "index.html").read_text()
    assert "http://" not in page and "https://" not in page  # nothing fetched from the network
    assert all((copy / src).is_file() for src in re.findall(r'<img src="([^"]+)"', page))


CHECK = """<script>
const errors = [];
window.addEventListener('error', e => errors.push(String(e.message || e.target.src || 'error')), true);
const origError = console.error; console.error = (...a) => { errors.push(a.join(' ')); origError(...a); };
window.addEventListener('load', () => {
  const imgs = [...document.images].map(i => i.naturalWidth);
  const out = document.createElement('pre'); out.id = 'esp-check';
  // wider than the window: only inside a scrolling container is that allowed
  const wide = [...document.body.querySelectorAll('*')].filter(e => e.getBoundingClientRect().right > 1400
      && !e.closest('.scroll')).map(e => e.tagName + '.' + e.className);
  out.textContent = JSON.stringify({imgs, rows: document.querySelectorAll('tr.kpi').length, errors,
      scrollWidth: document.documentElement.scrollWidth, wide});
  document.body.appendChild(out);
});
</script>"""


@pytest.mark.skipif(shutil.which("chromium") is None, reason="Debian's chromium is not installed (.ci/run installs it)")
def test_headless_chromium_loads_every_image_without_errors(small_store, report, tmp_path):
    page = report.read_text().replace("</body>", CHECK + "</body>")
    probe = report.parent / "index_check.html"
    probe.write_text(page)
    result = subprocess.run(
        ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'profile'}", "--allow-file-access-from-files", "--window-size=1400,900",
         "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    match = re.search(r'<pre id="esp-check">(.*?)</pre>', result.stdout, re.S)
    assert match, result.stderr[-2000:]
    check = json.loads(match.group(1).replace("&quot;", '"'))
    assert check["imgs"] and all(width > 0 for width in check["imgs"])
    assert check["rows"] == len(store.read_runs(small_store))
    assert check["errors"] == []
    assert check["scrollWidth"] <= 1400 and check["wide"] == [], check  # nothing overflows a 1400 px window


def cli(*args):
    return subprocess.run([sys.executable, "-m", "esp_cli", *map(str, args)], capture_output=True, text=True)


def test_bad_stores_and_empty_filters_exit_2(small_store, tmp_path):
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("x")
    empty = tmp_path / "empty"
    (empty / "runs").mkdir(parents=True)
    for args in ([foreign], [empty], [small_store, "--variant", "improved"], [tmp_path / "missing"]):
        result = cli("report", *args, "--out", tmp_path / "out")
        assert result.returncode == 2 and "Traceback" not in result.stderr, result.stderr


def test_filters_select_runs(small_store, tmp_path):
    index = build_report(small_store, tmp_path / "r", variants=["redesigned"])
    page = index.read_text()
    assert page.count("<tr class='kpi'>") == 1 and "redesigned" in page


def test_hostile_yaml_file_is_escaped_end_to_end(tmp_path):
    data = yaml.safe_load((MANEUVERS / "step_steer_iso7401.yaml").read_text())
    data["name"] = HOSTILE
    maneuver = tmp_path / "hostile.yaml"
    maneuver.write_text(yaml.safe_dump(data))
    assert cli("run", maneuver, "--store", tmp_path / "st").returncode == 0
    assert cli("report", tmp_path / "st", "--out", tmp_path / "rep").returncode == 0
    assert HOSTILE not in (tmp_path / "rep" / "index.html").read_text()
