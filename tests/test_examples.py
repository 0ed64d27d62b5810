"""The numbered teaching examples: the numbers their ``main()`` returns, and the script.

Each example (``examples/NN_name.py``, not a package) is imported by its path and its
``main(plot=FILE)`` called, as scikit-fem tests its examples; ``main`` prints the report
a student sees and returns its numbers. Every number of the report but the wall times is
pinned, with a tolerance that follows from its error:

* discretisation errors, measured against finer references (a finer flow mesh, more
  shell elements, ``validation/results/coupling_convergence.csv``), times 2-10, so that
  another machine's mesh or round-off (sparse LU differs at 1e-10) passes and a change
  of the method fails;
* closed forms and table look-ups: the precision the report prints;
* dof counts of the graded meshes: 5 % (they follow the size field; Delaunay ties and
  smoothing may place a few points differently on another machine).

One example also runs as a student runs it, ``python examples/NN_name.py --plot FILE`` in
a new interpreter, in an empty temporary working directory; the figures go to the
temporary directory (nothing is written into the tree).
"""

import importlib.util
import math
import os
import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import skfsi

EXAMPLES = Path(__file__).parents[1] / "examples"
TESTED = (
    "01_stokes_disk_in_pipe.py",
    "02_shell_snapping_under_pressure.py",
    "03_one_way_coupling.py",
    "04_two_way_coupled_threshold.py",
)
#: The longest an example may be, its derivation (the comment cells) included.
MAX_LINES = 110
NUMBER = re.compile(r"(?<![\w.])\d+(?:\.(\d+))?(?:e([-+]?\d+))?")


def run(name: str, tmp_path: Path, capsys) -> tuple[dict, str]:
    """Import ``examples/name`` by path and run ``main(plot=...)``: (its numbers, its report)."""
    spec = importlib.util.spec_from_file_location(f"skfsi_example_{name[:2]}", EXAMPLES / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    import matplotlib.pyplot as plt

    png = tmp_path / "figure.png"
    try:
        with warnings.catch_warnings():
            # the examples' scenes are inside every model's range
            warnings.simplefilter("error", skfsi.SkfsiWarning)
            values = module.main(plot=str(png))
    finally:
        plt.close("all")
    assert png.stat().st_size > 10_000  # the figure was drawn
    return values, capsys.readouterr().out


def quoted(name: str, value: float, rel: float = 0.0) -> bool:
    """``value`` is a number the gallery's index (``examples/README.rst``) quotes for the
    example ``name``: equal to the digits quoted, or within ``rel`` (the value's error)."""
    text = (EXAMPLES / "README.rst").read_text()
    item = text.split(f"* ``{name}``")[1].split("\n* ")[0]
    for m in NUMBER.finditer(item):
        decimals = len(m[1] or "") - int(m[2] or 0)
        if abs(float(m[0]) - abs(value)) <= max(0.5 * 10.0**-decimals, rel * abs(value)):
            return True
    return False


def test_every_example_is_pinned_and_short():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(TESTED)
    for name in TESTED:
        assert len((EXAMPLES / name).read_text().splitlines()) <= MAX_LINES, name


@pytest.fixture(scope="module")
def numba_cache(tmp_path_factory) -> str:
    """The user's numba cache if set (CI sets one), else one per test module."""
    return os.environ.get("NUMBA_CACHE_DIR") or str(tmp_path_factory.mktemp("numba-cache"))


@pytest.mark.slow
def test_an_example_runs_as_a_script(tmp_path, numba_cache):
    """``python examples/02_....py --plot FILE``: the report on stdout, the figure, no warning."""
    here = str(Path(skfsi.__file__).resolve().parents[1])  # the skfsi under test
    path = os.pathsep.join(p for p in (here, os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "MPLBACKEND": "Agg", "NUMBA_CACHE_DIR": numba_cache}
    env.update(PYTHONPATH=path, PYTHONDONTWRITEBYTECODE="1")
    p = subprocess.run(
        [sys.executable, str(EXAMPLES / TESTED[1]), "--plot", "figure.png"],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    assert "SkfsiWarning" not in p.stderr
    assert sorted(f.name for f in tmp_path.iterdir()) == ["figure.png"]
    assert (tmp_path / "figure.png").stat().st_size > 10_000
    assert "prefactor c = dp_s/(theta dp_b) = 0.185" in p.stdout
    assert "load control failed: load control, step 10 of 10, lam = 1.10 lam_s" in p.stdout


def test_01_stokes_disk_in_pipe(tmp_path, capsys):
    out, report = run(TESTED[0], tmp_path, capsys)
    # delta: (table, series, series error %, default mesh's tolerance, flag, dofs)
    rows = {
        0.3: (1.905018, 1.903536, -0.08, 3e-4, "", 7504),
        0.6: (5.403039, 5.259572, -2.66, 1.5e-4, "> 1 %", 7485),
        0.9: (79.66009, 62.686949, -21.31, 8e-4, "> 10 %", 6960),
    }
    assert sorted(out["rows"]) == sorted(rows)
    for delta, (table, series, err, tol, flag, dofs) in rows.items():
        row = out["rows"][delta]
        # the default mesh's error, measured against the converged table (size 0.5 is within
        # 2e-6 of it): +6.5e-5, +8.2e-5, +2.1e-4 (the rosette mesher; were -1.4e-4, -1.1e-4,
        # -2.8e-4); at most twice what was once measured allowed
        assert row["gamma"] == pytest.approx(table, rel=tol)
        assert row["error"] == pytest.approx(row["gamma"] / table - 1, abs=1e-12)
        assert row["table"] == pytest.approx(table, abs=1e-6)  # the table: printed digits
        assert row["series"] == pytest.approx(series, abs=1e-6)  # the closed form: printed digits
        assert 100 * row["series_error"] == pytest.approx(err, abs=0.01)
        assert row["flag"] == flag
        assert row["dofs"] == pytest.approx(dofs, rel=0.05)
        assert f"{row['gamma']:15.6f}  {row['error']:+9.1e}" in report
    # halving the mesh size: below 1e-5 (measured +2.8e-6; the table's error bars 2e-6)
    fine = out["fine"]
    assert fine["gamma"] == pytest.approx(5.403039, rel=1e-5) and abs(fine["error"]) < 1e-5
    assert fine["dofs"] == pytest.approx(32235, rel=0.05)  # ~4x: the dofs grow like size^-2
    # the crossings, on the table's spline (interpolating it linearly instead moves them by
    # 0.002 and 0.006: that is the table's resolution, not this machine's)
    assert out["series_low"][0.01] == pytest.approx(0.496, abs=1e-3)
    assert out["series_low"][0.1] == pytest.approx(0.777, abs=1e-3)
    assert "the series is more than 10 % low for delta > 0.777" in report
    name = TESTED[0]
    for delta, (_, _, err, tol, _, _) in rows.items():
        assert quoted(name, out["rows"][delta]["error"], rel=tol) and quoted(name, err)
    assert quoted(name, out["fine"]["error"], rel=5.0)  # round-off of the table's last digit
    assert quoted(name, out["series_low"][0.01]) and quoted(name, out["series_low"][0.1])


def test_02_shell_snapping_under_pressure(tmp_path, capsys):
    out, report = run(TESTED[1], tmp_path, capsys)
    # the default 32 elements against 128: dp_s/dp_b 0.0970878530 vs 0.0970878424 (1.1e-7),
    # w/R 0.1447327 vs 0.1447337 (6.7e-6); allowed: 1e-6 and 5e-5
    for method in ("displacement control", "arc length"):
        assert out[method]["lam"] == pytest.approx(0.0970878424, rel=1e-6)
        assert out[method]["w"] == pytest.approx(0.1447337, rel=5e-5)
    # the cheaper, where it works: 8 path points against 50
    assert out["displacement control"]["points"] < out["arc length"]["points"]
    # both maxima are refined to round-off (regula falsi to 1e-8 in w; lam is flat there)
    assert out["d_lam"] < 1e-10 and out["d_w"] < 1e-8
    assert out["dp_s"] == pytest.approx(33.479, abs=1e-3)  # lam_s (1e-6) times dp_b, 3 decimals
    assert out["c"] == pytest.approx(0.18542, abs=1e-5)
    # load control: 1.1 lam_s in 10 steps fails at the 10th, its last load is 0.99 lam_s
    assert out["failed_at"] == "load control, step 10 of 10"
    assert out["failed_lam"] == pytest.approx(1.1, abs=5e-3)
    assert out["last_lam"] == pytest.approx(0.99, abs=5e-3)
    assert out["last_w"] == pytest.approx(0.136847, rel=1e-4)
    (lam1, e1), (lam99, e99), (lam100, e100) = out["eigenvalues"].items()
    assert lam99 == out["last_lam"] and lam100 == 1.0
    assert e1 > e99 > 0 and abs(e100) < 1e-6 * e1  # stable before, singular at the maximum
    # near a fold lam_min ~ sqrt(1 - lam/lam_s): 0.1124 measured, 0.1132 by the law
    assert e99 / e1 == pytest.approx(math.sqrt((1 - lam99) / (1 - lam1)), rel=0.1)
    assert "load control failed: load control, step 10 of 10, lam = 1.10 lam_s" in report
    name = TESTED[1]
    lam, w = out["displacement control"]["lam"], out["displacement control"]["w"]
    assert quoted(name, lam, rel=1e-6) and quoted(name, w, rel=5e-5)
    assert quoted(name, out["dp_s"], rel=1e-6) and quoted(name, out["c"], rel=1e-6)


def test_03_one_way_coupling(tmp_path, capsys):
    out, report = run(TESTED[2], tmp_path, capsys)
    # the rigid cap's drag: default mesh 5.45736, mesh size 0.5 5.45798 (1.1e-4)
    assert out["dofs"] == pytest.approx(8403, rel=0.05)  # the rosette mesher (issue 15)
    assert out["gamma_cap"] == pytest.approx(5.45798, rel=3e-4)
    assert out["gamma_disk"] == pytest.approx(5.4030, abs=1e-4)
    assert out["c_y"] == pytest.approx(0.0856, abs=1e-4)
    assert out["d_c_y"] == pytest.approx(0.0275, abs=1e-4)
    # references on the flow mesh of size 0.5 (shell elements x2 change them by < 1e-5):
    # 133.021, 121.855, 114.976 mL/min; the default mesh is 1.1e-4 - 1.7e-4 above them
    refs = {
        "closed form": (148.89, 1e-4, 1.52),
        "uniform": (133.021, 1e-3, 1.03),
        "pressure": (121.855, 1e-3, 0.68),
        "pressure + shear": (114.976, 1e-3, 0.47),
    }
    assert list(out["Q_cr"]) == list(refs)
    for key, (ref, rel, sigmas) in refs.items():
        q = out["Q_cr"][key]
        assert q == pytest.approx(ref, rel=rel, abs=0.05)  # and the print's 0.05
        assert out["sigmas"][key] == pytest.approx(sigmas, abs=0.06)
        assert f"Q_cr = {q:5.1f} mL/min  {out['sigmas'][key]:4.1f}" in report
    assert "level 0, closed form (eq. 3, c = 0.20)" in report
    name = TESTED[2]
    assert quoted(name, out["c_y"]) and quoted(name, out["d_c_y"])
    for key, (_, rel, sigmas) in refs.items():
        assert quoted(name, out["Q_cr"][key], rel=rel) and quoted(name, sigmas)


@pytest.mark.slow
def test_04_two_way_coupled_threshold(tmp_path, capsys):
    out, report = run(TESTED[3], tmp_path, capsys)
    assert out["delta"] == pytest.approx(0.6, abs=5e-4)
    assert out["R_over_h"] == pytest.approx(65.2, abs=0.05)
    assert out["cauchy"] == pytest.approx(0.0856, abs=1e-4)
    # the references and tolerances of tests/test_coupling.py (validation/
    # coupling_convergence.csv: the default mesh within 1.8e-4 of meshes refined twice);
    # w_cr/R: a maximum is flat, refining it to 1e-7 moves w by 7.5e-4 (3e-3 allowed);
    # level 1's is the shell's limit point (6.7e-6, the print's 5e-5)
    refs = {0: (148.89, 1e-4, None, 0), 1: (134.37, 2e-3, (0.14473, 1e-4), 0)}
    refs.update({2: (118.05, 2e-3, (0.13571, 4e-4), 1), 3: (111.68, 2e-3, (0.13674, 4e-4), 1)})
    solves = out["solves"]
    for lv, (q_ref, rel, w_ref, coupled) in refs.items():
        t = out["levels"][lv]
        assert t.Q_cr_ml_min == pytest.approx(q_ref, rel=rel, abs=0.05)
        assert t.cauchy_cr == pytest.approx(out["cauchy"] * t.Q_cr_ml_min / 100, rel=1e-9)
        if w_ref is None:
            assert t.w_cr_over_R is None
        else:
            assert t.w_cr_over_R == pytest.approx(w_ref[0], abs=w_ref[1])
        assert (4 <= solves[lv] <= 15) if coupled else solves[lv] == 0  # 5 shapes, 1-3 passes
        assert f"{t.Q_cr_ml_min:13.1f}  {t.cauchy_cr:.4f}" in report
    passes = out["passes"]  # one Stokes solve each, and the rigid cap's
    assert len(passes) == len(out["levels"][3].history)
    assert sum(passes) + 1 == solves[3] and max(passes) <= 3
    rho = out["rho"]
    assert 0 < rho[0] and rho[1] < 0.05  # under rim-displacement control (2e-3 - 7e-3)
    # omega = 0.5 multiplies the residual by 1 - 0.5 (1 - rho) ~ 0.5 per pass, so its
    # contraction bound (rho / (1 - rho) times the last step) ends a state only after more
    # passes than IQN-ILS's 1-2: 8 Stokes solves against 5 on Fig. 1c (before the bound
    # ended passes, 19 against 10)
    slow = out["slow"]
    assert slow.iterations > solves[3]
    assert slow.Q_cr_ml_min == pytest.approx(111.68, rel=2e-3, abs=0.05)
    assert 100 * out["gain"] == pytest.approx(20.3, abs=0.6)
    assert 100 * out["above_experiment"] == pytest.approx(11.7, abs=0.6)
    assert round(100 * out["uncertainty"]) == 32
    assert f"{slow.iterations} Stokes solves, Q_cr = {slow.Q_cr_ml_min:.1f} mL/min" in report
    name = TESTED[3]
    for lv, (_, rel, _, _) in refs.items():
        assert quoted(name, out["levels"][lv].Q_cr_ml_min, rel=rel)
    assert quoted(name, 100 * out["above_experiment"], rel=0.05)  # the 0.6 % of the test
    assert quoted(name, 100 * out["uncertainty"])
