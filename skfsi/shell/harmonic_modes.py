"""The harmonic tangents of the cap about an axisymmetric state, one wave number at a time.

The banded matrices ``K_n`` and ``M_n`` of a wave number ``n`` at a state
(:func:`forms`, :func:`mode_matrices`; the kernels in :mod:`.harmonic_element`), their
boundary conditions (:func:`mode_constraints`), their LU and smallest eigenvalues
(:class:`ModeLU`, :func:`smallest_eigenvalue`), and the path point they are taken at
(:class:`PathPoint`). :mod:`.harmonic` checks them along a path; the conditions and the
load are described there.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgbtrf, dgbtrs

from ..checks import ConvergenceError, integer
from ..limits import HARMONIC_MODES_MAX
from . import banded
from .element import GAUSS_X
from .harmonic_element import (
    BWH,
    D_SPARSE,
    NODE_DOFS,
    PV_SPARSE,
    assemble_mass,
    assemble_mode,
    band_matvec,
    state_forms,
)
from .loads import PRESSURE, Load, Pressure, Traction

__all__ = [
    "EDGES",
    "POLES",
    "ModeLU",
    "ModeResult",
    "PathPoint",
    "StateForms",
    "boundary",
    "check_modes",
    "dense",
    "eigenvalue_unit",
    "forms",
    "mode_constraints",
    "mode_eigenvalue",
    "mode_matrices",
    "mode_sign",
    "smallest_eigenvalue",
]


def check_modes(modes: object) -> int:
    """``modes`` as an int in [1, :data:`skfsi.limits.HARMONIC_MODES_MAX`], or a named error."""

    return integer(
        "modes",
        modes,
        1,
        HARMONIC_MODES_MAX,
        why="the harmonic check scans wave numbers 1 to modes and on while the eigenvalue "
        "at the fold falls; skfsi.limits.HARMONIC_MODES_MAX: beyond it the default meridian "
        "mesh no longer resolves the waves",
    )


# --- the state's forms ------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StateForms:
    """The per-Gauss-point matrices of one axisymmetric state (all wave numbers share them).

    ``HZ``, ``GZ``: see :func:`~skfsi.shell.harmonic_element.state_forms`; ``lam_cp`` is
    ``lam c_p``, the load's factor in the tangent ``K_int - lam c_p K_g``.
    """

    model: object
    q: np.ndarray
    lam: float
    lam_cp: float
    HZ: np.ndarray
    GZ: np.ndarray
    #: the flow's own load stiffness beyond the follower's: ``flow(n)`` (dense (ndof,
    #: ndof), per unit ``c_p``; ``K_n - lam c_p flow(n)``); None: the traction held
    flow: Callable[[int], np.ndarray] | None = None


def _traction_arrays(model, load: Load) -> tuple[np.ndarray, np.ndarray]:
    shape = (model.elements, GAUSS_X.size)
    if isinstance(load, Traction):
        if load.tn.shape != shape:
            raise ValueError(f"traction must have shape {shape} (elements, Gauss points)")
        return load.tn, load.tt
    if isinstance(load, Pressure):
        return -np.ones(shape), np.zeros(shape)
    raise ValueError(
        f"the harmonic tangent takes a Pressure or a Traction (a follower load), got {load!r}"
    )


def forms(
    model, q: np.ndarray, lam: float, load: Load | None = None, flow: Callable | None = None
) -> StateForms:
    """The forms of the axisymmetric state ``q`` of ``model`` (a :class:`CapModel`) at ``lam``.

    ``load`` defaults to the model's own (:attr:`~skfsi.shell.model.CapModel.default_load`);
    ``flow``: :attr:`StateForms.flow`.
    """
    load = model.default_load if load is None else load
    tn, tt = _traction_arrays(model, load)
    beta = model.h_over_R**2 / 3.0
    u = model.to_u(np.asarray(q, dtype=float))
    HZ, GZ = state_forms(model.s, u, model.nu, beta, tn, tt, *D_SPARSE, *PV_SPARSE)
    return StateForms(model, q, float(lam), float(lam) * model.scale_of(load), HZ, GZ, flow)


@functools.lru_cache(maxsize=32)
def _mass(model) -> np.ndarray:
    """The banded L2 matrix of ``model``'s mesh (read-only: copy before changing it)."""
    M = assemble_mass(model.s)
    M.flags.writeable = False
    return M


# --- boundary conditions ----------------------------------------------------------------


#: Pole conditions: ``"rod"`` (bonded to a rigid rod at ``s_c``), ``"held"`` (a point
#: support that holds the pole and clamps its tangent plane), ``"free"`` (regularity only:
#: the apex of the classical clamped cap, or of a complete sphere).
POLES = ("rod", "held", "free")
#: Edge conditions at ``theta``: ``"free"``, ``"clamped"`` (no displacement, no rotation),
#: ``"symmetric"`` (the equator of a complete sphere, theta = pi/2, for modes symmetric about
#: it: ``U_x = U_r' = V' = 0``).
EDGES = ("free", "clamped", "symmetric")


def boundary(model) -> tuple[str, str]:
    """The ``(pole, edge)`` conditions of ``model``'s axisymmetric problem (see :data:`POLES`)."""
    if model.s_c > 0.0:
        pole = "rod"
    else:
        pole = "held" if model.rim == "free" else "free"
    return pole, model.rim


def mode_constraints(
    model, n: int, pole: str | None = None, edge: str | None = None
) -> tuple[list[tuple[int, int, float]], np.ndarray]:
    """Boundary conditions of wave number ``n``: ``(rotations, fixed)``.

    ``pole`` and ``edge`` default to the model's (:func:`boundary`). ``rotations`` are
    ``(i, j, angle)``: the dofs ``i, j`` are replaced by ``(a, b)`` with ``x_i = c a - s
    b``, ``x_j = s a + c b`` before fixing (a constraint on a combination of two dofs, e.g.
    ``U_r + V = 0``, becomes a fixed dof); ``fixed`` the constrained dofs in that basis.
    See the module's docstring for the conditions and the rod model.
    """
    p0, e0 = boundary(model)
    pole = p0 if pole is None else pole
    edge = e0 if edge is None else edge
    if pole not in POLES or edge not in EDGES:
        raise ValueError(f"pole = {pole!r}, edge = {edge!r}: not among {POLES}, {EDGES}")
    last = NODE_DOFS * model.elements
    rot: list[tuple[int, int, float]] = []
    fixed: list[int] = []
    q4 = math.pi / 4  # (a, b) = ((U_r + V), (V - U_r)) / sqrt 2
    if n == 0:
        fixed += [NODE_DOFS * k + d for k in range(model.elements + 1) for d in (4, 5)]
    if pole == "rod":
        fixed += [0, 1, 2, 3, 4]  # bonded to the rigid rod
    elif pole == "held":
        if n == 0:
            fixed += [0, 1, 2]  # held, symmetric (the axisymmetric model's pole)
        elif n == 2:
            rot += [(3, 5, q4)]
            fixed += [0, 1, 2, 4, 3]  # held, clamped; U_r' + V' = 0 (regularity)
        else:
            fixed += [0, 1, 2, 3, 4, 5]
    else:  # a free apex: regularity only
        if n == 0:
            fixed += [1, 2]
        elif n == 1:
            rot += [(2, 4, q4)]
            fixed += [0, 2, 3, 5]  # U_r + V = 0: a lateral translation; U_x' (tilt) free
        elif n == 2:
            rot += [(3, 5, q4)]
            fixed += [0, 1, 2, 4, 3]
        else:
            fixed += [0, 1, 2, 3, 4, 5]
    if edge == "clamped":
        # no displacement, no rotation: the slopes rotated to the reference meridian's
        # (tangent, normal), the normal one fixed (as the axisymmetric model does).
        # (u_x', u_r') = a (-sin, cos) + b (-cos, -sin): a rotation by theta + pi/2
        rot += [(last + 1, last + 3, model.theta + math.pi / 2)]
        fixed += [last, last + 2, last + 4, last + 3]
    elif edge == "symmetric":
        fixed += [last, last + 3, last + 5]
    return rot, np.array(sorted(set(fixed)), dtype=int)


def _rotate(band: np.ndarray, i: int, j: int, angle: float) -> None:
    """``band <- T^T band T`` for the rotation ``T`` of dofs ``i``, ``j`` (in place).

    ``x_phys = T x_new`` with ``x_i = c a - s b``, ``x_j = s a + c b``.
    """
    lo = max(0, min(i, j) - BWH)
    hi = min(band.shape[1], max(i, j) + BWH + 1)
    A = banded.dense(band, lo, hi)
    T = np.eye(hi - lo)
    c, s = math.cos(angle), math.sin(angle)
    a, b = i - lo, j - lo
    T[a, a], T[a, b], T[b, a], T[b, b] = c, -s, s, c
    banded.set_dense(band, T.T @ A @ T, lo)


def dense(band: np.ndarray) -> np.ndarray:
    """The banded matrix (half bandwidth :data:`BWH`) as a dense array."""
    return banded.dense(band)


@functools.lru_cache(maxsize=256)
def _fixed_index(ndof: int, fixed: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Band positions ``(rows, cols)`` of the rows and columns of ``fixed``, and their diagonal."""
    rows, cols = [], []
    for i in fixed:
        j = np.arange(max(0, i - BWH), min(ndof, i + BWH + 1))
        rows += [BWH + i - j, BWH + j - i]
        cols += [j, np.full(j.size, i)]
    return np.concatenate(rows), np.concatenate(cols), np.array(fixed, dtype=int)


def _constrain(K: np.ndarray, M: np.ndarray, rot, fixed) -> None:
    for i, j, angle in rot:
        _rotate(K, i, j, angle)
        _rotate(M, i, j, angle)
    rows, cols, diag = _fixed_index(K.shape[1], tuple(int(i) for i in fixed))
    K[rows, cols] = 0.0
    M[rows, cols] = 0.0
    K[BWH, diag] = 1.0


def mode_matrices(
    f: StateForms,
    n: int,
    constrained: bool = True,
    pole: str | None = None,
    edge: str | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(K_n, M_n, K_g)``: banded tangent and mass of wave number ``n`` at the state ``f``.

    ``K_n = K_int - lam c_p K_g``. With ``constrained`` (default), the boundary conditions
    of :func:`mode_constraints` (``pole``, ``edge``: the model's by default) are applied
    (constrained dofs: identity rows and columns in ``K_n``, zero in ``M_n``, whose
    eigenvalue is then infinite) and ``K_g`` is None;
    without, ``K_n`` is ``K_int`` alone and ``K_g`` is returned.
    """
    if f.flow is not None and f.lam_cp != 0.0:
        return _dense_mode(f, int(n), constrained, pole, edge)
    M = _mass(f.model).copy()
    if not constrained:
        K, Kg = assemble_mode(f.model.s, f.HZ, f.GZ, int(n), f.lam_cp, True)
        return K, M, Kg
    K, _ = assemble_mode(f.model.s, f.HZ, f.GZ, int(n), f.lam_cp, False)
    rot, fixed = mode_constraints(f.model, int(n), pole, edge)
    _constrain(K, M, rot, fixed)
    return K, M, None


def _dense_mode(f: StateForms, n: int, constrained: bool, pole, edge):
    """:func:`mode_matrices` with the flow's stiffness: dense ``(K_n, M_n, K_g)``."""
    K, Kg = assemble_mode(f.model.s, f.HZ, f.GZ, n, f.lam_cp, True)
    A = f.flow(n)
    M = dense(_mass(f.model))
    if not constrained:
        return dense(K), M, dense(Kg) + A
    K = dense(K) - f.lam_cp * (dense(Kg) + A)
    rot, fixed = mode_constraints(f.model, n, pole, edge)
    T = np.eye(K.shape[0])
    for i, j, angle in rot:
        c, s = math.cos(angle), math.sin(angle)
        R = np.eye(K.shape[0])
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        T = T @ R
    K, M = T.T @ K @ T, T.T @ M @ T
    K[fixed, :] = K[:, fixed] = 0.0
    M[fixed, :] = M[:, fixed] = 0.0
    K[fixed, fixed] = 1.0
    return K, M, None


def _is_dense(K: np.ndarray) -> bool:
    return K.shape[0] == K.shape[1] and K.shape[0] != 2 * BWH + 1


# --- factorisation, determinant sign, eigenvalues --------------------------------------


class ModeLU:
    """Banded LU (LAPACK ``dgbtrf``) of a :func:`mode_matrices` tangent.

    ``sign`` is the sign of its determinant (0 if singular): it flips where one real
    eigenvalue crosses zero.
    """

    def __init__(self, K: np.ndarray) -> None:
        n = K.shape[1]
        self.dense = _is_dense(K)
        if self.dense:  # the flow's stiffness (dense): LAPACK getrf
            from scipy.linalg import lu_factor

            self.lu, self.piv = lu_factor(K, check_finite=False)
            d = np.diag(self.lu)
            self.singular = bool(np.any(d == 0.0))
            swaps = int(np.count_nonzero(self.piv != np.arange(n)))
            self.sign = 0 if self.singular else int(np.prod(np.sign(d)) * (-1) ** swaps)
            return
        ab = np.zeros((3 * BWH + 1, n))
        ab[BWH:] = K
        lu, piv, info = dgbtrf(ab, BWH, BWH)
        self.lu, self.piv, self.singular = lu, piv, info > 0
        d = lu[2 * BWH]
        swaps = int(np.count_nonzero(piv != np.arange(n)))
        self.sign = 0 if self.singular else int(np.prod(np.sign(d)) * (-1) ** swaps)

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self.dense:
            from scipy.linalg import lu_solve

            return lu_solve((self.lu, self.piv), b, check_finite=False)
        x, info = dgbtrs(self.lu, BWH, BWH, b, self.piv)
        return x


def _band_matvec(band: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``A x`` for the banded ``A`` (half bandwidth :data:`BWH`)."""

    return band_matvec(band, np.ascontiguousarray(x, dtype=float))


def smallest_eigenvalue(
    K: np.ndarray, M: np.ndarray, lu: ModeLU | None = None, k: int = 3, vector: bool = False
):
    """Smallest real eigenvalue of ``K x = mu M x`` among the ``k`` nearest to zero.

    Shift-invert Arnoldi (ARPACK) at zero on the banded LU. ``K`` is not symmetric under a
    follower load; a complex pair among those nearest zero is skipped (its real part is
    reported only if no real eigenvalue is found). Infinite eigenvalues of the constrained
    dofs do not interfere. With ``vector``, ``(mu, x)``.

    Where one eigenvalue is nearly zero (the ``n = 0`` tangent at a fold, a refined
    crossing: ``K`` singular to rounding), Arnoldi at zero resolves only that one: the
    others come out with errors of the order of ``tol`` times the ratio of the inverted
    eigenvalues, O(1) at a fold (a spurious -0.904 E h / R^2 beside the true 1e-11 and
    0.53, its sign set by the BLAS kernel's rounding). There the solve is repeated
    shifted off zero, by :data:`FOLD_SHIFT` of the next eigenvalue.
    """
    lu = ModeLU(K) if lu is None else lu
    n = K.shape[1]
    if _is_dense(K):
        return _dense_smallest(K, M, k, vector)
    if lu.singular:
        return (0.0, np.zeros(n)) if vector else 0.0
    mu, X = _nearest(lu, M, min(k, n - 2), 0.0, vector)
    order = np.argsort(np.abs(mu))
    near, rest = abs(mu[order[0]]), np.abs(mu[order[1:]])
    if rest.size and near < FOLD_RATIO * rest.max():
        sigma = -FOLD_SHIFT * rest.max()
        mu, X = _nearest(ModeLU(K - sigma * M), M, min(k, n - 2), sigma, vector)
    real = np.abs(mu.imag) <= 1e-8 * np.abs(mu)
    idx = np.flatnonzero(real) if real.any() else np.arange(mu.size)
    i = idx[np.argmin(mu.real[idx])]
    if not vector:
        return float(mu.real[i])
    x = np.real(X[:, i])
    return float(mu.real[i]), x / np.max(np.abs(x))


def _dense_smallest(K: np.ndarray, M: np.ndarray, k: int, vector: bool):
    """:func:`smallest_eigenvalue` of dense matrices: QZ, the ``k`` finite eigenvalues
    nearest zero, the smallest real one among them (the real part of the nearest if none)."""
    from scipy.linalg import eig

    out = eig(K, M, right=vector, check_finite=False)
    mu, X = out if vector else (out, None)
    finite = np.flatnonzero(np.isfinite(mu))
    near = finite[np.argsort(np.abs(mu[finite]))[:k]]
    real = near[np.abs(mu[near].imag) <= 1e-8 * np.abs(mu[near])]
    i = real[np.argmin(mu[real].real)] if real.size else near[0]
    if not vector:
        return float(mu[i].real)
    x = np.real(X[:, i])
    return float(mu[i].real), x / np.max(np.abs(x))


#: An eigenvalue below this fraction of the others' largest is "nearly zero" for
#: :func:`smallest_eigenvalue` (the others then carry errors ~ 1e-10 / FOLD_RATIO).
FOLD_RATIO = 1e-4
#: ... and the shift off zero then, as a fraction of that largest (errors ~ 1e-10 / it).
FOLD_SHIFT = 1e-2


def _nearest(lu: ModeLU, M: np.ndarray, k: int, sigma: float, vector: bool):
    """``(mu, X)``: the ``k`` eigenvalues of ``K x = mu M x`` nearest ``sigma`` (``lu``:
    of ``K - sigma M``) and, with ``vector``, their vectors (else None)."""
    from scipy.sparse.linalg import ArpackNoConvergence, LinearOperator, eigs

    n = M.shape[1]
    op = LinearOperator((n, n), matvec=lambda x: lu.solve(_band_matvec(M, np.ravel(x))))
    X = None
    try:
        if vector:
            theta, X = eigs(op, k=k, which="LM", v0=np.ones(n), tol=1e-10)
        else:
            theta = eigs(op, k=k, which="LM", v0=np.ones(n), tol=1e-10, return_eigenvectors=False)
    except ArpackNoConvergence as exc:
        theta, X = exc.eigenvalues, exc.eigenvectors
        if theta.size == 0:
            raise ConvergenceError("harmonic eigenvalue", "ARPACK did not converge") from None
    return sigma + 1.0 / theta, X


# --- along a path ------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class PathPoint:
    """An axisymmetric equilibrium with the load that holds it.

    ``model`` a :class:`~skfsi.shell.model.CapModel`, ``q`` its dofs, ``lam`` the load
    multiplier, ``w`` the control displacement / R, ``load`` the follower load per unit
    ``lam`` (a uniform pressure, or a coupled state's converged traction).
    """

    model: object
    q: np.ndarray
    lam: float
    w: float
    load: Load = PRESSURE
    #: False for a coupled path's point estimated with an interpolated traction
    exact: bool = True
    #: True for a linear interpolation between two path points (not an equilibrium)
    interpolated: bool = False
    #: the flow's own stiffness at this state (:attr:`StateForms.flow`), or None
    flow: Callable[[int], np.ndarray] | None = None

    def forms(self) -> StateForms:
        return forms(self.model, self.q, self.lam, self.load, self.flow)


@dataclass(frozen=True)
class ModeResult:
    """One wave number along the path.

    ``mu_fold``: the smallest eigenvalue of ``K_n x = mu M x`` at the last point (the fold,
    or the coupled threshold), in units of ``E h / R^2`` (see :func:`eigenvalue_unit`);
    ``bracket``: the loads ``(lam_a, lam_b)`` of the two path points between which it first
    crosses zero (None: it does not before the fold, or not before the first crossing of
    a lower wave number, after which it cannot come first; ``mu_fold < 0`` tells the two
    apart); ``crossing``: that crossing refined, for the wave numbers that cross in the
    earliest bracket (None for the others).
    """

    n: int
    mu_fold: float
    bracket: tuple[float, float] | None = None
    crossing: PathPoint | None = None


def eigenvalue_unit(model) -> float:
    """The factor from the model's ``mu`` to units of ``E h / R^2``.

    With displacements in R and the energy in ``pi E h R^2 / (4 (1 - nu^2))``, ``mu`` of
    ``K x = mu M x`` is the second variation of the energy over ``int |dX|^2 dA`` in units
    of ``8 (1 - nu^2) E h / R^2``: the stiffness per unit area against the mode.
    """
    return 1.0 / (8.0 * (1.0 - model.nu**2))


def mode_eigenvalue(f: StateForms, n: int) -> float:
    """Smallest eigenvalue of wave number ``n`` at the state ``f``, in units of ``E h / R^2``."""
    K, M, _ = mode_matrices(f, n)
    return smallest_eigenvalue(K, M) * eigenvalue_unit(f.model)


def mode_sign(f: StateForms, n: int) -> int:
    """Sign of ``det K_n`` at the state ``f`` (+1 where no real eigenvalue has crossed)."""
    return ModeLU(mode_matrices(f, n)[0]).sign
