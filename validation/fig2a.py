"""Fig. 2a: shapes of the shell under the uniform pressure (level 1) and the flow (2, 3).

R/h = 50, delta = 0.7, theta = 35, 60, 90 deg: the meridians at the same rim
displacements w, up to the coupled threshold, from the shell under the disk's uniform
pressure (the paper's 1D model, level 1) and from the two-way coupled problem with the
Stokes pressure (level 2) and the full traction (level 3). The paper's Fig. 2a compares
its 1D model with its 2D FSI the same way and claims "a very good agreement between 1D
and 2D, albeit deteriorating for larger theta near the boundary". One path per level
and angle, marched in w (12 steps) with the previous state as the predictor: a chain of
dependent solves, not independent cases, so it does not go through the sweep.
``fig2a.csv``: the rim's position per level and w (the deviation between levels).

    python fig2a.py [--quick] [--out DIR]
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from _common import parser, pyplot, write_csv

from skfsi import Channel, Flow, Fluid, Scene, Shell
from skfsi.checks import ConvergenceError
from skfsi.coupling import CoupledCap, CouplingError, CouplingOptions, predict_threshold
from skfsi.numerics.continuation import dlam_dw, equilibrium_at_w
from skfsi.shell import PRESSURE, CapModel


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    thetas = (35.0,) if args.quick else (35.0, 60.0, 90.0)
    plt = pyplot()
    fig, axs = plt.subplots(1, len(thetas), figsize=(4.2 * len(thetas), 4.2), squeeze=False)
    rows = []
    for ax, theta in zip(axs[0], thetas, strict=True):
        R = 15e-3
        shell = Shell(R=R, h=R / 50, theta=math.radians(theta), E=1.1e6)
        scene = Scene(shell, Channel(Rc=shell.R_p / 0.7), Fluid(), Flow(1e-3))
        model = CapModel.from_shell(scene.shell)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                w_end = predict_threshold(scene, 3).w_cr_over_R
            except CouplingError as exc:  # deep caps: the flow mesher's limits
                print(f"theta {theta:g}: level 3 failed ({exc}); shapes up to level 1's w")
                w_end = 0.8 * predict_threshold(scene, 1).w_cr_over_R
        ws = np.linspace(0.0, 1.0, 13)[1:] * w_end  # march in small steps, draw every third
        s = np.linspace(0.0, model.theta, 200)
        for level, style in ((1, "C0-"), (2, "C1--"), (3, "C3:")):
            prob = CoupledCap(model, scene.scales.R_over_Rc, CouplingOptions(shear=level == 3))
            q, lam = np.zeros(model.ndof), 0.0
            T = PRESSURE if level == 1 else prob.unit_traction(q)
            slope, dq = dlam_dw(model.loaded(T), q, 0.0)  # the path's tangent at rest
            for k, w in enumerate(ws):
                w_prev = ws[k - 1] if k else 0.0
                if dq is not None:  # predictor along the last state's tangent
                    q, lam = q + dq * (w - w_prev), lam + slope * (w - w_prev)
                try:
                    if level == 1:
                        st = equilibrium_at_w(model.loaded(PRESSURE), q, lam, w, "fig 2a")
                        q, lam, dq, slope = st.q, st.lam, st.dq_dw, st.slope
                    else:
                        st = prob.solve_at(w, q, lam, T)
                        q, lam, T, dq, slope = st.q, st.lam, st.traction, st.dq_dw, st.slope
                except (CouplingError, ConvergenceError) as exc:
                    print(f"theta {theta:g} level {level} w/R {w:.3f}: {exc}")
                    break
                if k % 3 != 2:
                    continue
                x, r = model.position(q, s)
                ax.plot(x, r, style, lw=1.2, label=f"level {level}" if k == 2 else None)
                rows.append(
                    dict(theta_deg=theta, level=level, w_over_R=w, x_rim=x[-1], r_rim=r[-1])
                )
        s0 = np.linspace(0, model.theta, 100)
        ax.plot(np.cos(s0) - 1, np.sin(s0), "k", lw=0.8, label="undeformed")
        ax.set_aspect("equal")
        ax.set_title(rf"$\theta$ = {theta:g}$^\circ$, R/h = 50, $\delta$ = 0.7", fontsize=10)
        ax.set_xlabel("x / R (flow →)")
        ax.set_ylabel("r / R")
        ax.legend(fontsize=7)
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "fig2a.png", dpi=150)
    write_csv(args.out / "fig2a.csv", rows)


if __name__ == "__main__":
    main()
