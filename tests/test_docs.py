"""What the README and the documentation pages claim about the package, checked against it.

The site itself is built by ``python -m sphinx -W -b html docs docs/_build`` (in
``.ci/run``); these tests hold the pages' examples to what the code does: the Python
snippets of the README and of the Python API page print the numbers their comments
quote, the grid files of the sweeps page are valid grids of the stated size, and its
Python snippet runs.
"""

import re
import shutil
from pathlib import Path

import pytest

from skfsi.sweep import records

ROOT = Path(__file__).resolve().parents[1]
GUIDE = ROOT / "docs" / "guide"
NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.(\d+))?(?:e([-+]?\d+))?")


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


def test_the_python_snippets_print_what_their_comments_say():
    """README's snippet, then the Python API page's, in one namespace (the page goes on
    from the README's scene). Each ``print(a, b, ...)  # x, y, ...`` prints x, y, ... to
    the digits quoted, or within 2e-3 (the coupled threshold's error)."""
    code = python_blocks(ROOT / "README.md") + python_blocks(GUIDE / "python.md")
    printed = []
    namespace = {"print": lambda *args: printed.append(args)}
    exec(compile("\n".join(code), "README.md", "exec"), namespace)
    comments = [
        line.split("#", 1)[1] for block in code for line in block.splitlines()
        if line.startswith("print(")
    ]  # fmt: skip
    assert len(printed) == len(comments) == 4
    for args, comment in zip(printed, comments, strict=True):
        quoted = NUMBER.finditer(comment)
        for value in args:
            if isinstance(value, bool):
                assert str(value) in comment
                continue
            m = next(quoted)
            decimals = len(m[1] or "") - int(m[2] or 0)
            tol = max(0.5 * 10.0**-decimals, 2e-3 * abs(value))
            assert float(m[0]) == pytest.approx(value, abs=tol), comment


def test_the_sweeps_page_grids_are_valid(tmp_path):
    csv_cases = records(GUIDE / "grid.csv", levels=[0], out=tmp_path)
    assert len(csv_cases) == 3
    assert [c.inputs["theta-deg"] for c, _ in csv_cases] == [25.0, 35.0, 45.0]
    assert csv_cases[2][0].inputs["h-mm"] == 0.23  # the empty cell: the default
    toml_cases = records(GUIDE / "grid.toml", levels=[0, 1], out=tmp_path)
    page = (GUIDE / "sweeps.md").read_text()
    m = re.search(r"This file is (\d+) scenes; `--level 0 1` makes them (\d+) cases", page)
    scenes, cases = m.groups()
    assert len(toml_cases) == int(cases) == 2 * int(scenes) == 14
    assert {c.inputs["Q-ml-min"] for c, _ in toml_cases} == {50.0}  # [defaults]


def test_the_sweeps_page_python_snippet_runs(tmp_path, monkeypatch, capsys):
    page = (GUIDE / "sweeps.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", page, re.S)
    shutil.copy(GUIDE / "grid.csv", tmp_path)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "sweeps.md", "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in lines] == [
        [t, lv] for t in ("25.0", "35.0", "45.0") for lv in ("0", "1")
    ]


def test_the_quick_start_table_is_what_skfsi_snap_prints(capsys):
    """README's quick-start output, every number but the seconds, as `skfsi snap` prints it
    (the plot's path aside): the README is what a newcomer checks first."""
    from skfsi.cli import main

    readme = (ROOT / "README.md").read_text()
    block = readme.split("skfsi snap: snapping threshold", 1)[1].split("```", 1)[0]
    assert main(["snap"]) == 0
    printed = capsys.readouterr().out.split("skfsi snap: snapping threshold", 1)[1]

    def rows(text):
        out = []
        for line in text.splitlines():
            f = line.split()
            if f and f[0] in ("delta", "h_over_R", "theta_deg", "Q_ml_min", "cauchy"):
                out.append(f[:2])
            elif f and f[0] in "0123":
                out.append(f[:4])  # level, Q_cr, C_Y^cr, w_cr/R: not the seconds
        return out

    assert rows(block) == rows(printed) and len(rows(block)) == 9


def test_the_readme_quotes_the_harmonic_map_as_its_csv_has_it():
    """README's margins of the non-axisymmetric modes (validation/harmonic_map.py's CSV)."""
    import csv

    rows = list(csv.DictReader((ROOT / "validation/results/harmonic_map.csv").open()))
    crossed = [r for r in rows if r["margin_3"] and float(r["margin_3"]) < 1.0]
    band = [float(r["margin_3"]) for r in crossed if 9.5 < float(r["lambda_shallow"]) < 10.7]
    hemi = [float(r["margin_3"]) for r in crossed if float(r["theta_deg"]) == 90.0]
    text = " ".join((ROOT / "README.md").read_text().split())
    m = re.search(r"at level 3 at ([\d.]+)-([\d.]+) of the threshold for the shells of lambda "
                  r"9\.6-10\.6 and down to ([\d.]+)-([\d.]+) for hemispheres", text)  # fmt: skip
    assert m, "the README's sentence on the harmonic map changed: update this test"
    quoted = [float(x) for x in m.groups()]
    assert quoted == [round(min(band), 2), round(max(band), 2), round(min(hemi), 2),
                      round(max(hemi), 2)]  # fmt: skip


def test_the_api_page_lists_every_module_and_the_configuration_reads_it():
    """docs/api.rst names every module of the package but the numba kernels and the entry
    points (a module missing broke the site's build once: skfsi.reports), and docs/conf.py's
    module tables are read from it (one list)."""
    import pkgutil

    import skfsi

    api = re.findall(r"^   (skfsi[\w.]*)$", (ROOT / "docs" / "api.rst").read_text(), re.M)
    modules = {m.name for m in pkgutil.walk_packages(skfsi.__path__, "skfsi.")} | {"skfsi"}
    unlisted = {m for m in modules if m.endswith((".kernels", "__main__", "._numba"))}
    # the package's function march has its module's name: its submodules are listed
    unlisted.add("skfsi.numerics")
    assert sorted(modules - unlisted) == sorted(api)
    # (conf.py imports sphinx, which the test extras do not hold: read, not run)
    conf = (ROOT / "docs" / "conf.py").read_text()
    assert 'API_MODULES, IMPLEMENTATION_MODULES = _autosummary_blocks("api.rst")' in conf
    assert not re.findall(r'"skfsi\.(?!css")[\w.]+"', conf)  # no second list of modules


