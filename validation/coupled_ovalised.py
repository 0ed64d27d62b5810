"""Levels 2 and 3 along the path the shell takes: the coupled ovalised snap (issue 21, 2-3).

For the Fig. 4 shell that ovalises (R 15 mm, h 0.3 mm, 60 deg, Rc 18.56 mm: delta 0.7,
R/h 50) and the paper's two valve shells (``fig4.VALVES``: theta 53 and 63 deg, the open
tube at delta = xi), at levels 1, 2 and 3 with ``axisymmetric=False``
(:func:`skfsi.coupling.predict_threshold`; levels 2, 3:
:func:`skfsi.coupling.ovalised.coupled_branch_snap`): the threshold along the real path,
the axisymmetric fold, their ratio, the first crossing, the snap's wave number and end,
the load the flow's response to the m = n part (included) adds at the snap
(``snap_flow_shift``), at levels 2, 3 the same branch without it (``held_Q_cr_ml_min``,
``flow_effect`` = Q_cr / held - 1, ``first_order_shift`` today's estimate at its snap,
``cost_ratio`` the branch's seconds with the response over without;
``ovalised_map_coupled.held``), the residual history of the coupled ovalised states'
fixed points and the seconds.

Also, for the 60 deg shell at level 3: the flow mesh halved in size (``--flow-size
0.5``), and the same shell at delta 0.9 (Rc changed) at levels 1 and 3: how the ratio
snap/fold of the coupled level compares with level 1's (a uniform pressure) as the
traction's distribution changes. Writes ``coupled_ovalised.csv``.

    python coupled_ovalised.py [--quick] [--out DIR] [--workers N] [--class-response]

``--class-response``: levels 2 and 3 of the three shells, each also with the watched
classes' tangents carrying the flow's response of their wave numbers
(``ovalised_map_coupled.class_response``: ``class_Q_cr_ml_min``, ``class_effect``, its end
and seconds, the classes unstable at the branch's start); writes
``coupled_ovalised_class.csv``.

``--quick``: the 60 deg shell at level 3 alone on coarse meshes (16 shell elements, the
flow mesh at size 2), checked (:func:`check_quick`).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor

from _common import machine, parser, write_csv
from fig4 import VALVES
from ovalised_map_coupled import class_response, held

SHELL_60 = {"R-mm": 15.0, "h-mm": 0.3, "theta-deg": 60.0, "Rc-mm": 18.55769}


def case(
    name: str,
    lab: dict,
    level: int,
    flow_size: float | None = None,
    elements: int | None = None,
    classes: bool = False,
) -> dict:
    from skfsi.coupling import CouplingOptions, predict_threshold
    from skfsi.mesh import GradedSpec
    from skfsi.scene import Scene

    scene = Scene.from_lab(lab)
    options = None if flow_size is None else CouplingOptions(mesh=GradedSpec(size=flow_size))
    load = os.getloadavg()[0]
    c0 = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        th = predict_threshold(scene, level, options=options, axisymmetric=False,
                               elements=elements)  # fmt: skip
    cpu = time.process_time() - c0
    ov = [h for h in th.history if "n" in h]
    extra = {}
    if level >= 2 and th.snap_n and th.snap_flow_shift is not None:
        # the same branch without the flow's response to its m = n part
        extra = held(scene, level, th, elements, options)
        if classes:  # and with the watched classes' own
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    extra.update(class_response(scene, level, th, elements, options))
                except Exception as exc:  # a record, not a dropped case
                    extra["class_snap_end"] = f"failed: {type(exc).__name__}: {exc}"[:300]
    return dict(
        shell=name,
        level=level,
        delta=scene.delta,
        flow_size=flow_size or 1.0,
        Q_cr_ml_min=th.Q_cr_ml_min,
        axisymmetric_Q_cr_ml_min=th.axisymmetric_Q_cr_ml_min,
        snap_over_fold=th.Q_cr_ml_min / th.axisymmetric_Q_cr_ml_min,
        asymmetric_n=th.asymmetric_n,
        asymmetric_Q_over_Q_cr=th.asymmetric_Q_over_Q_cr,
        snap_n=th.snap_n,
        snap_end=th.snap_end,
        snap_flow_shift=th.snap_flow_shift,
        **extra,
        ovalised_states=len(ov),
        passes=" ".join(str(h["passes"]) for h in ov),
        last_residuals=" ".join(f"{h['residuals'][-1]:.1e}" for h in ov),
        max_first_residual=max((h["residuals"][0] for h in ov), default=math.nan),
        flow_solves=th.iterations,
        seconds=th.seconds,
        cpu_seconds=cpu,
        harmonic_seconds=th.harmonic_seconds,
        snap_seconds=th.snap_seconds,
        load_1min=load,
        warnings=" | ".join(w[:160] for w in th.warnings),
    )


def main() -> None:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2, help="processes (2)")
    p.add_argument("--class-response", action="store_true",
                   help="levels 2, 3 of the three shells alone, each also with the watched "
                        "classes' tangents carrying the flow's response "
                        "(coupled_ovalised_class.csv)")  # fmt: skip
    a = p.parse_args()
    shells = {"fig4_60deg_delta0.7_Rh50": SHELL_60}
    shells.update({f"valve_{v['theta-deg']:g}deg": v for v in VALVES})
    R_p = SHELL_60["R-mm"] * math.sin(math.radians(SHELL_60["theta-deg"]))
    if a.quick:  # on coarse meshes (16 shell elements, the flow mesh at size 2)
        cases = [("fig4_60deg_delta0.7_Rh50", SHELL_60, 3, 2.0, 16)]
    else:
        cases = [(name, lab, level, None, None) for name, lab in shells.items()
                 for level in (1, 2, 3)]  # fmt: skip
        cases.append(("fig4_60deg_delta0.7_Rh50", SHELL_60, 3, 0.5, None))
        lab = {**SHELL_60, "Rc-mm": R_p / 0.9}
        cases += [("60deg_delta0.9_Rh50", lab, level, None, None) for level in (1, 3)]
    name = "coupled_ovalised.csv"
    if a.class_response:
        cases = [(c[0], c[1], c[2], None, None, True) for c in cases[:9] if c[2] >= 2]
        name = "coupled_ovalised_class.csv"
    with ProcessPoolExecutor(max(1, a.workers)) as pool:
        rows = list(pool.map(case, *zip(*cases, strict=True)))
    for r in rows:
        r["machine"] = machine()
    write_csv(a.out / name, rows)
    for r in rows:
        print(
            f"{r['shell']:28s} L{r['level']} size {r['flow_size']:.2g}: Q {r['Q_cr_ml_min']:.5g}"
            f" / fold {r['axisymmetric_Q_cr_ml_min']:.5g} = {r['snap_over_fold']:.4f}"
            f"  n {r['snap_n']} ({r['snap_end']}) shift {r['snap_flow_shift']}"
            f"  {r['cpu_seconds']:.1f} s CPU"
            + (f"; classes' response: {r.get('class_effect')} ({r.get('class_snap_end')}, "
               f"unstable at start: {r.get('unstable_at_start')})" if a.class_response else "")
        )  # fmt: skip
    if a.quick:
        check_quick(rows[0])


def check_quick(r: dict) -> None:
    """Exit 1 unless the quick case snaps as the full run's: n = 2, along the branch
    between its crossing and its fold, with the flow's response measured at the snap."""
    bad = []
    if r["snap_n"] != 2 or not r["snap_end"].startswith(("secondary", "limit")):
        bad.append(f"snap_n {r['snap_n']}, {r['snap_end']}")
    if not r["asymmetric_Q_over_Q_cr"] < r["snap_over_fold"] < 1.0:
        bad.append(f"the snap at {r['snap_over_fold']:.4f} of the fold, the crossing at "
                   f"{r['asymmetric_Q_over_Q_cr']:.4f}")  # fmt: skip
    if r["snap_flow_shift"] is None or not abs(r["snap_flow_shift"]) < 0.05:
        bad.append(f"snap_flow_shift {r['snap_flow_shift']}")
    for b in bad:
        print(f"FAILED {b}")
    if bad:
        raise SystemExit(1)
    print("quick check passed")


if __name__ == "__main__":
    main()
