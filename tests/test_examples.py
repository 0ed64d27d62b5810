"""The teaching examples run and print the numbers their docs quote."""

import re
import runpy
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).parents[1] / "examples"


def test_two_way_coupling_example_prints_the_thresholds(capsys):
    runpy.run_path(str(EXAMPLES / "two_way_coupling.py"), run_name="__main__")
    out = capsys.readouterr().out
    q = {int(lv): float(v) for lv, v in re.findall(r"level (\d) .*?Q_cr = ([\d.]+) mL/min", out)}
    # the references and their tolerances are those of tests/test_coupling.py
    assert q[0] == pytest.approx(148.9, abs=0.05)
    assert q[1] == pytest.approx(134.4, rel=2e-3)
    assert q[2] == pytest.approx(118.1, rel=2e-3)
    assert q[3] == pytest.approx(111.7, rel=2e-3)
    assert "every model is above it" in out
