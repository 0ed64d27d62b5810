r"""The flow's linear response to a shape perturbation of wave number m, by domain mapping.

The base state is an axisymmetric Stokes flow ``(u_0, p_0)`` around an obstacle at rest
(:func:`skfsi.flow.solve_stokes` on a mesh of :mod:`skfsi.mesh`). The obstacle's wall is
displaced by ``eps d`` of wave number m, ``d = (d_z cos m phi, d_r cos m phi, d_phi sin m
phi)``. Instead of moving the no-slip condition to the unperturbed wall (transpiration,
``u' = -(d . grad) u_0``, whose data grow like ``rho^(-1/2)`` at a rim that moves and do not
converge), the fluid domain is mapped, ``x = X + eps V(X)``, with ``V`` a smooth extension of
``d`` into the fluid (zero on the tube's walls, inlet and outlet; :func:`extension`), and the
mapped problem is differentiated in ``eps`` on the reference domain. With ``F = I + eps grad
V`` and ``J = det F``, the forms of :mod:`skfsi.flow.fourier` become
``int (grad u F^-1) : (grad v F^-1) J`` and ``int q tr(grad u F^-1) J``; their derivatives at
``eps = 0`` are

.. math::

    \delta a(u, v; V) &= \int \left[(G_u : G_v)\,\mathrm{tr}\,G_V - (G_u G_V) : G_v
        - G_u : (G_v G_V)\right] r\,dA, \\
    \delta b(q, u; V) &= \int q \left[\mathrm{tr}\,G_u\,\mathrm{tr}\,G_V
        - G_u : G_V^T\right] r\,dA,

with the cylindrical gradients ``G`` of :func:`skfsi.flow.fourier.gradient` (the base
state's of wave number 0, ``V`` and the test functions' of wave number m; every product
keeps the azimuthal factors of its wave-number-m factor, so the azimuthal integrals are
:func:`~skfsi.flow.fourier.phi_weight` throughout). The perturbation ``(u', p')`` of wave
number m (the mapped, Lagrangian one) solves

    ``a(u', v) - b(p', v) - b(q, u') = -[da(u_0, v; V) - db(p_0, v; V) - db(q, u_0; V)]``

with ``u' = 0`` on every wall (the obstacle stays at rest: quasi-static) and the axis
conditions of wave number m; the perturbation of the obstacle's consistent reaction
(:class:`~skfsi.flow.fourier.FourierSolution`) is the residual of the same linearised form
on its dofs. In the reference configuration that reaction is the traction per unit
*reference* area (the Piola traction) integrated against the test functions; its density
along the meridian (:func:`skfsi.flow.wall_traction.traction_response`) follows from
the faces' mass matrix.
A no-slip wall at rest has ``(grad u)^T n = 0``, so this natural traction of the vector
Laplacian is the physical one on the perturbed shape as on the base shape.

In the continuum the traction cannot depend on the extension chosen, so long as it is
smooth; on the mesh the dependence is a discretisation error
(``tests/test_shape_derivative.py``). The plain harmonic extension is not smooth at the
slit's tip (its gradient grows like ``rho^(-1/2)`` there): the default (:data:`EXTENSIONS`)
stiffens the small elements, so that the rim's rings move almost rigidly. With an affine
(P1) ``V`` the mapped problem is exactly the base mesh with its nodes moved by ``eps V``:
for m = 0 the linearisation equals the central difference of two axisymmetric solves on
moved meshes, to ``O(eps^2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from skfem import Basis, BilinearForm, ElementTriP1, ElementTriP2, ElementVector

from .fourier import (
    COMPONENTS,
    RIGID_MOTIONS,
    FourierStokes,
    axis_conditions,
    composite_basis,
    gradient,
    phi_weight,
    rigid_motion,
)
from .solution import OBSTACLE_FACES
from .taylor_hood import HOOP_ORDER

__all__ = [
    "EXTENSIONS",
    "Extension",
    "Perturbation",
    "ShapeDerivative",
    "extension",
    "perturbation",
    "shape_form",
]

#: The extensions of the wall's displacement into the fluid (:class:`Extension`): the
#: exponent of the element weight ``(area / mean area)^-e`` of the vector Laplacian.
#: ``stiffened`` (the default, as :mod:`skfsi.mesh.motion`'s 1.5) and ``stiffer`` keep the
#: rim's tiny elements almost rigid; ``harmonic`` (no weight) is the plain harmonic
#: extension, whose gradient grows like ``rho^(-1/2)`` at the slit's tip (Dirichlet data on
#: both faces): tractions near the rim then converge slowly (``docs/guide/fourier.md``).
EXTENSIONS = {"stiffened": 1.5, "stiffer": 3.0, "harmonic": 0.0}


def _ddot(A, B):
    return np.einsum("ij...,ij...->...", A, B)


def _mul(A, B):
    return np.einsum("ij...,jk...->ik...", A, B)


def shape_form(m: int) -> BilinearForm:
    """The derivative of the mapped Stokes forms, bilinear in the extension ``V`` (trial,
    vector P1 of 3 components) and the test functions ``(v, q)`` of wave number m, with the
    base state's velocity (``w["u0"]`` (3, ...) and its gradient ``w["du0"]``) and pressure
    (``w["p0"]``) as parameters: ``da(u0, v; V) - db(p0, v; V) - db(q, u0; V)``."""

    @BilinearForm
    def form(V, v, q, w):
        r = w.x[1]
        G0 = gradient(w["u0"], w["du0"], 0, r)
        GV = gradient(V, V.grad, m, r)
        Gv = gradient(v, v.grad, m, r)
        trV = np.trace(GV)
        da = _ddot(G0, Gv) * trV - _ddot(_mul(G0, GV), Gv) - _ddot(G0, _mul(Gv, GV))
        db_p0 = w["p0"] * (np.trace(Gv) * trV - _ddot(Gv, np.swapaxes(GV, 0, 1)))
        db_q = q * (np.trace(G0) * trV - _ddot(G0, np.swapaxes(GV, 0, 1)))
        return (da - db_p0 - db_q) * r

    return form


def _vector_p1(mesh):
    return Basis(mesh, ElementVector(ElementTriP1(), 3), intorder=HOOP_ORDER)


class Extension:
    """A smooth extension ``V`` (3, nv) of wave number m of a displacement at mesh vertices,
    factorised once for one set of held vertices.

    ``held`` vertices take the given values (3, n) (components z, r, phi); the tube's wall,
    inner tube, inlet and outlet are held at zero; the axis carries the conditions of wave
    number m (:data:`~skfsi.flow.fourier.AXIS_CONDITIONS`: a displacement is a field of
    wave number m as the velocity is). The field solves the vector Laplacian of wave
    number m (P1, r-weighted) with the element weight ``(area / mean)^-e``, ``e`` of
    ``kind`` (:data:`EXTENSIONS`).
    """

    def __init__(self, tube, m: int, held: np.ndarray, kind: str = "stiffened") -> None:
        from scipy.sparse.linalg import splu

        if kind not in EXTENSIONS:
            raise ValueError(f"kind = {kind!r} is not one of {tuple(EXTENSIONS)}")
        mesh = tube.mesh
        self.nv = nv = mesh.p.shape[1]
        sb = Basis(mesh, ElementTriP1(), intorder=HOOP_ORDER)
        area = np.asarray(sb.dx).sum(axis=1)
        weight = (area / area.mean()) ** -EXTENSIONS[kind]
        kq = np.repeat(weight[:, None], sb.X.shape[1], axis=1)

        @BilinearForm
        def lap(u, v, w):
            return (u.grad[0] * v.grad[0] + u.grad[1] * v.grad[1]) * w.x[1] * w["k"]

        @BilinearForm
        def hoop(u, v, w):
            return u * v / w.x[1] * w["k"]

        L, M = lap.assemble(sb, k=kq), hoop.assemble(sb, k=kq)
        # the viscous block of wave number m (skfsi.flow.fourier), dofs 3 i + c
        blocks = [
            [L + m * m * M, None, None],
            [None, L + (m * m + 1) * M, 2 * m * M],
            [None, 2 * m * M, L + (m * m + 1) * M],
        ]
        perm = (np.arange(nv)[:, None] + nv * np.arange(3)[None, :]).ravel()
        K = sp.bmat(blocks, format="csr")[perm][:, perm].tocsr()
        b = mesh.boundaries
        walls = [n for n in ("wall", "inner_tube", "inlet", "outlet") if n in b]
        zero = np.unique(np.concatenate([mesh.facets[:, b[n]].ravel() for n in walls]))
        self.held = held = np.asarray(held, dtype=np.int64)
        zero = zero[~np.isin(zero, held)]
        axis = np.unique(mesh.facets[:, b["axis"]].ravel())
        axis = axis[~np.isin(axis, np.concatenate([held, zero]))]
        fixed = [3 * held + c for c in range(3)] + [3 * zero + c for c in range(3)]
        conditions = axis_conditions(m)
        for c, name in enumerate(COMPONENTS):
            if name in conditions:
                fixed.append(3 * axis + c)
        fixed = np.unique(np.concatenate(fixed))
        slaves = 3 * axis + 2 if "r+phi" in conditions else np.zeros(0, dtype=np.int64)
        masters = slaves - 1  # V_phi = -V_r on the axis
        is_free = np.ones(3 * nv, dtype=bool)
        is_free[fixed] = False
        is_free[slaves] = False
        free = np.flatnonzero(is_free)
        index = np.full(3 * nv, -1, dtype=np.int64)
        index[free] = np.arange(free.size)
        rows = np.concatenate([free, slaves])
        cols = np.concatenate([np.arange(free.size), index[masters]])
        vals = np.concatenate([np.ones(free.size), -np.ones(slaves.size)])
        self.T = sp.csr_matrix((vals, (rows, cols)), shape=(3 * nv, free.size))
        self.K = K
        self.lu = splu((self.T.T @ K @ self.T).tocsc())

    def __call__(self, values: np.ndarray) -> np.ndarray:
        """``V`` (3, nv) for the held vertices' displacement ``values`` (3, n_held)."""
        x = np.zeros(3 * self.nv)
        for c in range(3):
            x[3 * self.held + c] = values[c]
        y = self.lu.solve(-(self.T.T @ (self.K @ x)))
        return (x + self.T @ y).reshape(self.nv, 3).T


def extension(
    tube, m: int, held: np.ndarray, values: np.ndarray, kind: str = "stiffened"
) -> np.ndarray:
    """:class:`Extension` once: ``V`` (3, nv) with ``values`` (3, n) at the ``held`` vertices."""
    return Extension(tube, m, held, kind)(values)


def _base_fields(base, basis):
    """The base state's velocity as a 3-component field (U_phi = 0) and its pressure, at
    ``basis``'s quadrature points."""
    vb = basis.with_element(ElementTriP2())
    pb = basis.with_element(ElementTriP1())
    uz = vb.interpolate(base.u[0::2])
    ur = vb.interpolate(base.u[1::2])
    value = np.array([np.asarray(uz), np.asarray(ur), 0 * np.asarray(uz)])
    grad = np.array([np.asarray(uz.grad), np.asarray(ur.grad), 0 * np.asarray(uz.grad)])
    return value, grad, np.asarray(pb.interpolate(base.p))


def _coupling(base, m: int, readable: bool = False) -> sp.csr_matrix:
    """The matrix C (mode-m system dofs x 3 nv) with ``C V`` the derivative of the mapped
    residual at the base state, in :class:`~skfsi.flow.fourier.FourierStokes`'s dof order.

    :func:`shape_form` regrouped by trial function: ``G_v : S(V) + q s(V)``, with ``S(V) =
    G_0 tr G_V - G_0 G_V - G_0 G_V^T - p_0 (tr G_V I - G_V^T)`` and ``s(V) = -(tr G_0 tr G_V -
    G_0 : G_V^T)`` computed once per trial function (scikit-fem's assembly calls the form
    per pair: 15 s against 0.3 s here on the default mesh); ``readable`` assembles
    :func:`shape_form` itself (the tests compare them).
    """
    if base.degree != 2:
        raise ValueError(f"the base flow must be P2-P1 (degree 2), got degree {base.degree}")
    mesh = base.tube.mesh
    test = composite_basis(mesh)
    trial = _vector_p1(mesh)
    u0, du0, p0 = _base_fields(base, trial)
    perm = np.concatenate(test.split_indices())  # perm[ours] = scikit-fem's
    if readable:
        C = shape_form(m).assemble(trial, test, u0=u0, du0=du0, p0=p0)
        return C.tocsr()[perm]
    r = np.asarray(trial.global_coordinates())[1]
    wr = r * np.asarray(trial.dx)
    G0 = gradient(u0, du0, 0, r)
    trG0 = np.trace(G0)
    eye = np.eye(3)[:, :, None, None]
    S, sq = [], []
    for (f,) in trial.basis:
        GV = gradient(np.asarray(f), f.grad, m, r)
        trV = np.trace(GV)
        GVt = np.swapaxes(GV, 0, 1)
        Sj = G0 * trV - _mul(G0, GV) - _mul(G0, GVt) - p0 * (trV * eye - GVt)
        S.append(Sj * wr)
        sq.append(-(trG0 * trV - _ddot(G0, GVt)) * wr)
    nt, ne = len(test.basis), mesh.t.shape[1]
    Ce = np.zeros((nt, len(S), ne))
    for i, (fv, fq) in enumerate(test.basis):
        Gv = gradient(np.asarray(fv), fv.grad, m, r)
        q = np.asarray(fq)
        for j in range(len(S)):
            Ce[i, j] = np.sum(_ddot(Gv, S[j]) + q * sq[j], axis=-1)
    ours = np.empty_like(perm)
    ours[perm] = np.arange(perm.size)
    rows = np.broadcast_to(ours[test.element_dofs][:, None, :], Ce.shape)
    cols = np.broadcast_to(trial.element_dofs[None, :, :], Ce.shape)
    shape = (perm.size, trial.N)
    return sp.csr_matrix((Ce.ravel(), (rows.ravel(), cols.ravel())), shape=shape)


@dataclass(frozen=True, eq=False)
class Perturbation:
    """The linear response of wave number m to one shape perturbation.

    Attributes
    ----------
    system : FourierStokes
        The mode-m system (walls at rest, the base's outlet condition).
    V : (3, nv) array
        The extension used.
    x : (N,) array
        The perturbation's dofs (velocity ``3 s + c``, pressure).
    nodal_force : (3, n) array
        The change of the fluid's force on the obstacle at its velocity nodes
        (``system.obstacle``), per unit :func:`~skfsi.flow.fourier.phi_weight`, in the
        base state's units (per unit eps).
    """

    system: FourierStokes
    V: np.ndarray
    x: np.ndarray
    nodal_force: np.ndarray

    def force(self, motion: str) -> float:
        """The change of the force or torque conjugate to a rigid motion (per eps).

        The change of the nodal forces paired with the motion at the nodes' reference
        positions: for a rotation, the moment of the change of the traction, the change of
        its lever arms (``V x f_0``) left out; for a rigidly translated body that is the
        torque about its translated reference point.
        """
        if RIGID_MOTIONS[motion][0] != self.system.m:
            raise ValueError(f"motion = {motion!r} is not of wave number {self.system.m}")
        z, r = self.system.scalar_doflocs(self.system.obstacle)
        return phi_weight(self.system.m) * float(
            np.sum(self.nodal_force * rigid_motion(motion, z, r))
        )


class ShapeDerivative:
    """The linearised mapped Stokes problem of wave number m about an axisymmetric base flow.

    Parameters
    ----------
    base : FlowSolution
        The axisymmetric flow (P2-P1, :func:`~skfsi.flow.solve_stokes`) around the obstacle
        at rest, Poiseuille inflow and the natural outlet.
    m : int
        The perturbation's wave number.
    """

    def __init__(self, base, m: int) -> None:
        self.base, self.m = base, int(m)
        self.system = FourierStokes(base.tube, self.m)
        self.C = _coupling(base, self.m)
        mesh = base.tube.mesh
        b = mesh.boundaries
        self.obstacle_vertices = np.unique(
            np.concatenate([mesh.facets[:, b[f]].ravel() for f in OBSTACLE_FACES])
        )

    def solve(self, V: np.ndarray) -> Perturbation:
        """The response to the mapping ``X + eps V`` (V (3, nv) at the vertices)."""
        x, force = self.solve_many(np.asarray(V)[None])
        return Perturbation(self.system, V, x[0], force[0])

    def solve_many(self, Vs: np.ndarray, refine: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The responses to k mappings ``Vs`` (k, 3, nv) at once: the dofs (k, N) and the
        obstacle's nodal forces (k, 3, n). ``refine``: one step of iterative refinement
        (the back-substitutions' cost doubled)."""
        sys = self.system
        k = Vs.shape[0]
        rhs = self.C @ Vs.transpose(0, 2, 1).reshape(k, -1).T  # (N, k)
        b = -(sys.T.T @ rhs)
        if sys._lu is None:
            sys.solve_reduced(b[:, 0])  # factorises
        y = sys._lu.solve(b)
        if refine:
            y += sys._lu.solve(b - sys.K_reduced @ y)  # one refinement step
        x = sys.T @ y
        res = sys.K @ x + rhs
        s = sys.obstacle
        force = -np.stack([res[3 * s + c] for c in range(3)], axis=0)  # (3, n, k)
        return x.T, force.transpose(2, 0, 1)


def perturbation(base, m: int, V: np.ndarray) -> Perturbation:
    """:meth:`ShapeDerivative.solve` once."""
    return ShapeDerivative(base, m).solve(V)
