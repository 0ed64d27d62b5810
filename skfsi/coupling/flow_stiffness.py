r"""The flow's own load stiffness of wave number n at a coupled state (issue 21, item 2).

The harmonic check (:mod:`skfsi.shell.harmonic`) holds a coupled state's traction as a
follower load: the force per ``ds dvarphi`` is ``t_n N + t_t |N| tau`` (``N = X_2 x X_1``,
``tau = X_1 / |X_1|``) with the values ``t_n``, ``t_t`` fixed, so that ``K_n``'s load
stiffness linearises only how that fixed traction turns and stretches with the shell.
The flow answers the mode's shape as well: its traction of wave number n
(:mod:`skfsi.flow.shape_derivative`, by domain mapping: the Lagrangian perturbation of
the consistent reaction, per unit *reference* area, i.e. the Piola traction ``P``).

**The split.** With ``j = |N| / |N_0|`` the area ratio and ``t = P / j`` the traction per
deformed area, ``P |N_0| = t_n N + t_t |N| tau + t_c |N| c`` exactly (``c = tau x n``, the
base state's ``t_c = 0``). Its linearisation about the base state is

.. math::

    |N_0|\,\delta P = \underbrace{t_n\,\delta N + t_t\,\delta(|N|\tau)}_{\text{follower,
        already in } K_n}
      + |N_0|\,(\delta t_n\, n_0 + \delta t_t\, \tau_0 + \delta t_c\, c_0),

so the flow adds only the change of the traction's components in the moving frame,

.. math::

    \delta t_n &= \delta P\cdot n_0 - t_n\,\delta j - t_t\, n_0\cdot\delta\tau, \\
    \delta t_t &= \delta P\cdot \tau_0 - t_t\,\delta j - t_n\, \tau_0\cdot\delta n, \\
    \delta t_c &= \delta P\cdot c_0 - t_n\, c_0\cdot\delta n - t_t\, c_0\cdot\delta\tau,

with, for ``delta X = (U_x cos, U_r cos, V sin)`` about ``X_0 = (psi, phi)``, ``J = |X_1|``
(``'`` = d/ds, the colatitude): ``delta j = (U_r + n V)/phi + (psi' U_x' + phi' U_r')/J^2``,
``tau_0 . delta n = -n_0 . delta tau = (phi' U_x' - psi' U_r')/J^2`` (cos),
``c_0 . delta n = (-n phi' U_x + (n U_r + V) psi')/(phi J)`` and ``c_0 . delta tau = V'/J``
(sin). A rigid rotation about the axis (n = 0, ``V = phi``) turns the flow with the shell:
the rest vanishes (``tests/test_flow_stiffness.py``). At level 2 (pressure only) the load
is ``t_n N``: only ``delta t_n n_0`` is added (its ``t_t`` term, the turning of the shear
into the normal, stays: ``t_n`` is the normal component of the full traction).

**Discretely** everything is done on the flow's obstacle nodes as the transfer does
(:mod:`skfsi.coupling.transfer`): the consistent nodal forces ``F_i`` and their
perturbations ``delta F_i`` (per radian; per unit ``phi_weight`` for n >= 1, which with
the harmonic matrices' omitted factor 1/2 is the same pairing), at the nodes' material
coordinates ``s_i``; the rest ``delta F_i - F_n,i (delta j n_0 + delta n) - F_t,i (delta j
tau_0 + delta tau)`` is paired with the shell's test functions there,
``A_n[k, l] = (Rc/R)^2 sum_i rest_i(e_l) . N_k(s_i)``. The shell's mode displacement goes
to the flow's obstacle vertices through the meridian polyline the flow sees (its
vertices at material points, linear between them), lengths times ``R / Rc``. ``K_n``
becomes ``K_n - lam c_p A_n`` (:attr:`skfsi.shell.harmonic.StateForms.flow`); ``A_n`` is
dense and not symmetric.

Cost: one factorisation of the Stokes system of wave number n per state and n, and one
back-substitution per shell dof (~6 per node), batched.
"""

from __future__ import annotations

import time

import numpy as np

from ..flow.shape_derivative import EXTENSIONS, Extension, ShapeDerivative
from ..flow.solution import OBSTACLE_FACES
from ..shell.harmonic_element import NODE_DOFS
from .transfer import material_coordinates, meridian

__all__ = ["FlowStiffness", "flow_stiffness"]


def _mode_basis(model, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values and s-derivatives (3, len(s), ndof) of the mode's (U_x, U_r, V) at the
    colatitudes ``s`` per harmonic dof (6 per node); zero in a rod's region s < s_c."""
    ndof = NODE_DOFS * (model.elements + 1)
    s = np.asarray(s, dtype=float)
    val = np.zeros((3, s.size, ndof))
    der = np.zeros((3, s.size, ndof))
    on = np.flatnonzero(s >= model.s[0] - 1e-12)
    if on.size == 0:
        return val, der
    e, N, D = model.interpolation(np.clip(s[on], model.s[0], model.s[-1]))
    for k in range(4):  # (value a, slope a, value b, slope b)
        node = e + (k // 2)
        for f in range(3):
            dof = NODE_DOFS * node + 2 * f + (k % 2)
            val[f, on, dof] += N[:, k]
            der[f, on, dof] += D[:, k]
    return val, der


class FlowStiffness:
    """The flow's load stiffness ``A_n`` beyond the follower's, at one coupled state.

    Parameters
    ----------
    model : CapModel
        The shell.
    q : array
        The state's axisymmetric dofs.
    solution : FlowSolution
        The state's converged flow at unit speed (P2-P1, :attr:`CoupledState.solution`),
        on the mesh of ``meridian(model, q, R_over_Rc)``.
    R_over_Rc : float
        The shell's radius over the tube's.
    shear : bool
        Level 3 (the whole traction held) or level 2 (its normal component only).
    kind : str
        The extension of the wall's displacement into the fluid
        (:data:`skfsi.flow.shape_derivative.EXTENSIONS`).

    Calling it with ``n`` gives ``A_n`` (dense, (ndof, ndof), per unit ``c_p`` and unit
    ``lam``, the physical harmonic dofs), cached; :meth:`parts` the total and follower
    parts separately.
    """

    def __init__(
        self, model, q, solution, R_over_Rc: float, shear: bool = True, kind: str = "harmonic"
    ) -> None:
        if solution is None:
            raise ValueError("the coupled state keeps no flow solution (CoupledState.solution)")
        if kind not in EXTENSIONS:
            raise ValueError(f"kind = {kind!r} is not one of {EXTENSIONS}")
        self.model, self.q, self.solution = model, np.asarray(q, dtype=float), solution
        self.scale = float(R_over_Rc)
        self.shear, self.kind = bool(shear), kind
        #: n = 0: also the torsion's columns (V, V'; unloaded and removed from K_0)
        self.torsion = False
        self.seconds = 0.0
        self._cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _geometry(self):
        if hasattr(self, "_geo"):
            return self._geo
        model, q, sol = self.model, self.q, self.solution
        curve, s_vertices = meridian(model, q, self.scale)
        tube = sol.tube
        if curve.points.shape != tube.curve.points.shape or not np.allclose(
            curve.points, tube.curve.points, atol=1e-9
        ):
            raise ValueError("the flow solution is not on the meridian of the state q")
        mesh = tube.mesh
        b = mesh.boundaries

        held = np.unique(np.concatenate([mesh.facets[:, b[f]].ravel() for f in OBSTACLE_FACES]))
        s_held = material_coordinates(curve, s_vertices, mesh.p[:, held])
        # the polyline's vertices -> the held vertices, linearly in s between them
        W = np.array([np.interp(s_held, s_vertices, e) for e in np.eye(s_vertices.size)]).T
        s_nodes = material_coordinates(curve, s_vertices, sol.nodes)
        geo = dict(held=held, W=W, s_vertices=s_vertices, s_nodes=s_nodes)
        # the base state at the nodes: frame, radius, stretch, nodal forces (n, t parts)
        on = np.clip(s_nodes, model.s[0], model.s[-1])
        nrm, tan, J = model.frame(q, on)
        phi = model.position(q, on)[1]
        F = sol.force
        geo.update(nrm=nrm, tan=tan, J=J, phi=phi, Fn=np.sum(F * nrm, 0), Ft=np.sum(F * tan, 0))
        geo["rod"] = s_nodes < model.s[0] - 1e-12  # forces there go to the rod
        self._geo = geo
        return geo

    def parts(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """``(total, follower)``: the load stiffness of the flow's whole Piola traction
        perturbation and of the follower part it contains, (ndof, ndof) each, on the
        nodes (``A_n`` is their difference, its normal part at level 2)."""
        n = int(n)
        if n in self._cache:
            return self._cache[n]
        t0 = time.perf_counter()
        model, sol, g = self.model, self.solution, self._geometry()
        ndof = NODE_DOFS * (model.elements + 1)
        # the mode at the polyline's vertices, then at the held mesh vertices (Rc)
        val_v, _ = _mode_basis(model, g["s_vertices"])
        disp = self.scale * (g["W"] @ val_v).transpose(2, 0, 1)  # (ndof, 3, n_held), Rc
        sd = ShapeDerivative(sol, n)
        if not np.allclose(sd.system.scalar_doflocs(sd.system.obstacle), sol.nodes, atol=1e-12):
            raise ValueError("the mode-n system's obstacle nodes differ from the solution's")
        ext = Extension(sol.tube, n, g["held"], self.kind)
        # the columns that move the obstacle (for n = 0 not the torsion: it is not loaded)
        cols = np.flatnonzero(np.abs(disp).reshape(ndof, -1).max(axis=1) > 0.0)
        if n == 0 and not self.torsion:
            cols = cols[(cols % NODE_DOFS) < 4]
        Vs = np.stack([ext(disp[k]) for k in cols])
        dF = np.zeros((ndof, 3, sol.nodes.shape[1]))
        # per unit harmonic dof (disp is in Rc); the refinement step changes A_n by ~1e-9
        dF[cols] = sd.solve_many(Vs, refine=False)[1]
        # the follower part at the nodes, from the shell's kinematics
        val, der = _mode_basis(model, g["s_nodes"])
        Ux, Ur, V = val
        dUx, dUr, dV = der
        nrm, tan, J, phi = g["nrm"], g["tan"], g["J"], g["phi"]
        dpsi, dphi = (J * tan)[:, :, None]
        J2 = (J**2)[:, None]
        safe = np.where(phi > 1e-12, phi, np.inf)[:, None]  # the axis: its force vanishes
        dj = (Ur + n * V) / safe + (dpsi * dUx + dphi * dUr) / J2
        tdn = (dphi * dUx - dpsi * dUr) / J2  # tau0 . dn = -n0 . dtau
        cdn = (-n * dphi * Ux + (n * Ur + V) * dpsi) / (safe * J[:, None])
        cdt = dV / J[:, None]
        Fn, Ft = g["Fn"][:, None], g["Ft"][:, None]
        a_n = Fn * dj - Ft * tdn  # along n0
        a_t = Fn * tdn + Ft * dj  # along tau0
        a_c = Fn * cdn + Ft * cdt  # along e_phi
        fol = np.stack(
            [a_n * nrm[0][:, None] + a_t * tan[0][:, None],
             a_n * nrm[1][:, None] + a_t * tan[1][:, None],
             a_c]
        ).transpose(2, 0, 1)  # (ndof, 3, m)  # fmt: skip
        w = 1.0 / self.scale**2  # (Rc / R)^2: flow forces per radian -> the shell's
        keep = (~g["rod"]).astype(float)
        test = val * keep[None, :, None]  # (3, m, ndof)

        def work(f):  # sum_i f_l(s_i) . N_k(s_i): (k, l)
            return w * sum(test[c].T @ f[:, c].T for c in range(f.shape[1]))

        skipped = np.setdiff1d(np.arange(ndof), cols)
        fol[skipped] = 0.0
        total, follower = work(dF), work(fol)
        if not self.shear:
            # level 2: only the normal component of the rest, along n0
            rest_n = np.einsum("lci,ci->li", dF[:, :2] - fol[:, :2], nrm)
            total = follower + work(rest_n[:, None, :] * nrm[None])
        self._cache[n] = (total, follower)
        self.seconds += time.perf_counter() - t0
        return total, follower

    def __call__(self, n: int) -> np.ndarray:
        total, follower = self.parts(n)
        return total - follower


def flow_stiffness(R_over_Rc: float, shear: bool = True, kind: str = "harmonic"):
    """A factory for :func:`skfsi.shell.harmonic.coupled_harmonics`: ``(model, q,
    solution) -> FlowStiffness``."""

    def make(model, q, solution):
        return FlowStiffness(model, q, solution, R_over_Rc, shear, kind)

    return make
