"""validation/ovalised_map_coupled.py's CSV against the library (issue 21, 4)."""

import csv
import math
import warnings
from pathlib import Path

import pytest

from skfsi.coupling import predict_threshold
from skfsi.scene import Scene

CSV = Path(__file__).parents[1] / "validation" / "results" / "ovalised_map_coupled.csv"


def _row(level: int, theta_deg: float, R_over_h: float) -> dict:
    for r in csv.DictReader(CSV.open()):
        if (int(r["level"]), float(r["theta_deg"]), float(r["R_over_h"])) == (
            level,
            theta_deg,
            R_over_h,
        ):
            return r
    raise AssertionError(f"no row level {level}, theta {theta_deg}, R/h {R_over_h} in {CSV}")


@pytest.mark.slow
def test_the_map_row_is_what_the_library_gives():
    """The 60 deg, R/h 100 cap at level 3, delta 0.7 (its n = 3 bifurcation unstable,
    b < 0: the snap is the crossing): the CSV's real threshold, fold and their ratio are
    predict_threshold(axisymmetric=False)'s, to the coupling's tolerance (1e-4 on the
    fold, 1e-3 on the located crossing); the wave number and the end the same."""
    r = _row(3, 60.0, 100.0)
    R = 15.0
    lab = {"R-mm": R, "h-mm": R / 100.0, "theta-deg": 60.0, "E-MPa": 1.1, "nu": 0.5}
    lab["Rc-mm"] = R * math.sin(math.radians(60.0)) / 0.7
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        th = predict_threshold(Scene.from_lab(lab), 3, axisymmetric=False)
    assert th.snap_n == int(r["snap_n"]) and th.snap_end == r["snap_end"]
    assert th.axisymmetric_Q_cr_ml_min == pytest.approx(float(r["axisymmetric_Q_cr_ml_min"]),
                                                        rel=1e-4)  # fmt: skip
    assert th.Q_cr_ml_min == pytest.approx(float(r["Q_cr_ml_min"]), rel=1e-3)
    ratio = th.Q_cr_ml_min / th.axisymmetric_Q_cr_ml_min
    assert ratio == pytest.approx(float(r["snap_over_fold"]), rel=1e-3)
    assert ratio < 1.0


def test_the_readme_quotes_the_coupled_map_as_its_csv_has_it():
    """README's ranges of the real threshold over the fold at levels 2, 3 (the caps whose
    branch was followed, lambda 9-14 and 15-28) are the CSV's, rounded as quoted."""
    import re

    rows = [r for r in csv.DictReader(CSV.open()) if not r["snap_end"].startswith("failed")]
    readme = Path(__file__).parents[1] / "README.md"
    text = " ".join(readme.read_text().split())
    m = re.search(r"the ratio is ([\d.]+)-([\d.]+) at level 2 and ([\d.]+)-([\d.]+) at level 3 "
                  r"for lambda = 9\.6-13\.6, and ([\d.]+)-([\d.]+) and ([\d.]+)-([\d.]+) for "
                  r"lambda = 15\.6-27\.2", text)  # fmt: skip
    assert m, "the README's sentence on the coupled map changed: update this test"
    for (lo, hi), (level, band) in zip(
        zip(m.groups()[::2], m.groups()[1::2], strict=True),
        [(2, (9, 14)), (3, (9, 14)), (2, (15, 28)), (3, (15, 28))],
        strict=True,
    ):
        x = [
            float(r["snap_over_fold"])
            for r in rows
            if int(r["level"]) == level and band[0] < float(r["shallowness"]) < band[1]
        ]
        places = [len(q.split(".")[1]) for q in (lo, hi)]
        assert (float(lo), float(hi)) == (round(min(x), places[0]), round(max(x), places[1]))


def test_at_the_limit_points_the_response_moves_the_snap_by_the_load_it_adds_there():
    """The map's rows that end at a limit point with and without the flow's response to
    the m = n part: the snap's shift (flow_effect, against the held branch) is the load the
    response adds at the snap's w (snap_flow_shift; a maximum of lam(w): equal to second
    order, the held branch's fall from its maximum to that w, never larger: 3.7e-4 at a
    shift of 1.0e-2, 60 deg R/h 33 level 2) to the flow meshes' history (~5e-5; measured
    2e-6 to 4e-5 where the shift is below 1.3e-3); at the secondary bifurcations it is not
    (the bifurcation moves along the branch: -43 % at 90 deg, R/h 33, level 3, where 0.9 %
    is added at w)."""
    rows = [r for r in csv.DictReader(CSV.open()) if r.get("flow_effect")]
    limits = [r for r in rows if r["snap_end"] == r["held_snap_end"] == "limit point"]
    assert len(limits) >= 2
    for r in limits:
        effect, at_w = float(r["flow_effect"]), float(r["snap_flow_shift"])
        assert effect == pytest.approx(at_w, abs=1e-4 + 5.0 * at_w**2)
        assert effect < at_w + 1e-4
        q = float(r["Q_cr_ml_min"]) / float(r["held_Q_cr_ml_min"]) - 1.0
        assert q == pytest.approx(effect, rel=1e-9)
