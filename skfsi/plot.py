"""Figures. Matplotlib is imported lazily with the non-interactive Agg backend."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .scales import ML_PER_MIN, MM

if TYPE_CHECKING:
    from .scene import Scene
    from .theory import TheoryResult


def _save(fig, path: str) -> None:
    """Write the figure to a temporary file beside ``path``, then rename it into place.

    A run killed while writing leaves no half-written figure under the user's name.
    """
    import os

    d, name = os.path.split(os.path.abspath(path))
    suffix = os.path.splitext(name)[1]
    # matplotlib creates the file, so it gets the user's umask (mkstemp's is 0600)
    tmp = os.path.join(d, f".{name}.{os.getpid()}.tmp{suffix}")
    try:
        fig.savefig(tmp, dpi=150, format=suffix.lstrip(".") or None)
        os.replace(tmp, os.path.join(d, name))
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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
    _save(fig, path)
    plt.close(fig)


def shell_chart(snap, path: str, tail=None, inverted=None, n_shapes: int = 6) -> None:
    """dp/E against w/R through the limit point, with meridian shapes up to snapping.

    ``snap`` is a :class:`skfsi.shell.Snapping`; ``tail`` (a ``Path``, optional) the path
    continued past the limit point, ``inverted`` (a ``State``, optional) the snapped state
    at the same pressure — computed by the caller: plots never run solvers.
    """
    import math

    import numpy as np

    plt = _pyplot()
    m = snap.model
    to_E = 2.0 * m.h_over_R**2 / math.sqrt(3.0 * (1.0 - m.nu**2))  # dp/E per unit lam
    tail = snap.path if tail is None else tail
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    pre = [s for s in snap.path.states if s.w <= snap.w_s]
    ax.plot(tail.w, tail.lam * to_E, color="0.6", lw=1, label="path past the limit point")
    ax.plot(
        [s.w for s in pre] + [snap.w_s],
        [s.lam * to_E for s in pre] + [snap.lam_s * to_E],
        "C0-",
        lw=2,
        label="stable branch",
    )
    ax.plot(
        snap.w_s,
        snap.lam_s * to_E,
        "C3o",
        label=rf"limit point: $\Delta p_s/E$ = {snap.lam_s * to_E:.4g}",
    )
    ax.set_xlabel("w / R")
    ax.set_ylabel(r"$\Delta p / E$")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=8)
    ax.set_title(
        rf"$\theta$ = {math.degrees(m.theta):.3g}$^\circ$, R/h = {1 / m.h_over_R:.4g}, "
        rf"$\nu$ = {m.nu:g}, rim {m.rim}",
        fontsize=10,
    )
    picks = np.linspace(0, len(pre) - 1, min(n_shapes, len(pre))).astype(int)
    cmap = plt.get_cmap("viridis")
    for j, i in enumerate(picks):
        x, r = m.shape(pre[i].q)
        bx.plot(x, r, color=cmap(j / max(1, len(picks))), lw=1, label=f"w/R = {pre[i].w:.3f}")
    x, r = m.shape(snap.limit.q)
    bx.plot(x, r, "C3", lw=2, label=f"limit, w/R = {snap.w_s:.3f}")
    if inverted is not None:
        x, r = m.shape(inverted.q)
        bx.plot(x, r, "k--", lw=1.5, label="snapped, same pressure")
    bx.set_aspect("equal")
    bx.set_xlabel("x / R (flow →)")
    bx.set_ylabel("r / R")
    bx.legend(fontsize=7, loc="best")
    _save(fig, path)
    plt.close(fig)


def flow_chart(sol, path: str, xlim: tuple[float, float] | None = None) -> None:
    """Streamlines over ``|u|`` (top) and pressure contours (bottom), like the paper's Fig. 1b.

    ``sol`` is a :class:`skfsi.flow.FlowSolution`; fields are dimensionless (``|u| / Umax``,
    ``p / (mu Umax / Rc)``).
    """
    import numpy as np
    from matplotlib.tri import Triangulation
    from skfem import ElementTriP2

    plt = _pyplot()
    mesh = sol.tube.mesh
    ux = sol.u[sol.basis_u.nodal_dofs[0]]
    ur = sol.u[sol.basis_u.nodal_dofs[1]]
    speed = np.hypot(ux, ur)
    psi = sol.stream_function()[sol.basis_u.with_element(ElementTriP2()).nodal_dofs[0]]
    tri = Triangulation(mesh.p[0], mesh.p[1], mesh.t.T)
    rim = sol.tube.rim
    xlim = xlim or (rim[0] - 1.5, rim[0] + 1.5)
    fig, axs = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    c0 = axs[0].tricontourf(tri, speed, levels=30, cmap="viridis")
    axs[0].tricontour(
        tri, psi, levels=np.linspace(psi.min(), psi.max(), 16)[1:-1], colors="w", linewidths=0.6
    )
    fig.colorbar(c0, ax=axs[0], label=r"$|u|/U_{max}$")
    plo, phi = np.percentile(sol.p_vertices, [2, 98])
    c1 = axs[1].tricontourf(tri, np.clip(sol.p_vertices, plo, phi), levels=30, cmap="RdBu_r")
    axs[1].tricontour(tri, np.clip(sol.p_vertices, plo, phi), levels=15, colors="k", linewidths=0.4)
    fig.colorbar(c1, ax=axs[1], label=r"$p/(\mu U_{max}/R_c)$")
    for ax in axs:
        if sol.tube.curve is not None:
            ax.plot(*sol.tube.curve.points.T, "k", lw=2)
        ax.set_xlim(*xlim)
        ax.set_ylim(0, 1)
        ax.set_aspect("equal")
        ax.set_ylabel("r / Rc")
    axs[1].set_xlabel("x / Rc")
    axs[0].set_title(f"Stokes flow, Γ = {sol.gamma:.5g}, {sol.dofs} dofs", fontsize=10)
    _save(fig, path)
    plt.close(fig)


def snap_chart(scene: Scene, results: dict, path: str) -> None:
    """The coupled threshold: flow rate along the path, shapes and traction at the threshold.

    ``results`` maps a level to its :class:`skfsi.coupling.Threshold`; nothing is computed
    here. Left: the flow rate in equilibrium with the rim displacement w along each
    level's path (its maximum is the threshold; the closed form is a line). Middle: the
    meridians at the threshold, beside the undeformed shell and the tube wall. Right: the
    normal and tangential traction on the shell at the threshold (levels 2, 3).
    """
    import numpy as np

    plt = _pyplot()
    S = scene.scales
    sh = scene.shell
    fig, (ax, bx, cx) = plt.subplots(
        1, 3, figsize=(13, 4), constrained_layout=True, gridspec_kw={"width_ratios": [1.2, 1, 1.2]}
    )
    colours = {0: "0.4", 1: "C0", 2: "C1", 3: "C3"}
    for level, res in sorted(results.items()):
        c = colours[level]
        label = f"level {level}: {res.Q_cr_ml_min:#.4g} mL/min"
        if res.w_cr_over_R is None:
            ax.axhline(res.Q_cr_ml_min, color=c, ls=":", label=label)
            continue
        order = np.argsort(res.path_w_over_R)
        ax.plot(
            res.path_w_over_R[order],
            S.Q_ml_min(res.path_Umax[order]),
            "o-" if level >= 2 else "-",
            color=c,
            ms=3,
            label=label,
        )
        ax.plot(res.w_cr_over_R, res.Q_cr_ml_min, "*", color=c, ms=12)
        if res.shape is not None:
            bx.plot(res.shape[0] / MM, res.shape[1] / MM, color=c, label=f"level {level}")
        if res.traction is not None:
            s_deg = np.degrees(res.traction[0])
            cx.plot(s_deg, res.traction[1], color=c, label=f"$t_n$, level {level}")
            cx.plot(s_deg, res.traction[2], color=c, ls="--", label=f"$t_t$, level {level}")
    ax.set_xlabel("rim displacement w / R")
    ax.set_ylabel("flow rate in equilibrium, Q (mL/min)")
    ax.legend(fontsize=8)
    ax.set_title("maximum along the path = snapping threshold", fontsize=10)
    s = np.linspace(0.0, sh.theta, 100)
    bx.plot(sh.R * (np.cos(s) - 1) / MM, sh.R * np.sin(s) / MM, "k:", lw=1, label="undeformed")
    bx.axhline(scene.channel.Rc / MM, color="k", lw=2, label="tube wall")
    bx.set_aspect("equal", adjustable="datalim")
    bx.set_xlabel("x (mm, flow →)")
    bx.set_ylabel("r (mm)")
    bx.legend(fontsize=8, loc="lower right")
    bx.set_title("shapes at the threshold", fontsize=10)
    cx.axhline(0, color="k", lw=0.5)
    cx.set_xlabel("colatitude s (deg)")
    cx.set_ylabel("traction on the shell at the threshold (Pa)")
    if cx.lines[1:]:
        cx.legend(fontsize=8)
    cx.set_title("$t_n < 0$ pushes downstream", fontsize=10)
    fig.suptitle(
        rf"$\theta$ = {np.degrees(sh.theta):.3g}$^\circ$, R/h = {1 / sh.h_over_R:.3g}, "
        rf"$\delta$ = {scene.delta:.3g}",
        fontsize=11,
    )
    _save(fig, path)
    plt.close(fig)


def loop_chart(res, path: str) -> None:
    """The valve's hysteresis loop (a :class:`skfsi.coupling.valve.LoopResult`).

    Left: the pressure drop along the coaxial section (the sensor) against the flow rate,
    each branch in its colour, the jumps (snap, reset) dashed, the lift-off marked; the
    whole valve's drop thin. Right: the seal force against the flow rate. Nothing is
    computed here.
    """
    import numpy as np

    plt = _pyplot()
    colours = {"open": "C0", "sealed": "C3", "lifted": "C2", "reset": "C1"}
    # the branches by their JSON names (``branch``), then what they are
    labels = {
        "open": "open: original shape",
        "sealed": "sealed: inverted, on the lip",
        "lifted": "lifted: inverted, off the lip",
        "reset": "reset: original shape again",
    }
    q, dp, dpt = res.Q_ml_min, res.dp_inner_Pa, res.dp_total_Pa
    br = np.array(res.branch)
    fig, (ax, bx) = plt.subplots(
        1, 2, figsize=(12, 4.5), constrained_layout=True, gridspec_kw={"width_ratios": [1.5, 1]}
    )
    seen = set()
    for i in range(len(q) - 1):
        same = br[i] == br[i + 1]
        c = colours[br[i + 1]] if same else "0.5"
        ax.plot(q[i : i + 2], dp[i : i + 2], color=c, ls="-" if same else "--", lw=2)
        ax.plot(q[i : i + 2], dpt[i : i + 2], color=c, ls="-" if same else "--", lw=0.7)
    for name in colours:
        sel = br == name
        if sel.any():
            ax.plot(q[sel], dp[sel], "o", color=colours[name], ms=4, label=labels[name])
            seen.add(name)
            bx.plot(q[sel], res.seal_force_N[sel], "o-", color=colours[name], ms=4)
    ax.axvline(res.snap_Q_ml_min, color="C3", lw=0.8, ls=":")
    ax.annotate("snap", (res.snap_Q_ml_min, 0), fontsize=8, rotation=90, va="bottom")
    if res.lift_Q_ml_min is not None:
        ax.axvline(res.lift_Q_ml_min, color="C2", lw=0.8, ls=":")
        ax.annotate("lift-off", (res.lift_Q_ml_min, 0), fontsize=8, rotation=90, va="bottom")
    if res.reset_Q_ml_min is not None:
        ax.axvline(res.reset_Q_ml_min, color="C1", lw=0.8, ls=":")
        ax.annotate("reset", (res.reset_Q_ml_min, 0), fontsize=8, rotation=90, va="bottom")
    ax.axhline(0, color="k", lw=0.5)
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("flow rate Q (mL/min; negative: reversed)")
    ax.set_ylabel("pressure drop (Pa)")
    ax.plot([], [], "k-", lw=2, label="coaxial section (the sensor)")
    ax.plot([], [], "k-", lw=0.7, label="whole valve, inlet to outlet")
    ax.plot([], [], "--", color="0.5", label="jump (snap, reset) or not computed")
    ax.legend(fontsize=8, loc="upper left")
    jump = "unsealed" if res.S_Pa_per_m is None else f"S = {res.S_Pa_per_m:.4g} Pa/m"
    ax.set_title(f"level {res.level}: snap {res.snap_Q_ml_min:.4g} mL/min, {jump}", fontsize=10)
    bx.axhline(0, color="k", lw=0.5)
    bx.set_xlabel("flow rate Q (mL/min)")
    bx.set_ylabel("seal force on the lip (N)")
    bx.set_title("the lip's ring force", fontsize=10)
    _save(fig, path)
    plt.close(fig)


def sweep_chart(pairs, varied: list[str], path: str, fixed: dict | None = None) -> None:
    """A sweep's critical flow rate against the first varied grid column.

    ``pairs`` are :func:`skfsi.sweep.records`' ``(case, record)`` of the grid; ``varied``
    its columns whose values change between rows, in the grid's order, ``fixed`` those
    it holds at one value (named in the title). One curve per
    level and per combination of the other varied columns; failed cases and cases
    without a record are left out (the title counts them). A log axis where Q_cr spans
    more than a decade.
    """
    plt = _pyplot()
    x_col, others = (varied[0], varied[1:]) if varied else (None, [])
    curves: dict[tuple, list[tuple[float, float]]] = {}
    missing = 0
    for i, (case, rec) in enumerate(pairs):
        res = (rec or {}).get("result") or {}
        q = res.get("Q_cr_ml_min")
        if rec is None or rec.get("status") != "ok" or q is None:
            missing += 1
            continue
        x = case.inputs[x_col] if x_col else float(i)
        label = (case.level, *(case.inputs[c] for c in others))
        curves.setdefault(label, []).append((x, q))
    fig, ax = plt.subplots(figsize=(5.5, 3.8), constrained_layout=True)
    markers = "os^D"
    for (level, *rest), pts in sorted(curves.items(), key=lambda kv: tuple(map(str, kv[0]))):
        pts.sort()
        name = f"level {level}" + "".join(
            f", {c} = {v:g}" for c, v in zip(others, rest, strict=True)
        )
        ax.plot(*zip(*pts, strict=True), marker=markers[level % 4], ms=4, label=name)
    qs = [q for pts in curves.values() for _, q in pts]
    if qs and min(qs) > 0 and max(qs) / min(qs) > 10.0:
        ax.set_yscale("log")
    ax.set_xlabel(x_col or "case")
    ax.set_ylabel(r"$Q_{cr}$ (mL/min)")
    n = len(pairs)
    title = f"sweep: {n - missing} of {n} cases"
    if missing:
        title += f" ({missing} failed or not computed)"
    if fixed:
        title += "; " + ", ".join(f"{c} = {v:g}" for c, v in fixed.items())
    ax.set_title(title, fontsize=9)
    if curves:
        ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    _save(fig, path)
    plt.close(fig)
