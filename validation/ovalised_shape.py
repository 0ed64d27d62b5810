"""The ovalised cap in 3-D: at the start of its branch and at its first instability.

The paper's theta = 60 deg, R/h = 50, nu = 0.5 cap held at a point, under uniform
pressure (level 1): the wave number n = 2 becomes unstable at 0.346 of the axisymmetric
fold; skfsi.shell.ovalised follows the bifurcated branch (K harmonics 0, 2, ..., 2 (K - 1))
to its first instability. Draws both states (matplotlib, the displacement exaggerated by
nothing: the shapes as they are) and writes them as VTU surfaces with the displacement
(meshio; ParaView). Writes ``ovalised_shape.png``, ``ovalised_start.vtu``,
``ovalised_snap.vtu``. ``--quick``: K = 4.
"""

from __future__ import annotations

import math

from _common import parser, pyplot

from skfsi.shell import CapModel, snap
from skfsi.shell import harmonic as hm
from skfsi.shell import ovalised as ov


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    K = 4 if args.quick else ov.HARMONICS
    m = CapModel(theta=math.radians(60.0), h_over_R=0.02, nu=0.5, elements=38)
    res = snap(m)
    chk = hm.shell_harmonics(res, 8)
    first = chk.first
    br = ov.ovalised_branch(first.crossing, first.n, K, lam_stop=2 * res.lam_s)
    prob = br.problem
    states = [(br.states[0], "start of the branch"), (br.snap_state or br.states[-1], br.end)]
    plt = pyplot()
    fig = plt.figure(figsize=(10, 4.6))
    for i, (st, what) in enumerate(states):
        ax = fig.add_subplot(1, 2, i + 1, projection="3d")
        X, Y, Z = prob.surface(st.q)
        ax.plot_surface(X, Y, Z, cmap="viridis", linewidth=0, antialiased=True, alpha=0.9)
        ax.set_title(
            f"{what}: p / p_fold = {st.lam / res.lam_s:.3f}\n"
            f"(n = {first.n}, K = {K}, rim w/R = {st.w:.3f})",
            fontsize=9,
        )
        ax.set_box_aspect((1, 1, 0.6))
        ax.set_axis_off()
    fig.tight_layout()
    args.out.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out / "ovalised_shape.png", dpi=130)
    print(f"wrote {args.out / 'ovalised_shape.png'}")
    for name, (st, _) in zip(("start", "snap"), states, strict=True):
        path = args.out / f"ovalised_{name}.vtu"
        prob.write_vtu(str(path), st.q)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
