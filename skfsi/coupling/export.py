"""A threshold's state as a file: the deformed shell and the flow around it (VTU).

``skfsi snap --vtu DIR`` writes one file per level: the Stokes flow around the shell's
deformed meridian at the level's threshold, on the flow mesh's quadratic triangles
(``triangle6``: the P2 velocity at its vertex and edge-midpoint nodes, the P1 pressure
interpolated to the midpoints), and the meridian itself as a polyline. In SI: points
``(x, r, 0)`` in m (pole at the origin, flow towards +x), ``velocity`` ``(u_x, u_r, 0)``
in m/s at the critical speed, ``pressure`` in Pa (zero mean normal stress at the
outlet). Cell data ``part``: 0 fluid, 1 shell. On the shell's points the velocity is zero
(no slip, quasi-static) and the pressure NaN: it jumps across the shell (the two faces'
values are the fluid's points on either side); what the flow does to the shell is
``traction`` there instead: the force per unit area of the fluid on the shell, both faces
and pressure and viscous parts together, ``(t_x, t_r, 0)`` in Pa, and its components
``traction_normal`` (along the normal towards the sphere's centre, upstream: ``< 0``
pushes downstream) and ``traction_tangential`` (along the meridian towards the rim), the
convention of :attr:`Threshold.traction <skfsi.coupling.Threshold>`. On the fluid's
points these three are NaN. ``2 pi int t_x r ds`` over the meridian is the drag.
meshio and ParaView read it.

For levels 2 and 3 the flow is the coupled one (solved again on the converged shape: the
same to the coupling's tolerance); level 1 loaded its shell with the rigid disk's uniform
pressure, so its file shows the flow that shape would see; level 0 has no shape.
"""

from __future__ import annotations

import numpy as np

from ..flow import OBSTACLE_FACES, FlowDomain, FlowSolution, solve_stokes
from ..geometry import Curve
from ..mesh import GradedSpec, MeshSpec
from ..scene import Scene
from .levels import Threshold
from .transfer import pole_region

__all__ = ["shell_traction", "threshold_curve", "threshold_flow", "write_threshold_vtu"]


def threshold_curve(scene: Scene, threshold: Threshold) -> Curve:
    """The threshold's deformed meridian as the flow's obstacle curve (lengths in Rc)."""
    if threshold.shape is None:
        raise ValueError(
            f"level = {threshold.level} has no shape at its threshold (the closed form): "
            "nothing to export"
        )
    sh = scene.shell
    pole = pole_region(sh.s_c)[1] * sh.R
    return Curve(np.hstack([pole, threshold.shape]).T / scene.channel.Rc)


def threshold_flow(
    scene: Scene, threshold: Threshold, spec: GradedSpec | MeshSpec | None = None
) -> FlowSolution:
    """Stokes flow around the threshold's deformed shell (per unit ``Umax``, lengths in
    ``Rc``, stresses in ``mu Umax / Rc``: :mod:`skfsi.flow`'s units), in the scene's
    domain (its inner tube too) on the mesh ``spec`` (default: the graded mesh)."""
    domain = FlowDomain.from_scene(scene, spec)
    return solve_stokes(domain.mesh(threshold_curve(scene, threshold)))


def shell_traction(sol: FlowSolution, points: np.ndarray):
    """The fluid's force per unit area on the shell at ``points`` (n, 2) of its meridian
    (from the pole to the rim, lengths in Rc): ``(t, t_n, t_t)``, ``t`` (2, n) axial and
    radial, both faces summed, and its normal and tangential parts (module docstring), in
    ``mu Umax / Rc``.

    Each face's traction (:meth:`~skfsi.flow.FlowSolution.traction`, at its facet
    quadrature points) interpolated in arclength to the points' projections on the
    obstacle curve.
    """
    s = sol.tube.curve.locate(points)
    t = np.zeros((2, len(points)))
    for face in OBSTACLE_FACES:
        s_flow, t_p, t_v = sol.traction(face)
        for k in range(2):
            t[k] += np.interp(s, s_flow, t_p[k] + t_v[k])
    d = np.gradient(points, axis=0).T  # the meridian's tangent, towards the rim
    tau = d / np.hypot(*d)
    n = np.vstack([-tau[1], tau[0]])  # towards the sphere's centre, upstream
    return t, np.sum(t * n, axis=0), np.sum(t * tau, axis=0)


def write_threshold_vtu(path: str, scene: Scene, threshold: Threshold, sol: FlowSolution) -> None:
    """Write the flow ``sol`` (:func:`threshold_flow`) at the threshold's critical speed
    and the deformed meridian to the VTU file ``path`` (module docstring)."""
    import meshio

    Rc, mu, U = scene.channel.Rc, scene.fluid.mu, threshold.Umax_cr
    m, basis = sol.tube.mesh, sol.basis_u
    nv = m.p.shape[1]
    # quadratic triangles: the vertices, then the midpoints of the edges (0 1), (1 2),
    # (0 2) -- scikit-fem's t2f order, which is VTK's (0 1), (1 2), (2 0)
    points = np.hstack([m.p, m.p[:, m.facets].mean(axis=1)]) * Rc
    triangles = np.vstack([m.t, nv + m.t2f]).T
    u = [
        np.concatenate([sol.u[basis.nodal_dofs[k]], sol.u[basis.facet_dofs[k]]]) * U for k in (0, 1)
    ]
    p = np.concatenate([sol.p, 0.5 * (sol.p[m.facets[0]] + sol.p[m.facets[1]])]) * mu * U / Rc
    shell = threshold.shape.T  # (n, 2), m
    n_fluid, n_shell = points.shape[1], len(shell)
    xyz = np.zeros((n_fluid + n_shell, 3))
    xyz[:n_fluid, :2] = points.T
    xyz[n_fluid:, :2] = shell
    velocity = np.zeros((len(xyz), 3))
    velocity[:n_fluid, 0], velocity[:n_fluid, 1] = u
    pressure = np.full(len(xyz), np.nan)
    pressure[:n_fluid] = p
    t, tn, tt = shell_traction(sol, shell / Rc)
    traction = np.full((len(xyz), 3), np.nan)
    traction[n_fluid:] = 0.0
    traction[n_fluid:, :2] = t.T * mu * U / Rc
    traction_n, traction_t = np.full(len(xyz), np.nan), np.full(len(xyz), np.nan)
    traction_n[n_fluid:], traction_t[n_fluid:] = tn * mu * U / Rc, tt * mu * U / Rc
    segments = n_fluid + np.column_stack([np.arange(n_shell - 1), np.arange(1, n_shell)])
    meshio.write(
        path,
        meshio.Mesh(
            xyz,
            [("triangle6", triangles), ("line", segments)],
            point_data={
                "velocity": velocity,
                "pressure": pressure,
                "traction": traction,
                "traction_normal": traction_n,
                "traction_tangential": traction_t,
            },
            cell_data={
                "part": [np.zeros(len(triangles), np.int32), np.ones(n_shell - 1, np.int32)]
            },
        ),
    )
