"""The valve's pressure-flow loop, its seal force and its pressure jump S (issue 14, 3-4).

``skfsi loop``'s computation (:func:`skfsi.coupling.valve.predict_loop`) for the Fig. 1c
shell in the valve (xi = delta = 0.6, the lip at the mirror image of the undeformed rim,
L = 10 Rc) at levels 2 and 3 with the face contact (the default) and at level 3 with the
mid-surface contact, and for the paper's two valve shells (level 3, face) on a sharp lip
and on a 0.5 mm lip wall (its edge a full round):

* ``valve_loop.csv``: every state of every loop (branch, Q, w, the sensor's and the whole
  valve's pressure drop, the seal force); ``valve_loop_summary.csv``: the snap, lift-off
  and reset flow rates, the jump S at the snap, the cost; the open channel's reset
  (``coupled_minimum`` without the inner tube) beside the valve's;
* ``valve_S.csv``: S_bar of the deformable valve at the snap against the rigid caps'
  (:func:`skfsi.flow.valve`, the undeformed and the mirrored cap) and eq. 4; and its limit
  as the shell stiffens (E x 1, 10, 100 at 12 mL/min, the cap held on the lip);
* ``valve_loop.png``: the loops (pressure against flow rate, the branches marked) and the
  seal force.

``--quick``: the Fig. 1c loop at level 2 on a coarse mesh (size 2), the S table without
its E limit.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import replace

import numpy as np
from _common import machine, parser, pyplot, write_csv

from skfsi import InnerTube, fig1c_scene, theory
from skfsi.coupling import CoupledCap, CouplingOptions, coupled_minimum
from skfsi.coupling.valve import SealedCap, predict_loop, valve_pressures
from skfsi.flow import FlowDomain, valve
from skfsi.mesh import GradedSpec
from skfsi.scene import Channel, Flow, Fluid, Scene, Shell
from skfsi.shell import CapModel, is_bistable
from skfsi.shell.reset import shell_reset


def scenes(quick: bool) -> list[tuple[str, Scene, int, str]]:
    sc = fig1c_scene()
    fig1c = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))
    if quick:
        return [("Fig. 1c", fig1c, 2, "face")]
    cases = [
        ("Fig. 1c", fig1c, 2, "face"),
        ("Fig. 1c", fig1c, 3, "face"),
        ("Fig. 1c", fig1c, 3, "mid-surface"),
    ]
    for h, th, xi in ((0.267, 53.0, 0.76), (0.273, 63.0, 0.91)):
        Rc = 22.5 * math.sin(math.radians(th)) / xi
        ch = Channel.from_lab(Rc)
        s = Scene(
            Shell.from_lab(22.5, h, th, 1.1, 0.5),
            ch,
            Fluid(),
            Flow.from_lab(100.0, ch),
            InnerTube.from_xi(xi, ch, 10 * ch.Rc),
        )
        cases.append((f"valve shell theta {th:g} deg", s, 3, "face"))
        cases.append((f"valve shell theta {th:g} deg, 0.5 mm lip", s, 3, "face"))
    return cases


def open_reset(scene: Scene, level: int, spec) -> float:
    """The reset in the open channel (no inner tube), mL/min: what design reported before."""
    S = scene.scales
    model = CapModel.from_shell(scene.shell)
    rs = shell_reset(model)
    opts = CouplingOptions(shear=level == 3, mesh=spec)
    cm = coupled_minimum(model, S.R_over_Rc, rs.segment, rs.state_min, opts)
    return S.Q_ml_min(S.umax_from_lam(cm.lam))


def stiffening(spec) -> list[dict]:
    """S_bar of the Fig. 1c valve held on the lip as E grows, against the rigid valve's."""
    rows = []
    rigid = valve(0.6, math.radians(30.0), 10.0, spec).S_bar
    for factor in (1.0, 10.0, 100.0):
        sc = fig1c_scene()
        sc = replace(sc, shell=replace(sc.shell, E=sc.shell.E * factor))
        sc = replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))
        S = sc.scales
        model = CapModel.from_shell(sc.shell)
        domain = FlowDomain.from_scene(sc, spec)
        opts = CouplingOptions()
        lam = 2 * 12e-6 / 60 / sc.channel.area * S.lam_per_umax
        cap = CoupledCap(model, S.R_over_Rc, opts, domain)
        o = cap.solve_at_load(lam, np.zeros(model.ndof), cap.unit_traction(np.zeros(model.ndof)), 0)
        sealed = SealedCap(model, S.R_over_Rc, opts, domain)
        x0, cp0, mode = sealed.pressed(is_bistable(model)[1].q)
        T0 = sealed.unit_traction(x0[: model.ndof], cp0)
        st = sealed.solve_at_load(lam, x0, T0, cp0.s, 0.0, mode=mode)
        jump = (valve_pressures(st.solution, domain.inner)[0] - valve_pressures(o.solution,
                domain.inner)[0]) / 10.0  # fmt: skip
        rows.append(
            dict(
                E_factor=factor,
                S_bar=jump,
                S_bar_rigid=rigid,
                rel_to_rigid=jump / rigid - 1.0,
                seal_force_sign=math.copysign(1.0, st.force),
            )
        )
        print(f"E x {factor:g}: S_bar {jump:.5f}, rigid {rigid:.5f} ({jump / rigid - 1:+.2e})")
    return rows


def main() -> int:
    args = parser(__doc__.splitlines()[0]).parse_args()
    t0 = time.perf_counter()
    print(f"machine: {machine()}")
    spec = GradedSpec(size=2.0) if args.quick else None
    points, summary, s_rows = [], [], []
    loops = []
    for label, sc, level, contact in scenes(args.quick):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lip = 0.5e-3 if "0.5 mm lip" in label else 0.0
            res = predict_loop(sc, level, CouplingOptions(mesh=spec), contact=contact, lip=lip)
        loops.append((f"{label} ({contact})", level, res))
        for i, br in enumerate(res.branch):
            points.append(
                dict(
                    case=label,
                    level=level,
                    contact=contact,
                    branch=br,
                    Q_ml_min=res.Q_ml_min[i],
                    w_over_R=res.w_over_R[i],
                    dp_inner_Pa=res.dp_inner_Pa[i],
                    dp_total_Pa=res.dp_total_Pa[i],
                    seal_force_N=res.seal_force_N[i],
                )
            )
        xi, th, L = sc.xi, sc.shell.theta, sc.inner_tube.length / sc.channel.Rc
        rigid = valve(xi, th, L, spec).S_bar if abs(xi - sc.delta) < 1e-9 else math.nan
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            q_open_reset = open_reset(sc, level, spec)
        summary.append(
            dict(
                case=label,
                level=level,
                contact=contact,
                lip_mm=res.lip_mm,
                xi=xi,
                snap_Q_ml_min=res.snap_Q_ml_min,
                rim_reaches_lip=res.rim_reaches_lip,
                lift_Q_ml_min=res.lift_Q_ml_min,
                reset_Q_ml_min=res.reset_Q_ml_min,
                reset_open_channel_Q_ml_min=q_open_reset,
                seal_force_at_snap_N=float(res.seal_force_N[list(res.branch).index("sealed")])
                if "sealed" in res.branch
                else math.nan,
                seal_mode=res.seal_mode,
                S_Pa_per_m=res.S_Pa_per_m,
                flow_solves=res.flow_solves,
                seconds=res.seconds,
                notes=" | ".join(res.notes),
            )
        )
        s_rows.append(
            dict(
                case=label,
                level=level,
                contact=contact,
                lip_mm=res.lip_mm,
                xi=xi,
                L_over_Rc=L,
                S_bar_deformable_at_snap=res.S_bar,
                S_bar_rigid=rigid,
                S_bar_eq4=theory.valve_S_bar(xi),
                deformable_over_rigid=res.S_bar / rigid,
                rigid_over_eq4=rigid / theory.valve_S_bar(xi),
            )
        )
        print(
            f"{label} level {level} ({contact}): snap {res.snap_Q_ml_min:.4g}, lift "
            f"{res.lift_Q_ml_min}, "
            f"reset {res.reset_Q_ml_min} (open channel {q_open_reset:.4g}) mL/min; S_bar "
            f"{res.S_bar:.4g} (rigid {rigid:.4g}, eq. 4 {theory.valve_S_bar(xi):.4g}); "
            f"{res.flow_solves} solves, {res.seconds:.1f} s",
            flush=True,
        )
    write_csv(args.out / "valve_loop.csv", points)
    write_csv(args.out / "valve_loop_summary.csv", summary)
    write_csv(args.out / "valve_S.csv", s_rows)
    if not args.quick:
        write_csv(args.out / "valve_stiffening.csv", stiffening(spec))
    plot(loops, args.out)
    print(f"valve_loop: {time.perf_counter() - t0:.1f} s")
    return 0


def plot(loops, out) -> None:
    plt = pyplot()
    n = len(loops)
    fig, axes = plt.subplots(2, n, figsize=(4.2 * n, 7), constrained_layout=True, squeeze=False)
    colours = {"open": "C0", "sealed": "C3", "lifted": "C2", "reset": "C1"}
    for k, (label, level, res) in enumerate(loops):
        ax, bx = axes[0, k], axes[1, k]
        br = np.array(res.branch)
        for i in range(len(br) - 1):
            same = br[i] == br[i + 1]
            c = colours[br[i + 1]] if same else "0.5"
            ax.plot(res.Q_ml_min[i : i + 2], res.dp_inner_Pa[i : i + 2], color=c,
                    ls="-" if same else "--")  # fmt: skip
        for name, c in colours.items():
            sel = br == name
            ax.plot(res.Q_ml_min[sel], res.dp_inner_Pa[sel], "o", color=c, ms=3, label=name)
            bx.plot(res.Q_ml_min[sel], res.seal_force_N[sel], "o-", color=c, ms=3)
        ax.axhline(0, color="k", lw=0.5)
        ax.axvline(0, color="k", lw=0.5)
        ax.set_title(f"{label}, level {level}", fontsize=9)
        ax.set_xlabel("Q (mL/min)")
        ax.set_ylabel("dp along the coaxial section (Pa)")
        bx.set_xlabel("Q (mL/min)")
        bx.set_ylabel("seal force (N)")
        if k == 0:
            ax.legend(fontsize=7)
    fig.savefig(out / "valve_loop.png", dpi=130)
    print(f"wrote {out / 'valve_loop.png'}")


if __name__ == "__main__":
    sys.exit(main())
