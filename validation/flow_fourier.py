"""Stokes flow of wave number m and its response to a shape perturbation (issue 21, item 2).

Part A (:mod:`skfsi.flow.fourier`):

* m = 0 against today's axisymmetric solver on the same meshes (disk and 40 deg cap,
  Poiseuille and translating);
* m = 1, the disk translating edgewise, F = 32/3 mu a U unbounded, and rotating about a
  diameter, T = 32/3 mu a^3 Omega; m = 0 swirl, rotating about its axis (the same 32/3):
  disks of radius a = 0.1-0.25 Rc in the tube, extrapolated to a -> 0 with the wall's
  reflections (``a / F = 1/f - k a / (6 pi) + beta a^3``), k against Happel & Brenner's
  1.804 for a sphere on the axis moving across it (shape-independent, Brenner 1962), and
  a 60 deg cap's k;
* the wrong axis conditions (m = 0's and m = 2's on an m = 1 flow) in the mesh.

Part B (:mod:`skfsi.flow.shape_derivative`):

* m = 0 against the central difference of two solves on meshes moved by +- h V;
* the traction against the extension chosen (stiffened, stiffer, harmonic), m = 0, 1, 2;
* m = 1: the disk tilted about a diameter in Poiseuille flow, lateral force against
  (16 - 32/3) mu a Umax with the first reflections of Part A's resistances; the disk
  displaced across the axis, torque against Part A's 32/3 mu a^3 times the shear rate
  2 eps Umax / Rc that a thin disk follows.

Writes ``flow_fourier.csv`` (one row per check) and ``flow_fourier_disks.csv`` (the
disks' resistances per radius and mesh). ``--quick``: every check on one coarse mesh
(``QUICK_SIZE``).
"""

import dataclasses
import logging
import math
import os
import time

import numpy as np
from _common import machine, parser, write_csv
from skfem import MeshTri

from skfsi.flow import FlowDomain, solve_stokes
from skfsi.flow.fourier import FourierStokes
from skfsi.flow.shape_derivative import Extension, ShapeDerivative
from skfsi.flow.wall_traction import traction_response
from skfsi.geometry import cap, disk, obstacle_curve
from skfsi.mesh import GradedSpec
from skfsi.mesh.quality import with_names

logging.getLogger("skfem").setLevel(logging.ERROR)
DISK = 32.0 / 3.0
K_AXIAL, K_TRANSVERSE = 2.10444, 1.804
RADII = np.array([0.1, 0.15, 0.2, 0.25])
#: ``--quick``'s one mesh size (the full run's: 1.0, 0.7, 0.5; Part B 1.0, 0.7): every check
#: on a coarser mesh, for CI.
QUICK_SIZE = 2.0


def mesh(curve, size=1.0):
    return FlowDomain(None, GradedSpec(size=size)).mesh(curve)


def wall_fit(a, F):
    X = np.column_stack([np.ones_like(a), -a / (6 * math.pi), a**3])
    c, *_ = np.linalg.lstsq(X, a / F, rcond=None)
    return 1.0 / c[0], c[1]


def torque_fit(a, T):
    t = T / (DISK * a**3)
    X = np.column_stack([np.ones_like(a), a**3, a**5])
    c, *_ = np.linalg.lstsq(X, t, rcond=None)
    return c[0]


def row(check, value, reference, **kw):
    err = value - reference if reference is not None else float("nan")
    print(f"{check:58s} {value:12.6g}  ref {reference}  err {err:+.2e}  {kw}", flush=True)
    return dict(check=check, value=value, reference=reference, error=err, **kw)


def part_a(sizes, rows, disks):
    for name, curve in (("disk 0.6", disk(0.6)), ("cap 40 deg", obstacle_curve(0.6, 0.698))):
        tube = mesh(curve, sizes[0])
        p = FourierStokes(tube, 0).solve(inlet="poiseuille").force("translation_z")
        t = FourierStokes(tube, 0, outlet="closed").solve(obstacle="translation_z")
        ref_p, ref_t = solve_stokes(tube).drag, solve_stokes(tube, translating=True).drag
        rows.append(row(f"m=0 Poiseuille drag / solve_stokes, {name}", p / ref_p, 1.0, m=0))
        rows.append(
            row(
                f"m=0 translating drag / solve_stokes, {name}",
                t.force("translation_z") / ref_t,
                1.0,
                m=0,
            )
        )
    for size in sizes:
        res = []
        for a in RADII:
            tube = mesh(disk(a), size)
            one = FourierStokes(tube, 1, outlet="closed")
            t0 = time.perf_counter()
            tr = one.solve(obstacle="translation_x")
            seconds = time.perf_counter() - t0
            F = -tr.force("translation_x")
            T = -one.solve(obstacle="rotation_y").force("rotation_y")
            spin = FourierStokes(tube, 0, outlet="closed").solve(obstacle="rotation_z")
            Tz = -spin.force("rotation_z")
            res.append((F, T, Tz))
            disks.append(
                dict(
                    size=size,
                    a=a,
                    dofs=one.N,
                    edgewise_over_32_3_a=F / (DISK * a),
                    diameter_torque_over_32_3_a3=T / (DISK * a**3),
                    axial_torque_over_32_3_a3=Tz / (DISK * a**3),
                    edgewise_by_traction=-tr.force_by_traction("translation_x") / (DISK * a),
                    seconds_assemble_solve=one.seconds["assemble"] + seconds,
                )
            )
        F, T, Tz = np.array(res).T
        f, k = wall_fit(RADII, F)
        rows.append(row("m=1 edgewise disk, unbounded F / (32/3 mu a U)", f / DISK, 1.0, size=size))
        rows.append(row("m=1 wall coefficient k (across the axis)", k, K_TRANSVERSE, size=size))
        rows.append(
            row("m=1 disk about a diameter, T / (32/3 mu a^3 Omega)", torque_fit(RADII, T), 1.0)
            | dict(size=size)
        )
        rows.append(
            row("m=0 disk about its axis, T / (32/3 mu a^3 Omega)", torque_fit(RADII, Tz), 1.0)
            | dict(size=size)
        )
        Fc = []
        for a in RADII:
            tube = mesh(cap(a / math.sin(math.radians(60)), math.radians(60)), size)
            sol = FourierStokes(tube, 1, outlet="closed").solve(obstacle="translation_x")
            Fc.append(-sol.force("translation_x"))
        fc, kc = wall_fit(RADII, np.array(Fc))
        rows.append(row("m=1 wall coefficient k, 60 deg cap", kc, K_TRANSVERSE, size=size))
        rows.append(row("m=1 60 deg cap, unbounded F / (32/3 mu a U)", fc / DISK, None, size=size))
        tube = mesh(disk(0.2), size)
        right = FourierStokes(tube, 1, outlet="closed").solve(obstacle="translation_x")
        right = -right.force("translation_x")
        for axis_m in (0, 2):
            wrong = FourierStokes(tube, 1, outlet="closed", axis_m=axis_m)
            wrong = -wrong.solve(obstacle="translation_x").force("translation_x")
            rows.append(
                row(
                    f"m=1 disk 0.2 edgewise with m={axis_m}'s axis conditions / right",
                    wrong / right,
                    1.0,
                )
                | dict(size=size)
            )


def moved(tube, V, h):
    p = np.ascontiguousarray(tube.mesh.p + h * V[:2])
    m = with_names(MeshTri(p, tube.mesh.t, validate=False), tube.mesh.boundaries, tube.mesh)
    return dataclasses.replace(tube, mesh=m)


def part_b(sizes, quick, rows):
    tube = mesh(obstacle_curve(0.6, math.radians(40)), sizes[0])
    base = solve_stokes(tube)
    sd = ShapeDerivative(base, 0)
    held = sd.obstacle_vertices
    L = tube.curve.length
    sh = tube.curve.locate(tube.mesh.p[:, held].T)
    for kind in ("stiffened", "harmonic"):
        V = Extension(tube, 0, held, kind)(np.array([0.3 * (sh / L) ** 2, 0.2 * sh / L, 0 * sh]))
        lin = sd.solve(V)
        for h in (1e-4, 1e-5):
            plus, minus = solve_stokes(moved(tube, V, h)), solve_stokes(moved(tube, V, -h))
            fd = (plus.force - minus.force) / (2 * h)
            err = np.abs(fd - lin.nodal_force[:2]).max() / np.abs(lin.nodal_force).max()
            rows.append(
                row(f"B m=0 nodal force vs central difference, max rel, {kind}", err, 0.0)
                | dict(h=h)
            )
            drag = (plus.drag - minus.drag) / (2 * h)
            rows.append(
                row(
                    f"B m=0 drag derivative / central difference, {kind}",
                    lin.force("translation_z") / drag,
                    1.0,
                )
                | dict(h=h)
            )
    for size in sizes:
        tube = mesh(obstacle_curve(0.6, math.radians(40)), size)
        base = solve_stokes(tube)
        L = tube.curve.length
        s = np.linspace(0.0, L, 11)
        x = s / L
        for m in (0, 1, 2):
            d = np.array([x**2, 0.5 * x, -0.5 * x]) if m else np.array([1 - x**2, 0.5 * x, 0 * x])
            t, secs = {}, {}
            for kind in ("stiffened", "stiffer", "harmonic"):
                t0 = time.perf_counter()
                resp = traction_response(base, m, s, kind)
                secs[kind] = time.perf_counter() - t0
                t[kind] = np.einsum("aibj,bj->ai", resp.matrix, d)
            scale = np.abs(t["stiffened"][:, :-1]).max()
            inner = x <= 0.7 + 1e-9
            for other in ("stiffer", "harmonic"):
                diff = np.abs(t[other] - t["stiffened"]) / scale
                rows.append(
                    row(
                        f"B m={m} {other} / stiffened extension, s <= 0.7 L",
                        diff[:, inner].max(),
                        0.0,
                    )
                    | dict(size=size, m=m, seconds=secs["stiffened"], points=s.size)
                )
                rows.append(
                    row(f"B m={m} {other} / stiffened extension, s = 0.9 L", diff[:, -2].max(), 0.0)
                    | dict(size=size, m=m)
                )
    for size in sizes if not quick else sizes[:1]:
        y, spread = [], []
        for a in RADII:
            tube = mesh(disk(a), size)
            base = solve_stokes(tube)
            sd = ShapeDerivative(base, 1)
            held = sd.obstacle_vertices
            z, r = tube.mesh.p[:, held]
            F = {}
            for kind in ("stiffened", "stiffer", "harmonic"):
                resp = sd.solve(Extension(tube, 1, held, kind)(np.array([-r, z, -z])))
                F[kind] = resp.force("translation_x")
            y.append(F["stiffened"] / ((16 - DISK) * a))
            spread.append(max(abs(F[k] / F["stiffened"] - 1) for k in ("stiffer", "harmonic")))
        P = (1 - DISK * RADII / (6 * math.pi) * K_TRANSVERSE) * (
            1 - 16 * RADII / (6 * math.pi) * K_AXIAL
        )
        X = np.column_stack([np.ones_like(RADII), RADII**2, RADII**3])
        c, *_ = np.linalg.lstsq(X, np.array(y) * P, rcond=None)
        rows.append(
            row("B m=1 tilted disk lateral force / ((16 - 32/3) mu a U), a -> 0", c[0], 1.0)
            | dict(size=size, m=1)
        )
        rows.append(
            row("B m=1 tilted disk force, other extensions / stiffened - 1", max(spread), 0.0)
            | dict(size=size, m=1)
        )
        # displaced across the axis: torque (32/3) mu a^3 x 2 eps (Part A x Jeffery's rate)
        small = np.array([0.05, 0.075, 0.1, 0.15, 0.2])
        y, lateral = [], []
        for a in small:
            tube = mesh(disk(a), size)
            sd = ShapeDerivative(solve_stokes(tube), 1)
            held = sd.obstacle_vertices
            ones = np.ones(held.size)
            resp = sd.solve(Extension(tube, 1, held)(np.array([0 * ones, ones, -ones])))
            torque = resp.force("rotation_y")
            y.append(torque / (64 / 3 * a**3))
            lateral.append(abs(resp.force("translation_x")) * a / abs(torque))
        for degree in (2, 3):
            X = np.column_stack([small**k for k in range(degree + 1)])
            c, *_ = np.linalg.lstsq(X, np.array(y), rcond=None)
            rows.append(
                row(
                    f"B m=1 displaced disk torque / (64/3 mu a^3 U eps), a -> 0, fit {degree}",
                    c[0],
                    1.0,
                )
                | dict(size=size, m=1)
            )
        rows.append(
            row("B m=1 displaced disk lateral force a / torque", max(lateral), 0.0)
            | dict(size=size, m=1)
        )


def main() -> None:
    args = parser(__doc__).parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    sizes = [QUICK_SIZE] if args.quick else [1.0, 0.7, 0.5]
    rows, disks = [], []
    t0 = time.perf_counter()
    part_a(sizes, rows, disks)
    part_b(sizes[:1] if args.quick else [1.0, 0.7], args.quick, rows)
    load = os.getloadavg()[0]
    for r in rows:
        r.setdefault("size", 1.0)
    print(f"{time.perf_counter() - t0:.1f} s on {machine()}, load {load:.1f}")
    write_csv(args.out / "flow_fourier.csv", rows)
    write_csv(args.out / "flow_fourier_disks.csv", disks)


if __name__ == "__main__":
    main()
