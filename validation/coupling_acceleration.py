"""The coupling's accelerations side by side: where the relaxation matters and where not.

``--acceleration constant|aitken|iqn-ils`` and ``--omega`` (``skfsi snap``, ``design``,
``sweep``) choose how each coupled fixed point (shell -> Stokes -> traction) is relaxed.
Two protocols, the same shells:

* path following under rim-displacement control (what ``skfsi snap`` does): the shape
  is set by ``w`` and the traction's magnitude is the unknown, so the fixed point
  contracts strongly and plain staggering (``constant``, omega = 1) converges in a few
  passes; a constant omega = 0.5 only slows it, and Aitken and IQN-ILS start with the
  same full pass (omega = 1), which is why on the Fig. 1c scene the three give the same
  threshold to the last digit at the default tolerance;
* the paper's protocol, a ramp of the flow rate with bisection (load control,
  :func:`skfsi.coupling.ramp_threshold`): near the threshold the shell's tangent
  stiffness vanishes and the fixed point contracts less with each ramp step; there the
  accelerations cut the Stokes solves.

Each row: the protocol, the scheme and omega, the tolerance, the threshold (Q_cr, or the
bracket of the ramp), the Stokes solves, the most passes of one fixed point, seconds, and
the warning of a threshold whose refinement stopped on a coupled solve that did not
converge (the result is then the bracket's best point, and says how far off it may be).

    python coupling_acceleration.py [--quick] [--out DIR]
"""

from __future__ import annotations

import math
import time
import warnings

from _common import machine, parser, write_csv

from skfsi import fig1c_scene
from skfsi.checks import SkfsiWarning
from skfsi.coupling import CouplingOptions, predict_threshold, ramp_threshold
from skfsi.scales import ML_PER_MIN
from skfsi.scene import Scene
from skfsi.shell import CapModel

SCHEMES = (("constant", 1.0), ("constant", 0.5), ("aitken", None), ("iqn-ils", None))
RAMP_SCHEMES = (
    ("constant", 1.0),
    ("constant", 0.5),
    ("aitken", 0.5),
    ("aitken", 1.0),
    ("iqn-ils", 0.5),
    ("iqn-ils", 1.0),
)


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    warnings.simplefilter("ignore", SkfsiWarning)
    scenes = {"Fig. 1c (30 deg, delta 0.6)": fig1c_scene()}
    if not args.quick:
        scenes["90 deg, delta 0.95, R/h 100"] = Scene.from_lab(
            theta_deg=90.0, delta=0.95, R_over_h=100.0
        )
    tols = (1e-4,) if args.quick else (1e-4, 1e-7)
    rows = []
    for name, scene in scenes.items():
        for tol in tols:
            for acc, omega in SCHEMES:
                t0 = time.perf_counter()
                opts = CouplingOptions(acceleration=acc, omega=omega, tol=tol, max_iter=80)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always", SkfsiWarning)
                    r = predict_threshold(scene, 3, options=opts)
                said = [str(w.message) for w in caught if "refinement" in str(w.message)]
                rows.append(
                    dict(
                        protocol="path following (w control)",
                        scene=name,
                        acceleration=acc,
                        omega=1.0 if omega is None else omega,
                        tol=tol,
                        Q_cr_ml_min=r.Q_cr_ml_min,
                        Q_bracket_ml_min="",
                        flow_solves=r.iterations,
                        most_passes=max(h["passes"] for h in r.history),
                        seconds=time.perf_counter() - t0,
                        warning=said[0] if said else "",
                    )
                )
                _print(rows[-1])
    # the paper's protocol on the Fig. 1c shell, level 3: steps of 23 % of the threshold
    # (a step that does not divide it), then bisection
    scene = fig1c_scene()
    ref = next(r["Q_cr_ml_min"] for r in rows if r["tol"] == 1e-4)
    lam_cr = ref * ML_PER_MIN / scene.scales.Q_per_umax * scene.scales.lam_per_umax
    schemes = RAMP_SCHEMES[::2] if args.quick else RAMP_SCHEMES
    for acc, omega in schemes:
        t0 = time.perf_counter()
        opts = CouplingOptions(acceleration=acc, omega=omega, tol=1e-6, max_iter=200)
        ramp = ramp_threshold(
            CapModel.from_shell(scene.shell),
            scene.scales.R_over_Rc,
            lam_step=0.23 * lam_cr,
            bisections=3 if args.quick else 6,
            options=opts,
        )
        lo, hi = (lam / lam_cr * ref for lam in (ramp.lam_stable, ramp.lam_snapped))
        rows.append(
            dict(
                protocol="ramp + bisection (load control)",
                scene="Fig. 1c (30 deg, delta 0.6)",
                acceleration=acc,
                omega=omega,
                tol=1e-6,
                Q_cr_ml_min=0.5 * (lo + hi),
                Q_bracket_ml_min=f"{lo:.4f}-{hi:.4f}",
                flow_solves=ramp.flow_solves,
                most_passes="",
                seconds=time.perf_counter() - t0,
                warning="",
            )
        )
        _print(rows[-1])
    write_csv(args.out / "coupling_acceleration.csv", rows)
    print(f"machine: {machine()}")
    assert all(math.isfinite(r["Q_cr_ml_min"]) for r in rows)
    # the same threshold whichever scheme, to the coupling's tolerance (x10 for the
    # threshold's refinement), unless the refinement of the maximum failed, which warns
    # (a silent wrong number would be a bug); the relaxed constant scheme the dearest
    for name in scenes:
        for tol in tols:
            sel = [r for r in rows if r["scene"] == name and r["tol"] == tol]
            ok = [r["Q_cr_ml_min"] for r in sel if not r["warning"]]
            assert max(ok) / min(ok) - 1 < max(10 * tol, 1e-4), (name, tol, ok)
            for r in sel:
                off = abs(r["Q_cr_ml_min"] / max(ok) - 1)
                assert off < max(10 * tol, 1e-4) or r["warning"], r
            slow = next(r for r in sel if r["acceleration"] == "constant" and r["omega"] == 0.5)
            assert slow["flow_solves"] == max(r["flow_solves"] for r in sel)


def _print(r: dict) -> None:
    q = r["Q_bracket_ml_min"] or f"{r['Q_cr_ml_min']:.6f}"
    print(
        f"{r['protocol']:>31} | {r['scene']:>27} | {r['acceleration']:>8} omega "
        f"{r['omega']:<4g} tol {r['tol']:.0e}: Q_cr {q} mL/min, {r['flow_solves']} Stokes "
        f"solves, {r['seconds']:.1f} s"
        + (f"\n    warning: {r['warning']}" if r["warning"] else ""),
        flush=True,
    )


if __name__ == "__main__":
    main()
