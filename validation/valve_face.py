"""The open valve's flow seeing the shell's face, not its mid-surface (issue 23, 5).

The open branch's threshold (the coupled maximum before the snap) is computed with the
flow around the shell's mid-surface (:class:`~skfsi.coupling.CoupledCap`), while the
lip touches the face, h/2 nearer; near the lip h/2 is comparable to the mesher's
``GAP_MIN``. Here the same threshold with the flow's obstacle moved towards the lip by
h/2 at the point nearest to it (:class:`~skfsi.coupling.valve.LiftedCap`, the window
between face and lip, the shift fading towards the pole) against the mid-surface's (and
the mid-surface's on that class's mesh, which resolves windows down to 1e-5 Rc): the
Fig. 1c shell at levels 2 and 3 with xi = delta = 0.6 (the lip at the rim's mirror
image), and at level 3 with xi = 0.5; L = 10 Rc. ``--quick``: level 3, xi = 0.6.
``valve_face.csv``.

    python valve_face.py [--quick] [--out DIR]
"""

from __future__ import annotations

import warnings
from dataclasses import replace

from _common import machine, parser, write_csv

from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import CouplingOptions, coupled_threshold
from skfsi.coupling.coupled import CoupledCap
from skfsi.coupling.valve import LiftedCap, contact_offset, lip_of
from skfsi.flow import FlowDomain
from skfsi.shell.model import CapModel


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    sc = fig1c_scene()
    model = CapModel.from_shell(sc.shell)
    R = sc.scales.R_over_Rc
    rows = []
    cases = [(3, 0.6)] if args.quick else [(2, 0.6), (3, 0.6), (3, 0.5)]
    for level, xi in cases:
        valve = replace(sc, inner_tube=InnerTube.from_xi(xi, sc.channel, 10 * sc.channel.Rc))
        domain = FlowDomain.from_scene(valve)
        opts = CouplingOptions(shear=level == 3)
        offset = contact_offset(model, "face")
        lip = lip_of(domain.inner, R)
        out = {}
        for name, problem in (
            ("mid-surface", CoupledCap(model, R, opts, domain)),
            # the lifted branch's domain (windows meshed down to WINDOW_GAP_MIN) alone
            ("mid-surface, window mesh", LiftedCap(model, R, opts, domain, 0.0, lip)),
            ("face", LiftedCap(model, R, opts, domain, offset, lip)),
        ):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                th = coupled_threshold(model, R, problem=problem)
            out[name] = th
            Q = sc.scales.Q_ml_min(sc.scales.umax_from_lam(th.lam))
            rows.append(
                dict(
                    level=level,
                    xi=xi,
                    flow_sees=name,
                    Q_cr_ml_min=Q,
                    w_cr_over_R=th.w,
                    lip_gap_Rc=th.lip_gap,
                    rim_reaches_lip=th.rim_reaches_lip,
                    flow_solves=th.flow_solves,
                    half_thickness_Rc=offset * R,
                )
            )
        change = out["face"].lam / out["mid-surface"].lam - 1.0
        mesh = out["mid-surface, window mesh"].lam / out["mid-surface"].lam - 1.0
        rows[-1]["face_over_mid_minus_1"] = change
        rows[-2]["face_over_mid_minus_1"] = mesh
        print(
            f"level {level}, xi {xi}: Q_cr {rows[-3]['Q_cr_ml_min']:.5f} (mid-surface) -> "
            f"{rows[-1]['Q_cr_ml_min']:.5f} mL/min (face): {100 * change:+.3f} % (the window "
            f"mesh alone {100 * mesh:+.3f} %); h/2 = "
            f"{offset * R:.4f} Rc, the face's gap to the lip at the threshold "
            f"{out['face'].lip_gap:.4f} Rc"
        )
    write_csv(args.out / "valve_face.csv", rows)
    print(f"machine: {machine()}")


if __name__ == "__main__":
    main()
