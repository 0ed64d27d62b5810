"""A solved Stokes field and what is derived from it: drag, pressure drop, traction, forces.

Dimensionless: lengths in ``Rc``, velocity in ``Umax``, pressure and stress in
``mu Umax / Rc``, forces in ``mu Umax Rc``. Forces carry the azimuthal ``2 pi``;
nodal force arrays are per radian (the forms' own units), so ``2 pi`` times their sum
is the force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from skfem import Basis, BilinearForm, ElementTriP2, ElementVector, FacetBasis

from ..mesh import TubeMesh
from ..result import Result, output, quantity
from .system import OBSTACLE_FACES, StokesSystem, default_walls, direct_solve, refined
from .taylor_hood import HOOP_ORDER, element_class

__all__ = ["FlowSolution", "OBSTACLE_FACES"]

#: Gauss order of the traction integrals along the faces (P3 gradients times r, and more).
HOOP_FACET = 6


@dataclass(eq=False)
class FlowSolution(Result):
    """A solved Stokes field (dimensionless) and the quantities derived from it.

    Picklable: the finite-element bases are rebuilt from the mesh on demand, and the
    factorisation kept for the next solve is not part of the state.

    Attributes
    ----------
    tube : TubeMesh
    u : (n_u,) array
        Velocity dofs (P_k, components interleaved as scikit-fem numbers them).
    p : (n_p,) array
        Pressure dofs (P_(k-1)): the vertex values first (:attr:`p_vertices`).
    drag : float
        Axial force on the obstacle / (mu Umax Rc), from the variationally consistent
        reaction (the weak-form residual on the obstacle's velocity dofs).
    dofs : int
    seconds : dict
        Wall time of the stages, s.
    nodes : (2, m) array
        Positions (x, r) of the obstacle's velocity nodes (both faces; coincident
        nodes of the two faces appear twice).
    force : (2, m) array
        The fluid's force on the obstacle at ``nodes``, per radian: the consistent
        reaction, pressure and viscous traction together.
    degree : int
        Velocity degree k of the Taylor-Hood pair P_k-P_(k-1).
    basis_cache, lu_factors
        The velocity basis and the LU factors of the system, kept for the fields and for
        the next shape's solve (:class:`~skfsi.flow.StokesSolver`) and the adjoint; None
        after pickling (the basis is then rebuilt by :attr:`basis_u`).
    system : StokesSystem
        The dof maps and prescribed dofs of the solve (:class:`~skfsi.flow.system.StokesSystem`).
    assembled : tuple or None
        ``(L, M, B, K_ff)``: the element matrices and the reduced system of the solve,
        kept for the adjoint and the error estimate; None after pickling.
    """

    tube: TubeMesh
    u: np.ndarray
    p: np.ndarray
    drag: float = quantity("mu Umax Rc", "axial force on the obstacle, the consistent reaction")
    dofs: int = quantity("", "velocity and pressure unknowns")
    seconds: dict
    nodes: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)), repr=False)
    force: np.ndarray = field(default_factory=lambda: np.zeros((2, 0)), repr=False)
    degree: int = 2
    basis_cache: Basis | None = field(default=None, repr=False)
    lu_factors: object = field(default=None, repr=False)
    system: object = field(default=None, repr=False)
    assembled: tuple | None = field(default=None, repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["basis_cache"] = None
        state["lu_factors"] = None
        state["system"] = None
        state["assembled"] = None  # remade on demand (large, cheap to redo), as the adjoint
        state["_cache"] = {k: v for k, v in self._cache.items() if k != "adjoint"}
        return state

    @property
    def basis_u(self) -> Basis:
        """The velocity basis, vector P_k (rebuilt after unpickling)."""
        if self.basis_cache is None:
            self.basis_cache = Basis(
                self.tube.mesh, ElementVector(element_class(self.degree)()), intorder=HOOP_ORDER
            )
        return self.basis_cache

    @property
    def basis_p(self) -> Basis:
        return self.basis_u.with_element(element_class(self.degree - 1)())

    @property
    def p_vertices(self) -> np.ndarray:
        """The pressure at the mesh's vertices (its first dofs, whatever the degree)."""
        return self.p[: self.tube.mesh.p.shape[1]]

    @output("mu Umax Rc", "the drag from integrating the traction over both faces")
    def drag_traction(self) -> float:
        """The drag by integrating the traction (pressure and viscous) over both faces
        (computed when first asked for)."""
        return self._traction()[0]

    @output("mu Umax Rc", "its pressure part")
    def drag_pressure(self) -> float:
        """The pressure part of :attr:`drag_traction` alone."""
        return self._traction()[1]

    def _traction(self) -> tuple[float, float]:
        if "traction" not in self._cache:
            has = all(f in self.tube.mesh.boundaries for f in OBSTACLE_FACES)
            self._cache["traction"] = self.force_by_traction() if has else (0.0, 0.0)
        return self._cache["traction"]

    @property
    def force_pressure(self) -> np.ndarray:
        """The pressure part of :attr:`force`, ``int p n phi_j r dl`` on each face at
        ``nodes``, per radian (computed when first asked for)."""
        if "force_pressure" not in self._cache:
            self._cache["force_pressure"] = self._pressure_forces()
        return self._cache["force_pressure"]

    def _pressure_forces(self) -> np.ndarray:
        from skfem import LinearForm

        @LinearForm
        def load(v, w):
            return w["ph"] * (w.n[0] * v[0] + w.n[1] * v[1]) * w.x[1]

        mesh = self.tube.mesh
        b = self.basis_u
        total = np.zeros(b.N)
        for face in OBSTACLE_FACES:
            fb = FacetBasis(mesh, b.elem, facets=mesh.boundaries[face], intorder=HOOP_FACET)
            ph = fb.with_element(self.basis_p.elem).interpolate(self.p)
            total += load.assemble(fb, ph=ph)
        # the nodes are the obstacle's scalar dofs in ascending order (the solver's);
        # a dof on both faces (the rim) gets both faces' pressure integrals
        s = np.unique(np.concatenate([b.get_dofs(f).all(["u^1"]) for f in OBSTACLE_FACES])) // 2
        return np.vstack([total[2 * s], total[2 * s + 1]])

    def adjoint(self) -> np.ndarray:
        """The adjoint of the drag: Stokes flow with the obstacle at unit axial speed.

        The velocity is 1 in x on both faces of the obstacle and prescribed as the
        primal's elsewhere (zero: the inlet, the walls, the axis's u_r); the outlet is
        natural. The same symmetric operator as the primal, so one more back-substitution
        with its factors. Returns the full dof vector (velocity, then pressure); the drag
        is ``-2 pi z^T K x``.
        """
        if "adjoint" not in self._cache:
            sys = self.system
            if sys is None:  # unpickled: rebuild the dof maps
                sys = self.system = StokesSystem(
                    self.tube.mesh, default_walls(self.tube.mesh), degree=self.degree
                )
            th, pattern = sys.th, sys.pattern
            z = sys.adjoint_values()
            if self.assembled is not None:
                # the primal's matrix: with a cut valve's outlet resistance (among free
                # outlet dofs only, so the adjoint's lifting is the same without it)
                L, M, B, Kff = self.assembled
                _, rhs = pattern.assemble(L, M, B, z)
            else:
                if getattr(getattr(self.tube, "inner", None), "beyond", 0.0) > 0.0:
                    raise ValueError(
                        "the drag's adjoint of an unpickled cut valve domain needs its "
                        "outlet resistance: solve the flow again (skfsi.flow.solve_stokes)"
                    )
                L, M, B = th.element_matrices(self.tube.mesh.p)
                Kff, rhs = pattern.assemble(L, M, B, z)
            lu = self.lu_factors
            if lu is not None and lu.shape[0] == pattern.n:
                # as the primal: one refinement step if the residual asks for it
                zf = refined(Kff, rhs, lu, 1e-10 * max(1.0, float(np.abs(rhs).max())))
            else:
                zf, self.lu_factors = direct_solve(Kff, rhs)
            z[pattern.free] = zf
            self._cache["adjoint"] = z
        return self._cache["adjoint"]

    @property
    def R_p(self) -> float:
        """Projected radius of the obstacle / Rc: its largest r (the rim's, unless the rim
        curls back towards the axis)."""
        curve = self.tube.curve
        return 0.0 if curve is None else float(curve.points[:, 1].max())

    @output("mu Umax/Rc", "mean pressure drop across the obstacle, drag / (pi R_p^2)")
    def dp(self) -> float:
        """Mean pressure drop across the obstacle, ``D / (pi R_p^2)``, / (mu Umax / Rc)."""
        return self.drag / (math.pi * self.R_p**2)

    @output("", "measured confinement factor drag / (16 mu Umax R_p)")
    def gamma(self) -> float:
        """``dp / (16 mu Umax / (pi R_p))``: the confinement factor Gamma(delta) measured."""
        return self.drag / (16.0 * self.R_p)

    @property
    def drag_shear(self) -> float:
        """The viscous part of the drag: the consistent reaction less the pressure part."""
        return self.drag - 2.0 * math.pi * float(self.force_pressure[0].sum())

    def pressure_drop(self) -> float:
        """Mean inlet pressure minus mean outlet pressure (area-weighted), / (mu Umax / Rc)."""
        out = []
        for name in ("inlet", "outlet"):
            fb = FacetBasis(
                self.tube.mesh, self.basis_p.elem, facets=self.tube.mesh.boundaries[name]
            )
            ph = fb.interpolate(self.p)
            r = np.asarray(fb.global_coordinates())[1]
            out.append(float(np.sum(ph * r * fb.dx) / np.sum(r * fb.dx)))
        return out[0] - out[1]

    def traction(self, face: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Traction of the fluid on one obstacle face, sampled at the facet quadrature points.

        Returns ``(s, t_p, t_v)``: arclength from the axis along the obstacle (in Rc) and the
        pressure and viscous parts of the force per unit area on the obstacle (2, n), in
        mu Umax / Rc, sorted by ``s``. Their sum integrated as ``2 pi int t r ds`` is the
        force on the obstacle from that face.
        """
        fb, t_p, t_v = self._face_traction(face)
        s = self._arclength(np.asarray(fb.global_coordinates())).ravel()
        order = np.argsort(s)
        return s[order], t_p.reshape(2, -1)[:, order], t_v.reshape(2, -1)[:, order]

    def cap_traction(self, s: np.ndarray, R: float) -> tuple[np.ndarray, np.ndarray]:
        """Net traction of the flow on the undeformed spherical cap, in the shell's convention.

        For the cap of radius ``R`` (in Rc) that this solution was computed around, at
        colatitudes ``s`` (rad, any shape, e.g. ``CapModel.gauss_s``): the sum of both
        faces' tractions, projected on the shell normal ``n`` (towards the sphere's
        centre, upstream) and on the meridian's tangent towards the rim, in
        mu Umax / Rc. A one-way (frozen-shape) transfer for teaching; the coupling
        (:mod:`skfsi.coupling`) transfers the consistent nodal forces instead.
        """
        s = np.asarray(s, dtype=float)
        net = np.zeros((2,) + s.shape)
        for face in OBSTACLE_FACES:
            s_flow, t_p, t_v = self.traction(face)
            for k in range(2):
                net[k] += np.interp(s * R, s_flow, t_p[k] + t_v[k])
        n = np.stack([-np.cos(s), -np.sin(s)])
        tau = np.stack([-np.sin(s), np.cos(s)])
        return (net * n).sum(axis=0), (net * tau).sum(axis=0)

    def _face_traction(self, face: str):
        """``(facet basis, t_p, t_v)`` on the quadrature points of one face, (2, nel, nqp)."""
        facets = self.tube.mesh.boundaries[face]
        fb = FacetBasis(self.tube.mesh, self.basis_u.elem, facets=facets, intorder=HOOP_FACET)
        n = fb.normals  # outward from the fluid, i.e. into the obstacle
        G = fb.interpolate(self.u).grad  # G[i, j] = d u_i / d x_j
        ph = np.asarray(fb.with_element(self.basis_p.elem).interpolate(self.p))
        # force on the obstacle = -(sigma . n_fluid) = p n - (grad u + grad u^T) n
        t_p = ph[None] * n
        t_v = -np.einsum("ij...,j...->i...", G + np.swapaxes(G, 0, 1), n)
        return fb, t_p, t_v

    def _arclength(self, xq: np.ndarray) -> np.ndarray:
        """Arclength from the axis of points on the obstacle (their nearest-point projection)."""
        xq = np.asarray(xq)
        return self.tube.curve.locate(xq.reshape(2, -1).T).reshape(xq.shape[1:])

    def pressure_samples(self, intorder: int = 21) -> tuple[np.ndarray, np.ndarray]:
        """The pressure's force on the obstacle at the facet quadrature points, per radian.

        Returns ``(points, forces)``, (2, n) each: ``p n r dl`` of both faces at their
        Gauss points, so that ``sum forces f(points)`` integrates the discrete (P1)
        pressure against a function ``f`` along the obstacle: exactly for polynomials of
        degree ``intorder - 2`` on each facet, and accurately for a structure's shape
        functions that are polynomial on pieces smaller than a facet (the shell's elements
        can be: away from the rim the flow's facets are up to ``MeshSpec.h_max`` long),
        hence the high default order.
        """
        pts, forces = [], []
        for face in OBSTACLE_FACES:
            fb = FacetBasis(
                self.tube.mesh,
                self.basis_p.elem,
                facets=self.tube.mesh.boundaries[face],
                intorder=intorder,
            )
            x = np.asarray(fb.global_coordinates())
            ph = np.asarray(fb.interpolate(self.p))
            w = x[1] * fb.dx
            pts.append(x.reshape(2, -1))
            forces.append((ph[None] * fb.normals * w[None]).reshape(2, -1))
        return np.concatenate(pts, axis=1), np.concatenate(forces, axis=1)

    def force_by_traction(self) -> tuple[float, float]:
        """(total, pressure part) of the axial force on the obstacle, traction integrated."""
        total = pres = 0.0
        for face in OBSTACLE_FACES:
            fb, t_p, t_v = self._face_traction(face)
            w = 2 * math.pi * np.asarray(fb.global_coordinates())[1] * fb.dx
            total += float(np.sum((t_p[0] + t_v[0]) * w))
            pres += float(np.sum(t_p[0] * w))
        return total, pres

    def stream_function(self) -> np.ndarray:
        """Stokes stream function psi, P2 dofs of the scalar element; psi = 0 on the axis.

        ``u_x = (1/r) dpsi/dr``, ``u_r = -(1/r) dpsi/dx``: solved in the least-squares sense
        from ``grad psi = r (-u_r, u_x)``.
        """
        from skfem import LinearForm, condense, solve
        from skfem.helpers import grad

        sb = self.basis_u.with_element(ElementTriP2())
        uh = self.basis_u.interpolate(self.u)

        @BilinearForm
        def lap(a, b, w):
            return (grad(a)[0] * grad(b)[0] + grad(a)[1] * grad(b)[1]) / w.x[1]

        @LinearForm
        def rhs(b, w):
            return -w["u"][1] * grad(b)[0] + w["u"][0] * grad(b)[1]

        A = lap.assemble(sb)
        f = rhs.assemble(sb, u=uh)
        fixed = sb.get_dofs("axis").all()
        return solve(*condense(A, f, D=fixed))
