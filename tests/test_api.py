"""The README's Python API example runs as written (in a fresh folder), and returns what it says."""

from __future__ import annotations

import contextlib
import io
import os
import re
from pathlib import Path

import pandas as pd

README = Path(__file__).resolve().parents[1] / "README.md"


def _example() -> str:
    text = README.read_text(encoding="utf-8")
    match = re.search(r"<!-- api-example[^>]*-->\s*```python\n(.*?)```", text, re.S)
    assert match, "the README lost its API example"
    return match.group(1)


def test_readme_api_example_runs(tmp_path):
    code = _example()
    cwd = os.getcwd()
    os.chdir(tmp_path)
    out = io.StringIO()
    scope: dict = {}
    try:
        with contextlib.redirect_stdout(out):
            exec(compile(code, str(README), "exec"), scope)
    finally:
        os.chdir(cwd)
    runs = scope["runs"]
    assert isinstance(runs, pd.DataFrame) and list(runs["variant"]) == ["redesigned"]
    assert runs["status"].iloc[0] == "ok" and runs["t_response_s"].iloc[0] > 0
    assert set(scope["results"].runs["run_id"]) == set(runs["run_id"])
    assert scope["ts"]["run_id"].eq(runs.run_id[0]).all() and len(scope["ts"]) > 100
    assert (tmp_path / "report" / "index.html").is_file() and scope["index"] == Path("report") / "index.html"
    assert scope["table"].table.yaw_rate.shape[0] == 2  # two speeds
    assert "Step steer (ISO 7401)" in out.getvalue() and "bmw.table.parquet" in out.getvalue()
