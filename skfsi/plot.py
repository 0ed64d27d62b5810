"""Figures. Matplotlib is imported lazily with the non-interactive Agg backend."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .scene import Scene
    from .theory import TheoryResult

ML_PER_MIN = 1e-6 / 60.0


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def theory_chart(scene: Scene, res: TheoryResult, path: str) -> None:
    """Mean pressure drop dp_W against flow rate, with the snapping pressure dp_s.

    Stokes flow is linear, so dp_W grows linearly with Q; the closed form predicts
    snapping where it crosses dp_s (level 0 of the model hierarchy).
    """
    import numpy as np

    plt = _pyplot()
    q_cr = res.Q_cr / ML_PER_MIN
    q = scene.Q / ML_PER_MIN
    qq = np.linspace(0.0, 1.6 * max(q, q_cr), 200)
    fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
    ax.plot(qq, res.dp_w * qq / q, color="C0", label=r"$\Delta p_W(Q)$ (disk in tube, eq. 2)")
    ax.axhline(
        res.dp_s,
        color="C3",
        ls="--",
        label=rf"$\Delta p_s = {res.prefactor:g}\,\theta\,\Delta p_b$ = {res.dp_s:.3g} Pa",
    )
    ax.axvline(q_cr, color="k", lw=0.8)
    ax.annotate(
        f"$Q_{{cr}}$ = {q_cr:.3g} mL/min\n$F$ = {res.F:.3g}",
        (q_cr, res.dp_s),
        xytext=(8, -38),
        textcoords="offset points",
    )
    ax.plot(
        [q],
        [res.dp_w],
        "o",
        color="C1",
        label=f"scene: Q = {q:.3g} mL/min, $C_Y$ = {res.cauchy:.3g}",
    )
    ax.set_xlabel("flow rate Q (mL/min)")
    ax.set_ylabel("mean pressure drop (Pa)")
    sh = scene.shell
    ax.set_title(
        rf"$\theta$ = {np.degrees(sh.theta):.3g}$^\circ$, R/h = {1 / sh.h_over_R:.3g}, "
        rf"$\delta$ = {res.delta:.3g}",
        fontsize=10,
    )
    ax.set_xlim(0, qq[-1])
    ax.set_ylim(0, None)
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=150)
    plt.close(fig)
