"""The scene's schema (skfsi.schema): one table behind the dataclasses, the flags, the grid
columns and the JSON keys; derived inputs (delta solves Rc, R/h solves h)."""

from __future__ import annotations

import dataclasses
import glob
import json
import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

import skfsi
from skfsi import result, schema
from skfsi.checks import SkfsiWarning
from skfsi.cli import main
from skfsi.scene import Channel, Flow, Fluid, InnerTube, Scene, Shell, resolve_lab
from skfsi.sweep.grid import case_key, make_cases, read_grid

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RECORDS = sorted(
    glob.glob(os.path.join(ROOT, "validation", "results", "sweeps", "*", "records", "*.json"))
)


def test_the_table_is_the_dataclasses_fields():
    """Every attribute of the scene's dataclasses is a field of the table, and back."""
    classes = {
        "shell": Shell,
        "channel": Channel,
        "fluid": Fluid,
        "flow": Flow,
        "inner_tube": InnerTube,
    }
    for part, cls in classes.items():
        table = [f.name for f in schema.FIELDS if f.part == part]
        assert [f.name for f in dataclasses.fields(cls)] == table, part
    assert schema.SI_NAMES == tuple(skfsi.fig1c_scene().to_si())
    # every column is a flag of skfsi theory and of skfsi snap (and a grid column)
    from skfsi.cli import build_parser

    parser = build_parser()
    for cmd in ("theory", "snap"):
        args = parser.parse_args([cmd])
        for c in schema.COLUMNS:
            assert hasattr(args, c.flag.replace("-", "_")), (cmd, c.flag)


@pytest.mark.skipif(not RECORDS, reason="no committed sweep records")
def test_committed_records_rebuild_their_scenes_and_keys_from_their_inputs():
    """The schema converts lab inputs to the same SI floats as the code that wrote the
    records (bit for bit): resuming the validation sweeps recomputes nothing."""
    rebuilt = 0
    for path in RECORDS:
        with open(path) as f:
            rec = json.load(f)
        (case,), _ = make_cases(
            [(rec["inputs"], path)],
            [rec["level"]],
            rec["settings"],
            rec["version"],
            rec.get("task"),
        )
        for k, v in rec["scene"].items():
            assert case.si[k] == v, (path, k)  # exact
        if rec["scene"]["Ri"] is None:  # (inner-tube records predate the hashed gap)
            assert case.key == rec["key"], path
            rebuilt += 1
    assert rebuilt >= 300


def test_delta_solves_Rc_and_R_over_h_solves_h():
    lab, scene = resolve_lab({"theta-deg": 45.0, "delta": 0.6})
    assert scene.delta == pytest.approx(0.6, rel=1e-15)
    assert scene.channel.Rc == pytest.approx(0.015 * math.sin(math.radians(45)) / 0.6, rel=1e-15)
    assert lab["Rc-mm"] == pytest.approx(scene.channel.Rc * 1e3, rel=1e-15)  # the solved one
    assert lab["delta"] == 0.6 and lab["R-over-h"] is None
    s = Scene.from_lab(R_over_h=50.0, theta_deg=60.0, delta=0.7)
    assert s.shell.h == pytest.approx(0.015 / 50.0, rel=1e-15)
    # the derived input and the field it solves cannot both be given
    with pytest.raises(
        ValueError, match=r"^delta = 0.6 and Rc = 10 mm are both given \(delta, Rc-mm\)"
    ):
        Scene.from_lab(delta=0.6, Rc_mm=10.0)
    with pytest.raises(ValueError, match=r"^R/h = 50 and h = 0.2 mm are both given"):
        Scene.from_lab(R_over_h=50.0, h_mm=0.2)
    # their ranges, in their units
    with pytest.raises(ValueError, match=r"^delta = 1.2 is outside the allowed range \(0, 1\)"):
        Scene.from_lab(delta=1.2)
    with pytest.raises(ValueError, match=r"^R/h = 2 is outside the allowed range \[5, 100000\]"):
        Scene.from_lab(R_over_h=2.0)


def test_checks_speak_the_units_they_were_given_in():
    with pytest.raises(
        ValueError, match=r"^theta = 200 deg is outside the allowed range \(0, 180\) deg"
    ):
        Scene.from_lab(theta_deg=200.0)
    with pytest.raises(
        ValueError, match=r"^theta = 4 rad is outside the allowed range \(0, pi\) rad"
    ):
        Shell(R=0.015, h=2e-4, theta=4.0, E=1e6)
    with pytest.raises(
        ValueError, match=r"^s_c = 40 deg is outside the allowed range \[0, theta = 30\) deg"
    ):
        Scene.from_lab(sc_deg=40.0)
    with pytest.raises(ValueError, match=r"^R = -1 mm is outside the allowed range \(0, inf\) mm"):
        Scene.from_lab(R_mm=-1.0)
    with pytest.raises(ValueError, match=r"^length = -1 m is outside"):  # SI: the keyword
        InnerTube(Ri=0.005, length=-1.0)
    with pytest.raises(ValueError, match=r"^L = -1 mm is outside"):  # lab: the flag's symbol
        Scene.from_lab(xi=0.5, L_mm=-1.0)
    with pytest.raises(ValueError, match=r"^colour: unknown column"):
        Scene.from_lab(colour=1.0)


def test_to_si_and_from_si_round_trip():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkfsiWarning)
        for scene in (
            skfsi.fig1c_scene(),
            Scene.from_lab(xi=0.5),  # the default gap is resolved into to_si
            Scene.from_lab(xi=0.5, L_mm=80.0, gap_mm=6.0, theta_deg=40.0, delta=0.7),
        ):
            si = scene.to_si()
            assert Scene.from_si(si).to_si() == si
            assert Scene.from_si(si).delta == scene.delta
    assert Scene.from_lab(xi=0.5).to_si()["gap"] is not None
    with pytest.raises(ValueError, match=r"^Rc: missing"):
        Scene.from_si({k: v for k, v in skfsi.fig1c_scene().to_si().items() if k != "Rc"})
    with pytest.raises(ValueError, match=r"^colour: not a scene field"):
        Scene.from_si({**skfsi.fig1c_scene().to_si(), "colour": 1.0})
    # records written before the gap existed have no "gap": still a scene
    old = {k: v for k, v in skfsi.fig1c_scene().to_si().items() if k != "gap"}
    assert Scene.from_si(old) == skfsi.fig1c_scene()


def test_cli_delta_flag(capsys):
    assert main(["theory", "--theta-deg", "45", "--delta", "0.6", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["delta"] == pytest.approx(0.6, rel=1e-15)
    assert main(["theory", "--delta", "0.6", "--Rc-mm", "10"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("skfsi: error: delta = 0.6 and Rc = 10 mm are both given (delta, Rc-mm)")


def test_grid_with_a_derived_column(tmp_path):
    """theta 25-60 at delta 0.6: the user no longer computes Rc per row."""
    grid = tmp_path / "grid.csv"
    grid.write_text("theta-deg,delta\n25,0.6\n40,0.6\n60,0.6\n")
    cases, _ = make_cases(read_grid(grid), [0], {})
    for c, theta in zip(cases, (25, 40, 60), strict=True):
        assert c.si["R"] * math.sin(c.si["theta"]) / c.si["Rc"] == pytest.approx(0.6, rel=1e-15)
        assert c.inputs["theta-deg"] == theta and c.inputs["delta"] == 0.6
        assert c.inputs["Rc-mm"] == pytest.approx(c.si["Rc"] * 1e3, rel=1e-15)
    # the same scene given by Rc is the same case (the key hashes the SI scene)
    rc = cases[0].inputs["Rc-mm"]
    (same,), _ = make_cases([({"theta-deg": 25.0, "Rc-mm": rc}, "row")], [0], {})
    assert same.key == case_key(cases[0].si, 0, {}, cases[0].version)
    bad = tmp_path / "bad.csv"
    bad.write_text("theta-deg,delta,Rc-mm\n25,0.6,12\n")
    with pytest.raises(ValueError, match=r"are both given \(delta, Rc-mm\).*\(bad.csv line 2\)"):
        make_cases(read_grid(bad), [0], {})


def test_the_sweep_does_not_import_the_command_line():
    code = (
        "import sys, skfsi.sweep, skfsi.sweep.grid, skfsi.sweep.worker;"
        "from skfsi.sweep.grid import make_cases;"
        "make_cases([({'theta-deg': 40.0}, 'row')], [0], {});"
        "sys.exit('skfsi.cli' in sys.modules)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_results_table_has_each_column_once_and_the_derived_ones(tmp_path):
    import csv

    from skfsi.sweep import sweep

    grid = tmp_path / "grid.csv"
    grid.write_text("theta-deg,Rc-mm\n25,12.5\n40,14\n")
    r = sweep(grid, [0], tmp_path / "d", workers=0, progress=False)
    with open(r["results_csv"], newline="") as f:
        header = next(csv.reader(f))
        f.seek(0)
        rows = list(csv.DictReader(f))
    assert len(header) == len(set(header))  # nu, mu, rho once (lab and SI are one)
    assert {"delta", "R-over-h", "nu", "mu", "rho", "R", "Rc"} <= set(header)
    for row in rows:
        theta, rc = math.radians(float(row["theta-deg"])), float(row["Rc-mm"])
        assert float(row["delta"]) == pytest.approx(15.0 * math.sin(theta) / rc, rel=1e-14)
        assert float(row["R-over-h"]) == pytest.approx(15.0 / 0.23, rel=1e-14)


def test_result_metadata_gives_as_dict_the_epilog_and_the_report(capsys):
    from skfsi.cli import epilog, print_report

    @dataclasses.dataclass(frozen=True)
    class R(result.Result):
        Q_cr: float = result.quantity("m^3/s", "critical flow rate")
        path: tuple = ()  # not an output
        snaps: bool = result.quantity("", "whether it snaps", default=False)

    assert result.outputs(R) == (
        result.Output("Q_cr", "m^3/s", "critical flow rate"),
        result.Output("snaps", "", "whether it snaps"),
    )
    r = R(Q_cr=1.5e-6, path=(1, 2), snaps=True)
    assert r.as_dict() == {"Q_cr": 1.5e-6, "snaps": True}
    text = epilog(result.outputs(R))
    assert "\n  Q_cr   [m^3/s] critical flow rate\n" in text
    print_report("x: y", r.as_dict(), result.outputs(R))
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["Q_cr", "1.5e-06", "m^3/s", "critical", "flow", "rate"]
    assert lines[2].split()[:2] == ["snaps", "yes"]


def test_a_result_renames_derives_leaves_out_and_holds_parts():
    """A key other than the attribute's, an output property after the fields, an
    optional output left out where None, a part's outputs in its place, arrays as lists."""

    @dataclasses.dataclass(frozen=True)
    class Inner(result.Result):
        n: int = result.quantity("", "wave number", key="koiter_n")
        w: np.ndarray = result.quantity("m", "deflections")

        @result.output("m", "largest deflection", key="w_max")
        def _w_max(self) -> float:
            return self.w.max()

    @dataclasses.dataclass(frozen=True)
    class Outer(result.Result):
        Q: float = result.quantity("m^3/s", "flow rate")
        inner: Inner = result.part(Inner)
        xi: float | None = result.quantity("", "radius ratio", optional=True)

    keys = [o.key for o in result.outputs(Outer)]
    assert keys == ["Q", "koiter_n", "w", "w_max", "xi"]
    d = Outer(2.0, Inner(3, np.array([1.0, 4.0])), None).as_dict()
    assert d == {"Q": 2.0, "koiter_n": 3, "w": [1.0, 4.0], "w_max": 4.0}
    assert type(d["w"]) is list and type(d["w_max"]) is float
    assert Outer(2.0, Inner(3, np.zeros(1)), 0.5).as_dict()["xi"] == 0.5


def test_snap_documents_every_key_and_each_level_s_from_threshold_metadata(capsys):
    from skfsi.cli import COMMANDS
    from skfsi.coupling import Threshold

    assert main(["snap", "--level", "0", "1", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    (snap,) = [c for c in COMMANDS if c.name == "snap"]
    documented = {o.key for o in snap.output_list()}
    assert set(r) - {"warnings"} <= documented
    per_level = {k.removeprefix("levels.L.") for k in documented if k.startswith("levels.L.")}
    assert per_level == {o.key for o in result.outputs(Threshold)} | {"snaps_at_Q"}
    for lv in ("0", "1"):
        assert set(r["levels"][lv]) == per_level
