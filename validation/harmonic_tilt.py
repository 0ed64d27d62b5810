"""The n = 1 tilt and the pole model: the point-held pole against the rod (issue 21, 1).

The watched odd classes of the coupled ovalised branch (the tilt's, n = 1) came out
unstable at the branch's start with the flow's response in their tangents
(``ovalised_map_class.csv``). Is that the point-held pole's doing? Measured on the Fig. 4
caps theta 45 deg, R/h 50 and theta 60 deg, R/h 33 at delta 0.7 (R 15 mm, E 1.1 MPa,
nu 0.5), level 2, with a point-held pole (``s_c = 0``) and with the paper's 1 mm rod on
the 15 mm shell (``sc_deg`` 1.9: 0.033 rad): the smallest eigenvalue ``mu_n`` of the
wave number n block (:mod:`skfsi.shell.harmonic`, in E h / R^2):

* ``rest``: the unloaded cap, the elastic tangent alone, as the meridian is refined
  (16 to 256 elements); the point pole on meshes whose first element is the mesh's own
  (the library's floor :data:`skfsi.shell.model.POLE_ELEMENT`, 0.03 rad, lowered to 0 in
  this process) and, for contrast, on the library's meshes (the floor kept). Clamping the
  rotation of a Kirchhoff shell at a point (an H^1 field in 2-D) has a stiffness that
  vanishes as 1 / log(1 / element): ``1 / mu_1`` rises by the same step per halving.
* ``fold``: the coupled fold (:func:`skfsi.coupling.coupled.coupled_threshold`) on each
  mesh, ``mu_1`` with the state's traction held (``mu1_held``) and with the flow's
  response ``K_1 - lam c_p A_1`` (``mu1_flow``, :mod:`skfsi.coupling.flow_stiffness`);
  and the weathervane's sign: on the held tangent's softest n = 1 mode ``x`` the
  Rayleigh quotients of ``K_1`` (``rayleigh_K``) and of ``-lam c_p A_1``
  (``rayleigh_flow``; negative: the flow's torque destabilises the tilt). ``A_n`` needs
  a flow mesh that resolves the shell's elements: on 64 elements the flow mesh at size 2
  gives ``rayleigh_flow`` -1.7e-2, at size 1 and 0.5 -9.6e-4 (both), so the full run
  uses size 1.
* ``path``: coupled states below the fold of each cap (32 elements, w from 0.95 to 0.2
  of the fold's in steps of 0.05): ``mu_1`` held and with the response, ``mu_2`` and
  ``mu_3`` held (the ovalisations that start the branch); ``crossing`` rows: where each
  first crosses zero along the path (``Q_over_fold``, linear between states), to see
  which wave number leaves axisymmetry first when the tilt carries the flow's response.

Writes ``harmonic_tilt.csv`` (one row per case, ``kind`` rest / fold / path / crossing).

    python harmonic_tilt.py [--quick] [--out DIR] [--branch]

``--branch``: instead, each cap with the rod through ``predict_threshold(...,
axisymmetric=False)`` and the coupled ovalised branch with the watched classes' flow
response (``ovalised_map_coupled.class_response``) on that script's ``--quick`` meshes;
writes ``harmonic_tilt_branch.csv`` (compare ``ovalised_map_class.csv``, the point pole).

``--quick``: the first cap, rest on 16-64 elements, the fold on 16 and 32 (flow mesh
size 2), two path states.
"""

from __future__ import annotations

import math
import os
import time
import warnings

import numpy as np
from _common import machine, parser, write_csv

DELTA, LEVEL = 0.7, 2
#: the caps (theta deg, R/h): the first is refined, both followed along the path
CAPS = ((45.0, 50.0), (60.0, 33.0))
#: the paper's 1 mm carbon rod on the 15 mm shell, deg
ROD_DEG = math.degrees(1.0 / 30.0)
POLES = {"point": 0.0, "rod": ROD_DEG}


def scene(sc_deg: float, cap_: tuple[float, float] = CAPS[0]):
    from skfsi.scene import Scene

    R, (theta_deg, R_over_h) = 15.0, cap_
    th = math.radians(theta_deg)
    lab = {"R-mm": R, "h-mm": R / R_over_h, "theta-deg": theta_deg, "E-MPa": 1.1,
           "Rc-mm": R * math.sin(th) / DELTA, "nu": 0.5, "sc-deg": sc_deg}  # fmt: skip
    return Scene.from_lab(lab)


def cap(sc_deg: float, elements: int, floor: bool = False, cap_=CAPS[0]):
    """The cap's :class:`CapModel` on ``elements``; a point pole's first element the
    mesh's own unless ``floor`` (the library's 0.03 rad floor)."""
    import skfsi.shell.model as sm
    from skfsi.coupling import transfer
    from skfsi.shell import harmonic_modes

    # caches keyed by the model's fields, which do not hold the floor: emptied, so that a
    # model of another floor (equal fields) does not find this one's matrices
    harmonic_modes._mass.cache_clear()
    transfer._gauss_basis.cache_clear()
    keep = sm.POLE_ELEMENT
    sm.POLE_ELEMENT = keep if floor else 0.0
    try:
        model = sm.CapModel.from_shell(scene(sc_deg, cap_).shell, elements)
        _ = model.s  # the mesh is made (and cached) under this floor
    finally:
        sm.POLE_ELEMENT = keep
    return model


def pole_element(model) -> float:
    return float(model.s[1] - model.s[0])


def mu(f, n: int) -> float:
    from skfsi.shell.harmonic import mode_eigenvalue

    return mode_eigenvalue(f, n)


def rest_rows(quick: bool) -> list[dict]:
    from skfsi.shell.harmonic import forms

    rows = []
    sizes = (16, 32, 64) if quick else (16, 32, 64, 128, 256)
    for pole, sc in POLES.items():
        for floor in (False, True) if pole == "point" else (False,):
            for N in sizes:
                if floor and N < 64:
                    continue  # the floor is not reached below
                model = cap(sc, N, floor)
                m1 = mu(forms(model, np.zeros(model.ndof), 0.0), 1)
                rows.append(dict(kind="rest", pole=pole + (" (floor 0.03)" if floor else ""),
                                 sc_deg=sc, elements=N, pole_element=pole_element(model),
                                 mu1_rest=m1, inv_mu1_rest=1.0 / m1))  # fmt: skip
    return rows


def flow_parts(model, st, R_over_Rc: float):
    """``(mu1_held, mu1_flow, rayleigh_K, rayleigh_flow, mu2_held)`` at the coupled state
    ``st`` (its traction and its flow solution)."""
    from skfsi.coupling.flow_stiffness import flow_stiffness
    from skfsi.shell.harmonic import (
        dense,
        eigenvalue_unit,
        forms,
        mode_matrices,
        smallest_eigenvalue,
    )

    u = eigenvalue_unit(model)
    held = forms(model, st.q, st.lam, st.traction)
    K, M, _ = mode_matrices(held, 1)
    m1, x = smallest_eigenvalue(K, M, vector=True)
    A = flow_stiffness(R_over_Rc, shear=LEVEL == 3)(model, st.q, st.solution)
    loaded = forms(model, st.q, st.lam, st.traction, A)
    Kf, _, _ = mode_matrices(loaded, 1)
    Kd = dense(K)
    xm = x @ dense(M) @ x
    return dict(
        mu1_held=m1 * u,
        mu1_flow=mu(loaded, 1),
        rayleigh_K=float(x @ Kd @ x / xm) * u,
        rayleigh_flow=float(x @ (Kf - Kd) @ x / xm) * u,
        mu2_held=mu(held, 2),
        mu3_held=mu(held, 3),
    )


def coupled(sc_deg: float, elements: int, size: float, cap_=CAPS[0]):
    from skfsi.coupling import CouplingOptions
    from skfsi.coupling.coupled import CoupledCap, coupled_threshold
    from skfsi.coupling.levels import coupled_setup
    from skfsi.mesh import GradedSpec

    sc = scene(sc_deg, cap_)
    opts, domain = coupled_setup(sc, LEVEL, CouplingOptions(mesh=GradedSpec(size=size)))
    model = cap(sc_deg, elements, cap_=cap_)
    S = sc.scales
    res = coupled_threshold(model, S.R_over_Rc, opts, domain)
    return sc, model, res, CoupledCap(model, S.R_over_Rc, opts, domain)


def _row(kind, cap_, pole, sc, model, size, st, top, S, t0) -> dict:
    return dict(kind=kind, theta_deg=cap_[0], R_over_h=cap_[1], pole=pole, sc_deg=sc,
                elements=model.elements, pole_element=pole_element(model), flow_size=size,
                w_over_R=float(st.w), lam=float(st.lam),
                Q_ml_min=float(S.Q_ml_min(S.umax_from_lam(st.lam))),
                Q_over_fold=float(st.lam / top.lam), **flow_parts(model, st, S.R_over_Rc),
                seconds=time.perf_counter() - t0)  # fmt: skip


def fold_rows(quick: bool) -> tuple[list[dict], dict]:
    """The coupled fold of each pole on each mesh (the first cap; the others on 32
    elements): ``(rows, folds)``, ``folds[cap, pole, elements]`` its problem."""
    rows, folds = [], {}
    size = 2.0 if quick else 1.0
    for k, cap_ in enumerate(CAPS[:1] if quick else CAPS):
        meshes = (16, 32) if quick else (16, 32, 64) if k == 0 else (32,)
        for pole, sc in POLES.items():
            for N in meshes:
                t0 = time.perf_counter()
                s, model, res, problem = coupled(sc, N, size, cap_)
                folds[cap_, pole, N] = (s, model, res, problem, size)
                st = res.state
                rows.append(_row("fold", cap_, pole, sc, model, size, st, st, s.scales, t0))
                print(rows[-1], flush=True)
    return rows, folds


def path_rows(quick: bool, folds: dict) -> list[dict]:
    """Coupled states down from each cap's fold on 32 elements, in steps of 0.05 of its w,
    each warm-started from the last along its tangent (one step of 0.1 moved the flow
    mesh so far that A_1 came out 3 times too large: -3.3e-3 against -9.9e-4 at 0.958 of
    the fold, 32 elements)."""
    rows = []
    fractions = (0.95, 0.9) if quick else np.round(np.arange(0.95, 0.19, -0.05), 2)
    for (cap_, pole, N), (s, model, res, problem, size) in folds.items():
        if N != 32:
            continue
        top = near = res.state
        for frac in fractions:
            t0 = time.perf_counter()
            w = frac * top.w
            q0, lam0 = near.q * (w / near.w), near.lam  # the shape scaled: a guess
            if near.dq_dw is not None and math.isfinite(near.slope):  # along the tangent
                q0, lam0 = near.q + near.dq_dw * (w - near.w), near.lam + near.slope * (w - near.w)
            try:
                near = problem.solve_at(w, q0, lam0, near.traction)
            except Exception as exc:  # a record: the path below is not followed
                rows.append(dict(kind="path", theta_deg=cap_[0], R_over_h=cap_[1], pole=pole,
                                 failed=f"{type(exc).__name__}: {exc}"[:300]))  # fmt: skip
                break
            rows.append(_row("path", cap_, pole, sc_of(pole), model, size, near, top,
                             s.scales, t0))  # fmt: skip
            print(rows[-1], flush=True)
    return rows


def sc_of(pole: str) -> float:
    return POLES[pole]


#: the eigenvalues whose first zero below the fold :func:`crossings` locates
CROSSING_OF = ("mu1_flow", "mu1_held", "mu2_held", "mu3_held")


def crossings(rows: list[dict]) -> list[dict]:
    """Per cap and pole (32 elements), where each of :data:`CROSSING_OF` first crosses
    zero going up the path from its lowest state (linear in ``Q_over_fold`` between the
    two states around it; the fold included): ``kind`` = crossing, ``Q_over_fold`` of
    each (None: it does not cross below the fold; "below the lowest state": negative
    on the whole path followed)."""
    out = []
    for cap_ in CAPS:
        for pole in POLES:
            pts = [r for r in rows if r["kind"] in ("fold", "path") and "failed" not in r
                   and (r["theta_deg"], r["R_over_h"], r["pole"], r["elements"])
                   == (*cap_, pole, 32)]  # fmt: skip
            if not pts:
                continue
            pts.sort(key=lambda r: r["Q_over_fold"])
            row = dict(kind="crossing", theta_deg=cap_[0], R_over_h=cap_[1], pole=pole,
                       sc_deg=POLES[pole], elements=32,
                       lowest_Q_over_fold=pts[0]["Q_over_fold"])  # fmt: skip
            for key in CROSSING_OF:
                at = "below the lowest state" if pts[0][key] <= 0.0 else None
                for a, b in zip(pts, pts[1:], strict=False):
                    if a[key] > 0.0 >= b[key]:
                        t = a[key] / (a[key] - b[key])
                        at = a["Q_over_fold"] + t * (b["Q_over_fold"] - a["Q_over_fold"])
                        break
                row[f"{key}_zero_Q_over_fold"] = at
            out.append(row)
    return out


def branch_rows() -> list[dict]:
    """``--branch``: each cap with the rod at level 2 on ``ovalised_map_coupled.py``'s
    ``--quick`` meshes: the threshold along the real path (``predict_threshold(...,
    axisymmetric=False)``) and the coupled ovalised branch with the watched classes'
    flow response (``class_response``: its snap, its end, the classes unstable at its
    start), as ``ovalised_map_class.csv`` has them for the point pole."""
    import ovalised_map_coupled as omc

    from skfsi.coupling import predict_threshold

    rows = []
    elements, options = omc.coarse()
    for cap_ in CAPS:
        t0 = time.perf_counter()
        sc = scene(ROD_DEG, cap_)
        th = predict_threshold(sc, LEVEL, axisymmetric=False, elements=elements,
                               options=options)  # fmt: skip
        row = dict(theta_deg=cap_[0], R_over_h=cap_[1], delta=DELTA, level=LEVEL,
                   sc_deg=ROD_DEG, elements=elements, Q_cr_ml_min=th.Q_cr_ml_min,
                   axisymmetric_Q_cr_ml_min=th.axisymmetric_Q_cr_ml_min,
                   asymmetric_n=th.asymmetric_n, asymmetric_Q_cr_ml_min=th.asymmetric_Q_cr_ml_min,
                   snap_n=th.snap_n, snap_end=th.snap_end)  # fmt: skip
        try:
            row.update(omc.class_response(sc, LEVEL, th, elements, options))
        except Exception as exc:  # a record, not a dropped case
            row["class_snap_end"] = f"failed: {type(exc).__name__}: {exc}"[:300]
        row.update(seconds=time.perf_counter() - t0)
        rows.append(row)
        print(row, flush=True)
    return rows


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--branch", action="store_true",
                   help="only the caps' coupled branches with the rod and class_response "
                        "(harmonic_tilt_branch.csv)")  # fmt: skip
    a = p.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    warnings.simplefilter("ignore")
    load = os.getloadavg()[0]
    if a.branch:
        rows = branch_rows()
        for r in rows:
            r.update(load_1min=load, machine=machine())
        write_csv(a.out / "harmonic_tilt_branch.csv", rows)
        return
    rows = rest_rows(a.quick)
    more, folds = fold_rows(a.quick)
    rows += more + path_rows(a.quick, folds)
    rows += crossings(rows)
    for r in rows:
        r.update(load_1min=load, machine=machine())
        if r["kind"] == "crossing":
            print(r)
    write_csv(a.out / "harmonic_tilt.csv", rows)


if __name__ == "__main__":
    main()
