"""The skfsi command: JSON interface, flags and one-line errors."""

import json
import subprocess
import sys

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
        "25",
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
    assert r["delta"] == pytest.approx(22.5 * 0.79864 / 25, rel=1e-4)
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
