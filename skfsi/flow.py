r"""Axisymmetric Stokes flow around zero-thickness obstacles, Taylor-Hood P2-P1 on scikit-fem.

Dimensionless variables: lengths in ``Rc``, velocity in ``Umax``, pressure and stress in
``mu Umax / Rc``; forces in ``mu Umax Rc``. Coordinates: ``x[0]`` is the axial ``x``,
``x[1]`` the radial ``r``. The factor ``2 pi`` of the azimuthal integral is left out of
the forms and put back in every reported force.

Weak form, for all test fields ``(v, q)`` vanishing where ``u`` is prescribed:

.. math::

    \int \left[\nabla u : \nabla v + \frac{u_r v_r}{r^2}\right] r \,dA
    - \int p \left[\nabla\cdot v + \frac{v_r}{r}\right] r \,dA = 0, \qquad
    \int q \left[\nabla\cdot u + \frac{u_r}{r}\right] r \,dA = 0,

the vector Laplacian in cylindrical coordinates, with its hoop term. For a
divergence-free field it is the Stokes operator, and its natural boundary condition
``du/dn - p n = 0`` is the outlet condition: it holds exactly for Poiseuille outflow,
unlike the zero total traction of the symmetric-gradient form (see design notes). On
no-slip walls ``(grad u)^T n = 0``, so tractions computed from either form agree.

Boundary conditions: Poiseuille inflow ``u = (1 - r^2, 0)`` at the inlet, no slip on
the wall, on both faces of the obstacle and on the inner tube, ``u_r = 0`` on the axis,
the natural condition at the outlet (which sets the pressure level there).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import (
    Basis,
    BilinearForm,
    ElementTriP1,
    ElementTriP2,
    ElementVector,
    FacetBasis,
    Functional,
    asm,
    bmat,
)
from skfem.helpers import ddot, div, grad

from .checks import ConvergenceError, in_range
from .geometry import Curve, cap, disk, inverted_cap
from .mesh import InnerWall, MeshSpec, TubeMesh, tube_mesh

__all__ = [
    "FlowSolution",
    "KrylovReport",
    "ValveResult",
    "solve_stokes",
    "obstacle_curve",
    "drag",
    "valve",
    "OBSTACLE_FACES",
]

OBSTACLE_FACES = ("obstacle_up", "obstacle_down")
#: Quadrature order of the P2 forms: exact for the polynomial parts (degree 3 with the
#: weight r); the hoop term u_r v_r / r is rational.
INTORDER = 3


@BilinearForm
def _viscous(u, v, w):
    r = w.x[1]
    return ddot(grad(u), grad(v)) * r + u[1] * v[1] / r


@BilinearForm
def _convection(u, v, w):
    # (b . grad) u . v r with b the previous iterate: no swirl, so no extra hoop term
    r = w.x[1]
    b = w["b"]
    G = grad(u)
    return ((b[0] * G[0, 0] + b[1] * G[0, 1]) * v[0] + (b[0] * G[1, 0] + b[1] * G[1, 1]) * v[1]) * r


@BilinearForm
def _divergence(u, q, w):
    # q (div u + u_r / r) r
    r = w.x[1]
    return q * (div(u) * r + u[1])


@dataclass(eq=False)
class FlowSolution:
    """A solved Stokes field (dimensionless) and the quantities derived from it.

    Attributes
    ----------
    tube : TubeMesh
    u : (n_u,) array
        Velocity dofs (P2, components interleaved by scikit-fem).
    p : (n_p,) array
        Pressure at the mesh vertices (P1).
    drag : float
        Axial force on the obstacle / (mu Umax Rc), from the variationally consistent
        reaction (the weak-form residual on the obstacle's velocity dofs).
    drag_traction : float
        The same force by integrating the traction (pressure and viscous) over both faces.
    drag_pressure : float
        The pressure part of ``drag_traction`` alone.
    dofs : int
    seconds : dict
        Wall time of the stages (mesh is the caller's).
    """

    tube: TubeMesh
    basis_u: Basis
    basis_p: Basis
    u: np.ndarray
    p: np.ndarray
    drag: float
    drag_traction: float
    drag_pressure: float
    dofs: int
    seconds: dict
    lu: object = None  # LU factors of the Stokes system, reused by the next shape's solve

    @property
    def R_p(self) -> float:
        """Projected radius of the obstacle (its rim radius) / Rc."""
        return float(self.tube.rim[1])

    @property
    def dp(self) -> float:
        """Mean pressure drop across the obstacle, ``D / (pi R_p^2)``, / (mu Umax / Rc)."""
        return self.drag / (math.pi * self.R_p**2)

    @property
    def gamma(self) -> float:
        """``dp / (16 mu Umax / (pi R_p))``: the confinement factor Gamma(delta) measured."""
        return self.drag / (16.0 * self.R_p)

    def pressure_drop(self) -> float:
        """Mean inlet pressure minus mean outlet pressure (area-weighted), / (mu Umax / Rc)."""
        out = []
        for name in ("inlet", "outlet"):
            fb = FacetBasis(self.tube.mesh, ElementTriP1(), facets=self.tube.mesh.boundaries[name])
            ph = fb.interpolate(self.p)

            @Functional
            def f(w):
                return w["ph"] * w.x[1]

            @Functional
            def one(w):
                return w.x[1]

            out.append(f.assemble(fb, ph=ph) / one.assemble(fb))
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
        """Net traction of the flow on a spherical cap, in the shell's convention.

        For the undeformed cap of radius ``R`` (in Rc) that this solution was computed
        around, at colatitudes ``s`` (rad, any shape, e.g. ``CapModel.gauss_s``): the sum
        of both faces' tractions, projected on the shell normal ``n`` (towards the
        sphere's centre, upstream) and on the meridian's tangent towards the rim, in
        mu Umax / Rc. This is the form :class:`skfsi.shell.CapModel` takes for
        ``load="traction"`` (after scaling to dp_b).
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
        fb = FacetBasis(self.tube.mesh, self.basis_u.elem, facets=facets, intorder=4)
        n = fb.normals  # outward from the fluid, i.e. into the obstacle
        G = fb.interpolate(self.u).grad  # G[i, j] = d u_i / d x_j
        ph = np.asarray(fb.with_element(ElementTriP1()).interpolate(self.p))
        # force on the obstacle = -(sigma . n_fluid) = p n - (grad u + grad u^T) n
        t_p = ph[None] * n
        t_v = -np.einsum("ij...,j...->i...", G + np.swapaxes(G, 0, 1), n)
        return fb, t_p, t_v

    def _arclength(self, xq: np.ndarray) -> np.ndarray:
        """Arclength from the axis of points on the obstacle (interpolated in r, monotone)."""
        pts = self.tube.curve.points
        s_nodes = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        return np.interp(xq[1].ravel(), pts[:, 1], s_nodes).reshape(xq.shape[1:])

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
        sb = self.basis_u.with_element(ElementTriP2())
        uh = self.basis_u.interpolate(self.u)

        @BilinearForm
        def lap(a, b, w):
            return (grad(a)[0] * grad(b)[0] + grad(a)[1] * grad(b)[1]) / w.x[1]

        from skfem import LinearForm, condense, solve

        @LinearForm
        def rhs(b, w):
            return -w["u"][1] * grad(b)[0] + w["u"][0] * grad(b)[1]

        A = lap.assemble(sb)
        f = rhs.assemble(sb, u=uh)
        fixed = sb.get_dofs("axis").all()
        return solve(*condense(A, f, D=fixed))


def _dirichlet(
    tube: TubeMesh, basis_u: Basis, walls: tuple[str, ...], translating: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Prescribed velocity dofs and their values.

    ``translating``: instead of Poiseuille inflow past a fixed obstacle, the obstacle
    moves at unit speed along the axis through fluid at rest (inlet and outlet
    closed), Van Dyke's problem.
    """
    inlet = basis_u.get_dofs("inlet").all()
    noslip = np.concatenate([basis_u.get_dofs(name).all() for name in walls])
    axis_r = basis_u.get_dofs("axis").all(["u^2"])
    ends = [inlet]
    if translating:
        ends.append(basis_u.get_dofs("outlet").all())
    dofs = np.unique(np.concatenate([*ends, noslip, axis_r]))
    values = np.zeros(basis_u.N)
    if translating:
        for face in OBSTACLE_FACES:
            values[basis_u.get_dofs(face).all(["u^1"])] = 1.0
    else:
        ix = basis_u.get_dofs("inlet").all(["u^1"])
        values[ix] = 1.0 - basis_u.doflocs[1, ix] ** 2
    return dofs, values


@BilinearForm
def _pressure_mass(p, q, w):
    return p * q * w.x[1]


#: Largest true relative residual accepted from MINRES.
TRUE_RESIDUAL = 1e-4


@dataclass
class KrylovReport:
    """Convergence of an iterative Stokes solve: MINRES iterations and relative residual."""

    iterations: int
    residual: float
    seconds_setup: float


def _iterative_solve(
    K, b: np.ndarray, n_u: int, Mp, x0: np.ndarray | None, tol: float, maxiter: int
) -> tuple[np.ndarray, KrylovReport]:
    """MINRES on the saddle-point system with the block preconditioner diag(AMG(A), M_p).

    The velocity block is the (r-weighted) vector Laplacian, for which smoothed-
    aggregation AMG is a spectrally equivalent preconditioner; the pressure Schur
    complement is spectrally equivalent to the pressure mass matrix, applied here by
    its diagonal. Both are symmetric positive definite, as MINRES requires.
    """
    import pyamg
    from scipy.sparse.linalg import LinearOperator, minres

    t0 = time.perf_counter()
    A = K[:n_u, :n_u].tocsr()
    ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", max_coarse=200)
    amg = ml.aspreconditioner(cycle="V")
    dp = 1.0 / Mp.diagonal()

    def apply(v):
        return np.concatenate([amg @ v[:n_u], dp * v[n_u:]])

    P = LinearOperator(K.shape, matvec=apply, dtype=float)
    setup = time.perf_counter() - t0
    count = [0]

    def cb(_):
        count[0] += 1

    x, info = minres(K, b, x0=x0, M=P, rtol=tol, maxiter=maxiter, callback=cb)
    res = float(np.linalg.norm(K @ x - b) / np.linalg.norm(b))
    report = KrylovReport(count[0], res, setup)
    # MINRES stops on the preconditioned residual; the true one is reported and checked
    if info != 0 or not res < TRUE_RESIDUAL:
        raise ConvergenceError(
            "Stokes MINRES",
            f"not converged in {count[0]} iterations "
            f"(relative residual {res:.2e}, target {tol:.0e})",
        )
    return x, report


def _direct_solve(K, b: np.ndarray, previous_lu=None):
    """Sparse LU of the symmetric saddle-point system, with one step of refinement.

    SuperLU in symmetric mode (minimum degree on K + K^T, diagonal pivots) fills in
    about half as much as the default COLAMD ordering and is twice as fast here; if it
    meets a bad pivot, the general ordering with partial pivoting takes over.

    ``previous_lu``, the factors of a nearby system on the same topology (the shape
    before a :meth:`~skfsi.mesh.TubeMesh.move_obstacle`), preconditions GMRES instead:
    a few iterations replace the factorisation. If they do not converge, a fresh LU is
    made. Returns ``(x, lu)``, ``lu`` the factors used.
    """
    tol = 1e-10 * max(1.0, float(np.abs(b).max()))
    if previous_lu is not None and previous_lu.shape == K.shape:
        from scipy.sparse.linalg import LinearOperator, gmres

        M = LinearOperator(K.shape, matvec=previous_lu.solve, dtype=float)
        x, info = gmres(K, b, M=M, rtol=1e-13, atol=0.0, restart=40, maxiter=2)
        if info == 0 and np.abs(K @ x - b).max() < tol:
            return x, previous_lu
    for opts in (
        dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True)),
        dict(permc_spec="COLAMD"),
    ):
        try:
            lu = splu(K, **opts)
        except RuntimeError:
            continue
        x = lu.solve(b)
        x += lu.solve(b - K @ x)
        if np.all(np.isfinite(x)) and np.abs(K @ x - b).max() < tol:
            return x, lu
    raise ConvergenceError(
        "Stokes solve",
        "the sparse LU failed: the system is singular "
        "(a boundary condition missing?) or too ill-conditioned",
    )


def solve_stokes(
    tube: TubeMesh,
    walls: tuple[str, ...] | None = None,
    translating: bool = False,
    reynolds: float = 0.0,
    tol: float = 1e-9,
    max_iter: int = 60,
    solver: str = "direct",
    krylov_tol: float = 1e-10,
    initial: FlowSolution | None = None,
) -> FlowSolution:
    """Solve Stokes flow on ``tube`` (dimensionless, see module docstring).

    ``walls``: no-slip boundaries besides the inlet (default: the tube wall, both
    obstacle faces and, if the mesh has one, the inner tube). ``translating``: the
    obstacle moves at unit speed through fluid at rest in a closed tube (Van Dyke's
    problem, for validation); the drag is then the force resisting that motion.

    ``reynolds`` > 0 solves the steady Navier-Stokes equations instead, with
    ``Re = 2 rho Umax Rc / mu`` (the paper's, on the diameter): the convective term
    ``(Re / 2) (u . grad) u`` is linearised by Picard (Oseen) iterations from the Stokes
    field until the relative change of the velocity is below ``tol``; a
    :class:`~skfsi.checks.ConvergenceError` says so if ``max_iter`` does not suffice.

    ``solver``: ``"direct"`` (sparse LU, the default) or ``"iterative"`` (MINRES with a
    pyamg block preconditioner, for large meshes; Stokes only), whose iterations and
    residual are reported in ``seconds["krylov"]``. ``initial``: a solution on the same
    topology (e.g. before :meth:`~skfsi.mesh.TubeMesh.move_obstacle`): MINRES starts
    from it, and the direct solver reuses its LU factors as a GMRES preconditioner.
    """
    if solver not in ("direct", "iterative"):
        raise ValueError(f"solver = {solver!r} is not one of ('direct', 'iterative')")
    if solver == "iterative" and reynolds > 0:
        raise ValueError("solver = 'iterative' supports Stokes flow only (reynolds = 0)")
    times = {}
    t0 = time.perf_counter()
    mesh = tube.mesh
    if walls is None:
        walls = tuple(n for n in ("wall", *OBSTACLE_FACES, "inner_tube") if n in mesh.boundaries)
    eu = ElementVector(ElementTriP2())
    basis_u = Basis(mesh, eu, intorder=INTORDER)
    basis_p = basis_u.with_element(ElementTriP1())
    A = asm(_viscous, basis_u)
    B = asm(_divergence, basis_u, basis_p)
    K = bmat([[A, -B.T], [-B, None]], "csc")
    times["assemble"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    nu_, np_ = basis_u.N, basis_p.N
    D, values = _dirichlet(tube, basis_u, walls, translating)
    x = np.zeros(nu_ + np_)
    x[:nu_] = values
    free = np.setdiff1d(np.arange(nu_ + np_), D)
    rhs = -K[free][:, D] @ x[D]
    krylov = None
    lu = None
    if solver == "direct":
        prev = None
        if initial is not None and reynolds == 0 and initial.lu is not None:
            prev = initial.lu
        x[free], lu = _direct_solve(K[free][:, free].tocsc(), rhs, prev)
    else:
        Mp = asm(_pressure_mass, basis_p)
        free_u = free[free < nu_]
        Kf = K[free][:, free].tocsr()
        x0 = None if initial is None else np.concatenate([initial.u, initial.p])[free]
        x[free], krylov = _iterative_solve(Kf, rhs, free_u.size, Mp, x0, krylov_tol, 5000)
    history: list[float] = []
    for _ in range(max_iter if reynolds > 0 else 0):
        C = asm(_convection, basis_u, b=basis_u.interpolate(x[:nu_]))
        Kc = K + sp.block_diag([0.5 * reynolds * C, sp.csr_matrix((np_, np_))], "csc")
        x_new = x.copy()
        x_new[free] = _direct_solve(Kc[free][:, free].tocsc(), -Kc[free][:, D] @ x[D])[0]
        change = float(np.linalg.norm(x_new[:nu_] - x[:nu_]) / np.linalg.norm(x_new[:nu_]))
        history.append(change)
        x = x_new
        if change < tol:
            K = Kc  # the reaction below is the residual of the Navier-Stokes form
            break
    else:
        if reynolds > 0:
            raise ConvergenceError(
                f"Picard iterations at Re = {reynolds:g}",
                f"no convergence in {max_iter} iterations",
                reynolds,
                history,
            )
    times["solve"] = time.perf_counter() - t0
    if krylov is not None:
        times["krylov"] = krylov

    t0 = time.perf_counter()
    # consistent reaction: the residual of the momentum equation on the obstacle's
    # axial velocity dofs is minus the force of the fluid on the obstacle
    res = K @ x
    obst = np.unique(np.concatenate([basis_u.get_dofs(f).all(["u^1"]) for f in OBSTACLE_FACES]))
    drag = -2.0 * math.pi * float(res[obst].sum())
    sol = FlowSolution(
        tube, basis_u, basis_p, x[:nu_], x[nu_:], drag, 0.0, 0.0, int(nu_ + np_), times, lu
    )
    sol.drag_traction, sol.drag_pressure = sol.force_by_traction()
    times["post"] = time.perf_counter() - t0
    return sol


def obstacle_curve(delta: float, theta: float | None = None) -> Curve:
    """The rigid obstacle of confinement ``delta``: a flat disk, or a cap of opening ``theta``.

    Lengths in Rc: the disk has radius ``delta``; the cap has ``R = delta / sin(theta)``, its
    pole at x = 0 and its rim upstream (concave side facing the flow).
    """
    delta = in_range(
        "delta", delta, 0.0, 1.0, why="the obstacle's rim radius must be smaller than the tube's"
    )
    if theta is None:
        return disk(delta)
    theta = in_range("theta", theta, 0.0, math.pi / 2, hi_open=False, unit=" rad", hi_text="pi/2")
    return cap(delta / math.sin(theta), theta)


def drag(delta: float, theta: float | None = None, spec: MeshSpec | None = None) -> FlowSolution:
    """Mesh and solve the rigid disk (or cap) of confinement ``delta`` in Poiseuille flow."""
    t0 = time.perf_counter()
    tube = tube_mesh(obstacle_curve(delta, theta), spec)
    t_mesh = time.perf_counter() - t0
    sol = solve_stokes(tube)
    sol.seconds["mesh"] = t_mesh
    return sol


@dataclass(frozen=True)
class ValveResult:
    """The coaxial valve of Fig. 5 with rigid caps (dimensionless, lengths in Rc).

    Attributes
    ----------
    S_bar : float
        ``(dp_a - dp_b) / L`` over ``mu Umax / Rc^2``: the inlet-to-outlet pressure drop
        after snapping (inverted cap closing the inner tube) minus before, per tube length.
    S_bar_theory : float
        Eq. 4 (with the sign of the derivation), :func:`skfsi.theory.valve_S_bar`.
    entrance : float
        ``(S_bar - S_bar_theory) L``: the part of the pressure-drop jump that does not
        grow with the tube length (entrance and exit losses, the cap's own drag).
    dp_before, dp_after : float
        The two pressure drops, / (mu Umax / Rc).
    """

    xi: float
    theta: float
    L: float
    S_bar: float
    S_bar_theory: float
    entrance: float
    dp_before: float
    dp_after: float
    dofs: int
    seconds: float


def valve(xi: float, theta: float, L: float = 10.0, spec: MeshSpec | None = None) -> ValveResult:
    """Pressure-drop jump of the snapping valve, from two rigid-cap Stokes solves.

    The cap's rim sits on the inner tube's radius (``R_p = Ri``); the tube starts where
    the inverted cap's rim lies, as in the paper's SI, so that the snapped cap closes it.
    """
    from . import theory

    t0 = time.perf_counter()
    xi = in_range("xi", xi, 0.0, 1.0, why="the inner tube must fit inside the channel")
    theta = in_range("theta", theta, 0.0, math.pi / 2, hi_open=False, unit=" rad", hi_text="pi/2")
    if not L > 0:
        raise ValueError(f"L = {L} is outside the allowed range (0, inf)")
    R = xi / math.sin(theta)
    depth = R * (1.0 - math.cos(theta))
    wall = InnerWall(xi, depth, depth + L)
    drops, dofs = [], 0
    for curve in (cap(R, theta), inverted_cap(R, theta)):
        sol = solve_stokes(tube_mesh(curve, spec, wall))
        drops.append(sol.pressure_drop())
        dofs = max(dofs, sol.dofs)
    S_bar = (drops[1] - drops[0]) / L
    S_th = theory.valve_S_bar(xi)
    return ValveResult(
        xi,
        theta,
        L,
        S_bar,
        S_th,
        (S_bar - S_th) * L,
        drops[0],
        drops[1],
        dofs,
        time.perf_counter() - t0,
    )
