r"""Stokes flow of circumferential wave number m on the meridian half-plane, Taylor-Hood P2-P1.

The fields are one Fourier mode of a three-dimensional Stokes flow around a body of
revolution,

.. math::

    u = (U_z \cos m\varphi,\; U_r \cos m\varphi,\; U_\varphi \sin m\varphi), \qquad
    p = P \cos m\varphi,

with ``(U_z, U_r, U_phi, P)`` functions of ``(z, r)`` on the meshes of
:mod:`skfsi.mesh` (``x[0]`` axial, ``x[1]`` radial, as :mod:`skfsi.flow.forms`). For
m = 0 the circumferential component is the swirl (the other parity: ``u_phi = U_phi``),
which decouples from ``(U_z, U_r, P)``. Stripped of their factors ``cos m phi`` or
``sin m phi``, the components of the velocity's gradient in the cylindrical frame are
(:func:`gradient`)

.. math::

    G = \begin{pmatrix}
        \partial_z U_z & \partial_r U_z & -m U_z / r \\
        \partial_z U_r & \partial_r U_r & -(m U_r + U_\varphi) / r \\
        \partial_z U_\varphi & \partial_r U_\varphi & (m U_\varphi + U_r) / r
    \end{pmatrix},

each entry of ``G(u) : G(v)`` and of ``tr G`` has the factor ``cos^2`` or ``sin^2``, whose
azimuthal integral is :func:`phi_weight` (pi for m >= 1, 2 pi for m = 0), left out of the
forms: for all test fields ``(v, q)`` vanishing where ``u`` is prescribed

.. math::

    \int G(u) : G(v)\, r\,dA - \int P\, \mathrm{tr}\,G(v)\, r\,dA = 0, \qquad
    \int Q\, \mathrm{tr}\,G(u)\, r\,dA = 0,

the vector Laplacian (its natural condition ``du/dn - p n = 0`` at an open outlet, as
today's m = 0 solver) and the divergence ``dU_z/dz + dU_r/dr + (U_r + m U_phi)/r``. Written
out, ``G(u) : G(v)`` is ``grad U . grad V`` per component plus the terms of wave number m,

.. math::

    \frac{m^2 U_z V_z + (m U_r + U_\varphi)(m V_r + V_\varphi)
    + (m U_\varphi + U_r)(m V_\varphi + V_r)}{r^2}.

Axis conditions (:data:`AXIS_CONDITIONS`), from the smoothness of the Cartesian field at
``r = 0``: m = 0, ``U_r = U_phi = 0``; m = 1, ``U_z = P = 0`` and ``U_r + U_phi = 0`` (then
``u_x = U_r``, ``u_y = 0`` on the axis: the transverse velocity of the axis itself); m >= 2,
all zero. The wrong ones converge, without complaint, to another problem's answer
(``tests/test_fourier.py`` shows it); the m = 1 condition is imposed by eliminating
``U_phi = -U_r`` at the axis's nodes, so that the ``1/r^2`` terms, singular there for each
component alone, cancel exactly.

Rigid motions of the obstacle (:data:`RIGID_MOTIONS`): m = 0, the axial translation
``(1, 0, 0)`` and the rotation about the axis ``(0, 0, r)``; m = 1, the translation across the
axis along ``x`` (``phi = 0``), ``(0, 1, -1)``, and the rotation about the diameter ``y``,
``(-r, z, -z)``. The force or torque conjugate to each is the consistent reaction (the
weak-form residual on the obstacle's velocity dofs) paired with the motion, as today's
drag (:mod:`skfsi.flow.solver`); the traction along the meridian comes from the symmetric
stress (:meth:`FourierSolution.traction`).

Dimensionless as the rest of :mod:`skfsi.flow`: lengths in Rc, velocity in Umax, stress in
``mu Umax / Rc``, forces in ``mu Umax Rc``, torques in ``mu Umax Rc^2``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from skfem import BilinearForm, ElementTriP1, ElementTriP2, ElementVector, FacetBasis

from .solution import OBSTACLE_FACES
from .system import direct_solve
from .taylor_hood import HOOP_ORDER, TaylorHood

__all__ = [
    "AXIS_CONDITIONS",
    "FourierSolution",
    "FourierStokes",
    "RIGID_MOTIONS",
    "gradient",
    "phi_weight",
    "rigid_motion",
    "stokes_form",
]

#: Velocity components of a field of wave number m, in the dof order ``3 s + c``.
COMPONENTS = ("z", "r", "phi")

#: What vanishes on the axis for each wave number (``"r+phi"``: the sum ``U_r + U_phi``).
AXIS_CONDITIONS = {0: ("r", "phi"), 1: ("z", "p", "r+phi"), 2: ("z", "r", "phi", "p")}

#: Rigid motions of the obstacle: name -> (wave number, velocity (U_z, U_r, U_phi) at
#: (z, r)); the conjugate force or torque is :meth:`FourierSolution.force`.
RIGID_MOTIONS: dict[str, tuple[int, Callable]] = {
    "translation_z": (0, lambda z, r: (np.ones_like(z), 0 * z, 0 * z)),
    "rotation_z": (0, lambda z, r: (0 * z, 0 * z, r)),
    "translation_x": (1, lambda z, r: (0 * z, np.ones_like(z), -np.ones_like(z))),
    "rotation_y": (1, lambda z, r: (-r, z, -z)),
}


def phi_weight(m: int) -> float:
    """The azimuthal integral of ``cos^2 m phi`` (and ``sin^2``): pi, or 2 pi for m = 0."""
    return 2.0 * math.pi if m == 0 else math.pi


def axis_conditions(m: int) -> tuple[str, ...]:
    """The axis conditions of wave number ``m`` (:data:`AXIS_CONDITIONS`)."""
    return AXIS_CONDITIONS[min(int(m), 2)]


def rigid_motion(name: str, z: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The velocity (3, n) of the rigid motion ``name`` (:data:`RIGID_MOTIONS`) at (z, r)."""
    if name not in RIGID_MOTIONS:
        raise ValueError(f"motion = {name!r} is not one of {tuple(RIGID_MOTIONS)}")
    z = np.asarray(z, dtype=float)
    return np.array(RIGID_MOTIONS[name][1](z, np.asarray(r, dtype=float)), dtype=float)


def gradient(u: np.ndarray, du: np.ndarray, m: int, r: np.ndarray) -> np.ndarray:
    """The cylindrical components (3, 3, ...) of the gradient of a field of wave number m.

    ``u`` (3, ...) the stripped components (U_z, U_r, U_phi), ``du`` (3, 2, ...) their
    derivatives in (z, r); row i is the component, column j the direction (z, r, phi);
    each entry stripped of its ``cos m phi`` (rows z, r with columns z, r; and (phi, phi))
    or ``sin m phi`` (the others).
    """
    uz, ur, uf = u[0], u[1], u[2]
    return np.array(
        [
            [du[0, 0], du[0, 1], -m * uz / r],
            [du[1, 0], du[1, 1], -(m * ur + uf) / r],
            [du[2, 0], du[2, 1], (m * uf + ur) / r],
        ]
    )


def stokes_form(m: int) -> BilinearForm:
    """The Stokes form of wave number ``m`` on a composite basis (vector P2 of 3, P1).

    ``G(u) : G(v) r - P tr G(v) r - Q tr G(u) r``: the readable form; :class:`FourierStokes`
    assembles the same matrix from the reference tensors of :mod:`skfsi.flow.taylor_hood`
    (``tests/test_fourier.py`` compares them).
    """

    @BilinearForm
    def form(u, p, v, q, w):
        r = w.x[1]
        Gu = gradient(u, u.grad, m, r)
        Gv = gradient(v, v.grad, m, r)
        viscous = np.einsum("ij...,ij...->...", Gu, Gv)
        return (viscous - p * np.trace(Gv) - q * np.trace(Gu)) * r

    return form


def _element_blocks(th: TaylorHood, m: int, p: np.ndarray | None = None):
    """The element matrices of wave number m from today's reference tensors.

    Returns ``(velocity blocks, pressure blocks)``: ``[(c, d, (ne, nb, nb))]`` for the
    velocity components c, d and ``[(c, (ne, nbp, nb))]`` for ``-Q tr G(u)``'s part in c.
    """
    L, M, B = th.element_matrices(p)
    adet = th.geometry(p)[0]
    N = adet[:, None, None] * th.ref.R[None]  # int psi_k phi_i (the m U_phi / r term, times r)
    vel = [
        (0, 0, L + m * m * M),
        (1, 1, L + (m * m + 1) * M),
        (2, 2, L + (m * m + 1) * M),
    ]
    if m:
        vel += [(1, 2, 2 * m * M), (2, 1, 2 * m * M)]
    pres = [(0, -B[..., 0]), (1, -B[..., 1])]
    if m:
        pres.append((2, -m * N))
    return vel, pres


def assemble(th: TaylorHood, m: int, p: np.ndarray | None = None) -> sp.csr_matrix:
    """The system matrix ``[[A, -B^T], [-B, 0]]`` of wave number m (velocity dofs ``3 s + c``,
    then the pressure), for the mesh's nodes or the moved nodes ``p``."""
    vel, pres = _element_blocks(th, m, p)
    s, q = th.scalar_dofs.T, th.pressure_dofs.T  # (ne, nb), (ne, nbp)
    n_u = 3 * th.n_scalar
    rows, cols, vals = [], [], []
    for c, d, Ke in vel:
        rows.append(np.broadcast_to((3 * s + c)[:, :, None], Ke.shape).ravel())
        cols.append(np.broadcast_to((3 * s + d)[:, None, :], Ke.shape).ravel())
        vals.append(Ke.ravel())
    for c, Be in pres:
        pr = np.broadcast_to((n_u + q)[:, :, None], Be.shape).ravel()
        uc = np.broadcast_to((3 * s + c)[:, None, :], Be.shape).ravel()
        rows += [pr, uc]
        cols += [uc, pr]
        vals += [Be.ravel(), Be.ravel()]
    N = n_u + th.n_pressure
    r, c, v = (np.concatenate(a) for a in (rows, cols, vals))
    return sp.csr_matrix((v, (r, c)), shape=(N, N))


class FourierStokes:
    """The Stokes system of wave number ``m`` on one mesh: dofs, constraints, factors.

    Velocity dof ``3 s + c`` is component c (0: z, 1: r, 2: phi) of scalar P2 dof s;
    pressure dofs follow.

    Parameters
    ----------
    tube : TubeMesh or GradedMesh
        A mesh of :mod:`skfsi.mesh` (or of :class:`~skfsi.flow.FlowDomain`): boundaries
        ``inlet``, ``outlet``, ``wall``, ``axis``, the obstacle's faces, ``inner_tube``.
    m : int
        The circumferential wave number, >= 0.
    outlet : {"natural", "closed"}
        The outlet's condition: the natural one of the vector Laplacian (as the m = 0
        solver's), or no slip (the fluid at rest in a closed tube, for moving obstacles).
    axis_m : int or None
        Take the axis conditions of this wave number instead of ``m``'s (None): only to
        show what wrong ones do.
    p : array (2, nv), optional
        Moved node positions (same topology); default the mesh's.
    """

    def __init__(
        self,
        tube,
        m: int,
        outlet: str = "natural",
        axis_m: int | None = None,
        p: np.ndarray | None = None,
    ) -> None:
        if int(m) != m or m < 0:
            raise ValueError(f"m = {m} must be an integer >= 0")
        if outlet not in ("natural", "closed"):
            raise ValueError(f"outlet = {outlet!r} is not one of ('natural', 'closed')")
        t0 = time.perf_counter()
        self.tube, self.m, self.outlet = tube, int(m), outlet
        mesh = tube.mesh
        self.p = mesh.p if p is None else p
        self.th = th = TaylorHood(mesh, 2)
        self.n_scalar = th.n_scalar
        self.n_u = 3 * th.n_scalar
        self.N = self.n_u + th.n_pressure
        b = mesh.boundaries
        faces = [f for f in OBSTACLE_FACES if f in b]
        self.obstacle = (
            th.facet_scalar_dofs(np.concatenate([b[f] for f in faces]))
            if faces
            else np.zeros(0, dtype=np.int64)
        )
        walls = [n for n in ("wall", "inner_tube", "inlet") if n in b]
        if outlet == "closed":
            walls.append("outlet")
        held = [th.facet_scalar_dofs(b[n]) for n in walls] + [self.obstacle]
        self.held = np.unique(np.concatenate(held))  # scalar dofs with all 3 prescribed
        axis = th.facet_scalar_dofs(b["axis"])
        axis = axis[~np.isin(axis, self.held)]
        axis_p = th.facet_scalar_dofs(b["axis"], degree=1)
        fixed = [3 * self.held + c for c in range(3)]
        slaves, masters = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        conditions = axis_conditions(self.m if axis_m is None else axis_m)
        for c, name in enumerate(COMPONENTS):
            if name in conditions:
                fixed.append(3 * axis + c)
        if "p" in conditions:
            fixed.append(self.n_u + axis_p)
        if "r+phi" in conditions:
            slaves, masters = 3 * axis + 2, 3 * axis + 1  # U_phi = -U_r
        if outlet == "closed" and self.m == 0:
            # all velocity prescribed: the pressure's level is free; hold one vertex's
            fixed.append(np.array([self.n_u + int(mesh.facets[0, b["outlet"][0]])]))
        self.fixed = np.unique(np.concatenate(fixed))
        self.slaves, self.masters = slaves, masters
        is_free = np.ones(self.N, dtype=bool)
        is_free[self.fixed] = False
        is_free[slaves] = False
        self.free = np.flatnonzero(is_free)
        index = np.full(self.N, -1, dtype=np.int64)
        index[self.free] = np.arange(self.free.size)
        # x = x_D + T y: the free dofs, and each slave -1 times its master
        rows = np.concatenate([self.free, slaves])
        cols = np.concatenate([np.arange(self.free.size), index[masters]])
        vals = np.concatenate([np.ones(self.free.size), -np.ones(slaves.size)])
        self.T = sp.csr_matrix((vals, (rows, cols)), shape=(self.N, self.free.size))
        self.K = assemble(th, self.m, self.p)
        self.K_reduced = (self.T.T @ self.K @ self.T).tocsc()
        self._lu = None
        self.seconds = {"assemble": time.perf_counter() - t0}

    # --- data -----------------------------------------------------------------------

    def scalar_doflocs(self, dofs: np.ndarray | None = None) -> np.ndarray:
        """Positions (2, n) of the scalar P2 dofs (all, or ``dofs``)."""
        return self.th.scalar_doflocs(dofs, p=self.p)

    def boundary_values(self, obstacle=None, inlet=None) -> np.ndarray:
        """The full vector with the prescribed values (zero elsewhere).

        ``obstacle``, ``inlet``: None (at rest), the name of a rigid motion
        (:data:`RIGID_MOTIONS`, of this wave number), ``"poiseuille"`` (inlet, m = 0:
        ``(1 - r^2, 0, 0)``) or a callable ``(z, r) -> (3, n)``.
        """
        x = np.zeros(self.N)
        b = self.tube.mesh.boundaries
        for where, data in (("obstacle", obstacle), ("inlet", inlet)):
            if data is None:
                continue
            s = self.obstacle if where == "obstacle" else self.th.facet_scalar_dofs(b["inlet"])
            z, r = self.scalar_doflocs(s)
            if isinstance(data, str):
                if data == "poiseuille":
                    if self.m != 0:
                        raise ValueError(f"Poiseuille inflow has m = 0, not m = {self.m}")
                    vals = np.array([1.0 - r**2, 0 * r, 0 * r])
                else:
                    if data in RIGID_MOTIONS and RIGID_MOTIONS[data][0] != self.m:
                        raise ValueError(
                            f"motion = {data!r} has m = {RIGID_MOTIONS[data][0]}, not {self.m}"
                        )
                    vals = rigid_motion(data, z, r)
            else:
                vals = np.asarray(data(z, r), dtype=float)
            for c in range(3):
                x[3 * s + c] = vals[c]
        return x

    # --- solves ---------------------------------------------------------------------

    def solve_reduced(self, rhs: np.ndarray) -> np.ndarray:
        """``y`` with ``T^T K T y = rhs`` (sparse LU, factorised on the first call)."""
        if self._lu is None:
            y, self._lu = direct_solve(self.K_reduced, rhs)
            return y
        y = self._lu.solve(rhs)
        y += self._lu.solve(rhs - self.K_reduced @ y)  # one refinement step, as the m = 0 solver
        return y

    def solve(self, obstacle=None, inlet=None) -> FourierSolution:
        """The Stokes flow of wave number m for the given boundary data
        (:meth:`boundary_values`): walls at rest, the natural (or closed) outlet."""
        t0 = time.perf_counter()
        xD = self.boundary_values(obstacle, inlet)
        y = self.solve_reduced(-(self.T.T @ (self.K @ xD)))
        x = xD + self.T @ y
        seconds = dict(self.seconds, solve=time.perf_counter() - t0)
        return FourierSolution(self, x, seconds)


@dataclass(eq=False)
class FourierSolution:
    """A solved Stokes field of wave number m and what is derived from it.

    Attributes
    ----------
    system : FourierStokes
    x : (N,) array
        All dofs: velocity ``3 s + c``, then the pressure.
    seconds : dict
    """

    system: FourierStokes
    x: np.ndarray
    seconds: dict = field(default_factory=dict)

    @property
    def m(self) -> int:
        return self.system.m

    @property
    def u(self) -> np.ndarray:
        """The velocity's scalar P2 dofs, (3, n): U_z, U_r, U_phi."""
        return self.x[: self.system.n_u].reshape(-1, 3).T

    @property
    def p(self) -> np.ndarray:
        """The pressure's P1 dofs."""
        return self.x[self.system.n_u :]

    @property
    def residual(self) -> np.ndarray:
        """``K x`` (full length): minus the reactions on the prescribed dofs."""
        return self.system.K @ self.x

    @property
    def nodes(self) -> np.ndarray:
        """Positions (2, n) of the obstacle's velocity nodes (the rim once)."""
        return self.system.scalar_doflocs(self.system.obstacle)

    @property
    def nodal_force(self) -> np.ndarray:
        """The fluid's force on the obstacle at :attr:`nodes`, (3, n), per unit of
        :func:`phi_weight` (the forms' units): the consistent reaction."""
        s = self.system.obstacle
        res = self.residual
        return -np.vstack([res[3 * s + c] for c in range(3)])

    def force(self, motion: str) -> float:
        """The force (or torque) of the fluid on the obstacle conjugate to the rigid motion
        ``motion`` (:data:`RIGID_MOTIONS`, of this wave number): its power per unit speed.

        ``translation_z``: the axial force (the drag); ``rotation_z``: the torque about the
        axis; ``translation_x``: the force along x; ``rotation_y``: the torque about y.
        """
        if RIGID_MOTIONS.get(motion, (self.m,))[0] != self.m:
            m = RIGID_MOTIONS[motion][0]
            raise ValueError(f"motion = {motion!r} has m = {m}, not {self.m}")
        z, r = self.nodes
        W = rigid_motion(motion, z, r)
        return phi_weight(self.m) * float(np.sum(self.nodal_force * W))

    def _face_traction(self, face: str, intorder: int = 6):
        """``(facet basis, t)``: the traction on the obstacle (3, nel, nqp), stripped."""
        mesh = self.system.tube.mesh
        facets = mesh.boundaries[face]
        fb = FacetBasis(mesh, ElementTriP2(), facets=facets, intorder=intorder)
        u = self.u
        vals = [fb.interpolate(u[c]) for c in range(3)]
        U = np.array([np.asarray(v) for v in vals])
        dU = np.array([np.asarray(v.grad) for v in vals])
        P = np.asarray(fb.with_element(ElementTriP1()).interpolate(self.p))
        r = np.asarray(fb.global_coordinates())[1]
        G = gradient(U, dU, self.m, r)
        E2 = G + np.swapaxes(G, 0, 1)  # 2 e(u), stripped (both factors of an entry alike)
        n = np.asarray(fb.normals)  # out of the fluid, into the obstacle
        n3 = np.array([n[0], n[1], 0 * n[0]])
        # force on the obstacle: p n - 2 e(u) n
        t = P[None] * n3 - np.einsum("ij...,j...->i...", E2, n3)
        return fb, t

    def traction(self, face: str, intorder: int = 6) -> tuple[np.ndarray, np.ndarray]:
        """The fluid's traction on one face of the obstacle at its facets' Gauss points.

        Returns ``(s, t)``: arclength from the axis (Rc), sorted, and the traction (3, n)
        ``(T_z, T_r, T_phi)`` (stripped of ``cos m phi``, ``cos``, ``sin``) in mu Umax / Rc,
        from the symmetric stress ``-P I + G + G^T``.
        """
        fb, t = self._face_traction(face, intorder)
        x = np.asarray(fb.global_coordinates()).reshape(2, -1)
        s = self.system.tube.curve.locate(x.T)
        order = np.argsort(s)
        return s[order], t.reshape(3, -1)[:, order]

    def force_by_traction(self, motion: str) -> float:
        """:meth:`force` from the traction integrated over both faces (slower to converge
        at the rim than the consistent reaction)."""
        total = 0.0
        for face in OBSTACLE_FACES:
            fb, t = self._face_traction(face)
            z, r = np.asarray(fb.global_coordinates())
            W = rigid_motion(motion, z, r)
            total += float(np.sum(np.sum(t * W, axis=0) * r * fb.dx))
        return phi_weight(self.m) * total


def composite_basis(mesh):
    """The scikit-fem basis (vector P2 of 3 components, P1) of :func:`stokes_form`."""
    from skfem import Basis

    return Basis(mesh, ElementVector(ElementTriP2(), 3) * ElementTriP1(), intorder=HOOP_ORDER)
