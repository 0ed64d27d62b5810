"""The delta = 0.6 disk's drag in NGSolve, run by ``bench_flow.py`` in an interpreter that
imports ngsolve (never a dependency of skfsi): one JSON line per configuration of its
argument (see ``bench_flow.ngsolve_runs``)."""

import json
import math
import sys
import time

import netgen.meshing as nm
import ngsolve
import numpy as np
from netgen.geom2d import SplineGeometry
from ngsolve import H1, BilinearForm, GridFunction, InnerProduct, Mesh, dx, grad, y


def slit_mesh(R, hrim, maxh, grading, L=3.0):
    g = SplineGeometry()
    pts = dict(a1=(-L, 0), b=(0, 0), a2=(L, 0), c2=(L, 1), t=(0, 1), c1=(-L, 1), rim=(0, R))
    ix = {k: g.AppendPoint(*v, maxh=(hrim if k == "rim" else 1e99)) for k, v in pts.items()}
    seg = [
        ("a1", "b", 1, 0, "axis"),
        ("b", "rim", 1, 2, "disk"),
        ("rim", "t", 1, 2, "gap"),
        ("t", "c1", 1, 0, "wall"),
        ("c1", "a1", 1, 0, "inlet"),
        ("b", "a2", 2, 0, "axis"),
        ("a2", "c2", 2, 0, "outlet"),
        ("c2", "t", 2, 0, "wall"),
    ]
    for a, b, left, right, bc in seg:
        g.Append(["line", ix[a], ix[b]], leftdomain=left, rightdomain=right, bc=bc)
    ng = g.GenerateMesh(maxh=maxh, grading=grading)
    # open the slit: the disk's nodes (the pole too, the rim not) get a copy for the
    # downstream domain's elements, so that the pressure may jump across the disk
    P = np.array([p.p for p in ng.Points()])[:, :2]
    on = (np.abs(P[:, 0]) < 1e-12) & (P[:, 1] < R - 1e-9)
    new = nm.Mesh(dim=2)
    pid = [new.Add(nm.MeshPoint(nm.Pnt(a, b, 0))) for a, b in P]
    dup = {i: new.Add(nm.MeshPoint(nm.Pnt(P[i, 0], P[i, 1], 0))) for i in np.flatnonzero(on)}
    new.SetMaterial(1, "up")
    new.SetMaterial(2, "down")
    for el in ng.Elements2D():
        v = [q.nr - 1 for q in el.vertices]
        ids = [dup[i] if el.index == 2 and i in dup else pid[i] for i in v]
        new.Add(nm.Element2D(el.index, ids))
    names = {"inlet": 1, "outlet": 2, "wall": 3, "axis": 4, "disk_up": 5, "disk_down": 6}
    for name, k in names.items():
        new.Add(nm.FaceDescriptor(bc=k, domin=1, surfnr=k))
        new.SetBCName(k - 1, name)
    for el in ng.Elements1D():
        v = [q.nr - 1 for q in el.vertices]
        bc = ng.GetBCName(el.index - 1)
        if bc == "gap":
            continue
        if bc == "disk":
            new.Add(nm.Element1D([pid[i] for i in v], index=names["disk_up"]))
            new.Add(nm.Element1D([dup.get(i, pid[i]) for i in v], index=names["disk_down"]))
        else:
            down = P[v, 0].mean() > 0
            new.Add(
                nm.Element1D([dup[i] if down and i in dup else pid[i] for i in v], index=names[bc])
            )
    return new


def run(R, hrim, maxh, grading, order, inverse):
    t = {}
    c0 = time.process_time()
    t0 = time.perf_counter()
    mesh = Mesh(slit_mesh(R, hrim, maxh, grading))
    t["mesh"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    walls = "inlet|wall|disk_up|disk_down"
    X = (
        H1(mesh, order=order, dirichlet=walls)
        * H1(mesh, order=order, dirichlet=walls + "|axis")
        * H1(mesh, order=order - 1)
    )
    (ux, ur, p), (vx, vr, q) = X.TnT()
    r = y  # x axial, y radial; the forms of skfsi.flow.forms, 2 pi left out
    a = BilinearForm(X, symmetric=True)
    a += (
        (grad(ux) * grad(vx) + grad(ur) * grad(vr)) * r
        + ur * vr / r
        - p * (grad(vx)[0] * r + grad(vr)[1] * r + vr)
        - q * (grad(ux)[0] * r + grad(ur)[1] * r + ur)
    ) * dx(bonus_intorder=2)
    a.Assemble()
    gf = GridFunction(X)
    gf.components[0].Set(1 - y * y, definedon=mesh.Boundaries("inlet"))
    t["assemble"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = gf.vec.CreateVector()
    res.data = -a.mat * gf.vec
    gf.vec.data += a.mat.Inverse(X.FreeDofs(), inverse=inverse) * res
    t["solve"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    # the consistent reaction: the residual tested with 1 on the disk's axial dofs
    w = GridFunction(X)
    w.components[0].Set(1, definedon=mesh.Boundaries("disk_up|disk_down"))
    Kx = gf.vec.CreateVector()
    Kx.data = a.mat * gf.vec
    drag = -2 * math.pi * InnerProduct(Kx, w.vec)
    t["force"] = time.perf_counter() - t0
    return dict(
        gamma=drag / (16 * R),
        dofs=X.ndof,
        stages=t,
        seconds=sum(t.values()),
        cpu_seconds=time.process_time() - c0,
    )


args = json.loads(sys.argv[1])
for cfg in args["configs"]:
    inverse = "umfpack" if cfg["order"] == 2 else "sparsecholesky"
    if args.get("once"):  # a new process: one solve, nothing warmed up
        d = run(args["R"], inverse=inverse, **cfg)
        print(json.dumps(dict(d, version=ngsolve.__version__, inverse=inverse, **cfg)))
        continue
    try:
        run(args["R"], inverse=inverse, **cfg)  # warm-up
        out = sorted(
            (run(args["R"], inverse=inverse, **cfg) for _ in range(args["repeat"])),
            key=lambda d: d["seconds"],
        )
    except Exception as exc:  # a mesh netgen cannot make: skipped
        print(f"skipped {cfg}: {exc}", file=sys.stderr)
        continue
    best = out[len(out) // 2]
    best["cpu_seconds"] = sorted(d["cpu_seconds"] for d in out)[len(out) // 2]
    print(json.dumps(dict(best, version=ngsolve.__version__, inverse=inverse, **cfg)), flush=True)
