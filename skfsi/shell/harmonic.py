r"""Harmonic bifurcation: is the axisymmetric state stable against waves ``cos n varphi``?

Every threshold of skfsi follows the axisymmetric path of the cap. Along it, each
circumferential wave number ``n`` has its own tangent ``K_n`` (:mod:`.harmonic_element`:
the same Koiter energy, linearised about the nonlinear axisymmetric state, elastic +
prestress + the follower load's stiffness); ``n = 0`` is the axisymmetric tangent itself
(``tests/test_harmonic.py`` checks the identity to round-off). The state is stable against
mode ``n`` while ``K_n`` is positive: the smallest eigenvalue ``mu_n`` of ``K_n x = mu M
x`` (``M`` the L2 matrix of the displacement) is positive. Where some ``mu_n`` with ``n >=
1`` crosses zero before the fold of the path (where ``mu_0`` does), the cap leaves
axisymmetry there: a bifurcation that the axisymmetric threshold does not see.

Boundary conditions per mode (:func:`mode_constraints`), as the axisymmetric model has
them:

* **the rod** (``s_c > 0``): the shell is bonded to a rigid rod that does not move:
  ``U_x = U_x' = U_r = U_r' = V = 0`` at ``s_c`` in every mode (the axisymmetric model
  clamps ``u_x, u_x', u_r, u_r'`` there); in particular for ``n = 1`` the rod resists the
  rigid tilt and the lateral translation of the cap completely;
* **the point-held pole** (``s_c = 0``): the rod holds the pole point and clamps its tangent
  plane in every mode (``U_x = U_x' = U_r = V = 0``: no translation, no tilt), and the
  fields are regular there (``U_r' = V' = 0`` for ``n = 1`` and ``n >= 3``, ``U_r' + V' =
  0`` for ``n = 2``);
* **the free rim**: no condition (natural);
* the classical **clamped rim** (the benchmarks): ``U_x = U_r = V = 0`` and no rotation at
  the rim; its apex is free, with the regularity conditions of a pole (``n = 1`` may
  translate laterally: ``U_r + V = 0``, and tilt).

For ``n = 0`` the circumferential field (torsion) decouples from the axisymmetric one and
is not loaded; its dofs are removed, so ``K_0`` is the axisymmetric tangent.

The follower load keeps the traction of the axisymmetric state (a uniform pressure, or the
converged flow traction of a coupled state). At a coupled state the flow's own response to
the mode's shape can be added (:attr:`StateForms.flow`,
:mod:`skfsi.coupling.flow_stiffness`): ``K_n - lam c_p A_n`` with a dense ``A_n``; the
mode's matrices are then dense (:func:`mode_matrices`), as are their LU and eigenvalues.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg.lapack import dgbtrf, dgbtrs

from ..checks import ConvergenceError
from ..result import Result, output, quantity
from . import banded
from .element import GAUSS_X
from .harmonic_element import (
    BWH,
    D_ROWS,
    D_SPARSE,
    NODE_DOFS,
    PV,
    PV_SPARSE,
    assemble_mass,
    assemble_mode,
    state_forms,
)
from .loads import PRESSURE, Load, Pressure, Traction

__all__ = [
    "BWH",
    "EDGES",
    "POLES",
    "HarmonicCheck",
    "Koiter",
    "ModeLU",
    "ModeResult",
    "PathPoint",
    "StateForms",
    "along_path",
    "boundary",
    "check_modes",
    "coupled_harmonics",
    "dense",
    "eigenvalue_unit",
    "forms",
    "fourier_branch",
    "koiter",
    "mode_constraints",
    "mode_eigenvalue",
    "mode_matrices",
    "mode_sign",
    "shell_harmonics",
    "shell_refine",
    "smallest_eigenvalue",
]


def check_modes(modes: object) -> int:
    """``modes`` as an int in [1, :data:`skfsi.limits.HARMONIC_MODES_MAX`], or a named error."""
    from ..checks import integer
    from ..limits import HARMONIC_MODES_MAX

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
    from .harmonic_element import band_matvec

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


@dataclass(frozen=True, repr=False)
class HarmonicCheck(Result):
    """Harmonic bifurcation along an axisymmetric path, up to its fold.

    Attributes
    ----------
    modes : tuple of ModeResult
        Wave numbers ``n = 1, 2, ...`` scanned, each with its eigenvalue at the fold and
        its first crossing along the path.
    mu0_fold : float
        The ``n = 0`` eigenvalue at the fold (zero at a limit point of a load-controlled
        path; not at a coupled threshold, whose traction is frozen here), ``E h / R^2``.
    fold : PathPoint
        The last point: the fold (limit point) or the coupled threshold.
    first : ModeResult or None
        The wave number that crosses first along the path (None: none crosses before the
        fold, the axisymmetric threshold holds).
    scan_stopped : str
        Where and why the scan over ``n`` stopped.
    seconds : float
    refinements : int
        Equilibria solved to locate the crossings.
    notes : tuple of str
        How the first crossing was located where it is not an exact equilibrium of the
        path (a coupled path's estimated lower part).
    """

    modes: tuple[ModeResult, ...]
    mu0_fold: float
    fold: PathPoint
    first: ModeResult | None
    scan_stopped: str = quantity("", "where and why the scan over n stopped")
    seconds: float = quantity("s", "time of the check", key="harmonic_seconds")
    refinements: int
    notes: tuple[str, ...] = quantity(
        "", "how the first crossing was located", key="harmonic_notes", default=()
    )

    @output("", "no wave number n >= 1 becomes unstable before the fold")
    def axisymmetric_holds(self) -> bool:
        """No wave number n >= 1 becomes unstable before the fold."""
        return self.first is None

    @output("", "the wave number that becomes unstable first (None: none)")
    def asymmetric_n(self) -> int | None:
        return None if self.first is None else self.first.n

    @output("dp_b", "its load at the crossing", key="asymmetric_lam")
    def _asymmetric_lam(self) -> float | None:
        return None if self.first is None else self.first.crossing.lam

    @output("", "control displacement there / R", key="asymmetric_w_over_R")
    def _asymmetric_w(self) -> float | None:
        return None if self.first is None else self.first.crossing.w

    @output("", "its load over the fold's", key="asymmetric_lam_over_fold")
    def lam_ratio(self) -> float | None:
        """The first crossing's load over the fold's (None when none crosses)."""
        if self.first is None:
            return None
        return self.first.crossing.lam / self.fold.lam

    @output("", "the highest wave number checked", key="modes_scanned")
    def n_scanned(self) -> int:
        return self.modes[-1].n if self.modes else 0

    @output("E h/R^2", "each n's smallest eigenvalue at the fold", key="eigenvalues_at_fold")
    def mu_at_fold(self) -> dict[str, float]:
        """``{n: mu_n}`` at the fold, n = 0 included, in units of ``E h / R^2``."""
        out = {"0": self.mu0_fold}
        out.update({str(m.n): m.mu_fold for m in self.modes})
        return out

    def eigenvalues_at_fold(self) -> dict[str, float]:
        """:attr:`mu_at_fold`."""
        return self.mu_at_fold

    @output("", "each n's bracket of its crossing, over the fold's load")
    def brackets(self) -> dict[str, list[float]]:
        return {
            str(m.n): [lam / self.fold.lam for lam in m.bracket] for m in self.modes if m.bracket
        }

    def __repr__(self) -> str:
        what = (
            "axisymmetric holds"
            if self.first is None
            else f"n = {self.first.n} at {self.lam_ratio:.4g} of the fold"
        )
        return f"HarmonicCheck({what}, n scanned 1-{self.n_scanned})"


Refine = Callable[[PathPoint, PathPoint, float], PathPoint]


def _crossing(
    a: PathPoint,
    b: PathPoint,
    n: int,
    refine: Refine | None,
    rtol: float,
    max_iter: int,
    count: list[int],
    ends: tuple[float, float] | None = None,
) -> PathPoint:
    """The point between ``a`` (mode ``n`` stable) and ``b`` (unstable) where mu_n = 0.

    Illinois regula falsi on ``mu_n`` in the fraction ``t`` of the way from ``a`` to ``b``
    (``refine(a, b, t)`` is the equilibrium there) until the bracket's load spans less than
    ``rtol`` of ``b.lam``. Without ``refine``, the linear interpolation of the bracket.
    ``ends``: ``mu_n`` at ``a`` and ``b`` if known.
    """
    from ..numerics.roots import Root, Sample, Tolerance, bracketed_root

    if ends is None:
        ends = (mode_eigenvalue(a.forms(), n), mode_eigenvalue(b.forms(), n))
    fa, fb = ends
    if refine is None or fa <= 0.0:
        t = 0.0 if fa <= 0.0 else fa / (fa - fb)
        return _interpolate(a, b, t) if t > 0.0 else a

    def done(p: Sample, q: Sample) -> bool:
        return abs(q.data.lam - p.data.lam) <= rtol * abs(b.lam)

    lo, hi = Sample(0.0, fa, a), Sample(1.0, fb, b)
    if done(lo, hi):
        return b
    last = [b]

    def evaluate(t: float, near: Sample):
        p = refine(a, b, t)
        count[0] += 1
        last[0] = p
        return mode_eigenvalue(p.forms(), n), p

    def interpolated(p: Sample, q: Sample, exc: BaseException) -> Root:
        # the equilibrium there was not found: the bracket so far, interpolated
        t = p.x + (q.x - p.x) * p.f / (p.f - q.f)
        return Root(Sample(t, 0.0, _interpolate(a, b, t)), 0, converged=False)

    tol = Tolerance(max_iter=max_iter, done=done)
    try:
        root = bracketed_root(
            evaluate,
            lo,
            hi,
            tol,
            errors=(ConvergenceError,),
            on_error=interpolated,
            where=f"harmonic crossing n = {n}",
        )
    except ConvergenceError:  # max_iter refinements: the last one
        return last[0]
    return root.data


def _interpolate(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
    """The point a fraction ``t`` from ``a`` to ``b``, linearly (not an equilibrium)."""
    return PathPoint(
        a.model,
        a.q + t * (b.q - a.q),
        a.lam + t * (b.lam - a.lam),
        a.w + t * (b.w - a.w),
        a.load,
        False,
        True,
        _blend_flow(a.flow, b.flow, t),
    )


def _blend_flow(fa, fb, t: float):
    """The flow's stiffness a fraction ``t`` from ``fa`` to ``fb`` (linearly; either may be
    None: the other, or None)."""
    if fa is None or fb is None or fa is fb:
        return fa if fb is None else fb if fa is None else fa
    return lambda n: (1.0 - t) * fa(n) + t * fb(n)


def along_path(
    points: Sequence[PathPoint],
    modes: int,
    refine: Refine | None = None,
    *,
    rtol: float = 1e-7,
    max_refine: int = 40,
    modes_max: int | None = None,
    refine_all: bool = False,
) -> HarmonicCheck:
    """Harmonic bifurcation along ``points``, from the unloaded state to the fold (the last).

    For ``n = 1, 2, ...`` the sign of ``det K_n`` at the points shows where a real
    eigenvalue crosses zero (for ``n <= modes`` at every point up to the earliest bracket
    found so far, since a later crossing cannot come first; beyond, only where the sign or
    the eigenvalue at the fold shows a crossing); the first crossing is bracketed by two
    points and refined by
    regula falsi on ``mu_n`` (``refine(a, b, t)``: the equilibrium a fraction ``t`` of the
    way from ``a`` to ``b``; None: interpolated). The scan runs to ``n = modes`` and on
    while the eigenvalue at the fold still falls with ``n`` (a high-n crossing of a shallow
    cap would be missed by a fixed N), at most to ``modes_max``
    (:data:`skfsi.limits.HARMONIC_MODES_MAX`). Only the crossings in the earliest bracket
    (those that can come first) are refined; with ``refine_all`` every wave number's first
    crossing is bracketed (every point scanned) and refined.
    """
    from ..limits import HARMONIC_MODES_MAX

    t0 = time.perf_counter()
    modes_max = HARMONIC_MODES_MAX if modes_max is None else modes_max
    if len(points) < 2:
        raise ValueError("along_path needs at least two points (the start and the fold)")
    F = [p.forms() for p in points]
    mu0 = mode_eigenvalue(F[-1], 0)
    scanned: list[tuple[int, float, int | None]] = []  # (n, mu at the fold, bracket index)
    stopped = ""
    earliest = None  # the earliest bracket so far: a later crossing cannot come first
    n = 0
    while True:
        n += 1
        K_fold, M_fold, _ = mode_matrices(F[-1], n)
        lu_fold = ModeLU(K_fold)
        mu_fold = smallest_eigenvalue(K_fold, M_fold, lu_fold) * eigenvalue_unit(F[-1].model)
        last = len(F) - 1 if earliest is None or refine_all else earliest
        sign0 = mode_sign(F[0], n)
        bracket = None
        # wave numbers up to `modes`: every point up to the earliest bracket; beyond, only
        # those whose sign or eigenvalue at the fold shows a crossing
        if n <= modes or lu_fold.sign != sign0 or mu_fold < 0.0:
            for i in range(1, last + 1):
                sign = lu_fold.sign if i == len(F) - 1 else mode_sign(F[i], n)
                if sign != sign0:
                    bracket = i
                    break
        if bracket is None and mu_fold < 0.0 and last == len(F) - 1:
            # an even number of real eigenvalues crossed: find the first negative one
            mus = [mode_eigenvalue(f, n) for f in F]
            bracket = next((i for i in range(1, len(F)) if mus[i] < 0.0), None)
        if bracket is not None:
            earliest = bracket if earliest is None else min(earliest, bracket)
        scanned.append((n, mu_fold, bracket))
        # on past `modes` while mode n is unstable at the fold or its eigenvalue falls
        rises = len(scanned) > 1 and mu_fold > scanned[-2][1]
        if n >= modes and mu_fold > 0.0 and rises:
            stopped = (
                f"n = {n}: the eigenvalue at the fold is positive and rises from n = {n - 1} "
                f"({scanned[-2][1]:.3g} to {mu_fold:.3g} E h / R^2)"
            )
            break
        if n >= modes_max:
            stopped = (
                f"n = {n}: the limit skfsi.limits.HARMONIC_MODES_MAX, the eigenvalue at the "
                "fold still negative or falling"
            )
            break
    # the path's load rises to its fold: the earliest bracket holds the first crossing.
    # Of its wave numbers, refine those whose crossing, interpolated linearly in mu_n
    # across the bracket, lies within a quarter of the bracket of the earliest one.
    earliest = min((i for _, _, i in scanned if i is not None), default=None)
    ends: dict[int, tuple[float, float]] = {}
    if earliest is not None:
        fa_, fb_ = F[earliest - 1], F[earliest]
        for k, _, i in scanned:
            if i == earliest:
                ends[k] = (mode_eigenvalue(fa_, k), mode_eigenvalue(fb_, k))
        est = {k: (fa / (fa - fb) if fa > 0.0 else 0.0) for k, (fa, fb) in ends.items()}
        soonest = min(est.values())
    count = [0]
    results: list[ModeResult] = []
    for k, mu_fold, i in scanned:
        if i is None:
            results.append(ModeResult(k, mu_fold))
            continue
        a, b = points[i - 1], points[i]
        crossing = None
        if refine_all or (i == earliest and est[k] <= soonest + 0.25):
            crossing = _crossing(a, b, k, refine, rtol, max_refine, count, ends.get(k))
        results.append(ModeResult(k, mu_fold, (a.lam, b.lam), crossing))
    crossed = [m for m in results if m.crossing is not None]
    first = min(crossed, key=lambda m: (m.crossing.lam, m.n), default=None)
    fold = points[-1]
    notes = ()
    if first is not None and first.crossing.interpolated and refine is not None:
        notes = (
            f"the first crossing (n = {first.n}) could not be refined to an equilibrium: "
            "interpolated between the last path points that bracket it",
        )
    return HarmonicCheck(
        tuple(results), mu0, fold, first, stopped, time.perf_counter() - t0, count[0], notes
    )


# --- the shell under its own load (level 1) ------------------------------------------------


def _rising_part(states) -> list:
    """The states of a path from its start up to the last one before the first load maximum."""
    from ..numerics.continuation import arc_tangent

    out = [states[0]]
    for st in states[1:]:
        if float(arc_tangent(st, 1.0)[-1]) <= 0.0:
            break
        out.append(st)
    return out


def shell_refine(problem, model, load: Load) -> Refine:
    """The equilibrium between two points of a shell path, for :func:`along_path`.

    Controlled by the dof that moves most between them (it varies monotonically across a
    short bracket, whether the path was followed in ``w`` or in arc length): one Newton
    solve of ``problem`` (a :class:`CapModel` or :class:`LoadedCap`) at fixed dof.
    """
    from ..numerics.continuation import equilibrium_at_w

    def refine(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
        free = model.free
        d = int(free[np.argmax(np.abs(b.q - a.q)[free])])
        target = a.q[d] + t * (b.q[d] - a.q[d])
        st = equilibrium_at_w(
            problem,
            a.q + t * (b.q - a.q),
            a.lam + t * (b.lam - a.lam),
            target,
            "harmonic crossing (shell path)",
            dof=d,
        )
        return PathPoint(model, st.q, st.lam, st.w, load)

    return refine


def shell_harmonics(snapping, modes: int = 8, **kw) -> HarmonicCheck:
    """Harmonic bifurcation along the path of a :class:`~skfsi.shell.snapping.Snapping`.

    The path from the unloaded cap to its first load maximum (the snap), under the load
    the snap was computed with (the model's own, or a :class:`LoadedCap`'s); crossings
    refined by Newton solves on the path. Keywords go to :func:`along_path`.
    """
    from .model import LoadedCap

    problem = snapping.model
    loaded = isinstance(problem, LoadedCap)
    model = problem.model if loaded else problem
    load = problem.load if loaded else model.default_load
    states = _rising_part(snapping.path.states)
    lim = snapping.limit
    points = [PathPoint(model, st.q, st.lam, st.w, load) for st in states]
    points.append(PathPoint(model, lim.q, lim.lam, lim.w, load))
    return along_path(points, modes, shell_refine(problem, model, load), **kw)


# --- a coupled path (levels 2, 3) -----------------------------------------------------------


def _blend(ta: Traction, tb: Traction, t: float) -> Traction:
    return Traction(ta.tn + t * (tb.tn - ta.tn), ta.tt + t * (tb.tt - ta.tt))


#: Steps of the coupled path's lower part (below the coupled march) estimated with an
#: interpolated traction, evenly spaced in w.
LOWER_POINTS = 8


def coupled_harmonics(
    model,
    states: Sequence,
    threshold,
    modes: int = 8,
    solve_at: Callable | None = None,
    rest_traction: Traction | None = None,
    flow: Callable | None = None,
    rest_solution: object | None = None,
    **kw,
) -> HarmonicCheck:
    """Harmonic bifurcation along a coupled path, up to its threshold.

    ``states`` are converged coupled equilibria (with ``w``, ``lam``, ``q`` and the
    converged ``traction`` per unit ``lam``, e.g. :class:`~skfsi.coupling.CoupledState`),
    ``threshold`` the one at the maximum of ``lam(w)``. Each state's traction is held as a
    follower load in ``K_n``; with ``flow`` (``flow(model, q, solution)``: the flow's own
    stiffness at a state from its kept flow solution, e.g.
    :func:`skfsi.coupling.flow_stiffness.flow_stiffness`) the flow's response to the mode
    is added (:attr:`StateForms.flow`), interpolated like the traction on the estimated
    part of the path (from ``rest_solution``'s, the unloaded cap's flow, if given; else
    the first state's).

    The coupled march starts near the threshold; below its first state the path is
    estimated at :data:`LOWER_POINTS` values of ``w`` by the shell under the traction
    interpolated in ``w`` between ``rest_traction`` (the unloaded cap's, per unit lam) and
    that state's (no flow solves). A crossing between coupled states is refined with
    ``solve_at(w, q0, lam0, T0)`` (each a few flow solves; :func:`along_path` gets ``rtol =
    1e-3`` and at most 4 of them unless ``kw`` says otherwise); one in the estimated part
    is located there and then corrected by two coupled solves next to it (``mu_n``
    interpolated linearly between them, in ``w``).
    Without ``solve_at`` crossings stay where the interpolated path puts them.
    """
    from ..numerics.continuation import dlam_dw, equilibrium_at_w

    before = sorted((s for s in states if s.w < threshold.w), key=lambda s: s.w)
    chain = before + [threshold]
    first = chain[0]
    T_rest = first.traction if rest_traction is None else rest_traction

    def stiffness(q, solution):
        return None if flow is None else flow(model, q, solution)

    chain_flow = [stiffness(s.q, s.solution) for s in chain]
    F_rest = chain_flow[0]
    if flow is not None and rest_solution is not None:
        F_rest = stiffness(np.zeros(model.ndof), rest_solution)
    points = [
        PathPoint(model, np.zeros(model.ndof), 0.0, 0.0, T_rest, rest_traction is None, flow=F_rest)
    ]
    notes: list[str] = []
    if rest_traction is not None:
        lower: list[PathPoint] = []
        try:
            q, lam = np.zeros(model.ndof), 0.0
            slope, dq = dlam_dw(model.loaded(T_rest), q, lam)  # the path's tangent at rest
            for w in np.linspace(0.0, first.w, LOWER_POINTS + 1)[1:-1]:
                T = _blend(T_rest, first.traction, w / first.w)
                w_prev = lower[-1].w if lower else 0.0
                guess, lam0 = q + dq * (w - w_prev), lam + slope * (w - w_prev)
                st = equilibrium_at_w(model.loaded(T), guess, lam0, w, "coupled path, lower part")
                if not (st.lam > lam and st.slope > 0.0):  # below the march lam(w) rises
                    raise ConvergenceError("coupled path, lower part", "lam(w) does not rise", lam)
                model.check_physical(st.q, "coupled path, lower part", st.lam)
                q, lam, dq, slope = st.q, st.lam, st.dq_dw, st.slope
                F = _blend_flow(F_rest, chain_flow[0], w / first.w)
                lower.append(PathPoint(model, q, lam, float(w), T, False, flow=F))
        except ConvergenceError as exc:
            lower = []
            notes.append(
                "the path below the coupled march could not be estimated with an interpolated "
                f"traction ({exc}): between the unloaded cap and the march's first state at "
                f"w/R = {first.w:.4g} only the signs of det K_n at its ends are compared"
            )
        points += lower
    points += [
        PathPoint(model, s.q, s.lam, s.w, s.traction, flow=F)
        for s, F in zip(chain, chain_flow, strict=True)
    ]

    def shell_at(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
        T = _blend(a.load, b.load, t)
        w = a.w + t * (b.w - a.w)
        st = equilibrium_at_w(
            model.loaded(T),
            a.q + t * (b.q - a.q),
            a.lam + t * (b.lam - a.lam),
            w,
            "coupled path, lower part",
        )
        return PathPoint(model, st.q, st.lam, st.w, T, False, flow=_blend_flow(a.flow, b.flow, t))

    def coupled_at(w: float, near: PathPoint) -> PathPoint:
        st = solve_at(w, near.q, near.lam, near.load)
        return PathPoint(model, st.q, st.lam, st.w, st.traction, flow=stiffness(st.q, st.solution))

    def refine(a: PathPoint, b: PathPoint, t: float) -> PathPoint:
        if a.exact and b.exact and solve_at is not None:
            return coupled_at(a.w + t * (b.w - a.w), a if t < 0.5 else b)
        return shell_at(a, b, t)

    opts = {"rtol": 1e-3, "max_refine": 4, **kw}
    check = along_path(points, modes, refine, **opts)
    f = check.first
    notes = [*check.notes, *notes]
    if f is None or f.crossing.exact or solve_at is None:
        return replace(check, notes=tuple(notes)) if notes else check
    # the crossing on the estimated part: two coupled solves near it, mu_n interpolated
    t0 = time.perf_counter()
    p0 = f.crossing
    try:
        p1 = coupled_at(p0.w, p0)
        mu1 = mode_eigenvalue(p1.forms(), f.n)
        # a step that the coupled solves' own error (their tolerance on the traction) does
        # not drown: 5 % of w, at least 1 % of the threshold's
        dw = max(0.05 * p0.w, 0.01 * threshold.w)
        p2 = coupled_at(p0.w - math.copysign(dw, mu1), p1)
        mu2 = mode_eigenvalue(p2.forms(), f.n)
        # interpolate, or extrapolate at most one step beyond the two
        t = min(max(mu1 / (mu1 - mu2), -1.0), 2.0) if mu1 != mu2 else 0.0
        best = replace(_interpolate(p1, p2, t), exact=True)
        if not (best.lam > 0.0 and 0.0 < best.w < threshold.w):
            best = p1
        note = (
            f"the first crossing (n = {f.n}) was located on an estimated part of the path "
            "and then corrected by two coupled solves next to it (mu_n interpolated between)"
        )
    except ConvergenceError as exc:
        best = p0
        note = (
            f"the first crossing (n = {f.n}) lies on an estimated part of the path; its "
            f"coupled correction failed ({exc}): the estimate is reported"
        )
    mode = replace(f, crossing=best)
    modes_ = tuple(mode if m.n == f.n else m for m in check.modes)
    return replace(
        check,
        modes=modes_,
        first=mode,
        seconds=check.seconds + time.perf_counter() - t0,
        refinements=check.refinements + 2,
        notes=(*notes, note),
    )


# --- Koiter's initial post-buckling analysis ------------------------------------------------


def _to_physical(x: np.ndarray, rot) -> np.ndarray:
    """``T x``: dofs of a rotated basis (:func:`mode_constraints`) back to the physical ones."""
    x = np.array(x, dtype=float)
    for i, j, angle in rot:
        c, s = math.cos(angle), math.sin(angle)
        x[i], x[j] = c * x[i] - s * x[j], s * x[i] + c * x[j]
    return x


def _to_rotated(F: np.ndarray, rot) -> np.ndarray:
    """``T^T F``: a load vector in the rotated basis."""
    F = np.array(F, dtype=float)
    for i, j, angle in rot:
        c, s = math.cos(angle), math.sin(angle)
        F[i], F[j] = c * F[i] + s * F[j], -s * F[i] + c * F[j]
    return F


def _band_transpose(band: np.ndarray) -> np.ndarray:
    n = band.shape[1]
    out = np.zeros_like(band)
    for d in range(-BWH, BWH + 1):  # out[BWH + d, j] = A^T[j + d, j] = A[j, j + d]
        lo, hi = max(0, -d), min(n, n - d)
        out[BWH + d, lo:hi] = band[BWH - d, lo + d : hi + d]
    return out


def _null_vector(K: np.ndarray, M: np.ndarray, iterations: int = 8) -> np.ndarray:
    """The eigenvector of ``K x = mu M x`` nearest mu = 0 (inverse iteration on the LU)."""
    lu = ModeLU(K)
    x = np.random.default_rng(0).standard_normal(K.shape[1])
    for _ in range(iterations):
        x = lu.solve(_band_matvec(M, x))
        x /= np.max(np.abs(x))
    return x


def _max_normal_deflection(model, u: np.ndarray, x: np.ndarray, per_element: int = 16) -> float:
    """Largest |normal deflection| of the mode ``x`` (6 dofs per node) about the state ``u``.

    Sampled inside the elements (the nodes alone would make the normalisation, and so b,
    depend on where they fall).
    """
    from .element import hermite

    out = 0.0
    for e in range(model.elements):
        L = model.s[e + 1] - model.s[e]
        ue = u[4 * e : 4 * e + 8]
        xe = x[6 * e : 6 * e + 12]
        for t in np.linspace(0.0, 1.0, per_element + 1):
            N, D, _ = hermite(t, L)
            s = model.s[e] + t * L
            dpsi = -math.sin(s) + D @ ue[[0, 1, 4, 5]]
            dphi = math.cos(s) + D @ ue[[2, 3, 6, 7]]
            wn = (-dphi * (N @ xe[[0, 1, 6, 7]]) + dpsi * (N @ xe[[2, 3, 8, 9]])) / math.hypot(
                dphi, dpsi
            )
            out = max(out, abs(wn))
    return out


@dataclass(frozen=True)
class Koiter(Result):
    """Koiter's initial post-buckling analysis of a harmonic bifurcation.

    Attributes
    ----------
    n : int
        The wave number.
    lam_c : float
        The bifurcation load.
    b : float
        The post-buckling coefficient: on the bifurcated branch ``lam / lam_c = 1 + b
        xi^2``, ``xi`` the amplitude of the mode's normal deflection over the thickness
        (the mode normalised to a largest normal deflection h). The quadratic term
        vanishes for ``n >= 1`` (the mode and its half-wave shift are equivalent).
        ``b < 0``: unstable, imperfection-sensitive; ``b > 0``: the shell carries more load
        as the mode grows.
    alpha : float
        Imperfection factor: ``(1 - lam/lam_c) xi + b xi^3 = alpha xi_bar`` for an initial,
        stress-free imperfection of the mode's shape with amplitude ``xi_bar h`` (1 under a
        linear, membrane prebuckling state).
    imperfection : float
        ``xi_bar`` of :attr:`knockdown`.
    knockdown : float or None
        For ``b < 0``, the buckling load of the imperfect shell over ``lam_c`` by Koiter's
        2/3-power law, ``1 - (3 / 2^(2/3)) (alpha xi_bar)^(2/3) (-b)^(1/3)`` (asymptotic:
        meaningful while it stays close to 1); None for ``b >= 0``.
    quadratic : float
        The quadratic coefficient computed (zero to round-off: a check).
    """

    n: int = quantity("", "the wave number of the bifurcation", key="koiter_n")
    lam_c: float
    b: float = quantity("", "Koiter's post-buckling coefficient (< 0: unstable)", key="koiter_b")
    alpha: float = quantity("", "the imperfection factor", key="koiter_alpha")
    imperfection: float = quantity("", "the imperfection amplitude / h", key="imperfection_over_h")
    knockdown: float | None = quantity(
        "", "the imperfect shell's buckling load over lam_c", key="imperfect_over_bifurcation"
    )
    quadratic: float
    seconds: float = quantity("s", "time of the analysis", key="koiter_seconds")
    #: the mode (largest normal deflection h), the second-order fields of wave numbers 0
    #: and 2n, physical dofs (6 per node)
    mode: np.ndarray = field(default=None, repr=False)
    v0: np.ndarray = field(default=None, repr=False)
    v2n: np.ndarray = field(default=None, repr=False)


def koiter(point: PathPoint, n: int, imperfection: float = 0.1, nphi: int | None = None) -> Koiter:
    """Koiter's ``b`` for the bifurcation of wave number ``n`` at ``point`` (where mu_n = 0).

    The second-order field (wave numbers 0 and 2n) is solved on the same elements; the
    third and fourth derivatives of the energy come exactly from truncated Taylor series
    of the strains (:func:`~skfsi.shell.harmonic_element.jet_energy_force`), averaged in
    varphi by the trapezoidal rule on ``nphi`` points (default ``4 n + 4``: exact for the
    products of harmonics n, n, n, n). The path derivative of ``K_n`` is a central
    difference over the axisymmetric path at fixed load ``lam_c (1 +- 1e-4)``, the load
    held as ``point.load`` (exact for a uniform pressure; for a coupled state the flow's
    change along the path, and its response to the mode, ``point.flow``, are left out).
    """
    from ..numerics.continuation import newton
    from .harmonic_element import ODD_MASK, imperfection_form, koiter_rhs, koiter_terms

    t0 = time.perf_counter()
    n = int(n)
    if n < 1:
        raise ValueError(f"n = {n}: Koiter's b is for wave numbers n >= 1")
    point = replace(point, flow=None)  # the banded, held-traction tangents
    model, load = point.model, point.load
    problem = model.loaded(load)
    if point.interpolated:  # not an equilibrium: the one at its load (before the fold)
        q = newton(problem, point.q, point.lam, where="Koiter: the bifurcation state")
        point = replace(point, q=q, interpolated=False)
    f = point.forms()
    nphi = 4 * n + 4 if nphi is None else int(nphi)
    rot_n, _ = mode_constraints(model, n)
    K, M, _ = mode_matrices(f, n)
    x_r = _null_vector(K, M)
    y_r = _null_vector(_band_transpose(K), M)
    x = _to_physical(x_r, rot_n)
    psi = _to_physical(y_r, rot_n)
    # normalise the mode: largest normal deflection h (lengths in R)
    u = model.to_u(point.q)
    scale = model.h_over_R / _max_normal_deflection(model, u, x)
    x, x_r = x * scale, x_r * scale
    beta = model.h_over_R**2 / 3.0
    tn, tt = _traction_arrays(model, load)
    lam_cp = f.lam_cp
    args = (model.s, u, model.nu, beta, tn, tt, lam_cp, x)
    # second-order field: K_0 v0 = -F0 and (1/2) K_2n v2n = -F2n
    v = {}
    for m, c_m in ((0, 1.0), (2 * n, 0.5)):
        F = koiter_rhs(*args, n, m, nphi, D_ROWS, PV, ODD_MASK)
        rot_m, fixed = mode_constraints(model, m)
        Km, _, _ = mode_matrices(f, m)
        rhs = -_to_rotated(F, rot_m) / c_m
        rhs[fixed] = 0.0
        v[m] = _to_physical(ModeLU(Km).solve(rhs), rot_m)
    A, B, C = koiter_terms(*args, psi, v[0], v[2 * n], n, nphi, D_ROWS, PV, ODD_MASK)
    # d K_n / d lam along the path, by central differences of the equilibrium at fixed load
    _, g, K0 = problem.evaluate(point.q, point.lam)
    dq = problem.solve(K0, g)
    dl = 1e-4 * abs(point.lam)
    Ks = []
    for sgn in (1.0, -1.0):
        lam = point.lam + sgn * dl
        q = newton(problem, point.q + sgn * dl * dq, lam, where="Koiter: path derivative")
        Ks.append(mode_matrices(forms(model, q, lam, load), n)[0])
    kappa = 0.5 * float(y_r @ _band_matvec(Ks[0] - Ks[1], x_r)) / (2.0 * dl)
    lam2 = -(A + B) / kappa
    b = lam2 / point.lam
    P = -0.5 * imperfection_form(model.s, u, model.nu, beta, x, psi, n, D_ROWS)
    alpha = P / (kappa * point.lam)
    knock = None
    if b < 0.0:
        knock = 1.0 - 3.0 / 2.0 ** (2.0 / 3.0) * abs(alpha * imperfection) ** (2.0 / 3.0) * (
            -b
        ) ** (1.0 / 3.0)
    quad = -C / (kappa * point.lam)
    return Koiter(
        n,
        point.lam,
        b,
        alpha,
        imperfection,
        knock,
        quad,
        time.perf_counter() - t0,
        x,
        v[0],
        v[2 * n],
    )


def fourier_branch(
    point: PathPoint, k: Koiter, xis: Sequence[float], multiples: int = 3, nphi: int | None = None
) -> list[tuple[float, float]]:
    """The bifurcated branch itself, for small mode amplitudes: ``[(xi, lam), ...]``.

    Solves the shell truncated to the wave numbers ``0, n, ..., (multiples - 1) n``
    (:func:`~skfsi.shell.harmonic_element.fourier_system`) by Newton, with the amplitude of
    the mode ``k.mode`` in the wave-number-n field prescribed to ``xi`` (in units of h),
    from Koiter's asymptotic state. ``(lam / lam_c - 1) / xi^2`` tends to ``k.b`` as
    ``xi -> 0``: a check of the asymptotic analysis (its algebra, the second-order fields,
    the jets) by a solution that makes none of its approximations.
    """
    from .harmonic_element import ODD_MASK, fourier_system

    point = replace(point, flow=None)  # the held traction, as koiter's
    model, load = point.model, point.load
    n = k.n
    ms = np.array([j * n for j in range(multiples)], dtype=np.int64)
    nphi = 4 * (multiples - 1) * n + 8 if nphi is None else int(nphi)
    nd = NODE_DOFS * (model.elements + 1)
    nh = ms.size
    # block rotations and constraints of every wave number
    T = np.eye(nh * nd)
    fixed = []
    for h, m in enumerate(ms):
        rot, fx = mode_constraints(model, int(m))
        for i, j, angle in rot:
            c, s_ = math.cos(angle), math.sin(angle)
            a, b_ = h * nd + i, h * nd + j
            T[a, a], T[a, b_], T[b_, a], T[b_, b_] = c, -s_, s_, c
        fixed += [h * nd + i for i in fx]
    free = np.setdiff1d(np.arange(nh * nd), fixed)
    beta = model.h_over_R**2 / 3.0
    tn, tt = _traction_arrays(model, load)
    cp = model.scale_of(load)
    u = model.to_u(point.q)
    a0 = np.zeros(nd)
    for d in range(4):
        a0[d::NODE_DOFS] = u[d::4]
    mode = k.mode
    Mn = mode_matrices(point.forms(), n)[1]
    wM = _band_matvec(Mn, mode)
    norm = float(mode @ wM)
    out = []
    for xi in xis:
        A = np.zeros((nh, nd))
        A[0] = a0 + xi**2 * k.v0
        A[1] = xi * mode
        if nh > 2:
            A[2] = xi**2 * k.v2n
        lam = k.lam_c * (1.0 + k.b * xi**2)
        for _ in range(30):
            Ri, G, Ti, Tg = fourier_system(
                model.s, model.nu, beta, tn, tt, A, ms, nphi, D_ROWS, PV, ODD_MASK
            )
            R = Ri - lam * cp * G
            Tm = Ti - lam * cp * Tg
            c = float(A[1] @ wM) / norm - xi
            # in the rotated basis: x_phys = T x_rot
            Rr = (T.T @ R)[free]
            Kr = (T.T @ Tm @ T)[np.ix_(free, free)]
            gr = -(T.T @ (cp * G))[free]
            crow = np.zeros(nh * nd)
            crow[nd : 2 * nd] = wM / norm
            cr = (T.T @ crow)[free]
            m_ = free.size
            Big = np.zeros((m_ + 1, m_ + 1))
            Big[:m_, :m_] = Kr
            Big[:m_, m_] = gr
            Big[m_, :m_] = cr
            sol = np.linalg.solve(Big, -np.append(Rr, c))
            dx = np.zeros(nh * nd)
            dx[free] = sol[:m_]
            A = A + (T @ dx).reshape(nh, nd)
            lam += sol[m_]
            if np.max(np.abs(sol[:m_])) < 1e-12 and abs(sol[m_]) < 1e-12 * abs(lam):
                break
        else:
            raise ConvergenceError("Fourier branch", f"no convergence at xi = {xi}", lam)
        out.append((float(xi), float(lam)))
    return out
