"""Teaching example: load the 1D shell with the traction of Stokes flow past the rigid cap.

One-way coupling, between levels 1 and 2 of skfsi's model hierarchy: the flow is solved
once around the undeformed cap (at unit Umax, Stokes is linear), its traction is handed
to the shell as a follower load that scales with the flow speed, and the shell's limit
point gives the speed at which this frozen load pattern would snap it. The full,
two-way coupling re-solves the flow on the deforming shape.

It prints the snapping flow rate of the Fig. 1c shell at each level and compares the
three with the experiment, which snapped at 100 mL/min: below all three thresholds.

    python one_way_coupling.py            # the Fig. 1c shell (theta 30 deg, delta 0.6)
"""

from skfsi import fig1c_scene, theory
from skfsi.flow import drag
from skfsi.shell import CapModel, default_elements, snap


def main() -> None:
    scene = fig1c_scene()
    sh = scene.shell
    sc = scene.scales  # every unit factor between SI and the solvers' variables
    sol = drag(scene.delta, sh.theta)  # unit Umax, lengths in Rc
    model0 = CapModel(
        theta=sh.theta,
        h_over_R=sh.h_over_R,
        nu=sh.nu,
        elements=default_elements(sh.theta, sh.h_over_R),
    )
    tn, tt = sol.cap_traction(model0.gauss_s, sc.R_over_Rc)  # per unit Umax, mu Umax / Rc
    # the shell's load multiplier lam of a traction given in mu Umax / Rc, per m/s of Umax
    unit = sc.lam_per_umax
    model = CapModel(
        theta=sh.theta,
        h_over_R=sh.h_over_R,
        nu=sh.nu,
        elements=model0.elements,
        load="traction",
        traction=(tn * unit, tt * unit),
    )
    umax_traction = snap(model).lam_s  # lam multiplies the traction at Umax = 1 m/s
    umax_uniform = snap(model0).lam_s / (sol.dp * unit)  # the FE mean pressure drop, uniform
    r = theory.predict(scene)
    levels = (
        (f"level 0: closed form (eq. 3, c = {r.prefactor:.2f})", r.Umax_cr),
        ("level 1: shell under the FE mean pressure drop (uniform)", umax_uniform),
        ("one-way level 2: shell under the rigid cap's FE traction", umax_traction),
    )
    print(f"rigid-cap drag: Gamma = {sol.gamma:.4f} (series {theory.gamma(scene.delta):.4f})")
    print("snapping flow rate of the Fig. 1c shell:")
    width = max(len(name) for name, _ in levels)
    for name, umax in levels:
        print(f"  {name:<{width}}  Q_cr = {sc.Q_ml_min(umax):5.1f} mL/min")

    q_exp = sc.Q_ml_min(scene.flow.Umax)
    high = [sc.Q_ml_min(umax) / q_exp - 1 for _, umax in levels]
    # The C_Y budget of tests/test_theory.py (SI eqs. S1-S2): mu 5 %, E 10 %, h 10 % (x3).
    c_y, d_c_y = theory.cauchy_uncertainty(
        scene.fluid.mu,
        scene.flow.Umax,
        sh.R,
        sh.E,
        sh.h,
        sh.nu,
        d_mu=0.05 * scene.fluid.mu,
        d_E=0.1 * sh.E,
        d_h=0.1 * sh.h,
    )
    short = [1 - q_exp / sc.Q_ml_min(umax) for _, umax in levels]  # C_Y / F short of 1
    rel = d_c_y / c_y
    beyond = [name.split(":")[0] for (name, _), s in zip(levels, short, strict=True) if s > rel]
    where = "all within it" if not beyond else f"{', '.join(beyond)} just beyond it"
    print(
        f"the experiment snapped at {q_exp:.0f} mL/min, below all three thresholds: the "
        f"models are {100 * min(high):.0f}-{100 * max(high):.0f} % high for this shell, i.e. "
        f"its C_Y was {100 * min(short):.0f}-{100 * max(short):.0f} % short of F; one "
        f"standard uncertainty of C_Y (h, E, mu) is {100 * rel:.0f} %: {where}"
    )


if __name__ == "__main__":
    main()
