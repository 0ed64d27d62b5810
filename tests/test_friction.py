"""The new user's friction (issue 17, item 4): each item that a test can pin.

``--level`` with ``--within`` refused, theory's Reynolds warning at the threshold, a
clean Ctrl-C of a sweep, the coupling's relaxation factor and flow-mesh size on the
command line. (``--vtu``: tests/test_export.py; a failed write: tests/test_cli.py; the
sweep's plot and warnings: tests/test_sweep_plot.py.)
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import warnings

import pytest

import skfsi
from skfsi import theory
from skfsi.checks import SkfsiWarning
from skfsi.cli import build_parser, coupling_options, main
from skfsi.coupling import CouplingOptions
from skfsi.mesh import GradedSpec
from skfsi.scene import Scene


def test_level_and_within_together_are_refused_naming_both(capsys):
    assert main(["snap", "--within", "0.1", "--level", "1"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1
    assert err.startswith("skfsi: error: ") and "--within" in err and "--level" in err
    # each alone still works
    assert main(["snap", "--within", "1", "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)["levels"]) == {"0"}


def test_theory_warns_about_the_reynolds_number_at_its_threshold(capsys):
    # a stiff shell: the scene's own 100 mL/min is Stokes flow, its threshold is not
    scene = Scene.from_lab(E_MPa=1000.0)
    assert scene.reynolds < 2
    with pytest.warns(SkfsiWarning, match=r"^Re = 223 at the closed form's threshold exceeds 2"):
        res = theory.predict(scene)
    assert (
        res.Re_cr == pytest.approx(2 * 970.0 * res.Umax_cr * 0.0125 / 1.0, rel=1e-15)
        and res.Re_cr > 2
    )
    assert main(["theory", "--E-MPa", "1000", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["Re_cr"] == pytest.approx(res.Re_cr, rel=1e-15)
    assert any("at the closed form's threshold" in w for w in r["warnings"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the default scene: no warning
        assert theory.predict(skfsi.fig1c_scene()).Re_cr < 2


def test_relaxation_factor_and_flow_mesh_size_reach_the_coupling(capsys):
    args = build_parser().parse_args(
        ["snap", "--acceleration", "constant", "--omega", "0.5", "--flow-size", "0.7"]
    )
    assert coupling_options(args) == CouplingOptions(
        acceleration="constant", omega=0.5, mesh=GradedSpec(size=0.7)
    )
    assert coupling_options(build_parser().parse_args(["snap"])) == CouplingOptions()
    for flag, value, text in (
        ("--omega", "2", "omega = 2 is outside the allowed range (0, 2)"),
        ("--flow-size", "0.1", "flow_size = 0.1 is outside the allowed range [0.2, 2]"),
    ):
        assert main(["snap", "--level", "2", flag, value]) == 2
        assert capsys.readouterr().err.startswith(f"skfsi: error: {text}")
    with pytest.raises(ValueError, match=r"^omega = 0 is outside"):
        CouplingOptions(omega=0.0)


def test_mesh_warning_names_a_knob_that_exists():
    from skfsi.coupling import levels

    text = open(levels.__file__).read()
    assert "--flow-size below 1" in text
    flags = build_parser().parse_args(["snap"])
    assert hasattr(flags, "flow_size")


@pytest.mark.slow
def test_ctrl_c_stops_a_sweep_with_one_line_and_keeps_the_records(tmp_path, sweep_driver):
    grid = tmp_path / "grid.csv"
    grid.write_text("theta-deg\n" + "".join(f"{t}\n" for t in range(26, 46)))
    out = tmp_path / "d"
    cmd = ["skfsi", "sweep", grid, "--level", "0", "--out", out, "--workers", "2"]
    # started by a runner that ignores SIGINT, as .ci/run's background pytest (bash gives
    # a script's `cmd &` SIGINT ignored): the driver still takes Ctrl-C as in a terminal
    runner = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        proc, env = sweep_driver(cmd, out, records=2, sleep=0.5)
    finally:
        signal.signal(signal.SIGINT, runner)
    # a terminal's Ctrl-C goes to the whole process group: the driver and its workers
    os.killpg(proc.pid, signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    text = stderr.decode()
    assert proc.returncode == 130, text
    assert stdout == b""
    assert len(text.splitlines()) == 1 and "Traceback" not in text, text
    assert text.startswith("skfsi: interrupted: the finished cases' records are kept")
    kept = [p for p in (out / "records").iterdir() if not p.name.startswith(".")]
    assert 2 <= len(kept) < 20
    # the rerun computes only the rest
    env.pop("SKFSI_SWEEP_TEST_SLEEP")
    rerun = [sys.executable, "-m", *map(str, cmd), "--json"]
    r = subprocess.run(rerun, env=env, capture_output=True, timeout=300)
    res = json.loads(r.stdout)
    assert (res["skipped"], res["computed"]) == (len(kept), 20 - len(kept))
