"""Solvers of the axisymmetric Stokes system on a :class:`~skfsi.mesh.TubeMesh`.

:func:`solve_stokes` solves one mesh. :class:`StokesSolver` serves a coupling loop that
moves the obstacle (same topology, new node positions): it keeps the dof maps, the
sparsity of the reduced system and the previous factorisation, which refines the solve of
the next shape iteratively.

Boundary conditions: Poiseuille inflow ``u = (1 - r^2, 0)`` at the inlet, no slip on
the wall, on both faces of the obstacle and on the inner tube, ``u_r = 0`` on the axis,
the natural condition at the outlet (which sets the pressure level there; a valve's
inner tube cut short of its length adds each passage's Poiseuille resistance of the
rest, :func:`outlet_resistance`).

The elements are Taylor-Hood P_k-P_(k-1), ``degree`` k = 2 (the default) or 3, assembled
by :mod:`skfsi.flow.taylor_hood`; the factors of the direct solve are kept with the
solution, so that the adjoint of the drag (:meth:`FlowSolution.adjoint`, the obstacle
moving at unit axial speed) costs one more back-substitution.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..checks import ConvergenceError
from ..mesh import TubeMesh
from .forms import convection, pressure_mass
from .solution import FlowSolution
from .system import StokesSystem, default_walls, direct_solve
from .taylor_hood import HOOP_ORDER, element_class

__all__ = [
    "KrylovReport",
    "StokesSolver",
    "StokesSystem",
    "outlet_fluxes",
    "outlet_resistance",
    "solve_stokes",
    "TRUE_RESIDUAL",
]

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


class StokesSolver:
    """Stokes solves on one mesh topology, for a loop that moves the obstacle.

    Keeps what does not change when only node positions do: the dof maps and the
    sparsity of the reduced system (:class:`StokesSystem`), and the last LU factors,
    which serve the next shape by iterative refinement (a few steps instead of a
    factorisation; a fresh LU when they do not suffice).

    Parameters
    ----------
    tube : TubeMesh
        The first mesh; later meshes must come from ``tube.move_obstacle``.
    walls : tuple of str, optional
        No-slip boundaries besides the inlet (default: the tube wall, both obstacle
        faces and, if the mesh has one, the inner tube).
    degree : int
        Velocity degree of the Taylor-Hood elements (2 or 3).
    """

    def __init__(
        self, tube: TubeMesh, walls: tuple[str, ...] | None = None, degree: int = 2
    ) -> None:
        mesh = tube.mesh
        self.walls = default_walls(mesh) if walls is None else walls
        self.degree = degree
        self.tube = tube
        self._lu = None
        self._system: StokesSystem | None = None
        self.factorisations = 0
        self.solves = 0

    def solve(self, tube: TubeMesh | None = None) -> FlowSolution:
        """Solve on ``tube`` (default: the last one), reusing the previous factors."""
        if tube is not None:
            if tube.mesh.t.shape != self.tube.mesh.t.shape or not np.array_equal(
                tube.mesh.t, self.tube.mesh.t
            ):
                self._lu = None  # a remeshed shape: nothing to reuse
                self._system = None
            self.tube = tube
        if self._system is None:
            self._system = StokesSystem(self.tube.mesh, self.walls, degree=self.degree)
        sol = solve_stokes(
            self.tube, self.walls, degree=self.degree, _lu=self._lu, _system=self._system
        )
        if sol.lu_factors is not self._lu:
            self.factorisations += 1
        self._lu = sol.lu_factors
        self.solves += 1
        return sol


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
    *,
    degree: int = 2,
    forces: bool = True,
    _lu=None,
    _system: StokesSystem | None = None,
) -> FlowSolution:
    """Solve Stokes flow on ``tube`` (dimensionless, see :mod:`skfsi.flow.forms`).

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
    from it, and the direct solver reuses its LU factors (iterative refinement)
    (for repeated solves, :class:`StokesSolver` does this bookkeeping).

    ``degree``: velocity degree of the Taylor-Hood elements, 2 (P2-P1, the default) or 3
    (P3-P2). ``forces = False`` leaves out the obstacle's nodal forces (the drag, the
    consistent reaction, is always computed); the traction integrals
    (:attr:`FlowSolution.drag_traction`) are computed when first asked for.
    """
    _check_solver(tube, solver, reynolds)
    times = {}
    t0 = time.perf_counter()
    mesh = tube.mesh
    if walls is None:
        walls = default_walls(mesh)
    system = _reused(_system, mesh, walls, translating, degree)
    th, pattern = system.th, system.pattern
    L, M, B = th.element_matrices(mesh.p)
    x = system.boundary_values(mesh.p)
    Kff, rhs = pattern.assemble(L, M, B, x)
    if not translating:
        Kff, rhs = outlet_resistance(tube, system, Kff, rhs, x)
    times["assemble"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    free = pattern.free
    if solver == "direct":
        if _lu is None and initial is not None and reynolds == 0:
            _lu = initial.lu_factors
        x[free], lu = direct_solve(Kff, rhs, _lu)
        krylov = None
    else:
        x[free], krylov = _minres(system, mesh, Kff, rhs, initial, krylov_tol)
        lu = None
    residual_K = None  # a Navier-Stokes matrix whose residual gives the reaction
    if reynolds > 0:
        x, residual_K = _picard(system, mesh, x, reynolds, tol, max_iter)
    times["solve"] = time.perf_counter() - t0
    if krylov is not None:
        times["krylov"] = krylov

    t0 = time.perf_counter()
    direct = reynolds == 0 and solver == "direct"
    sol = _solution(tube, system, x, (L, M, B, Kff), residual_K, times, forces, lu, direct)
    times["post"] = time.perf_counter() - t0
    return sol


def _check_solver(tube, solver: str, reynolds: float) -> None:
    if solver not in ("direct", "iterative"):
        raise ValueError(f"solver = {solver!r} is not one of ('direct', 'iterative')")
    if solver == "iterative" and reynolds > 0:
        raise ValueError("solver = 'iterative' supports Stokes flow only (reynolds = 0)")
    if reynolds > 0 and _cut(tube):
        raise ValueError(
            f"reynolds = {reynolds:g} on a cut valve domain: its outlet resistances are "
            "Stokes's (Poiseuille); mesh the whole inner tube (FlowDomain.valve(..., cut=None))"
        )


def _cut(tube) -> bool:
    """Whether ``tube`` is a valve whose inner tube is cut short (its outlet resistances)."""
    inner = getattr(tube, "inner", None)
    return inner is not None and inner.beyond > 0.0


def outlet_fluxes(tube, degree: int) -> list[tuple[float, np.ndarray]]:
    """Per passage of a cut valve's outlet (:attr:`~skfsi.mesh.InnerWall.beyond` > 0), the
    inner tube's then the annulus's (those meshed: a sealed valve has the annulus only):
    ``(R, b)``, the resistance (:meth:`~skfsi.mesh.InnerWall.outlet_resistances`) and the
    vector of its flux ``q = b u = int u_x r dr`` over the velocity dofs. Empty for
    any other mesh."""
    if not _cut(tube):
        return []
    inner = tube.inner
    mesh = tube.mesh
    facets = mesh.boundaries["outlet"]
    ends = mesh.facets[:, facets]
    r_mid = mesh.p[1, ends].mean(axis=0)
    parts = (r_mid < inner.Ri, r_mid > inner.Ri)
    return [
        (
            R,
            _flux_p2(mesh, facets[part])
            if degree == 2
            else _flux_basis(mesh, facets[part], degree),
        )
        for R, part in zip(inner.outlet_resistances(), parts, strict=True)
        if part.any()
    ]


def _flux_p2(mesh, facets: np.ndarray) -> np.ndarray:
    """:func:`_flux_basis` for P2 in closed form (a FacetBasis per solve took 1.8 s of the
    valve loop's 11.7 s CPU): on a facet of length ``l`` from ``r_a`` to ``r_b``,
    ``int phi r ds`` is ``l r_a / 6``, ``l r_b / 6`` at its ends and ``l (r_a + r_b) / 3``
    at its midpoint; scikit-fem numbers ``u_x`` of node ``i`` ``2 i``, of facet ``f``
    ``2 (n_nodes + f)`` (``tests/test_valve_cut.py`` checks it against the basis)."""
    a, b = mesh.facets[:, facets]
    ra, rb = mesh.p[1, a], mesh.p[1, b]
    length = np.hypot(*(mesh.p[:, b] - mesh.p[:, a]))
    out = np.zeros(2 * (mesh.p.shape[1] + mesh.facets.shape[1]))
    np.add.at(out, 2 * a, length * ra / 6.0)
    np.add.at(out, 2 * b, length * rb / 6.0)
    np.add.at(out, 2 * (mesh.p.shape[1] + facets), length * (ra + rb) / 3.0)
    return out


def _flux_basis(mesh, facets: np.ndarray, degree: int) -> np.ndarray:
    """``b`` with ``b . u = int u_x r ds`` over ``facets``, by a scikit-fem facet basis."""
    from skfem import ElementVector, FacetBasis, LinearForm

    element = ElementVector(element_class(degree)())
    fb = FacetBasis(mesh, element, facets=facets)
    return np.asarray(LinearForm(lambda v, w: v[0] * w.x[1]).assemble(fb))


def outlet_resistance(tube, system: StokesSystem, Kff, rhs: np.ndarray, x: np.ndarray):
    """``(Kff, rhs)`` with a cut valve's outlet resistance (:func:`outlet_fluxes`).

    The natural condition ``du/dn - p n = -R q n`` on each passage's outlet, ``q`` its
    flux: the pressure of fully developed flow over the unmeshed rest. Its weak form adds
    ``R (b . u)(b . v)``, symmetric and positive, to the r-weighted system: a dense block
    among the few outlet dofs of each passage. Unchanged for any other mesh.
    """
    parts = outlet_fluxes(tube, system.th.degree)
    if not parts:
        return Kff, rhs
    free = system.pattern.free
    n_u = system.th.n_u
    rows, cols, vals = [], [], []
    rhs = rhs.copy()
    for R, b in parts:
        full = np.zeros(x.size)
        full[:n_u] = b
        bf = full[free]
        k = np.flatnonzero(bf)
        rows.append(np.repeat(k, k.size))
        cols.append(np.tile(k, k.size))
        vals.append(R * np.outer(bf[k], bf[k]).ravel())
        # prescribed dofs on the outlet (the no-slip corners: 0) move to the right side
        rhs -= R * bf * (full @ x - bf @ x[free])
    block = sp.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=Kff.shape
    )
    # a sparse sum (the whole matrix through COO took 13 ms a solve)
    Kff = (Kff + block).tocsc()
    return Kff, rhs


def _solution(tube, system, x, assembled, residual_K, times, forces, lu, direct):
    """The :class:`FlowSolution` of the solved dofs ``x``: the drag and the obstacle's
    nodal forces as the consistent reaction (the residual of the momentum equation on
    its velocity dofs is minus the force of the fluid on it), from the element matrices
    ``assembled[:3]`` or the Navier-Stokes matrix ``residual_K``; the factors ``lu`` and
    the operator kept for the adjoint and the estimate if ``direct`` (a direct Stokes
    solve)."""
    th, L, M, B, Kff = system.th, *assembled
    res = system.pattern.residual(L, M, B, x) if residual_K is None else residual_K @ x
    s = system.obstacle
    drag = -2.0 * math.pi * float(res[2 * s].sum()) if s.size else 0.0
    nodes = force = np.zeros((2, 0))
    if s.size and forces:
        nodes = th.scalar_doflocs(s, p=tube.mesh.p)
        force = -np.vstack([res[2 * s], res[2 * s + 1]])
    return FlowSolution(
        tube,
        x[: th.n_u],
        x[th.n_u :],
        drag,
        int(th.N),
        times,
        nodes,
        force,
        degree=th.degree,
        lu_factors=lu if residual_K is None else None,
        system=system,
        assembled=(L, M, B, Kff) if direct else None,
    )


def _reused(system: StokesSystem | None, mesh, walls, translating: bool, degree: int):
    """``system`` if it is the one of these walls, motion and degree, else a new one."""
    if (
        system is None
        or system.translating != translating
        or system.walls != tuple(walls)
        or system.th.degree != degree
    ):
        return StokesSystem(mesh, walls, translating, degree)
    return system


def _minres(system: StokesSystem, mesh, Kff, rhs, initial, krylov_tol: float):
    """The free dofs by preconditioned MINRES (:func:`_iterative_solve`), and its report."""
    from skfem import asm

    th, free = system.th, system.pattern.free
    basis_u = _basis(mesh, th.degree)
    Mp = asm(pressure_mass, basis_u.with_element(_pressure_element(th.degree)))
    n_free_u = int(np.count_nonzero(free < th.n_u))
    x0 = None if initial is None else np.concatenate([initial.u, initial.p])[free]
    return _iterative_solve(Kff.tocsr(), rhs, n_free_u, Mp, x0, krylov_tol, 5000)


def _picard(system: StokesSystem, mesh, x, reynolds: float, tol: float, max_iter: int):
    """Picard (Oseen) iterations of steady Navier-Stokes from the Stokes field ``x``:
    ``(x, K)``, the converged field and the last linearised matrix (its residual is the
    reaction), or a :class:`~skfsi.checks.ConvergenceError`."""
    from skfem import asm

    th, pattern = system.th, system.pattern
    free, D = pattern.free, pattern.prescribed
    K = th.matrix(mesh.p).tocsr()
    basis_u = _basis(mesh, th.degree)
    n_u, n_p = th.n_u, th.n_pressure
    history: list[float] = []
    for _ in range(max_iter):
        C = asm(convection, basis_u, b=basis_u.interpolate(x[:n_u]))
        Kc = (K + sp.block_diag([0.5 * reynolds * C, sp.csr_matrix((n_p, n_p))])).tocsr()
        x_new = x.copy()
        x_new[free] = direct_solve(Kc[free][:, free].tocsc(), -Kc[free][:, D] @ x[D])[0]
        change = float(np.linalg.norm(x_new[:n_u] - x[:n_u]) / np.linalg.norm(x_new[:n_u]))
        history.append(change)
        x = x_new
        if change < tol:
            return x, Kc
    raise ConvergenceError(
        f"Picard iterations at Re = {reynolds:g}",
        f"no convergence in {max_iter} iterations",
        reynolds,
        history,
    )


def _pressure_element(degree: int):
    return element_class(degree - 1)()


def _basis(mesh, degree: int):
    from skfem import Basis, ElementVector

    return Basis(mesh, ElementVector(element_class(degree)()), intorder=HOOP_ORDER)
