"""skfsi.sweep: records per case, resume, a killed driver, a dying worker, Dask, bad input.

Levels 0 and 1 only (microseconds and ~50 ms per case); everything is written under
pytest's tmp_path. The worker's test hooks (``SKFSI_SWEEP_TEST_CRASH``, ``_SLEEP``,
``_LOG``) are documented in :mod:`skfsi.sweep.worker`.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import time
from pathlib import Path

import pytest

import skfsi
from skfsi.cli.sweep import report, run
from skfsi.progress import Progress
from skfsi.sweep import (
    make_cases,
    read_grid,
    read_summary,
    sweep,
)
from skfsi.sweep.executors import restored_environment
from skfsi.sweep.grid import case_key, scene_si
from skfsi.sweep.store import Store, valid_record

GRID = """theta-deg,h-mm,Rc-mm
30,0.23,12.5
40,0.23,
50,0.3,14
"""

RESULT_KEYS = ("Q_cr_ml_min", "cauchy_cr", "Umax_cr", "w_cr_over_R", "seconds", "iterations")


def write_grid(tmp_path: Path, text: str = GRID, name: str = "grid.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def expected_keys(grid: Path, levels) -> list[str]:
    cases, _ = make_cases(read_grid(grid), list(levels), {"elements": None})
    return [c.key for c in cases]


def cli_run(*argv: str) -> dict:
    """``skfsi sweep ARGV`` through a local registration of its flags and run."""
    from skfsi.cli import COMMANDS

    p = argparse.ArgumentParser(prog="skfsi sweep")
    (sweep_command,) = [c for c in COMMANDS if c.name == "sweep"]
    sweep_command.arguments(p)
    out = run(p.parse_args(list(argv)))
    json.dumps(out)  # JSON-serialisable, as skfsi.cli's COMMANDS require
    return out


def records(out: Path) -> dict[str, dict]:
    recs = {}
    for p in sorted((out / "records").iterdir()):
        assert not p.name.startswith("."), f"leftover temporary file {p.name}"
        rec = json.loads(p.read_text())  # every record is valid JSON
        assert valid_record(str(p)) is not None, p.name
        recs[p.stem] = rec
    return recs


def comparable(rec: dict) -> dict:
    """A record without what legitimately differs between runs (times, worker, pid)."""
    res = dict(rec["result"] or {})
    res.pop("seconds", None)
    err = rec["error"] and {"message": rec["error"]["message"]}
    keep = ("key", "status", "level", "inputs", "scene", "settings", "version", "warnings")
    return {**{k: rec[k] for k in keep}, "result": res, "error": err}


def stat(out: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "records").iterdir()}


# --- keys -----------------------------------------------------------------------


def test_case_key_is_exact_and_covers_what_changes_the_result():
    si = scene_si(skfsi.fig1c_scene())
    k = case_key(si, 1, {"elements": None}, "0.1.0")
    assert len(k) == 16 and int(k, 16) >= 0
    assert case_key(dict(si), 1, {"elements": None}, "0.1.0") == k  # deterministic
    nudged = {**si, "theta": si["theta"] + 2e-16 * si["theta"]}  # one ulp or so
    assert nudged["theta"] != si["theta"]
    assert case_key(nudged, 1, {"elements": None}, "0.1.0") != k
    assert case_key(si, 0, {}, "0.1.0") != k
    assert case_key(si, 1, {"elements": 40}, "0.1.0") != k
    assert case_key(si, 1, {"elements": None}, "0.1.1") != k
    # --tol is a setting of levels 2, 3 only: it does not re-key level 0 or 1
    g = [({"theta-deg": 30.0}, "row 1")]
    a, _ = make_cases(g, [0, 1, 2], {"elements": None, "tol": 1e-4})
    b, _ = make_cases(g, [0, 1, 2], {"elements": None, "tol": 1e-5})
    assert [c.key for c in a][:2] == [c.key for c in b][:2]
    assert a[2].key != b[2].key
    # a row repeating a scene (30 deg is the default) is one case, not two
    cases, dup = make_cases([({}, "row 1"), ({"theta-deg": 30.0}, "row 2")], [0], {})
    assert (len(cases), dup) == (1, 1)


# --- (1) records, table, resume -----------------------------------------------


@pytest.mark.slow
def test_sweep_writes_one_record_per_case_and_resume_rewrites_nothing(
    tmp_path, monkeypatch, capsys
):
    grid = write_grid(tmp_path)
    out = tmp_path / "run"
    keys = expected_keys(grid, [0, 1])
    assert len(keys) == 6
    monkeypatch.setenv("OMP_NUM_THREADS", "4")  # the driver's own: workers get 1
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    r = cli_run(str(grid), "--level", "0", "1", "--out", str(out), "--workers", "2")
    assert os.environ["OMP_NUM_THREADS"] == "4" and "NUMBA_NUM_THREADS" not in os.environ
    assert (r["cases"], r["computed"], r["skipped"], r["failed"]) == (6, 6, 0, 0)
    assert r["executor"].startswith("process pool")
    assert {"out", "results_csv", "seconds"} <= set(r)
    recs = records(out)
    assert sorted(recs) == sorted(keys)
    for key, rec in recs.items():
        assert rec["key"] == key and rec["status"] == "ok" and rec["error"] is None
        assert set(RESULT_KEYS) <= set(rec["result"])
        assert rec["result"]["level"] == rec["level"]
        assert rec["inputs"]["R-mm"] == 15.0 and rec["inputs"]["xi"] is None  # the defaults
        assert rec["scene"]["R"] == 0.015 and rec["scene"]["Rc"] in (0.0125, 0.014)
        assert rec["worker"]["threads"] == dict.fromkeys(
            ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"),
            "1",
        )
        assert rec["worker"]["pid"] != os.getpid()
    assert {rec["level"] for rec in recs.values()} == {0, 1}
    # level 1 of the Fig. 1c scene, as skfsi snap computes it
    from skfsi.coupling import predict_threshold

    fig1c = next(v for v in recs.values() if v["level"] == 1 and v["inputs"]["theta-deg"] == 30)
    assert fig1c["result"]["Q_cr_ml_min"] == predict_threshold(skfsi.fig1c_scene(), 1).Q_cr_ml_min

    with open(r["results_csv"], newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(row["key"] for row in rows) == sorted(keys)
    # in the grid's order (theta rising here), each scene's levels together, 0 before 1
    order = [(float(row["theta-deg"]), float(row["Rc-mm"]), int(row["level"])) for row in rows]
    assert order == sorted(order) and len(set(order)) == len(order)
    for row in rows:
        assert float(row["Q_cr_ml_min"]) == recs[row["key"]]["result"]["Q_cr_ml_min"]  # exact
        assert float(row["theta-deg"]) == recs[row["key"]]["inputs"]["theta-deg"]
    summary = read_summary(str(out / "summary.jsonl"))
    assert sorted(s["key"] for s in summary) == sorted(keys)

    before, lines = stat(out), (out / "summary.jsonl").read_text()
    time.sleep(0.05)
    again = cli_run(str(grid), "--level", "0", "1", "--out", str(out), "--workers", "2")
    assert (again["computed"], again["skipped"], again["failed"]) == (0, 6, 0)
    assert "nothing to compute" in again["message"]
    report("sweep: ...", again)
    text = capsys.readouterr().out
    assert "nothing to compute: all 6 cases have records" in text and "0 computed" in text
    assert stat(out) == before  # same inodes, same mtimes: no record rewritten
    assert (out / "summary.jsonl").read_text() == lines


def test_torn_or_foreign_records_are_recomputed_and_summary_tolerates_a_torn_line(tmp_path):
    grid = write_grid(tmp_path, "theta-deg\n30\n40\n")
    out = tmp_path / "run"
    sweep(grid, [0], out, workers=0)
    keys = sorted(records(out))
    (out / "records" / f"{keys[0]}.json").write_text('{"key": "')  # torn
    rec = json.loads((out / "records" / f"{keys[1]}.json").read_text())
    rec["scene"]["R"] = 0.02  # no longer hashes to its name
    (out / "records" / f"{keys[1]}.json").write_text(json.dumps(rec))
    (out / "records" / f".{keys[0]}.json.999.tmp").write_text("{")  # killed mid-record
    with open(out / "summary.jsonl", "a") as f:
        f.write('{"key": "abc", "lev')  # a driver killed mid-line
    assert len(read_summary(str(out / "summary.jsonl"))) == 2
    r = sweep(grid, [0], out, workers=0)
    assert (r["computed"], r["skipped"], r["invalid"]) == (2, 0, 2)
    assert sorted(records(out)) == keys  # and no leftover temporary file
    text = (out / "summary.jsonl").read_text()
    assert text.endswith("\n") and all(json.loads(line) for line in text.splitlines())
    assert len(text.splitlines()) == 4


def test_toml_grid_and_progress_bar(tmp_path):
    toml = write_grid(
        tmp_path,
        '[defaults]\n"h-mm" = 0.3\n\n[[scene]]\n"theta-deg" = 35\n\n'
        '[grid]\n"theta-deg" = [40, 50]\n"Rc-mm" = [12.5, 14]\n',
        "grid.toml",
    )
    rows = read_grid(toml)
    assert len(rows) == 5 and all(v["h-mm"] == 0.3 for v, _ in rows)
    assert rows[-1][0] == {"h-mm": 0.3, "theta-deg": 50.0, "Rc-mm": 14.0}

    class Tty:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return True

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    tty = Tty()
    bar = Progress(3, "sweep", unit="cases", failures=True, stream=tty)
    for failed in (False, True, False):
        bar.update(failed=failed)
    bar.close()
    assert tty.text.startswith("\rsweep: ") and "3/3 done, 1 failed, 0 left" in tty.text
    assert "cases/s" in tty.text and tty.text.endswith("\n")

    class Pipe(Tty):
        def isatty(self):
            return False

    pipe = Pipe()
    bar = Progress(3, "sweep", stream=pipe)
    bar.update()
    bar.close()
    assert pipe.text == ""


# --- (2) SIGKILL of the driver midway, then resume --------------------------------


def _gone(pid: int, timeout: float) -> bool:
    """Has process ``pid`` exited (or become a zombie nobody reaps) within ``timeout`` s?"""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        try:  # a container's init may not reap: an exited orphan stays a zombie
            with open(f"/proc/{pid}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X"):
                    return True
        except OSError:
            pass
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_sigkill_of_the_driver_then_resume_loses_and_duplicates_nothing(tmp_path, sweep_driver):
    text = "theta-deg,h-mm\n" + "".join(f"{t},0.25\n" for t in (26, 30, 34, 38, 42, 46, 50, 54))
    grid = write_grid(tmp_path, text)
    keys = expected_keys(grid, [0, 1])
    out = tmp_path / "killed"
    args = ["skfsi.sweep", grid, "--level", "0", "1", "--out", out, "--workers", "2"]
    proc, _ = sweep_driver(args, out, records=3, sleep=0.4)
    os.kill(proc.pid, signal.SIGKILL)  # the driver only; its workers are orphaned
    proc.wait(30)
    assert proc.returncode == -signal.SIGKILL
    time.sleep(0.5)  # an orphaned worker must not write anything
    survived = records(out)
    pids = {v["worker"]["pid"] for v in survived.values()} - {proc.pid}
    assert pids and all(_gone(pid, 10.0) for pid in pids)  # the orphans exit
    assert 3 <= len(survived) < len(keys) and set(survived) <= set(keys)
    before = stat(out)

    r = sweep(grid, [0, 1], out, workers=2)
    assert r["skipped"] == len(survived) and r["computed"] == len(keys) - len(survived)
    resumed = records(out)
    assert sorted(resumed) == sorted(keys)  # none lost
    # theta = 54 deg is beyond the FE table of level 1 (delta 0.971): a failure record
    assert [v["inputs"]["theta-deg"] for v in resumed.values() if v["status"] == "failed"] == [54]
    assert {k: v for k, v in stat(out).items() if k in before} == before  # none rewritten
    summary = [s["key"] for s in read_summary(str(out / "summary.jsonl"))]
    assert len(summary) == len(set(summary))  # no case computed twice
    assert set(summary) <= set(keys)

    fresh = tmp_path / "uninterrupted"
    sweep(grid, [0, 1], fresh, workers=0)
    clean = records(fresh)
    assert {k: comparable(v) for k, v in resumed.items()} == {
        k: comparable(v) for k, v in clean.items()
    }


# --- (3) a worker dying mid-case ------------------------------------------------


def test_a_dying_worker_rebuilds_the_pool_and_its_case_fails_after_two_attempts(
    tmp_path, monkeypatch
):
    grid = write_grid(tmp_path, "theta-deg\n30\n35\n40\n45\n50\n")
    keys = expected_keys(grid, [0])
    bad = keys[1]
    log = tmp_path / "starts.log"
    monkeypatch.setenv("SKFSI_SWEEP_TEST_CRASH", bad)
    monkeypatch.setenv("SKFSI_SWEEP_TEST_LOG", str(log))
    out = tmp_path / "run"
    r = sweep(grid, [0], out, workers=2)
    assert (r["cases"], r["computed"], r["failed"]) == (5, 5, 1)
    recs = records(out)
    assert sorted(recs) == sorted(keys)
    assert recs[bad]["status"] == "failed" and recs[bad]["result"] is None
    assert recs[bad]["error"]["type"] == "WorkerDied" and recs[bad]["attempts"] == 2
    assert "worker died" in recs[bad]["error"]["message"]
    for k in keys:
        if k != bad:
            assert recs[k]["status"] == "ok" and recs[k]["attempts"] <= 2
    starts = log.read_text().split()
    assert starts.count(bad) == 2  # attempted twice, then given up
    assert all(starts.count(k) <= 2 for k in keys)

    again = sweep(grid, [0], out, workers=2)  # a failure record is a record: skipped
    assert (again["computed"], again["skipped"], again["skipped_failed"]) == (0, 5, 1)
    monkeypatch.delenv("SKFSI_SWEEP_TEST_CRASH")
    retried = sweep(grid, [0], out, workers=0, retry_failed=True)
    assert (retried["computed"], retried["failed"], retried["skipped"]) == (1, 0, 4)
    assert records(out)[bad]["status"] == "ok"


def test_workers_that_cannot_start_stop_the_sweep_without_failure_records(tmp_path, monkeypatch):
    grid = write_grid(tmp_path, "theta-deg\n30\n40\n")
    monkeypatch.setenv("SKFSI_SWEEP_TEST_CRASH", "start")
    with pytest.raises(ValueError, match=r"^workers: .*die as they start.*2 cases left"):
        sweep(grid, [0], tmp_path / "run", workers=2)
    assert list((tmp_path / "run" / "records").iterdir()) == []
    monkeypatch.delenv("SKFSI_SWEEP_TEST_CRASH")
    assert sweep(grid, [0], tmp_path / "run", workers=2)["computed"] == 2


def test_an_exception_in_a_case_is_its_failure_record(tmp_path):
    # theta = 3 deg with h/R = 0.02 is far from bistable: level 1 finds no load maximum
    grid = write_grid(tmp_path, "theta-deg,h-mm\n30,0.23\n3,0.3\n")
    out = tmp_path / "run"
    r = sweep(grid, [1], out, workers=0)
    recs = records(out)
    failed = [v for v in recs.values() if v["status"] == "failed"]
    assert r["failed"] == len(failed) == 1 and r["computed"] == 2
    assert failed[0]["error"]["type"] == "ConvergenceError"
    assert failed[0]["error"]["message"].startswith("snap: no load maximum")
    assert failed[0]["inputs"]["theta-deg"] == 3.0 and failed[0]["result"] is None
    with open(out / "results.csv", newline="") as f:
        rows = {row["key"]: row for row in csv.DictReader(f)}
    assert rows[failed[0]["key"]]["error_type"] == failed[0]["error"]["type"]


# --- (4) Dask gives the same records -------------------------------------------


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_records_as_the_pool(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    import dask

    grid = write_grid(tmp_path)
    keys = expected_keys(grid, [0, 1])
    monkeypatch.setenv("SKFSI_SWEEP_TEST_CRASH", keys[2])
    pool = tmp_path / "pool"
    sweep(grid, [0, 1], pool, workers=2)
    with (
        restored_environment(),  # the nanny writes OMP_NUM_THREADS etc. into ours
        # a task whose worker dies is KilledWorker at once (default: after 4 deaths)
        dask.config.set({"distributed.scheduler.allowed-failures": 0}),
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as cluster,
    ):
        d = cli_run(
            str(grid), "--level", "0", "1", "--out", str(tmp_path / "dask"),
            "--scheduler", cluster.scheduler_address,
        )  # fmt: skip
    assert d["executor"].startswith("dask") and (d["computed"], d["failed"]) == (6, 1)
    a, b = records(pool), records(tmp_path / "dask")
    assert sorted(a) == sorted(b) == sorted(keys)
    assert b[keys[2]]["error"]["type"] == "KilledWorker" and b[keys[2]]["attempts"] == 2
    assert a[keys[2]]["error"]["type"] == "WorkerDied"
    for k in keys:
        if k != keys[2]:
            assert comparable(a[k]) == comparable(b[k])  # to the last digit
            # the nanny of a cluster skfsi did not start sets these three, not numba's
            threads = b[k]["worker"]["threads"]
            assert threads["OMP_NUM_THREADS"] == threads["OPENBLAS_NUM_THREADS"] == "1"
    assert (pool / "results.csv").read_text().count("\n") == 7
    assert (tmp_path / "dask" / "results.csv").read_text().count("\n") == 7


@pytest.mark.slow
def test_local_cluster_flag_starts_single_threaded_workers(tmp_path, monkeypatch):
    pytest.importorskip("distributed")
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    before = dict(os.environ)
    grid = write_grid(tmp_path, "theta-deg\n30\n40\n")
    r = cli_run(str(grid), "--level", "0", "--out", str(tmp_path / "run"), "--local-cluster", "1")
    assert r["executor"] == "dask LocalCluster (1 workers)" and r["computed"] == 2
    for rec in records(tmp_path / "run").values():
        assert rec["status"] == "ok" and set(rec["worker"]["threads"].values()) == {"1"}
    assert dict(os.environ) == before  # the nanny's variables do not stay in the driver
    again = cli_run(
        str(grid), "--level", "0", "--out", str(tmp_path / "run"), "--local-cluster", "1"
    )
    assert (again["computed"], again["skipped"], again["executor"]) == (0, 2, "none")


# --- (5) bad input ------------------------------------------------------------


@pytest.mark.parametrize(
    "text, start",
    [
        ("theta-deg,colour\n30,red\n", "colour: unknown column"),
        ("theta-deg,h-mm\n30,thin\n", "h-mm = 'thin'"),
        ("theta-deg\n200\n", "theta = 200"),
        ("theta-deg\n30,4\n", "grid = "),
        ("theta-deg,h-mm\n30\n", "grid = "),  # a short row is a mistake; 'a,,b' is not
        ("theta-deg\n", "grid = "),
    ],
)
def test_bad_grids_raise_value_errors_naming_the_parameter(tmp_path, text, start):
    grid = write_grid(tmp_path, text)
    with pytest.raises(ValueError) as info:
        sweep(grid, [0], tmp_path / "run", workers=0)
    assert str(info.value).startswith(start), str(info.value)
    assert not (tmp_path / "run").exists()


def test_grid_messages_name_the_header_and_the_file_line(tmp_path):
    grid = write_grid(tmp_path, "# scenes\ntheta-deg,colour\n30,red\n")
    with pytest.raises(ValueError, match=r"colour: unknown column in grid.csv header \(line 2\)"):
        sweep(grid, [0], tmp_path / "a", workers=0)
    grid = write_grid(tmp_path, "theta-deg,h-mm\n\n30,0.2\n40\n")
    with pytest.raises(ValueError, match="grid.csv line 4 has 1 cells for 2 columns"):
        sweep(grid, [0], tmp_path / "b", workers=0)


def test_a_column_given_twice_is_refused_naming_it_and_its_places(tmp_path):
    """docs/guide/sweeps.md: a column given twice is an error (it was the last value
    silently winning, theta 40 here); an alias of it too."""
    for text, places in (
        ("theta-deg,theta-deg\n30,40\n", "1 and 2"),
        ("theta_deg,h-mm,THETA-DEG\n30,0.2,40\n", "1 and 3"),
    ):
        grid = write_grid(tmp_path, text)
        with pytest.raises(ValueError) as info:
            sweep(grid, [0], tmp_path / "run", workers=0)
        assert str(info.value) == (
            f"theta-deg: column given twice in grid.csv header (line 1), columns {places}"
        )
        assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("name", ["grid.csv", "grid.toml"])
def test_a_grid_that_is_not_text_is_named_by_its_path(tmp_path, name):
    grid = tmp_path / name
    grid.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")  # a picture, given by mistake
    with pytest.raises(ValueError) as info:
        sweep(grid, [0], tmp_path / "run", workers=0)
    assert str(info.value).startswith(f"grid = {str(grid)!r} is not a text file (a grid is UTF-8")
    from skfsi.cli import main

    assert main(["sweep", str(grid), "--out", str(tmp_path / "run")]) == 2


def test_missing_file_bad_level_and_busy_directory(tmp_path):
    with pytest.raises(ValueError, match=r"^grid = .*nope\.csv.*no such file"):
        cli_run(str(tmp_path / "nope.csv"), "--out", str(tmp_path / "run"))
    grid = write_grid(tmp_path)
    with pytest.raises(ValueError, match=r"^level = 7"):
        sweep(grid, [7], tmp_path / "run")
    with pytest.raises(ValueError, match=r"^tol = 0.5"):
        cli_run(str(grid), "--out", str(tmp_path / "run"), "--tol", "0.5")
    with pytest.raises(ValueError, match=r"^elements = 2"):
        cli_run(str(grid), "--out", str(tmp_path / "run"), "--elements", "2")
    with pytest.raises(ValueError, match=r"^scheduler = 'not-an-address' is not"):
        cli_run(str(grid), "--out", str(tmp_path / "run"), "--scheduler", "not-an-address")
    assert not (tmp_path / "run").exists()
    with pytest.raises(SystemExit):  # argparse: checked while parsing
        cli_run(str(grid), "--out", str(grid))  # a file, not a directory
    with pytest.raises(SystemExit):  # a file on the way to DIR
        cli_run(str(grid), "--out", str(grid / "dir"))
    # missing parents of DIR are created, as mkdir -p would
    nested = tmp_path / "no" / "such" / "dir"
    assert cli_run(str(grid), "--out", str(nested), "--level", "0", "--workers", "0")["computed"]
    assert (nested / "results.csv").is_file()
    with Store(tmp_path / "busy"), pytest.raises(ValueError, match=r"^out = .*in use"):
        sweep(grid, [0], tmp_path / "busy", workers=0)


# --- tasks: scene sweeps that are not thresholds ----------------------------------


def _task_theta(scene, level, settings):
    """A task for the test below: a number of the scene and what the worker passed."""
    if scene.shell.theta > 0.8:
        raise ValueError("theta too large for this task")
    return {"theta": scene.shell.theta, "elements": settings.get("elements"), "lv": level}


def test_a_task_replaces_the_threshold_keeps_store_and_resume_and_leaves_keys_alone(tmp_path):
    from skfsi.sweep import records as sweep_records

    grid = write_grid(tmp_path)
    task = f"{__name__}:_task_theta"
    plain_keys = expected_keys(grid, [1])
    cases, _ = make_cases(read_grid(grid), [1], {"elements": None}, task=task)
    assert not {c.key for c in cases} & set(plain_keys)  # a task is part of the key
    # without a task the key is the one of before tasks existed (no "task" in its doc)
    si = scene_si(skfsi.fig1c_scene())
    assert case_key(si, 1, {"elements": None}, "0.1.0", None) == case_key(
        si, 1, {"elements": None}, "0.1.0"
    )
    out = tmp_path / "run"
    r = sweep(grid, [1], out, workers=0, task=task)
    assert (r["computed"], r["failed"]) == (3, 1)  # 50 deg raises: a failure record
    got = sweep_records(grid, [1], out, task=task)
    assert [c.key for c, _ in got] == [c.key for c in cases]
    ok = [rec for _, rec in got if rec["status"] == "ok"]
    assert [rec["result"]["theta"] for rec in ok] == pytest.approx([0.5235987755982988, 0.6981317])
    assert all(rec["task"] == task for _, rec in got)
    assert all(rec["result"]["lv"] == 1 and rec["result"]["elements"] is None for rec in ok)
    assert got[2][1]["error"]["type"] == "ValueError"
    before = stat(out)
    again = sweep(grid, [1], out, workers=0, task=task)
    assert again["computed"] == 0 and stat(out) == before  # resumed: nothing rewritten
    # the thresholds of the same grid are other cases: no records for them yet
    assert all(rec is None for _, rec in sweep_records(grid, [1], out))
    with pytest.raises(ValueError, match="module:function"):
        from skfsi.sweep.worker import task_function

        task_function("no_colon")


def test_a_sweep_too_small_for_a_pool_runs_in_process(tmp_path, monkeypatch):
    """The default executor: the 4-case level-1 sweep (0.2 s of work) runs in the driver,
    its records the pool's; level-3 cases (seconds each) get the pool; a given
    ``workers`` is used (at most one per case)."""
    from skfsi.sweep.executors import pool_size
    from skfsi.sweep.grid import Case

    monkeypatch.setattr(os, "cpu_count", lambda: 2)
    grid = write_grid(tmp_path, "theta-deg,h-mm\n25,0.2\n30,0.2\n35,0.2\n40,0.2\n")
    r = sweep(grid, [1], tmp_path / "small")
    assert r["executor"] == "in-process" and r["computed"] == 4 and r["failed"] == 0

    def cases(level, n):
        return [Case(f"k{i}", level, {}, {}, {}, "v") for i in range(n)]

    assert pool_size(cases(1, 4), None) == 0 and pool_size(cases(0, 1000), None) == 0
    assert pool_size(cases(3, 4), None) == 2 and pool_size(cases(1, 200), None) == 2
    assert pool_size(cases(3, 1), None) == 0  # one case: nothing to spread
    assert pool_size(cases(1, 4), 2) == 2 and pool_size(cases(3, 1), 2) == 1


_CRASHING_TASK = """
import math, os


def f(scene, level, settings):
    if abs(scene.shell.theta - math.radians(40)) < 1e-9:
        os._exit(3)  # the worker dies: the pool breaks for every case in flight
    return {"Q_cr": 1.0}
"""


@pytest.mark.slow
def test_a_case_that_kills_its_worker_is_isolated_and_the_others_recorded(tmp_path, monkeypatch):
    """A worker's death fails every case in flight (BrokenProcessPool); each is run again
    alone, so that only the one that kills its worker is recorded as failed, after
    MAX_CRASHES attempts, and the others (one of them in flight at the crash) are ok."""
    from skfsi.sweep import records
    from skfsi.sweep.executors import MAX_CRASHES

    (tmp_path / "crashtask.py").write_text(_CRASHING_TASK)
    monkeypatch.syspath_prepend(str(tmp_path))
    grid = [{"theta-deg": t} for t in (20.0, 30.0, 40.0, 50.0, 25.0)]
    out = tmp_path / "out"
    with pytest.warns(skfsi.SkfsiWarning, match="worker died"):
        r = sweep(grid, [1], out, workers=2, task="crashtask:f", progress=False)
    assert (r["cases"], r["computed"], r["failed"]) == (5, 5, 1)
    recs = [rec for _, rec in records(grid, [1], out, task="crashtask:f")]
    assert [rec["status"] for rec in recs] == ["ok", "ok", "failed", "ok", "ok"]
    assert recs[2]["attempts"] == MAX_CRASHES and "worker died" in recs[2]["error"]["message"]


def test_a_sweep_along_the_real_path_keys_levels_1_3_and_records_the_snap(tmp_path):
    """``axisymmetric=False`` (``--no-axisymmetric``): levels 1-3 get new keys (level 0's
    stays: it has no path), the records hold ``snap_n`` and the fold, and they are
    predict_threshold's along the real path (Fig. 1c: axisymmetric to its fold, snap_n 0);
    the default sweep's records say snap_n null (not followed)."""
    from skfsi.coupling import predict_threshold
    from skfsi.sweep import records as sweep_records

    grid = write_grid(tmp_path, "theta-deg\n30\n")
    plain = expected_keys(grid, [0, 1])
    real, _ = make_cases(read_grid(grid), [0, 1], {"elements": None, "axisymmetric": False})
    assert real[0].key == plain[0] and real[1].key != plain[1]
    assert real[1].settings == {"elements": None, "axisymmetric": False}
    out = tmp_path / "run"
    r = sweep(grid, [0, 1], out, workers=0, axisymmetric=False)
    assert (r["computed"], r["failed"]) == (2, 0)
    (_, rec0), (_, rec1) = sweep_records(grid, [0, 1], out, axisymmetric=False)
    want = predict_threshold(skfsi.fig1c_scene(), 1, axisymmetric=False)
    assert want.snap_n == 0 and rec1["result"]["snap_n"] == 0
    assert rec1["result"]["Q_cr_ml_min"] == want.Q_cr_ml_min  # exact: the same computation
    assert rec1["result"]["axisymmetric_Q_cr_ml_min"] == want.axisymmetric_Q_cr_ml_min
    assert rec0["result"]["snap_n"] is None
    with open(r["results_csv"], newline="") as f:
        rows = {row["key"]: row for row in csv.DictReader(f)}
    assert rows[real[1].key]["snap_n"] == "0"
    plain_run = sweep(grid, [1], tmp_path / "plain", workers=0)
    ((_, rec),) = sweep_records(grid, [1], tmp_path / "plain")
    assert plain_run["computed"] == 1 and rec["result"]["snap_n"] is None
    with pytest.raises(ValueError, match="axisymmetric = 'no' is not True or False"):
        sweep(grid, [1], out, workers=0, axisymmetric="no")
    from skfsi.cli import COMMANDS

    ns = argparse.ArgumentParser()
    (sweep_command,) = [c for c in COMMANDS if c.name == "sweep"]
    sweep_command.arguments(ns)
    assert ns.parse_args([str(grid), "--out", str(out), "--no-axisymmetric"]).axisymmetric is False
    assert ns.parse_args([str(grid), "--out", str(out)]).axisymmetric is True
