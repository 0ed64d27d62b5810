"""Equilibria of a discretised problem ``r(q, lam) = 0``: the :class:`Problem` protocol,
its :class:`State` and :class:`Path`, and Newton at a fixed load (:func:`newton`,
:func:`newton_to_load`, :func:`load_control`), at a fixed control displacement
(:func:`equilibrium_at_w`, with the path's slope :func:`dlam_dw`) or by energy
(:func:`minimize`); the stability of a state (:func:`min_eigenvalue`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ..checks import ConvergenceError
from .algebra import Algebra

__all__ = [
    "Problem",
    "State",
    "Path",
    "newton",
    "newton_to_load",
    "minimize",
    "load_control",
    "equilibrium_at_w",
    "dlam_dw",
    "min_eigenvalue",
]


TOL = 1e-8
MAX_ITER = 30


class Problem(Protocol):
    """What the continuation needs of a discretised problem ``r(q, lam) = 0``.

    :class:`~skfsi.shell.model.CapModel` is one; so is any wrapper that binds a load to
    it, or a coupled flow-shell problem. ``lam`` is the load multiplier, ``w`` the
    control displacement (the coordinate displacement control prescribes).
    """

    #: Number of dofs (the length of ``q``).
    ndof: int
    #: Dof that displacement control prescribes; ``w = load_sign * q[control_dof]``.
    control_dof: int
    #: +1 or -1: the sign relating ``q[control_dof]`` to ``w``.
    load_sign: float
    #: Indices of the unconstrained dofs.
    free: np.ndarray
    #: The tangent's storage: pinned copies, rows, columns, shifts, dense views.
    algebra: Algebra

    def evaluate(
        self, q: np.ndarray, lam: float, tangent: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``(r, g, K)``: residual, load derivative ``g = -dr/dlam`` and tangent.

        ``K = dr/dq`` in the problem's storage (:attr:`algebra`), with identity rows
        and columns at the constrained dofs; None when ``tangent`` is false.
        """
        ...

    def solve(self, K: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Solve ``K x = b`` (``b`` may have columns); NaN where ``K`` is singular.

        :func:`newton`, :func:`newton_to_load` and :func:`load_control` touch the tangent
        only through this method, so a problem may return its own tangent type (e.g. the
        shell bordered by a contact multiplier, :class:`skfsi.shell.contact.ContactCap`);
        displacement control and arc length also ask :attr:`algebra`.
        """
        ...

    def w(self, q: np.ndarray) -> float:
        """Control displacement of the dofs ``q``; linear in ``q`` (``w(t)`` is ``dw/ds``)."""
        ...

    def check_physical(self, q: np.ndarray, where: str, lam: float) -> None:
        """Raise :class:`~skfsi.checks.ConvergenceError` if ``q`` is not admissible."""
        ...

    def energy(self, q: np.ndarray) -> float:
        """Stored (elastic) energy at ``q``: :func:`minimize` descends it."""
        ...

    def mirrored(self) -> np.ndarray:
        """A start for the inverted branch (the mirror image of the reference)."""
        ...


@dataclass
class State:
    """An equilibrium: dofs ``q``, load ``lam = dp / dp_b``, control displacement ``w`` / R."""

    q: np.ndarray
    lam: float
    w: float
    method: str = ""
    slope: float = float("nan")  # d lam / d w, where known
    dq_dw: np.ndarray | None = None  # d q / d w, where known
    # Sign of the Schur complement of the w-controlled system: it flips across a fold in w
    fold_sign: float = float("nan")
    tangent: np.ndarray | None = None  # unit tangent (dq, dlam)/ds of arc-length states


@dataclass
class Path:
    """A sequence of equilibria."""

    states: list[State] = field(default_factory=list)

    @property
    def lam(self) -> np.ndarray:
        return np.array([s.lam for s in self.states])

    @property
    def w(self) -> np.ndarray:
        return np.array([s.w for s in self.states])

    def append(self, s: State) -> None:
        self.states.append(s)


def _converged(size: float, prev: float) -> bool:
    """Newton stopping test on the last two correction sizes.

    Stop when the correction is below TOL, or when it is contracting quadratically
    and the next one, estimated as ``size^3 / prev^2``, would be.
    """
    return size < TOL or (size < 1e-4 and size < 0.1 * prev and size**3 < TOL * prev**2)


def newton(
    model: Problem, q0: np.ndarray, lam: float, *, where: str = "Newton", max_iter: int = MAX_ITER
) -> np.ndarray:
    """Equilibrium at fixed load ``lam`` from the guess ``q0`` (Newton, backtracking)."""
    q = q0.copy()
    history: list[float] = []
    prev = np.inf
    for _ in range(max_iter):
        r, _, K = model.evaluate(q, lam)
        res = float(np.linalg.norm(r))
        history.append(res)
        dq = model.solve(K, -r)
        if not np.all(np.isfinite(dq)):
            raise ConvergenceError(where, "singular tangent", lam, history)
        size = float(np.max(np.abs(dq)))
        if size < TOL:  # at round-off the residual no longer guides a line search
            return q + dq
        alpha = 1.0
        for _ in range(8):  # backtrack while the residual grows
            r_try = model.evaluate(q + alpha * dq, lam, tangent=False)[0]
            if np.linalg.norm(r_try) <= res or alpha < 0.01:
                break
            alpha *= 0.5
        q = q + alpha * dq
        if alpha == 1.0 and _converged(size, prev):
            return q
        prev = size if alpha == 1.0 else np.inf
    raise ConvergenceError(where, f"no convergence in {max_iter} iterations", lam, history)


def newton_to_load(
    model: Problem, q: np.ndarray, lam0: float, lam: float, *, where: str = "load step"
) -> np.ndarray:
    """The equilibrium at ``lam`` carried from the one ``q`` at ``lam0`` (load control).

    Euler-predicted Newton steps, the increment halved where Newton fails (a softening
    path) and doubled after a success; one plain Newton solve if ``lam0 == lam`` (a new
    load of the same size, e.g. the next pass of a coupling). Raises
    :class:`~skfsi.checks.ConvergenceError` once the increment falls below a thousandth
    of ``lam - lam0`` (a limit point in between: no equilibrium nearby).
    """
    if lam0 == lam:
        return newton(model, q, lam, where=where)
    done, step = lam0, lam - lam0
    while abs(lam - done) > 1e-14 * abs(lam):
        step = step if abs(step) < abs(lam - done) else lam - done
        _, g, K = model.evaluate(q, done)
        dq = model.solve(K, g) * step
        guess = q + dq if np.all(np.isfinite(dq)) else q
        try:
            q = newton(model, guess, done + step, where=where)
        except ConvergenceError:
            if abs(step) < 1e-3 * abs(lam - lam0):
                raise
            step *= 0.5
            continue
        done += step
        step *= 2.0
    return q


def minimize(
    model: Problem, q0: np.ndarray, *, where: str = "energy minimisation", max_iter: int = 200
) -> np.ndarray:
    """Local minimum of the elastic energy (zero load) from ``q0``.

    Newton with a Levenberg-Marquardt shift ``mu I``: far from the minimum the tangent
    can be indefinite (the mirror-inverted cap is such a start), and the shift keeps each
    step a descent step; it decays to plain Newton near the minimum.
    """
    q = q0.copy()
    E = model.energy(q)
    mu = 1e-6
    history: list[float] = []
    for _ in range(max_iter):
        r, _, K = model.evaluate(q, 0.0)
        history.append(float(np.linalg.norm(r)))
        while True:
            dq = model.solve(model.algebra.shifted(K, model.free, mu), -r)
            if np.all(np.isfinite(dq)):
                if np.max(np.abs(dq)) < TOL:  # energy differences are round-off here
                    return newton(model, q + dq, 0.0, where=where)
                E_try = model.energy(q + dq)
                if E_try <= E:
                    break
            mu *= 10.0
            if mu > 1e6:
                raise ConvergenceError(where, "no descent direction", 0.0, history)
        q, E = q + dq, E_try
        mu = max(mu / 10.0, 1e-14)
    raise ConvergenceError(where, f"no convergence in {max_iter} iterations", 0.0, history)


def load_control(
    model: Problem, lam_max: float, steps: int = 20, q0: np.ndarray | None = None
) -> Path:
    """Follow the path by increments of ``lam`` up to ``lam_max``.

    Raises
    ------
    ConvergenceError
        At the first step Newton cannot converge, normally because ``lam`` exceeds
        the limit load: there is no nearby equilibrium beyond it.
    """
    q = np.zeros(model.ndof) if q0 is None else q0.copy()
    path_lam = 0.0
    path = Path([State(q, 0.0, model.w(q), "load")])
    for k, lam in enumerate(np.linspace(0.0, lam_max, steps + 1)[1:], start=1):
        # Euler predictor along dq/dlam = K^-1 g
        _, g, K = model.evaluate(q, path_lam)
        dq = model.solve(K, g) * (lam - path_lam)
        guess = q + dq if np.all(np.isfinite(dq)) else q
        try:
            q = newton(model, guess, lam, where=f"load control, step {k} of {steps}")
        except ConvergenceError as exc:
            raise ConvergenceError(
                exc.where,
                "no equilibrium found beyond the last converged load "
                f"{path.states[-1].lam:.6g}; a limit point lies in between and load "
                "control cannot pass it (use displacement control or arc length)",
                lam,
                exc.history,
            ) from None
        path.append(State(q, lam, model.w(q), "load"))
        path_lam = lam
    return path


def _dc_step(model: Problem, q: np.ndarray, lam: float, dof: int | None = None):
    """One linearisation of the displacement-controlled problem at ``(q, lam)``.

    The control coordinate is ``w`` (``model.control_dof``, signed) by default, or the
    raw dof ``dof``.

    With the control dof ``c`` pinned, ``K_p`` is ``K`` with row and column ``c`` set to
    the identity; it stays regular at load maxima, where ``K`` itself is singular. One
    banded solve with three right-hand sides gives both the Newton correction at
    fixed ``w`` and the path tangent ``(d q / d w, d lam / d w)``; the row-``c``
    equation closes each for its load increment.

    Returns ``(dq, dlam, dq_dw, slope, |r|, den)``; ``den``, the Schur complement of the
    bordered system, vanishes and changes sign where the path folds in ``w``.
    """
    c, sign = (model.control_dof, model.load_sign) if dof is None else (dof, 1.0)
    r, g, K = model.evaluate(q, lam)
    alg = model.algebra
    rhs = np.column_stack([-r, g, -sign * alg.column(K, c)])
    rhs[c] = 0.0
    sol = model.solve(alg.pinned(K, c), rhs)
    kc = alg.row(K, c)
    k_cc = float(kc[c])
    kc[c] = 0.0  # row c without its diagonal (dq_c is prescribed)
    den = kc @ sol[:, 1] - g[c]  # zero where the path folds in w
    dlam = -(r[c] + kc @ sol[:, 0]) / den
    slope = -(sign * k_cc + kc @ sol[:, 2]) / den
    dq = sol[:, 0] + sol[:, 1] * dlam
    dq_dw = sol[:, 2] + sol[:, 1] * slope
    dq_dw[c] = sign
    return dq, float(dlam), dq_dw, float(slope), float(np.linalg.norm(r)), float(den)


def equilibrium_at_w(
    model: Problem, q0: np.ndarray, lam0: float, w: float, where: str, dof: int | None = None
) -> State:
    """Equilibrium with the control coordinate fixed at ``w``; unknowns q and lam.

    The control coordinate is as in :func:`_dc_step`. The returned state carries the
    path slope (w.r.t. that coordinate) from the last linearisation, one Newton step
    before convergence, so accurate to about the size of that step.
    """
    q = q0.copy()
    if dof is None:
        q[model.control_dof] = model.load_sign * w
    else:
        q[dof] = w
    lam = lam0
    history: list[float] = []
    prev = np.inf
    for _ in range(MAX_ITER):
        dq, dlam, dq_dw, slope, res, den = _dc_step(model, q, lam, dof)
        history.append(res)
        if not (np.all(np.isfinite(dq)) and np.isfinite(dlam)):
            raise ConvergenceError(where, "singular displacement-control system", lam, history)
        q = q + dq
        lam = lam + dlam
        size = max(float(np.max(np.abs(dq))), abs(dlam))
        if _converged(size, prev):
            return State(q, lam, model.w(q), "displacement", slope, dq_dw, np.sign(den))
        prev = size
    raise ConvergenceError(where, f"no convergence in {MAX_ITER} iterations", lam, history)


def dlam_dw(
    model: Problem, q: np.ndarray, lam: float, dof: int | None = None
) -> tuple[float, np.ndarray]:
    """Slope ``d lam / d w`` of the path at an equilibrium, and ``d q / d w``.

    ``w`` is the control displacement, or the raw dof ``dof`` if given.
    """
    _, _, dq_dw, slope, _, _ = _dc_step(model, q, lam, dof)
    return slope, dq_dw


def min_eigenvalue(model: Problem, q: np.ndarray, lam: float) -> float:
    """Smallest real part of the eigenvalues of the tangent on the free dofs.

    Positive: the equilibrium is stable under the (fixed) pressure ``lam``.
    """
    _, _, K = model.evaluate(q, lam)
    A = model.algebra.dense(K)
    f = model.free
    return float(np.min(np.linalg.eigvals(A[np.ix_(f, f)]).real))
