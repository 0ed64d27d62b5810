"""``skfsi sweep --plot FILE`` (Q_cr against the varied grid column, only drawn on a
finished DIR) and the sweep's summary of its cases' warnings and failures."""

from __future__ import annotations

import json
import os

import pytest

from skfsi.cli import main


def _run(capsys, *argv):
    code = main(["sweep", *argv, "--json", "--workers", "0"])
    out, err = capsys.readouterr()
    return code, (json.loads(out) if out else None), err


def test_plot_draws_q_cr_against_the_varied_column(tmp_path, monkeypatch, capsys):
    grid = tmp_path / "grid.csv"
    grid.write_text("theta-deg,delta\n25,0.6\n40,0.6\n60,0.6\n")
    out, png = tmp_path / "d", tmp_path / "d" / "q.png"  # the figure inside DIR, not yet made
    drawn = []
    from skfsi import plot

    real = plot.sweep_chart

    def spy(pairs, varied, path, fixed=None):
        drawn.append((pairs, varied, fixed))
        real(pairs, varied, path, fixed)

    monkeypatch.setattr(plot, "sweep_chart", spy)
    code, r, err = _run(capsys, str(grid), "--level", "0", "--out", str(out), "--plot", str(png))
    assert code == 0 and r["computed"] == 3 and r["plot"] == str(png)
    assert png.stat().st_size > 1000
    pairs, varied, fixed = drawn[-1]
    assert varied == ["theta-deg"] and fixed == {"delta": 0.6}
    assert [c.inputs["theta-deg"] for c, _ in pairs] == [25.0, 40.0, 60.0]
    q = [rec["result"]["Q_cr_ml_min"] for _, rec in pairs]
    assert q == sorted(q)  # deeper caps at the same confinement snap later (level 0)
    # on the finished DIR: nothing computed, the figure drawn again
    os.unlink(png)
    code, r, err = _run(capsys, str(grid), "--level", "0", "--out", str(out), "--plot", str(png))
    assert code == 0 and r["computed"] == 0 and r["skipped"] == 3 and png.exists()
    # a figure outside DIR in a missing folder is refused before anything is computed
    code, r, err = _run(
        capsys,
        str(grid),
        "--level",
        "0",
        "--out",
        str(tmp_path / "e"),
        "--plot",
        "/nonexistent/q.png",
    )
    assert code == 2 and r is None and "does not exist" in err
    assert not (tmp_path / "e").exists()


def test_the_cases_warnings_and_failures_are_summarised_at_the_end(tmp_path, capsys):
    grid = tmp_path / "grid.csv"
    # two thick shells (h/R > 0.05: a thin-shell warning each), one far from bistable
    # (level 1 finds no load maximum: a failure)
    grid.write_text("theta-deg,h-mm,delta\n60,0.9,0.6\n70,0.95,0.6\n3,0.3,0.6\n30,0.23,0.6\n")
    code, r, err = _run(capsys, str(grid), "--level", "1", "--out", str(tmp_path / "d"))
    assert code == 0 and r["failed"] == 1 and r["warned"] >= 2
    lines = [ln for ln in err.splitlines() if ln.startswith("skfsi: warning: ")]
    (thin,) = [ln for ln in lines if "thin-shell theory is strained" in ln]
    assert "2 cases (grid.csv line 2, level 1; grid.csv line 3, level 1)" in thin
    (failed,) = [ln for ln in lines if "failed: ConvergenceError" in ln]
    assert "1 case (grid.csv line 4, level 1): failed: ConvergenceError: snap:" in failed
    assert set(r["warnings"]) >= {thin.removeprefix("skfsi: warning: ")}
    # the records keep each case's own
    recs = [json.load(open(p)) for p in (tmp_path / "d" / "records").glob("*.json")]
    assert sum(any("thin-shell" in w for w in rec["warnings"]) for rec in recs) == 2


@pytest.mark.parametrize("bad", ["q.txt"])
def test_plot_suffix_is_checked_while_parsing(tmp_path, capsys, bad):
    grid = tmp_path / "grid.csv"
    grid.write_text("theta-deg\n30\n")
    code = main(["sweep", str(grid), "--out", str(tmp_path / "d"), "--plot", str(tmp_path / bad)])
    assert code == 2 and "the suffix must name a figure format" in capsys.readouterr().err
