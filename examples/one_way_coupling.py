"""Teaching example: load the 1D shell with the traction of Stokes flow past the rigid cap.

One-way coupling, between levels 1 and 2 of skfsi's model hierarchy: the flow is solved
once around the undeformed cap (at unit Umax, Stokes is linear), its traction is handed
to the shell as a follower load that scales with the flow speed, and the shell's limit
point gives the speed at which this frozen load pattern would snap it. The full,
two-way coupling re-solves the flow on the deforming shape.

    python one_way_coupling.py            # the Fig. 1c shell (theta 30 deg, delta 0.6)
"""

from skfsi import fig1c_scene, theory
from skfsi.flow import drag
from skfsi.shell import CapModel, default_elements, snap


def main() -> None:
    scene = fig1c_scene()
    sh = scene.shell
    R_over_Rc = sh.R / scene.channel.Rc
    sol = drag(scene.delta, sh.theta)  # unit Umax, lengths in Rc
    model0 = CapModel(
        theta=sh.theta,
        h_over_R=sh.h_over_R,
        nu=sh.nu,
        elements=default_elements(sh.theta, sh.h_over_R),
    )
    tn, tt = sol.cap_traction(model0.gauss_s, R_over_Rc)  # per unit Umax, mu Umax / Rc
    # the shell's load multiplier lam scales a traction given in units of dp_b
    p_b = theory.dp_b(sh.E, sh.h, sh.R, sh.nu)
    unit = scene.fluid.mu * 1.0 / scene.channel.Rc / p_b  # traction scale at Umax = 1 m/s
    model = CapModel(
        theta=sh.theta,
        h_over_R=sh.h_over_R,
        nu=sh.nu,
        elements=model0.elements,
        load="traction",
        traction=(tn * unit, tt * unit),
    )
    res = snap(model)
    Umax_cr = res.lam_s  # lam multiplies the traction at Umax = 1 m/s
    Q_cr = 0.5 * Umax_cr * scene.channel.area / (1e-6 / 60)
    uniform = snap(model0)
    Umax_uniform = uniform.lam_s * p_b / (sol.dp * scene.fluid.mu / scene.channel.Rc)
    print(f"rigid-cap drag: Gamma = {sol.gamma:.4f} (series {theory.gamma(scene.delta):.4f})")
    print(f"one-way coupled snap: Umax = {1e3 * Umax_cr:.3f} mm/s, Q = {Q_cr:.1f} mL/min")
    print(f"uniform mean pressure instead (level 1): Umax = {1e3 * Umax_uniform:.3f} mm/s")
    r = theory.predict(scene)
    print(
        f"closed form (level 0): Q = {r.Q_cr_ml_min:.1f} mL/min; the experiment snapped at "
        f"{scene.Q / (1e-6 / 60):.0f} mL/min"
    )


if __name__ == "__main__":
    main()
