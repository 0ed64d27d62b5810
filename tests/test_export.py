"""``skfsi snap --vtu DIR``: the deformed shell and the flow field at each level's
threshold, read back with meshio (skfsi.coupling.export)."""

from __future__ import annotations

import json
import os

import meshio
import numpy as np
import pytest

import skfsi
from skfsi.cli import main
from skfsi.coupling import predict_threshold
from skfsi.coupling.export import threshold_flow, write_threshold_vtu


@pytest.fixture(scope="module")
def level1():
    scene = skfsi.fig1c_scene()
    th = predict_threshold(scene, 1)
    return scene, th, threshold_flow(scene, th)


def test_the_file_holds_the_p2_flow_and_the_meridian_in_si(tmp_path, level1):
    scene, th, sol = level1
    path = str(tmp_path / "t.vtu")
    write_threshold_vtu(path, scene, th, sol)
    m = meshio.read(path)
    tri, line = m.cells_dict["triangle6"], m.cells_dict["line"]
    u, p = m.point_data["velocity"], m.point_data["pressure"]
    assert u.shape == (len(m.points), 3) and p.shape == (len(m.points),)
    # VTK's quadratic triangle: nodes 3, 4, 5 are the midpoints of edges 01, 12, 20
    P = m.points[tri]
    for k, (a, b) in enumerate(((0, 1), (1, 2), (2, 0))):
        assert np.allclose(P[:, 3 + k], 0.5 * (P[:, a] + P[:, b]), rtol=0, atol=1e-15)
    # the shell's meridian: the threshold's shape, m, as a polyline
    shell = np.unique(line)
    assert np.array_equal(m.points[shell, :2], th.shape.T)
    assert np.all(u[shell] == 0.0) and np.all(np.isnan(p[shell]))
    Rc, U = scene.channel.Rc, th.Umax_cr
    # the inlet: Poiseuille flow at the critical speed (P2 holds the parabola exactly)
    fluid = np.unique(tri)
    x = m.points[fluid, 0]
    inlet = fluid[np.isclose(x, x.min(), rtol=0, atol=1e-12 * Rc)]
    assert len(inlet) >= 5
    r_in = m.points[inlet, 1] / Rc
    assert np.allclose(u[inlet, 0], U * (1.0 - r_in**2), rtol=0, atol=1e-9 * U)
    assert np.allclose(u[inlet, 1], 0.0, atol=1e-9 * U)
    # every node (vertex and edge midpoint) carries the FE field there: evaluate the P2
    # solution at 200 of the midpoint nodes and at 200 vertices and compare
    # (away from the slit, whose two faces' nodes coincide and differ in pressure)
    _, first, counts = np.unique(m.points[fluid], axis=0, return_index=True, return_counts=True)
    single = fluid[first[counts == 1]]
    xs, rs = m.points[single, 0], m.points[single, 1] / Rc
    inside = (rs > 1e-6) & (rs < 1 - 1e-6) & (xs > x.min() + 1e-9) & (xs < x.max() - 1e-9)
    single = set(single[inside])  # and off the outer boundary, where probes may miss
    rng = np.random.default_rng(0)
    mids = rng.choice([k for k in np.unique(tri[:, 3:]) if k in single], 200)
    verts = rng.choice([k for k in np.unique(tri[:, :3]) if k in single], 200)
    for nodes in (mids, verts):
        pts = m.points[nodes, :2].T / Rc
        ux = sol.basis_u.split_bases()[0].probes(pts) @ sol.u[sol.basis_u.split_indices()[0]]
        assert np.allclose(u[nodes, 0], ux * U, rtol=1e-9, atol=1e-12 * U)
        pp = sol.basis_p.probes(pts) @ sol.p
        assert np.allclose(
            p[nodes], pp * scene.fluid.mu * U / Rc, rtol=1e-9, atol=1e-9 * abs(p[fluid]).max()
        )
    # the pressure rises upstream of the shell (the flow pushes it downstream)
    assert np.nanmean(p[inlet]) > 0.0 > np.nanmin(p) - np.nanmax(p)


def test_snap_vtu_writes_one_file_per_level_with_a_shape(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["snap", "--level", "0", "1", "--vtu", str(out), "--json"])
    r = json.loads(capsys.readouterr().out)
    assert code == 0
    assert r["vtu"] == [str(out / "snap-level1.vtu"), str(out / "snap-level1-shell3d.vtu")]
    assert any("level 0 (the closed form) has no shape" in w for w in r["warnings"])
    m = meshio.read(r["vtu"][0])
    assert {"velocity", "pressure"} <= set(m.point_data) and "line" in m.cells_dict
    # the shell in 3-D: quads on the reference cap (the sphere of radius R about (0, 0, -R),
    # z along the flow's x) with the displacement to the state at the threshold
    shell = meshio.read(r["vtu"][1])
    R = 15e-3  # the Fig. 1c shell
    P, d = shell.points, shell.point_data["displacement"]
    assert "quad" in shell.cells_dict and d.shape == P.shape
    assert np.abs(np.linalg.norm(P + [0.0, 0.0, R], axis=1) - R).max() < 1e-9 * R
    w_rim = d[np.argmin(P[:, 2]), 2]  # the rim's axial displacement, downstream
    assert w_rim / R == pytest.approx(r["levels"]["1"]["w_cr_over_R"], rel=1e-9)
    # a --vtu that is a file is refused before anything is computed
    (tmp_path / "f").write_text("")
    assert main(["snap", "--level", "1", "--vtu", str(tmp_path / "f")]) == 2
    assert "exists and is not a directory" in capsys.readouterr().err


def test_the_shell_carries_the_fluids_traction(tmp_path, level1):
    """On the shell's points: the traction of both faces in Pa (it was NaN pressure
    only); its axial part integrates, short of the rim's last element (the traction is
    singular at the sharp rim), to the axial force of the faces' own quadrature there."""
    import math

    from skfsi.flow import OBSTACLE_FACES

    scene, th, sol = level1
    path = str(tmp_path / "t.vtu")
    write_threshold_vtu(path, scene, th, sol)
    m = meshio.read(path)
    shell = np.unique(m.cells_dict["line"])
    fluid = np.unique(m.cells_dict["triangle6"])
    t = m.point_data["traction"]
    tn, tt = m.point_data["traction_normal"], m.point_data["traction_tangential"]
    assert np.all(np.isfinite(t[shell])) and np.all(t[shell, 2] == 0.0)
    assert np.all(np.isnan(t[fluid])) and np.all(np.isnan(tn[fluid]))
    assert np.allclose(np.hypot(tn[shell], tt[shell]), np.hypot(*t[shell, :2].T), rtol=1e-12)
    assert np.all(tn[shell] < 0.0)  # the flow pushes the whole cap downstream
    Rc, mu, U = scene.channel.Rc, scene.fluid.mu, th.Umax_cr
    P = m.points[shell, :2]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
    keep = s <= s[-9]  # the shape has 8 points per element: all but the last element
    f = t[shell, 0] * P[:, 1]
    fk, sk = f[keep], s[keep]
    D = 2 * math.pi * np.sum(0.5 * (fk[1:] + fk[:-1]) * np.diff(sk))  # the trapezoid rule
    # the same from each face's facet quadrature (sol.traction), over the same arclength
    s0 = sol.tube.curve.locate(P[[0, keep.sum() - 1]] / Rc)
    ref = 0.0
    for face in OBSTACLE_FACES:
        fb, t_p, t_v = sol._face_traction(face)
        x = np.asarray(fb.global_coordinates())
        on = (sol._arclength(x) >= s0[0]) & (sol._arclength(x) <= s0[1])
        ref += 2 * math.pi * np.sum(((t_p + t_v)[0] * x[1] * fb.dx)[on])
    ref *= mu * U * Rc
    assert D == pytest.approx(ref, rel=0.01)


def test_drag_and_snap_vtu_take_a_file_or_a_folder_alike(tmp_path, capsys):
    """``--vtu`` of drag and snap: a .vtu file or a folder (drag took only a file, snap
    only a folder); a file's missing folder is refused by --vtu as by --plot, before
    anything is computed, a new folder is made as --out's."""
    from skfsi.cli import vtu_names

    d = str(tmp_path / "d")
    assert main(["drag", "--delta", "0.3", "--h-rim", "0.02", "--vtu", d, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["vtu"] == str(tmp_path / "d" / "drag.vtu")
    assert (tmp_path / "d" / "drag.vtu").stat().st_size > 10_000
    f = tmp_path / "one.vtu"
    assert main(["snap", "--level", "1", "--vtu", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["vtu"] == [str(f), str(tmp_path / "one-shell3d.vtu")]
    assert "traction" in meshio.read(str(f)).point_data
    for argv, flag in (
        (["snap", "--level", "1", "--vtu"], "--vtu"),
        (["drag", "--vtu"], "--vtu"),
        (["snap", "--level", "1", "--plot"], "--plot"),
    ):
        name = "x.png" if flag == "--plot" else "x.vtu"
        missing = str(tmp_path / "missing" / name)
        assert main([*argv, missing]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"skfsi: error: argument {flag}: directory ")
        assert "does not exist" in err
    assert not (tmp_path / "missing").exists()
    # the names: a folder holds <command>-<part>.vtu, a file is itself or <stem>-<part>.vtu
    assert vtu_names("o", "snap", ["level1", "level2"]) == [
        os.path.join("o", "snap-level1.vtu"),
        os.path.join("o", "snap-level2.vtu"),
    ]
    assert vtu_names("o.vtu", "snap", ["level1", "level2"]) == ["o-level1.vtu", "o-level2.vtu"]
    assert vtu_names("o.vtu", "drag", [""]) == ["o.vtu"]
