"""The discrete Stokes system of one mesh topology and its sparse direct solve.

:class:`StokesSystem` holds what the solves of one topology share (the Taylor-Hood dof
maps, the prescribed dofs and their values); :func:`direct_solve` is the sparse LU with
refinement, reusing a nearby shape's factors where they suffice. Both serve the primal
solve (:mod:`skfsi.flow.solver`) and the adjoint of a solution
(:meth:`skfsi.flow.FlowSolution.adjoint`), which is why they are here and not in either.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import splu

from ..checks import ConvergenceError
from .taylor_hood import DEGREES, StokesPattern, TaylorHood

__all__ = [
    "OBSTACLE_FACES",
    "REUSE_STEPS",
    "StokesSystem",
    "default_walls",
    "direct_solve",
    "refined",
]

#: The mesh boundaries of the obstacle's two faces.
OBSTACLE_FACES = ("obstacle_up", "obstacle_down")


class StokesSystem:
    """What the Stokes solves of one mesh topology share: dof maps and prescribed dofs.

    Parameters
    ----------
    mesh : skfem.MeshTri
        The topology (node positions may change between solves, connectivity not).
    walls : tuple of str
        No-slip boundaries besides the inlet.
    translating : bool
        The obstacle moves at unit axial speed through fluid at rest in a tube closed at
        both ends (Van Dyke's problem), instead of Poiseuille flow past it.
    degree : int
        Velocity degree of the Taylor-Hood pair (2 or 3).
    """

    def __init__(
        self, mesh, walls: tuple[str, ...], translating: bool = False, degree: int = 2
    ) -> None:
        if degree not in DEGREES:
            raise ValueError(f"degree = {degree} is not one of {DEGREES}")
        self.walls = tuple(walls)
        self.translating = translating
        self.th = th = TaylorHood(mesh, degree)
        b = mesh.boundaries
        faces = [f for f in OBSTACLE_FACES if f in b]
        obstacle = (
            th.facet_scalar_dofs(np.concatenate([b[f] for f in faces]))
            if faces
            else np.zeros(0, dtype=np.int64)
        )
        self.obstacle = obstacle  # scalar velocity dofs on both faces (the rim once)
        inlet = th.facet_scalar_dofs(b["inlet"])
        self.inlet_x = 2 * inlet
        ends = [th.boundary_dofs("inlet")]
        if translating:
            ends.append(th.boundary_dofs("outlet"))
        noslip = [th.boundary_dofs(name) for name in self.walls]
        axis_r = th.boundary_dofs("axis", components=(1,))
        self.pattern = StokesPattern(th, np.concatenate([*ends, *noslip, axis_r]))

    @property
    def free(self) -> np.ndarray:
        return self.pattern.free

    @property
    def prescribed(self) -> np.ndarray:
        return self.pattern.prescribed

    def boundary_values(self, p: np.ndarray) -> np.ndarray:
        """The full vector with the prescribed values (zero elsewhere) for nodes ``p``."""
        x = np.zeros(self.th.N)
        if self.translating:
            x[2 * self.obstacle] = 1.0
        else:
            r = self.th.scalar_doflocs(self.inlet_x // 2, p=p)[1]
            x[self.inlet_x] = 1.0 - r**2
        return x

    def adjoint_values(self) -> np.ndarray:
        """The adjoint's prescribed values: unit axial velocity on the obstacle."""
        z = np.zeros(self.th.N)
        z[2 * self.obstacle] = 1.0
        return z


def default_walls(mesh) -> tuple[str, ...]:
    """The no-slip boundaries of ``mesh`` besides the inlet: the wall, the obstacle's faces
    and the inner tube, those it has."""
    return tuple(n for n in ("wall", *OBSTACLE_FACES, "inner_tube") if n in mesh.boundaries)


#: SuperLU in symmetric mode (minimum degree on K + K^T, diagonal pivots) fills in about
#: half as much as the default COLAMD ordering and is twice as fast here; if it meets a
#: bad pivot, the general ordering with partial pivoting takes over.
_LU_OPTIONS = (
    dict(permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True)),
    dict(permc_spec="COLAMD"),
)


def direct_solve(K, b: np.ndarray, previous_lu=None):
    """Sparse LU of the symmetric saddle-point system, with one step of refinement.

    ``previous_lu``, the factors of a nearby system on the same topology (the shape
    before a :meth:`~skfsi.mesh.TubeMesh.move_obstacle`), is tried first by iterative
    refinement (:func:`_reuse`): a few steps replace the factorisation. If they do not
    converge, a fresh LU is made. Returns ``(x, lu)``, ``lu`` the factors used.
    """
    tol = 1e-10 * max(1.0, float(np.abs(b).max()))
    if previous_lu is not None and previous_lu.shape == K.shape:
        x = _reuse(K, b, previous_lu, tol)
        if x is not None:
            return x, previous_lu
    for opts in _LU_OPTIONS:
        try:
            lu = splu(K, **opts)
        except RuntimeError:
            continue
        x = refined(K, b, lu, tol)
        if np.all(np.isfinite(x)) and np.abs(K @ x - b).max() < tol:
            return x, lu
    raise ConvergenceError(
        "Stokes solve",
        "the sparse LU failed: the system is singular or too ill-conditioned "
        "(an obstacle touching the wall, or a degenerate mesh)",
    )


def refined(K, b: np.ndarray, lu, tol: float) -> np.ndarray:
    """``lu.solve(b)`` and, if its residual is not below ``tol`` (absolute, its largest
    entry), one step of iterative refinement (the symmetric mode's diagonal pivots can
    leave a residual; on the graded P3 meshes the first solve is at 1e-15 of a 1e-10
    tolerance, and the step, a back-substitution, was a tenth of the estimate's)."""
    x = lu.solve(b)
    r = b - K @ x
    if not np.abs(r).max() < tol:
        x += lu.solve(r)
    return x


#: Back-substitutions with a nearby shape's factors allowed before a fresh factorisation:
#: each costs ~1/15 of one (P2, 9k dofs).
REUSE_STEPS = 12


def _reuse(K, b: np.ndarray, lu, tol: float) -> np.ndarray | None:
    """``K x = b`` with the factors of a nearby matrix, or None.

    Iterative refinement with the factors of a slightly different shape (the next pass of
    a coupling loop, or the next point of its path): ``lu^-1 K`` is close to the identity,
    so a few steps, each a back-substitution and a product, replace a factorisation. None
    (a fresh factorisation is cheaper) as soon as a step reduces the residual by less than
    half, or if :data:`REUSE_STEPS` do not reach ``tol`` (absolute, on the residual's
    largest entry). (scipy's GMRES on the preconditioned operator took 0.24 s of its own
    per call on the valve's 10^5 dofs, twice a factorisation.)
    """
    x = lu.solve(b)
    r = b - K @ x
    err = float(np.abs(r).max())
    for _ in range(REUSE_STEPS):
        if not np.isfinite(err):
            return None
        if err < tol:
            return x
        x += lu.solve(r)
        r = b - K @ x
        new = float(np.abs(r).max())
        if not new < 0.5 * err:
            return None
        err = new
    return x if err < tol else None
