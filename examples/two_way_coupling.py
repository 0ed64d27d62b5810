"""Teaching example: the snapping threshold of the Fig. 1c shell, two-way coupled.

The flow pushes the shell, the shell's new shape changes the flow. In Stokes flow the
traction on a *fixed* shape is proportional to the flow speed, so the coupled problem
has one unknown speed per shape. skfsi prescribes the rim's axial displacement w and
solves for the shape, the speed and the traction together (a fixed point on the
traction: shell -> Stokes -> traction, accelerated by IQN-ILS). Along w, the speed in
equilibrium rises, peaks and falls: the peak is where the shell snaps under a flow
rate that is slowly increased.

    python two_way_coupling.py
"""

from skfsi import fig1c_scene
from skfsi.coupling import LEVEL_NAMES, predict_threshold


def main() -> None:
    scene = fig1c_scene()  # R = 15 mm, h = 0.23 mm, theta = 30 deg, Rc = 12.5 mm, E = 1.1 MPa
    print(
        f"delta = {scene.delta:.3f}, R/h = {1 / scene.h_over_R:.1f}, C_Y at 100 mL/min = "
        f"{scene.cauchy:.4f}"
    )
    results = {}
    for level in (0, 1, 2, 3):
        # 0: dp_s = c theta dp_b against the disk formula dp_W (closed form)
        # 1: the shell under a uniform live pressure equal to the disk's FE pressure drop
        # 2: the shell under the Stokes pressure of its own deforming shape
        # 3: the same with the viscous shear: the full traction of the flow
        r = predict_threshold(scene, level)
        results[level] = r
        where = "" if r.w_cr_over_R is None else f", rim displacement w/R = {r.w_cr_over_R:.4f}"
        print(
            f"level {level} ({LEVEL_NAMES[level]}): Q_cr = {r.Q_cr_ml_min:.1f} mL/min, "
            f"C_Y^cr = {r.cauchy_cr:.4f}{where} [{r.seconds:.2f} s]"
        )
    coupled = results[3]
    print(
        f"the coupled path: {len(coupled.history)} shapes, {coupled.iterations} Stokes "
        "solves; passes per shape: " + ", ".join(str(h["passes"]) for h in coupled.history)
    )
    gain = results[1].Q_cr_ml_min / results[3].Q_cr_ml_min - 1
    print(f"the uniform-pressure model (level 1) is {100 * gain:.0f} % above the coupled one:")
    print("the flow's load concentrates at the rim, and the shear pushes too.")
    print(
        "The experiment snapped at 100 mL/min: every model is above it, the coupled one by "
        f"{100 * (coupled.Q_cr_ml_min / 100 - 1):.0f} % (C_Y's uncertainty is about 25 %)."
    )


if __name__ == "__main__":
    main()
