"""A store that verifies itself, one writer at a time, workers that die with their parent (issue 19).

Each test builds the hostile case of the issue (a truncated, deleted, rewritten or another run's
timeseries; a stray Parquet file in runs/; a second writer; a temporary of a live writer; kill -9
of the suite's parent alone) and asserts the clean outcome. Sizes and checksums are computed
here from the files' bytes (os.stat, hashlib), not with the store's own functions."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import warnings
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import typer
import yaml
from typer.testing import CliRunner

from esp_cli import cli_store, suites
from esp_cli import store as st
from esp_cli.errors import InputError


def trace(n: int, seed: int) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    frame = pd.DataFrame({c: rng.normal(size=n) for c in st.TIMESERIES_REQUIRED})
    frame["t"] = np.arange(n) * 0.01
    frame["esp_active"] = rng.random(n) > 0.5
    return frame


def row(run_id: str, variant: str = "none", **more) -> dict:
    return {"run_id": run_id, "maneuver": "lane change", "vehicle": "BMW", "variant": variant, "status": "ok", **more}


@pytest.fixture()
def four(tmp_path: Path) -> Path:
    """Four runs with timeseries of different lengths (so a copy changes the size too)."""
    for i, rid in enumerate(("r1", "r2", "r3", "r4")):
        st.write_run(tmp_path, row(rid, ("none", "direct", "duisburg", "improved")[i]), trace(40 + 10 * i, i))
    return tmp_path


def ts_path(store: Path, rid: str) -> Path:
    return store / "timeseries" / f"{rid}.parquet"


def dead_pid() -> int:
    """The pid of a process that has ended (and been reaped)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


# --------------------------------------------------------------------------- the row records its file


def test_each_row_records_its_timeseries_size_and_sha256(four):
    for rid in ("r1", "r4"):
        data = ts_path(four, rid).read_bytes()
        got = st.read_run(four, rid)
        assert got["timeseries_bytes"] == len(data) == os.stat(ts_path(four, rid)).st_size
        assert got["timeseries_sha256"] == hashlib.sha256(data).hexdigest()
    schema = pq.read_schema(four / "runs" / "r1.parquet")
    assert schema.metadata[b"esp.store"] == b"runs"
    assert pq.read_schema(ts_path(four, "r1")).metadata[b"esp.store"] == b"timeseries"
    assert list(st.read_runs(four).columns)[-2:] == ["timeseries_bytes", "timeseries_sha256"]


def test_a_row_passed_in_with_other_figures_gets_the_written_files(tmp_path):
    st.write_run(tmp_path, row("x", timeseries_bytes=1, timeseries_sha256="0" * 64), trace(30, 0))
    assert st.read_run(tmp_path, "x")["timeseries_bytes"] == ts_path(tmp_path, "x").stat().st_size
    assert st.has_run(tmp_path, "x")


# --------------------------------------------------------------------------- resume test


def test_intact_runs_are_stored_whole(four):
    assert all(st.has_run(four, r) for r in ("r1", "r2", "r3", "r4"))
    assert st.verify(four) == []


@pytest.mark.parametrize(
    "damage, words",
    [
        (lambda s: ts_path(s, "r2").write_bytes(ts_path(s, "r2").read_bytes()[:-200]), "truncated"),
        (lambda s: ts_path(s, "r2").write_bytes(b""), "truncated"),
        (lambda s: ts_path(s, "r2").unlink(), "missing"),
        (lambda s: shutil.copyfile(ts_path(s, "r3"), ts_path(s, "r2")), "samples of run r3"),
    ],
    ids=["truncated", "empty", "deleted", "another-runs"],
)
def test_a_damaged_timeseries_is_not_a_stored_run(four, damage, words):
    damage(four)
    assert not st.has_run(four, "r2") and st.stored_run(four, "r2") is None
    assert st.has_run(four, "r1") and st.has_run(four, "r3")
    (found,) = st.verify(four)
    assert (found.kind, found.run_id, found.maneuver, found.vehicle, found.variant) == (
        "timeseries", "r2", "lane change", "BMW", "direct",
    )  # fmt: skip
    assert words in found.problem


def test_one_flipped_byte_of_the_same_size_is_found(four):
    """Sharper than truncation: same size, one byte changed in the middle of the data."""
    path = ts_path(four, "r3")
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    assert path.stat().st_size == st.read_run(four, "r3")["timeseries_bytes"]
    assert not st.has_run(four, "r3")
    (found,) = st.verify(four)
    assert "sha256" in found.problem


def test_a_runs_row_copied_over_another_runs_is_not_that_run(four):
    shutil.copyfile(four / "runs" / "r1.parquet", four / "runs" / "r2.parquet")
    assert not st.has_run(four, "r2")
    (found,) = st.verify(four)
    assert found.kind == "row" and found.run_id == "r2" and "'r1'" in found.problem


def test_an_unreadable_runs_row_is_listed(four):
    (four / "runs" / "r4.parquet").write_bytes(b"PAR1 cut")
    assert not st.has_run(four, "r4")
    (found,) = st.verify(four)
    assert found.kind == "row" and found.run_id == "r4" and "does not read" in found.problem


def _as_before_checksums(store: Path, rid: str) -> None:
    """Rewrite a runs row as esp wrote it before this change: no size, no checksum, no marker."""
    path = store / "runs" / f"{rid}.parquet"
    table = pq.read_table(path).drop_columns(list(st.STORE_COLUMNS))
    pq.write_table(table.replace_schema_metadata({}), path)


def test_rows_from_before_checksums_fall_back_to_readability_and_run_id(four):
    for rid in ("r1", "r2", "r3"):
        _as_before_checksums(four, rid)
    assert pd.isna(st.read_run(four, "r1")["timeseries_sha256"])  # read with nulls
    assert st.has_run(four, "r1")
    shutil.copyfile(ts_path(four, "r1"), ts_path(four, "r2"))  # another run's samples
    ts_path(four, "r3").write_bytes(ts_path(four, "r3").read_bytes()[:-100])  # footer gone
    assert st.has_run(four, "r1") and not st.has_run(four, "r2") and not st.has_run(four, "r3")
    problems = {d.run_id: d.problem for d in st.verify(four)}
    assert set(problems) == {"r2", "r3"}
    assert "samples of run r1" in problems["r2"] and "does not read" in problems["r3"]
    assert len(st.read_runs(four)) == 4  # a legacy row is still a run, not a stray


# --------------------------------------------------------------------------- stray files


def test_a_stray_parquet_file_in_runs_is_ignored_with_a_warning(four):
    foreign = pd.DataFrame({"run_id": [f"p{i}" for i in range(1367)], "status": "ok", "x": np.arange(1367.0)})
    foreign.to_parquet(four / "runs" / "phantoms.parquet")
    shutil.copyfile(ts_path(four, "r1"), four / "runs" / "r9.parquet")  # a timeseries in the wrong folder
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        runs = st.read_runs(four)
    said = [str(w.message) for w in caught if issubclass(w.category, st.StoreWarning)]
    assert len(said) == 2 and "phantoms.parquet" in said[0] and "not written by esp" in said[0]
    assert sorted(runs["run_id"]) == ["r1", "r2", "r3", "r4"]
    strays = {d.path.name: d for d in st.verify(four)}
    assert set(strays) == {"phantoms.parquet", "r9.parquet"}
    assert all(d.kind == "stray" for d in strays.values())
    assert "timeseries file" in strays["r9.parquet"].problem
    pd.DataFrame({"a": [1.0]}).to_parquet(four / "timeseries" / "notes.parquet")
    assert set(st.read_timeseries(four)["run_id"]) == {"r1", "r2", "r3", "r4"}


def test_a_file_whose_name_is_not_utf8_is_a_stray_named_printably(four):
    """Linux names may be any bytes; pyarrow cannot open such a file (a UnicodeEncodeError traceback
    in read_runs, verify and the report, before): a stray, its name shown with \\xNN."""
    for folder, name in (("runs", b"r9\xff.parquet"), ("timeseries", b"t\xfe.parquet")):
        shutil.copyfile(four / "runs" / "r1.parquet", four / folder / os.fsdecode(name))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert sorted(st.read_runs(four)["run_id"]) == ["r1", "r2", "r3", "r4"]
    assert any("r9\\xff.parquet" in str(w.message) for w in caught)
    assert set(st.read_timeseries(four)["run_id"]) == {"r1", "r2", "r3", "r4"}
    lines = sorted(d.line() for d in st.verify(four))
    assert len(lines) == 2 and all("stray" in line and "not UTF-8" in line for line in lines), lines
    assert "r9\\xff.parquet" in lines[0] + lines[1] and "t\\xfe.parquet" in lines[0] + lines[1]
    for line in lines:
        line.encode("utf-8")  # a terminal can print it
    moved = st.repair(four)
    assert len(moved) == 2 and all("\\xff" in line or "\\xfe" in line for line in moved), moved
    "\n".join(moved).encode("utf-8")  # printable
    assert st.verify(four) == []
    assert (four / "stray" / "runs" / os.fsdecode(b"r9\xff.parquet")).is_file()  # moved, not deleted


def test_only_stray_files_is_no_runs(tmp_path):
    (tmp_path / "runs").mkdir()
    pd.DataFrame({"a": [1, 2]}).to_parquet(tmp_path / "runs" / "x.parquet")
    with pytest.warns(st.StoreWarning), pytest.raises(InputError, match="holds no runs"):
        st.read_runs(tmp_path)


# --------------------------------------------------------------------------- readable_runs, repair


def test_readable_runs_gives_the_whole_runs_and_the_damage(four):
    ts_path(four, "r2").unlink()
    (four / "runs" / "r4.parquet").write_bytes(b"")
    pd.DataFrame({"a": [1]}).to_parquet(four / "runs" / "stray.parquet")
    runs, damage = st.readable_runs(four)
    assert sorted(runs["run_id"]) == ["r1", "r3"]
    assert sorted((d.kind, d.run_id) for d in damage) == [("row", "r4"), ("stray", None), ("timeseries", "r2")]


def test_repair_removes_damaged_runs_and_moves_strays(four):
    ts_path(four, "r2").write_bytes(b"")
    pd.DataFrame({"a": [1]}).to_parquet(four / "runs" / "stray.parquet")
    (four / "timeseries" / "orphan.parquet").write_bytes(ts_path(four, "r1").read_bytes())
    tmp = four / "timeseries" / f".r9.{dead_pid()}.abcd1234.tmp"
    tmp.write_bytes(b"half")
    done = st.repair(four)
    assert len(done) == 4
    assert st.verify(four) == []
    assert not (four / "runs" / "r2.parquet").exists() and not ts_path(four, "r2").exists()
    assert (four / "stray" / "runs" / "stray.parquet").is_file()  # moved, not deleted
    assert not tmp.exists() and not (four / "timeseries" / "orphan.parquet").exists()
    assert sorted(st.read_runs(four)["run_id"]) == ["r1", "r3", "r4"]


def _store_app() -> typer.Typer:
    app = typer.Typer()

    @app.callback()
    def main() -> None:
        """test app"""

    cli_store.register(app)
    return app


def test_store_check_command_exit_codes_and_lines(four):
    runner, app = CliRunner(), _store_app()
    clean = runner.invoke(app, ["store", "check", str(four)])
    assert clean.exit_code == 0, clean.output
    shutil.copyfile(ts_path(four, "r3"), ts_path(four, "r1"))
    damaged = runner.invoke(app, ["store", "check", str(four)])
    assert damaged.exit_code == 1
    (line,) = [x for x in damaged.output.splitlines() if x.startswith("r1 ")]
    assert "lane change / BMW / none" in line and "samples of run r3" in line
    fixed = runner.invoke(app, ["store", "check", str(four), "--repair"])
    assert fixed.exit_code == 0, fixed.output
    assert "runs it again" in fixed.output
    assert runner.invoke(app, ["store", "check", str(four)]).exit_code == 0
    missing = runner.invoke(app, ["store", "check", str(four / "nope")])
    assert missing.exit_code == 2 and "not a results store" in missing.output
    assert missing.exception is None or isinstance(missing.exception, SystemExit)


# --------------------------------------------------------------------------- temporaries


def test_clean_temporaries_leaves_a_live_writers_file(four):
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        live = four / "runs" / f".r7.{sleeper.pid}.0123abcd.tmp"
        dead = four / "runs" / f".r8.{dead_pid()}.0123abcd.tmp"
        old = four / "timeseries" / f".r6.{sleeper.pid}.0123abcd.tmp"
        nameless = four / "timeseries" / ".junk.tmp"
        for p in (live, dead, old, nameless):
            p.write_bytes(b"in flight")
        two_days = time.time() - 2 * 86400
        os.utime(old, (two_days, two_days))
        assert sorted(st.clean_temporaries(four)) == sorted([dead, old, nameless])
        assert live.exists()
        assert [d.path for d in st.verify(four)] == []  # a write in flight is not damage
    finally:
        sleeper.kill()
        sleeper.wait()


# --------------------------------------------------------------------------- one writer


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    with st.writer_lock(tmp_path) as held:
        info = json.loads((tmp_path / ".lock").read_text())
        assert info["pid"] == os.getpid() and info["host"] == socket.gethostname()
        started = time.monotonic()
        with pytest.raises(InputError) as caught, st.writer_lock(tmp_path, wait_s=0.5):
            pass
        assert 0.4 < time.monotonic() - started < 5
        assert f"process {os.getpid()} on {socket.gethostname()}" in caught.value.message
        assert str(tmp_path / ".lock") in caught.value.message
        assert json.loads((tmp_path / ".lock").read_text())["token"] == held["token"]  # not taken away
    assert not (tmp_path / ".lock").exists()


def test_a_stale_lock_is_taken(tmp_path):
    lock = tmp_path / ".lock"
    lock.write_text(json.dumps({"pid": dead_pid(), "host": socket.gethostname(), "started_utc": "x"}))
    with st.writer_lock(tmp_path, wait_s=0) as held:
        assert json.loads(lock.read_text())["token"] == held["token"]
    # another host's lock: trusted for LOCK_STALE_HOURS, then stale
    lock.write_text(json.dumps({"pid": 1, "host": "elsewhere.invalid", "started_utc": "x"}))
    with pytest.raises(InputError, match="elsewhere.invalid"), st.writer_lock(tmp_path, wait_s=0):
        pass
    old = time.time() - (st.LOCK_STALE_HOURS + 1) * 3600
    os.utime(lock, (old, old))
    with st.writer_lock(tmp_path, wait_s=0):
        pass
    assert not lock.exists()


def test_the_lock_releases_only_its_own(tmp_path):
    lock = tmp_path / ".lock"
    with st.writer_lock(tmp_path, wait_s=0):
        lock.write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "token": "other"}))
    assert json.loads(lock.read_text())["token"] == "other"


def write_suite(folder: Path, **content) -> Path:
    path = folder / "suite.yaml"
    body = {"name": "integrity", "vehicles": ["bmw_530i_e60"], "maneuvers": ["iso3888_1_100kmh"], **content}
    path.write_text(yaml.safe_dump(body))
    return path


def test_esp_run_on_a_store_being_written_exits_2_naming_the_holder(tmp_path, monkeypatch):
    from esp_cli.cli import app

    suite = write_suite(tmp_path, variants=["none"], mu=[1.0])
    folder = tmp_path / "store"
    monkeypatch.setenv("ESP_STORE_LOCK_WAIT", "0.3")
    with st.writer_lock(folder):
        result = CliRunner().invoke(app, ["run", str(suite), "--store", str(folder), "--jobs", "1"])
    assert result.exit_code == 2, result.output
    assert "one writer at a time" in result.output and f"process {os.getpid()}" in result.output
    assert not (folder / "runs").exists()  # nothing ran


# --------------------------------------------------------------------------- resume after damage


def test_resume_reruns_a_truncated_a_deleted_and_a_copied_over_timeseries(tmp_path):
    suite = write_suite(tmp_path, variants=["none", "direct"], mu=[0.8, 1.0])
    folder = tmp_path / "store"
    first = suites.run_target(suite, None, None, folder, False, jobs=1)
    assert first[0].startswith("4 runs (0 already in the store")
    ids = sorted(st.read_runs(folder)["run_id"])
    before = st.read_runs(folder).set_index("run_id")
    ts_path(folder, ids[0]).write_bytes(ts_path(folder, ids[0]).read_bytes()[:1000])
    ts_path(folder, ids[1]).unlink()
    shutil.copyfile(ts_path(folder, ids[3]), ts_path(folder, ids[2]))
    assert {d.run_id for d in st.verify(folder)} == set(ids[:3])
    again = suites.run_target(suite, None, None, folder, False, jobs=1)
    assert again[0].startswith("4 runs (1 already in the store"), again[0]
    assert st.verify(folder) == []
    after = st.read_runs(folder).set_index("run_id")
    for rid in ids:
        assert set(st.read_timeseries(folder, [rid])["run_id"]) == {rid}
    assert after.loc[ids[3], "created_utc"] == before.loc[ids[3], "created_utc"]  # the whole one was kept
    # the same figures as the first time: the runs were redone, not patched
    np.testing.assert_allclose(after.loc[ids, "max_abs_beta_deg"], before.loc[ids, "max_abs_beta_deg"], rtol=1e-12)
    assert not (folder / ".lock").exists()


# --------------------------------------------------------------------------- workers die with the parent


def _children(pid: int) -> set[int]:
    found: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return found


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has ended: it only waits to be reaped


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc (Linux)")
def test_kill_9_of_the_parent_alone_leaves_no_worker(tmp_path):
    speeds = [f"{v} km/h" for v in (60, 70, 80, 90, 100)]
    suite = write_suite(tmp_path, variants=["none", "direct", "duisburg", "improved"], mu=[0.6, 0.8, 1.0], speed=speeds)
    folder = tmp_path / "store"
    job = subprocess.Popen(
        [sys.executable, "-m", "esp_cli", "run", str(suite), "--store", str(folder), "--jobs", "2"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and job.poll() is None:
            workers = {c for c in _children(job.pid) if _running(c)}
            if len(workers) >= 2 and len(list((folder / "runs").glob("*.parquet"))) >= 1:
                break
            time.sleep(0.01)
        assert job.poll() is None and len(workers) >= 2, "the suite ended before its workers could be seen"
        os.kill(job.pid, signal.SIGKILL)  # the parent alone, not its group
        job.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_running(w) for w in workers):
            time.sleep(0.1)
        assert not [w for w in workers if _running(w)], "pool workers outlived their parent"
    finally:
        for w in workers:  # the test's own processes: never left behind, even when it fails
            if _running(w):
                os.kill(w, signal.SIGKILL)
        if job.poll() is None:
            job.kill()
            job.wait()
    # the parent's lock is stale now (its pid is gone): the next writer takes it at once
    with st.writer_lock(folder, wait_s=0):
        pass


def _forked(parent_of_child: int | None) -> int:
    """Exit code of a forked child that calls die_with_parent(its parent's pid, or the given one)."""
    from esp_cli.processes import die_with_parent

    pid = os.fork()
    if pid == 0:  # the child: never returns into pytest
        try:
            die_with_parent(os.getppid() if parent_of_child is None else parent_of_child)
            os._exit(0)
        finally:
            os._exit(3)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


@pytest.mark.skipif(not hasattr(os, "fork"), reason="forks")
def test_die_with_parent_ends_an_orphan_at_once():
    """The race: a worker whose parent died before it armed the signal (its parent id is not the
    one it was given) exits at once instead of living on; one with its parent alive goes on."""
    assert _forked(None) == 0
    assert _forked(dead_pid()) == 1


def test_timestamp_column_still_utc(four):
    """The runs file keeps DESIGN §7's types with the new columns (read from disk)."""
    schema = pq.read_schema(four / "runs" / "r1.parquet")
    assert schema.field("timeseries_bytes").type == pa.int64()
    assert schema.field("timeseries_sha256").type == pa.string()
    assert schema.field("created_utc").type.tz == "UTC"
    assert st.read_run(four, "r1")["created_utc"] <= pd.Timestamp(datetime.now(UTC))


@pytest.mark.parametrize("code", ["EROFS", "EACCES", "ENOSPC"])
def test_a_lock_that_cannot_be_made(tmp_path, monkeypatch, code):
    """A read-only disk or another user's store has no writer to exclude: read without a lock (a
    write would fail naming its file); any other reason (a full disk) is an error naming the file."""
    import errno

    number = getattr(errno, code)

    def refused(*args, **kwargs):
        raise OSError(number, os.strerror(number), str(tmp_path / ".lock"))

    monkeypatch.setattr(st, "_create_lock", refused)  # the lock's creation (its temporary, the link)
    if code == "ENOSPC":
        with pytest.raises(OSError) as caught, st.writer_lock(tmp_path, wait_s=0):
            pass
        assert caught.value.filename == str(tmp_path / ".lock")
    else:
        with st.writer_lock(tmp_path, wait_s=0) as held:
            assert held["token"] is None
    assert not (tmp_path / ".lock").exists()


def test_a_full_disk_names_the_file_and_keeps_what_was_stored(tmp_path, monkeypatch):
    """ENOSPC while a run is written (fsync with ESP_STORE_SYNC=1, where a full disk shows): the
    message names the file being written, exit 2, no traceback; the run stored before stays whole."""
    import errno

    from typer.testing import CliRunner

    from esp_cli.cli import app

    folder = tmp_path / "store"
    runner = CliRunner()
    assert runner.invoke(app, ["run", "step_steer_iso7401", "--store", str(folder)]).exit_code == 0
    before = st.read_runs(folder)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setenv("ESP_STORE_SYNC", "1")
    monkeypatch.setattr(os, "fsync", full)
    result = runner.invoke(app, ["run", "step_steer_iso7401", "--esp", "direct", "--store", str(folder)])
    assert result.exit_code == 2 and "Traceback" not in result.output
    assert "No space left on device" in result.output and str(folder) in result.output
    assert ".parquet" in result.output.split("No space")[0]  # the file, not only the folder
    monkeypatch.undo()
    after = st.read_runs(folder)
    assert list(after["run_id"]) == list(before["run_id"])
    assert not st.read_timeseries(folder, list(before["run_id"])).empty


def test_repair_moves_a_stray_that_sits_where_a_timeseries_was_and_keeps_a_run_redone_meanwhile(tmp_path):
    """A runs file copied over r1's timeseries is both r1's damage and a stray: repair moves it to
    stray/ (never deletes a file it did not write) and removes r1; a run made whole again after the
    damage was listed (a suite redoing it) is kept: repair looks again under the lock."""
    import shutil

    folder = tmp_path / "st"
    for k, rid in enumerate(("r1", "r2", "r3")):
        st.write_run(folder, {"run_id": rid, "maneuver": "m", "vehicle": "v", "variant": "none", "status": "ok"},
                     trace(40 + k, k))  # fmt: skip
    shutil.copyfile(folder / "runs" / "r2.parquet", folder / "timeseries" / "r1.parquet")
    r3 = folder / "timeseries" / "r3.parquet"
    whole = r3.read_bytes()
    r3.write_bytes(whole[: len(whole) // 2])
    listed = st.verify(folder)
    assert {d.run_id for d in listed if d.kind == "timeseries"} == {"r1", "r3"}
    r3.write_bytes(whole)  # redone before the repair runs
    done = st.repair(folder, listed)
    assert any("moved" in line and "r1.parquet" in line for line in done)
    moved = folder / "stray" / "timeseries" / "r1.parquet"
    assert moved.read_bytes() == (folder / "runs" / "r2.parquet").read_bytes()
    assert st.stored_run(folder, "r3") is not None and st.stored_run(folder, "r2") is not None
    assert st.stored_run(folder, "r1") is None and st.verify(folder) == []


def test_the_lock_file_is_never_empty(tmp_path):
    """Created by a hard link of a written temporary: whoever sees the lock reads its holder."""
    lock = tmp_path / ".lock"
    assert st._create_lock(lock, b'{"pid": 1}') and lock.read_bytes() == b'{"pid": 1}'
    assert not st._create_lock(lock, b'{"pid": 2}') and lock.read_bytes() == b'{"pid": 1}'
    assert [p.name for p in tmp_path.iterdir()] == [".lock"]  # no temporary left
