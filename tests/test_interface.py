"""One interface (issue 22 item 5, issue 24 item 1): every command's scene flags come from
the schema, in one place; errors state a range that does not depend on the value given;
the JSON and the report carry what a user feeds back; no flag is taken by its prefix."""

from __future__ import annotations

import ast
import json
import math
import pathlib
import re

import numpy as np
import pytest

from skfsi import cli, schema
from skfsi.cli import output, valve

SRC = pathlib.Path(cli.__file__).parents[1]  # skfsi/
SCENE_COMMANDS = ("theory", "snap", "loop", "shell", "drag", "valve", "design")


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _error(capsys, *argv) -> str:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "", (argv, code, out, err)
    (line,) = err.strip().splitlines()
    assert line.startswith("skfsi: error: ")
    return line[len("skfsi: error: ") :]


def _subparsers():
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, type(parser._subparsers._actions[-1]))]
    return sub.choices


# --- 1. the scene flags: from the schema, declared in one place -----------------------


def test_no_scene_flag_is_spelt_in_the_source():
    """No module of skfsi writes a scene flag ("--theta-deg") as a string: the one
    declaration is skfsi.cli.flags.add_scene_arguments' loop over schema.COLUMNS."""
    flags = {f"--{c.flag}" for c in schema.COLUMNS}
    found = []
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and node.value in flags:
                found.append(f"{path.relative_to(SRC)}:{node.lineno} {node.value}")
    assert found == []


@pytest.mark.parametrize("command", SCENE_COMMANDS)
def test_scene_flags_have_the_schemas_metavar_and_meaning(command):
    p = _subparsers()[command]
    scene_flags = 0
    for action in p._actions:
        flag = max(action.option_strings, key=len, default="")
        if flag[2:] not in {c.flag for c in schema.COLUMNS}:
            continue
        c = schema.column(flag[2:])
        scene_flags += 1
        assert action.metavar == c.symbol and action.type is float
        # the schema's words, then what this command makes of them
        assert action.help.startswith(c.doc.split(" (instead")[0]), (flag, action.help)
    assert scene_flags >= 2


def test_command_defaults_that_differ_from_the_scenes_say_so():
    """``shell --theta-deg`` keeps its 60 deg (acceptance commands rely on it) and its
    help says that the scene's default is 30."""
    p = _subparsers()["shell"]
    (theta,) = [a for a in p._actions if "--theta-deg" in a.option_strings]
    assert "60" in theta.help and "scene's 30" in theta.help
    ns = cli.build_parser().parse_args(["shell", "--json"])
    lab, _ = cli.scene_lab(ns)
    assert lab["theta-deg"] == 60.0 and lab["R-over-h"] == 50.0


@pytest.mark.parametrize("command", ("theory", "snap", "loop", "design"))
def test_delta_is_an_alternative_to_Rc(command):
    flags = {a for act in _subparsers()[command]._actions for a in act.option_strings}
    assert {"--delta", "--Rc-mm"} <= flags


def test_design_takes_delta_instead_of_Rc(monkeypatch, capsys):
    """``design --R-mm 15 --theta-deg 40 --delta 0.7``: Rc = R sin(theta) / delta."""
    seen = {}

    def fake(spec, options=None):
        seen["spec"] = spec
        raise ValueError("stop")

    monkeypatch.setattr("skfsi.design.design_valve", fake)
    _error(capsys, "design", "--R-mm", "15", "--theta-deg", "40", "--delta", "0.8")
    spec = seen["spec"]
    assert spec.Rc == pytest.approx(15e-3 * math.sin(math.radians(40)) / 0.8, rel=1e-14)
    assert spec.R * math.sin(spec.theta) / spec.Rc == pytest.approx(0.8, rel=1e-14)
    assert _error(
        capsys, "design", "--Rc-mm", "12", "--delta", "0.8", "--R-mm", "15", "--theta-deg", "40"
    ).startswith("delta = 0.8 and Rc = 12 mm are both given")


def test_valve_takes_the_inner_tube_in_mm_as_loop_does(capsys):
    """``valve --L-mm`` (mm, with ``--Rc-mm``) as ``loop``'s; ``--L`` (in Rc) stays."""
    ns = cli.build_parser().parse_args(["valve", "--L-mm", "62.5", "--Rc-mm", "12.5"])
    assert valve._valve_length(ns) == pytest.approx(5.0, rel=1e-15)
    ns = cli.build_parser().parse_args(["valve", "--L", "5"])
    assert valve._valve_length(ns) == 5.0
    msg = _error(capsys, "valve", "--L", "5", "--L-mm", "62.5")
    assert msg.startswith("L = 62.5 mm and L = 5 Rc are both given")


# --- 2. full precision in, round-off accepted, ranges that do not move ----------------


def test_xi_equal_to_delta_within_round_off_is_accepted(capsys):
    # delta = 15 sin(53 deg) / 15.762543 = 0.7599999981
    code, out, err = run(
        capsys, "snap", "--json", "--level", "0", "--R-mm", "15", "--theta-deg", "53",
        "--Rc-mm", "15.762543", "--xi", "0.76",
    )  # fmt: skip
    assert code == 0, err
    r = json.loads(out)
    assert r["delta"] == pytest.approx(0.76, rel=1e-8)
    # the design's report prints R to 7 digits: fed back, it is accepted too
    code, out, err = run(
        capsys, "theory", "--json", "--R-mm", "16.56274", "--h-mm", "0.2048698",
        "--theta-deg", "35", "--xi", "0.76",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["xi"] == pytest.approx(json.loads(out)["delta"], rel=1e-15)


def test_xi_beyond_delta_names_delta_and_suggests_it(capsys):
    msg = _error(capsys, "theory", "--R-mm", "16.56", "--theta-deg", "35", "--xi", "0.76")
    assert msg.startswith("xi = 0.76 is outside the allowed range [0.1, min(0.95, delta = ")
    assert "0.759874" in msg and "--delta 0.76" in msg


def test_the_design_report_prints_the_shell_to_feed_back():
    text = output._format(16.562744558400436, "R_mm")
    assert text == "16.56274"
    assert output._format(16.562744558400436, "Q_cr_ml_min") == "16.56"


@pytest.mark.parametrize(
    ("flag", "values"),
    [("--gap-mm", ("0", "0.1", "1e9", "-1")), ("--L-mm", ("0", "1", "1e9", "-1"))],
)
def test_an_errors_range_does_not_depend_on_the_value(capsys, flag, values):
    ranges = set()
    for v in values:
        msg = _error(capsys, "snap", "--level", "0", "--xi", "0.6", flag, v)
        ranges.add(re.search(r"allowed range (\S+, \S+\]?\)?) mm", msg).group(1))
    assert len(ranges) == 1, ranges


def test_xi_has_one_range_in_every_command(capsys):
    texts = [
        _error(capsys, "snap", "--level", "0", "--xi", "0.99"),
        _error(capsys, "loop", "--xi", "0.05"),
        _error(capsys, "design", "--xi", "0.99"),
        _error(capsys, "valve", "--xi", "0.99"),
    ]
    for t in texts:
        assert re.match(r"xi = 0\.\d+ is outside the allowed range \[0\.1, (min\(0\.95|0\.95\])", t)


@pytest.mark.parametrize(
    "argv",
    [
        ["loop", "--L", "10", "--xi", "0.6"],
        ["snap", "--lev", "0"],
        ["theory", "--theta", "30"],
        ["valve", "--x", "0.5"],
    ],
)
def test_no_flag_is_taken_by_its_prefix(capsys, argv):
    msg = _error(capsys, *argv)
    assert msg.startswith("unrecognized arguments: "), msg
    assert "flags are not abbreviated: --" in msg, msg


def test_loop_refuses_a_flow_rate(capsys):
    msg = _error(capsys, "loop", "--xi", "0.6", "--Q-ml-min", "5")
    assert "--Q-ml-min" in msg and "sweeps the flow rate" in msg


def _fake_loop(notes=()):
    from skfsi.coupling.valve import LoopResult

    a = np.array([1.0, 2.0, 3.0, -1.0])
    return LoopResult(
        Q_ml_min=a, branch=("open", "sealed", "lifted", "reset"), w_over_R=a, dp_inner_Pa=a,
        dp_total_Pa=a, seal_force_N=np.zeros(4), snap_Q_ml_min=2.0, lift_Q_ml_min=1.5,
        reset_Q_ml_min=-1.0, rim_reaches_lip=False, S_Pa_per_m=1.0, S_bar=1.0,
        w_snap_over_R=0.1, w_reset_over_R=0.2, level=3, flow_solves=1, seconds=0.0,
        notes=tuple(notes),
    )  # fmt: skip


def test_a_loop_note_is_said_once(monkeypatch, capsys):
    note = "between the lift-off and w/R = 0.25 not computed"
    monkeypatch.setattr("skfsi.coupling.valve.predict_loop", lambda *a, **k: _fake_loop([note]))
    code, out, err = run(capsys, "loop", "--xi", "0.6", "--json")
    r = json.loads(out)
    assert code == 0 and r["notes"] == [note] and r["warnings"] == [] and note not in err
    code, out, err = run(capsys, "loop", "--xi", "0.6")
    assert code == 0 and out.count(note) == 1 and note not in err


def test_the_loop_charts_branches_are_the_jsons(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from skfsi import plot

    legends = []
    monkeypatch.setattr(
        plot,
        "_save",
        lambda fig, path: legends.append(
            [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        ),
    )
    monkeypatch.setattr(plt, "close", lambda fig: None)
    plot.loop_chart(_fake_loop(), str(tmp_path / "x.png"))
    (texts,) = legends
    for name in ("open", "sealed", "lifted", "reset"):
        assert any(t.split(":")[0] == name for t in texts), texts


def test_a_convergence_failure_says_its_flow_rate_once(monkeypatch, capsys):
    from skfsi.checks import ConvergenceError
    from skfsi.coupling.coupled import CouplingError

    lam = 7.00117e-4
    inner = ConvergenceError("lip contact", "the snapped cap slips off the lip", lam)

    def fail(scene, *a, **k):
        raise CouplingError(f"sealed valve at lam = {lam:.6g}", f"the shell failed: {inner}", lam)

    monkeypatch.setattr("skfsi.coupling.valve.predict_loop", fail)
    msg = _error(capsys, "loop", "--xi", "0.6")
    assert "lam" not in msg and "load" not in msg, msg
    q = cli.scene_from_arguments(cli.build_parser().parse_args(["loop", "--xi", "0.6"]))
    q_ml = q.scales.Q_ml_min(q.scales.umax_from_lam(lam))
    assert msg.count(f"Q = {q_ml:.4g} mL/min") == 1, msg


def test_a_nested_convergence_error_gives_its_load_once():
    from skfsi.checks import ConvergenceError

    inner = ConvergenceError("lip contact", "slips off", 0.5)
    outer = ConvergenceError("sealed valve", f"the shell failed: {inner}", 0.5, [1e-3])
    assert str(outer).count("(load 0.5") == 1, str(outer)
    assert "residual history 1.00e-03" in str(outer)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["snap", "--level", "1"], "(0, 0.95]"),
        (["loop", "--xi", "0.3"], "(0, 0.95]"),
        (["theory"], "(0, 0.99]"),
        (["snap", "--level", "0"], "(0, 0.99]"),
    ],
)
def test_the_confinements_range_is_the_models_whatever_the_value(capsys, argv, expected):
    """delta's range is the one of the models the command runs: the flow's for levels
    1-3, the closed form's for level 0 (was (0, 1) for 1.2 and (0, 0.95] for 0.97)."""
    values = ("0", "0.995", "1.2", "-1") + (("0.97",) if "0.95" in expected else ())
    for value in values:
        msg = _error(capsys, *argv, "--delta", value)
        assert msg.startswith(f"delta = {float(value):g} is outside the allowed range {expected}")
    # computed from R, theta and Rc, the same range
    msg = _error(capsys, *argv, "--R-mm", "30")
    assert msg.startswith("delta = 1.2 is outside") and f"allowed range {expected}" in msg


def test_the_sweeps_own_command_takes_no_prefix_either(tmp_path, capsys):
    from skfsi.sweep.__main__ import main

    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "grid.csv"), "--out", str(tmp_path / "o"), "--wor", "0"])
    assert exc.value.code == 2 and "unrecognized arguments: --wor" in capsys.readouterr().err
