"""The skfsi command: JSON interface, flags and one-line errors."""

import json
import os
import subprocess
import sys
import warnings

import pytest

from skfsi.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_theory_json_default_scene(capsys):
    code, out, _ = run(capsys, "theory", "--json")
    assert code == 0
    r = json.loads(out)
    for key in ("Umax", "Re", "cauchy", "delta", "gamma", "F", "Q_cr_ml_min"):
        assert key in r
    assert r["Umax"] == pytest.approx(6.79e-3, rel=1e-3)
    assert r["cauchy"] == pytest.approx(0.0856, rel=1e-3)
    assert r["Q_cr_ml_min"] == pytest.approx(119.1 * 0.20 / 0.16, rel=1e-3)  # c = 0.20
    assert r["warnings"] == []


def test_theory_flags_change_the_scene(capsys):
    code, out, _ = run(
        capsys,
        "theory",
        "--json",
        "--R-mm",
        "22.5",
        "--h-mm",
        "0.267",
        "--theta-deg",
        "53",
        "--Rc-mm",
        "23.6",  # the paper prints 25, where this shell cannot close a xi = 0.76 tube
        "--E-MPa",
        "1.1",
        "--nu",
        "0.5",
        "--mu",
        "1",
        "--rho",
        "970",
        "--Q-ml-min",
        "50",
        "--xi",
        "0.76",
    )
    r = json.loads(out)
    assert code == 0
    assert r["delta"] == pytest.approx(22.5 * 0.79864 / 23.6, rel=1e-4)
    assert r["S_bar_theory"] > 0 and r["xi"] == pytest.approx(0.76)


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["--theta-deg", "0"], "theta"),
        (["--theta-deg", "200"], "theta"),
        (["--R-mm", "30"], "delta"),
        (["--nu", "0.6"], "nu"),
        (["--E-MPa", "-1"], "E"),
        (["--Q-ml-min", "nan"], "Q"),
        (["--xi", "1.0"], "xi"),
    ],
)
def test_bad_input_one_line(capsys, argv, name):
    code, out, err = run(capsys, "theory", *argv)
    assert code != 0 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"skfsi: error: {name} "), err


def test_warnings_reported(capsys):
    code, out, err = run(capsys, "theory", "--json", "--h-mm", "1.0")
    assert code == 0
    assert any("h/R" in w for w in json.loads(out)["warnings"])
    assert "skfsi: warning: h/R" in err


def test_plot(tmp_path, capsys):
    f = tmp_path / "t.png"
    code, _, _ = run(capsys, "theory", "--plot", str(f))
    assert code == 0 and f.stat().st_size > 10_000
    # the figure has the permissions of any file the user creates (umask), not 0600
    mask = os.umask(0)
    os.umask(mask)
    assert f.stat().st_mode & 0o777 == 0o666 & ~mask
    assert sorted(x.name for x in tmp_path.iterdir()) == ["t.png"]  # no temporary left


def test_a_misspelt_flag_is_the_commands_error_with_the_flag_it_resembles(capsys):
    code, _, err = run(capsys, "snap", "--theta-dg", "30")
    assert code == 2
    assert err.strip() == (
        "skfsi: error: unrecognized arguments: --theta-dg 30 (did you mean --theta-deg?) "
        "(see 'skfsi snap --help')"
    )


def test_console_entry_point():
    """The installed command and ``python -m skfsi`` exit non-zero with one line, no traceback."""
    p = subprocess.run(
        [sys.executable, "-m", "skfsi", "theory", "--theta-deg", "0"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "skfsi: error: theta = 0 deg is outside the allowed range (0, 180) deg"
    ]


def test_drag_json_vtu_and_plot(tmp_path, capsys):
    vtu, png = tmp_path / "f.vtu", tmp_path / "f.png"
    code, out, _ = run(
        capsys,
        "drag",
        "--delta",
        "0.6",
        "--theta-deg",
        "40",
        "--json",
        "--vtu",
        str(vtu),
        "--plot",
        str(png),
    )
    assert code == 0
    r = json.loads(out)
    for key in ("gamma", "gamma_series", "dofs", "seconds"):
        assert key in r
    assert r["gamma"] > r["gamma_series"]  # a cap drags more than the disk series says
    assert vtu.stat().st_size > 10_000 and png.stat().st_size > 10_000
    from skfsi.mesh import read_vtu

    mesh, data = read_vtu(str(vtu))
    assert set(data) == {"u_x", "u_r", "p"} and "obstacle_up" in mesh.boundaries


def test_valve_json(capsys):
    code, out, _ = run(capsys, "valve", "--xi", "0.76", "--L", "5", "--json")
    r = json.loads(out)
    assert code == 0 and r["S_bar"] > 0
    assert r["S_bar_theory"] == pytest.approx(234.865, rel=1e-5)
    # entrance = (S_bar - S_bar_theory) L by definition: exact up to float round-off
    assert r["S_bar"] == pytest.approx(r["S_bar_theory"] + r["entrance"] / 5, rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["drag", "--delta", "1.2"], "delta"),
        (["valve", "--xi", "1.0"], "xi"),
        (["shell", "--theta-deg", "200"], "theta"),
    ],
)
def test_fe_commands_reject_bad_input(capsys, argv, name):
    code, out, err = run(capsys, *argv)
    assert code == 2 and err.strip().startswith(f"skfsi: error: {name} ")
    assert len(err.strip().splitlines()) == 1


def test_theory_prefactor_options(capsys):
    code, out, _ = run(capsys, "theory", "--json", "--prefactor", "0.16")
    assert json.loads(out)["Q_cr_ml_min"] == pytest.approx(119.1, rel=1e-3)  # the paper's c
    code, out, _ = run(capsys, "theory", "--json", "--prefactor", "table")
    assert json.loads(out)["prefactor"] == pytest.approx(0.186, abs=0.002)
    code, _, err = run(capsys, "theory", "--prefactor", "big")
    assert code == 2 and err.startswith("skfsi: error: prefactor ")


# --- every input gets an answer (issue 7, section 2) ---------------------------------


def _strict(text):
    def refuse(constant):
        raise ValueError(constant)

    return json.loads(text, parse_constant=refuse)


def test_delta_range_of_the_closed_form(capsys):
    # Rc = 7.5 mm puts the rim on the wall up to round-off (delta = 1 - 1e-16): refused
    code, out, err = run(capsys, "theory", "--json", "--Rc-mm", "7.5")
    assert code == 2 and out == "" and err.startswith("skfsi: error: delta = ")
    assert "(0, 0.99]" in err  # a scene's shell has a rim: delta > 0 (issue 22: one range)
    # above the FE table: gamma_fe and F_fe are null, with a warning saying why
    code, out, err = run(capsys, "theory", "--json", "--Rc-mm", "7.6")
    r = _strict(out)
    # delta = R sin(theta) / Rc in floats: exact up to round-off
    assert code == 0 and r["delta"] == pytest.approx(7.5 / 7.6, rel=1e-12)
    assert r["gamma_fe"] is None and r["F_fe"] is None
    assert any("above the converged FE table" in w for w in r["warnings"])
    # where the series is more than 5 % low against the FE table, a warning
    code, out, err = run(capsys, "theory", "--json", "--Rc-mm", "10.5")  # delta = 0.714
    r = _strict(out)
    assert 1 - r["gamma"] / r["gamma_fe"] > 0.05
    assert any("underestimates" in w for w in r["warnings"])
    code, out, err = run(capsys, "theory", "--json", "--Rc-mm", "11.5")  # delta = 0.652
    assert 1 - _strict(out)["gamma"] / _strict(out)["gamma_fe"] < 0.05
    assert _strict(out)["warnings"] == []


def _fake_command(monkeypatch, run_):
    """Plug a command into COMMANDS, as a new subcommand would be."""
    from skfsi import cli
    from skfsi.cli import parser

    base = [e for e in parser.COMMANDS if e.name != "fake"]
    fake = cli.Command("fake", "", lambda p: None, run_)
    monkeypatch.setattr(parser, "COMMANDS", [*base, fake])


def test_non_finite_numbers_become_null_with_a_warning(monkeypatch, capsys):
    import numpy as np

    result = {"x": float("inf"), "y": [1.0, float("nan")], "z": np.float64(2.5)}
    result["a"] = np.array([1.0, -np.inf])
    _fake_command(monkeypatch, lambda a: dict(result))
    code, out, err = run(capsys, "fake", "--json")
    assert code == 0
    r = _strict(out)  # no NaN/Infinity literals
    assert r["x"] is None and r["y"] == [1.0, None] and r["z"] == 2.5 and r["a"] == [1.0, None]
    assert len(r["warnings"]) == 3 and "x = inf" in r["warnings"][0]
    assert "a[1] = -inf" in r["warnings"][2]
    assert err.count("skfsi: warning:") == 3


def test_only_bad_input_and_convergence_failures_are_one_line(monkeypatch, capsys):
    from skfsi.checks import ConvergenceError

    assert not issubclass(ConvergenceError, ArithmeticError)
    assert issubclass(ConvergenceError, RuntimeError)

    def diverge(args):
        raise ConvergenceError("load control, step 3", "Newton diverged", 0.5, [1.0, 10.0])

    _fake_command(monkeypatch, diverge)
    code, out, err = run(capsys, "fake")
    assert code == 2 and err.startswith("skfsi: error: load control, step 3: Newton diverged")

    def bug(args):
        return 1 / 0

    _fake_command(monkeypatch, bug)
    with pytest.raises(ZeroDivisionError):  # a real bug shows as a bug
        main(["fake"])


@pytest.mark.parametrize(
    ("argv", "start"),
    [
        (["theory", "--plot", "/nonexistent/dir/x.png"], "argument --plot: directory"),
        (["theory", "--plot", "x.nosuchformat"], "argument --plot: 'x.nosuchformat': the suffix"),
        (["drag", "--vtu", "/nonexistent/x.vtu"], "argument --vtu: directory"),
        (["drag", "--vtu", "x.txt"], "argument --vtu: 'x.txt': the suffix must be .vtu"),
        (["drag", "--plot", "/"], "argument --plot: '/'"),
        (["shell", "--plot", "/nonexistent/x.pdf"], "argument --plot: directory"),
    ],
)
def test_output_paths_are_checked_before_computing(monkeypatch, capsys, argv, start):
    def never(*a, **k):
        raise AssertionError("computed although the output path is bad")

    monkeypatch.setattr("skfsi.flow.drag", never)
    monkeypatch.setattr("skfsi.shell.shell_snap", never)
    monkeypatch.setattr("skfsi.theory.predict", never)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.splitlines() == [err.strip()] and err.startswith(f"skfsi: error: {start}"), err


def test_unwritable_output_keeps_the_result(monkeypatch, tmp_path, capsys):
    def full_disk(*a, **k):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("skfsi.plot.theory_chart", full_disk)
    code, out, err = run(capsys, "theory", "--json", "--plot", str(tmp_path / "t.png"))
    r = _strict(out)
    # the result is printed, the failed write is an error: exit status 1 (issue 17)
    assert code == 1 and "plot" not in r and r["Q_cr_ml_min"] > 0
    assert any("was not written" in w for w in r["warnings"])
    (line,) = [ln for ln in err.splitlines() if ln.startswith("skfsi: error:")]
    assert "the plot" in line and "No space left on device" in line
    # the report (no --json) too
    code, out, err = run(capsys, "theory", "--plot", str(tmp_path / "t.png"))
    assert code == 1 and "Q_cr_ml_min" in out and "was not written" in err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (
            ["drag", "--theta-deg", "180"],
            "theta = 180 deg is outside the allowed range (0, 90] deg",
        ),
        (["valve", "--theta-deg", "95"], "theta = 95 deg is outside the allowed range (0, 90] deg"),
        (["drag", "--delta", "0.999"], "delta = 0.999 is outside the allowed range (0, 0.95]"),
        (["valve", "--xi", "0.01"], "xi = 0.01 is outside the allowed range [0.1, 0.95]"),
        (["valve", "--xi", "0.999"], "xi = 0.999 is outside the allowed range [0.1, 0.95]"),
        (["valve", "--L", "1e300"], "L = 1e+300 Rc is outside the allowed range [2.5, 100] Rc"),
        (["valve", "--L", "inf"], "L must be finite"),
        (
            ["shell", "--elements", "100000"],
            "elements = 100000 is outside the allowed range [4, 400]",
        ),
        (["shell", "--R-over-h", "2e5"], "R/h = 200000 is outside the allowed range [5, 100000]"),
        (["shell", "--R-over-h", "1e5"], "elements = 1656 is outside the allowed range [4, 400]"),
        (["theory", "--Rc-mm", "1e300"], "Rc = 1e+300 mm is outside the allowed range"),
        (["theory", "--L-mm", "nan"], "L must be finite, got L = nan mm"),
        (["theory", "--L-mm", "100"], "L = 100 mm is the inner tube's length: --L-mm needs --xi"),
        (["theory", "--xi", "0.5", "--L-mm", "nan"], "L must be finite"),
        (["drag", "--h-rim", "1e-7"], "h_rim = 1e-07 is outside the allowed range [1e-05, 0.08]"),
        (["theory", "--prefactor", "1e300"], "prefactor = 1e+300 is outside the allowed range"),
    ],
)
def test_named_errors_in_the_users_units(capsys, argv, message):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert err.startswith(f"skfsi: error: {message}"), err


def test_shell_ratio_range_agrees_with_the_api(capsys):
    from skfsi import Shell
    from skfsi.limits import H_OVER_R_MAX, H_OVER_R_MIN

    # the closed ends of the one range are accepted by both, up to round-off
    for R_over_h in (1 / H_OVER_R_MIN, 1 / H_OVER_R_MAX):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # thick and not bistable: legal, but warned
            sh = Shell.from_lab(15.0, 15.0 / R_over_h, 60.0, 1.1)
        assert H_OVER_R_MIN <= sh.h_over_R <= H_OVER_R_MAX
    code, out, _ = run(capsys, "shell", "--json", "--R-over-h", "5", "--theta-deg", "60")
    assert code == 0 and _strict(out)["R_over_h"] == 5


def test_drag_to_1e5_reports_the_corrected_drag(capsys):
    """Issue 23's acceptance command, literally: ``gamma`` (the adjoint-corrected drag)
    within 1e-5 of 5.4030295 (the issue's converged value; 9.3e-6 measured, which the
    first mesh aimed at 0.7 rtol missed: 1.55e-5), and within its estimate (<= rtol) of
    the converged Gamma (5.4030304, flow_convergence.py: +1.55e-6 relative, estimate
    3.7e-6); the uncorrected drag and both estimates are there (+2.0e-5, estimate 2.8e-5;
    one mesh of 6140 dofs)."""
    code, out, _ = run(capsys, "drag", "--delta", "0.6", "--rtol", "1e-5", "--json")
    r = _strict(out)
    assert code == 0 and r["mesh"] == "graded"
    assert abs(r["gamma"] - 5.4030295) <= 1e-5
    true = abs(r["gamma"] / 5.4030304 - 1)
    assert true <= r["gamma_error_estimate"] <= 1e-5
    assert r["gamma_corrected"] == r["gamma"]
    true_u = abs(r["gamma_uncorrected"] / 5.4030304 - 1)
    assert true_u <= r["gamma_uncorrected_error_estimate"] and true_u > 5 * true


def test_h_rim_bounds_are_where_the_mesher_converges(capsys):
    """H_RIM_CONVERGED: Gamma of the delta = 0.6 disk within 0.1 % of the converged table."""
    from skfsi import theory
    from skfsi.limits import H_RIM_CONVERGED

    ref = theory.gamma_fe(0.6)
    for h in H_RIM_CONVERGED:
        code, out, err = run(capsys, "drag", "--json", "--h-rim", f"{h:g}")
        r = _strict(out)
        assert abs(r["gamma"] / ref - 1) < 1e-3 and r["warnings"] == []
    code, out, err = run(capsys, "drag", "--json", "--h-rim", "1e-5")
    r = _strict(out)
    assert abs(r["gamma"] / ref - 1) > 1e-3  # the warning is deserved
    assert any(w.startswith("h_rim = 1e-05 is outside") for w in r["warnings"])


def test_flow_size_estimate_matches_built_meshes():
    """limits.flow_mesh_size counts what the mesher builds (within 10 %), before building."""
    import math

    from skfsi.geometry import cap, obstacle_curve
    from skfsi.limits import flow_mesh_size
    from skfsi.mesh import InnerWall, MeshSpec, tube_mesh

    for delta, theta, h in ((0.6, None, 5e-4), (0.6, None, 1e-5), (0.95, 89.0, 5e-4)):
        curve = obstacle_curve(delta, None if theta is None else math.radians(theta))
        spec = MeshSpec(h_rim=h)
        tri, dofs = flow_mesh_size(delta, curve.length, spec)
        mesh = tube_mesh(curve, spec).mesh
        assert tri == pytest.approx(mesh.t.shape[1], rel=0.1)
        assert dofs == pytest.approx(9 * mesh.p.shape[1], rel=0.1)
    for xi, L in ((0.76, 10.0), (0.95, 30.0), (0.2, 5.0)):
        th = math.radians(53)
        R = xi / math.sin(th)
        depth = R * (1 - math.cos(th))
        spec = MeshSpec()
        tri, dofs = flow_mesh_size(xi, R * th, spec, L, 2 * depth)
        mesh = tube_mesh(cap(R, th), spec, InnerWall(xi, depth, depth + L)).mesh
        assert tri == pytest.approx(mesh.t.shape[1], rel=0.1)
    # a tube 1e300 long is estimated (closed form, no loop) and refused
    assert flow_mesh_size(0.76, 1.0, MeshSpec(), 1e300)[1] > 1e290


def test_flow_size_limit_refuses_before_meshing(monkeypatch):
    import math

    from skfsi import limits
    from skfsi.flow import valve

    def never(*a, **k):
        raise AssertionError("meshed although too large")

    monkeypatch.setattr("skfsi.flow.domain.tube_mesh", never)
    monkeypatch.setattr(limits, "FLOW_DOFS_MAX", 1000)
    with pytest.raises(ValueError, match=r"^L = 10, h_rim = 0.0005 .*FLOW_DOFS_MAX"):
        valve(0.76, math.radians(53), 10.0)


def test_valve_entrance_warning(capsys):
    code, out, err = run(capsys, "valve", "--json", "--xi", "0.2", "--L", "5")
    r = _strict(out)
    assert code == 0
    # the single tube's jump is dominated by the part that does not grow with L
    assert abs(r["S_bar"] / r["S_bar_theory"] - 1) > 0.1
    assert any("does not grow with L" in w for w in r["warnings"])


# --- output readable (issue 7, section 3) ----------------------------------------------


@pytest.mark.parametrize("command", ["theory", "shell", "drag", "valve"])
def test_report_and_help_document_every_output(capsys, command):
    from skfsi.cli import COMMANDS, build_parser, print_report

    code, out, _ = run(capsys, command, "--json")
    result = _strict(out)
    keys = set(result) - {"warnings"}
    (entry,) = [e for e in COMMANDS if e.name == command]
    documented = {k for k, _, _ in entry.output_list()}
    assert keys <= documented, keys - documented
    with pytest.raises(SystemExit):
        build_parser().parse_args([command, "--help"])
    helptext = capsys.readouterr().out
    assert "see docs" not in helptext
    for key in keys:
        assert f"\n  {key} " in helptext
    # the report: one line per quantity with its meaning; no 16-digit round-off. The FE
    # commands' report is printed from the JSON run's result (main prints the same).
    if command in ("theory", "shell"):
        code, out, _ = run(capsys, command)
    else:
        print_report(f"{command}: {entry.help}", result, entry.output_list())
        out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert lines[0].startswith(f"skfsi {command}: ")
    meanings = {k: m for k, _, m in entry.output_list()}
    for key in keys:
        (line,) = [ln for ln in lines[1:] if ln.split()[0] == key]
        assert line.endswith(meanings[key])
    assert "99999" not in out and "00000" not in out


def test_theory_report_has_units(capsys):
    code, out, _ = run(capsys, "theory")
    line = [ln for ln in out.splitlines() if ln.split()[0] == "Q_cr_ml_min"][0]
    assert line.split()[1:3] == ["148.9", "mL/min"]
    assert [ln for ln in out.splitlines() if ln.split()[0] == "delta"][0].split()[1] == "0.6"
    assert [ln for ln in out.splitlines() if ln.split()[0] == "snaps"][0].split()[1] == "no"


def test_shell_R_changes_the_si_outputs(capsys):
    a = _strict(run(capsys, "shell", "--json", "--R-mm", "15")[1])
    b = _strict(run(capsys, "shell", "--json", "--R-mm", "30")[1])
    # the same dimensionless solve scaled by R: exact up to round-off
    assert b["w_s_mm"] == pytest.approx(2 * a["w_s_mm"], rel=1e-12)
    assert b["h_mm"] == pytest.approx(2 * a["h_mm"], rel=1e-12)
    assert b["dp_s_Pa"] == pytest.approx(a["dp_s_Pa"], rel=1e-12)  # depends on E and R/h only
    assert a["w_s_mm"] == pytest.approx(a["w_s_over_R"] * 15, rel=1e-12)


def test_theory_does_not_import_the_fe_stack():
    code = (
        "import sys; from skfsi.cli import main; main(['theory', '--json']); "
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'skfem', 'numba', 'matplotlib'})"
        ", 'scipy.interpolate' in sys.modules)"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.strip().splitlines()[-1] == "[] False"


def test_flow_scenarios_check_their_arguments():
    import math

    from skfsi.flow import drag, valve

    with pytest.raises(ValueError, match="^spec must be a skfsi.mesh.GradedSpec or MeshSpec, got"):
        drag(0.6, None, "fine")
    with pytest.raises(ValueError, match="^spec must be"):
        valve(0.76, math.radians(53), 10.0, 0.001)
    with pytest.raises(ValueError, match=r"^delta = 0.97 is outside the allowed range \(0, 0.95\]"):
        drag(0.97)


def test_gap_flag_needs_xi_and_a_lip_outside_the_shell(capsys):
    code, _, err = run(capsys, "theory", "--gap-mm", "5")
    assert code == 2 and err.startswith("skfsi: error: gap = 5 mm") and "--xi" in err
    # Fig. 1c shell, xi = delta: the lip must be at least GAP_MIN Rc = 0.125 mm from the rim
    code, _, err = run(capsys, "theory", "--xi", "0.6", "--gap-mm", "0.1")
    assert code == 2
    assert err.startswith("skfsi: error: gap = 0.1 mm is outside the allowed range (0.125, 375] mm")
    code, out, _ = run(capsys, "theory", "--json", "--xi", "0.6", "--gap-mm", "40")
    assert code == 0


@pytest.mark.slow
def test_an_unsealed_loop_says_which_seat_would_seal_it_and_reports_no_jump(capsys):
    """The paper's theta = 53 deg valve shell on a 0.5 mm lip (issue 22's acceptance): no
    sealed branch, one note naming the seat that would seal it, and S null as what it is
    (no jump without a seal), not a NaN announced as "not a finite number"."""
    shell = ["--R-mm", "22.5", "--h-mm", "0.267", "--theta-deg", "53"]
    valve = ["--delta", "0.76", "--xi", "0.76", "--lip-mm", "0.5"]
    code, out, err = run(capsys, "loop", *shell, *valve, "--json")
    r = json.loads(out)
    assert code == 0 and "sealed" not in r["branch"]
    assert r["S_Pa_per_m"] is None and r["S_bar"] is None
    assert "not a finite number" not in err + out
    seat = [n for n in r["notes"] if "would seal" in n or "seals with" in n]
    assert len(seat) == 1 and "delta > xi" in seat[0]
