r"""The flow's response to the ovalised shape's ``m = n`` part along the coupled branch.

Along the coupled ovalised branch (:mod:`skfsi.coupling.ovalised`) the flow is solved on
the shape's axisymmetric (``m = 0``) part and its traction ``T`` held as a follower load on
the whole shape. The shape's ``m = n`` part ``U_n`` changes the flow too: to first order
its traction of wave number n beyond the follower's is ``lam c_p A_n U_n``
(:class:`~skfsi.coupling.flow_stiffness.FlowStiffness`, linearised about the ``m = 0``
part's flow, per unit ``c_p`` and ``lam``). :class:`FlowLoadedShell` adds it to the
:class:`~skfsi.shell.ovalised.FourierShell`'s residual as a displacement-dependent load,
in the n-block (half of the harmonic check's ``K_n`` normalisation: the mean of
``cos^2 n varphi``),

.. math::

    r \leftarrow r - \lambda\, c_p\, \tfrac12 P_n^T A_n P_n\, q, \qquad
    g \leftarrow g + c_p\, \tfrac12 P_n^T A_n P_n\, q, \qquad
    K \leftarrow K - \lambda\, c_p\, \tfrac12 P_n^T A_n P_n,

so that at an axisymmetric state its n-block is half the harmonic check's ``K_n - lam
c_p A_n`` (:func:`skfsi.shell.harmonic.coupled_harmonics` with the flow's response): the
bifurcation of the coupled branch is that check's crossing. ``A_n`` is taken about
coupled states (:class:`ResponseSources`): the crossing's, and each converged coupled
ovalised state's (the nearest in ``w`` serves the next ones; its dependence on the state
is not differentiated in the tangent). What stays out: the second-order parts (the
shape's ``m = n`` part changes the flow's ``m = 0`` and ``2n`` tractions by ``O(U_n^2)``).

:func:`flow_response_shift` measures the response's effect on the snap's load to first
order, at the snap: ``delta lam = psi . delta r / psi . g``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.sparse as sp

from ..checks import ConvergenceError
from ..shell.fourier_algebra import Tangent
from ..shell.ovalised import FourierShell
from .flow_stiffness import FlowStiffness

__all__ = ["FlowLoadedShell", "ResponseSources", "crossing_sources", "flow_response_shift"]

#: Default spacing in ``w`` (rim displacement / R) of the coupled states ``A_n`` is taken
#: about (:class:`ResponseSources`). theta 60 deg, R/h 50, delta 0.7, level 3 (the branch
#: from w/R 0.30 to its snap at 0.48): the snap at 0.62451 of the fold with ``A_n`` about
#: every state (20 of them), 0.62227 with the crossing's alone, 0.65381 without the
#: response; the branch's seconds 370, 170 and 103 (load 9 on 2 cores).
SPACING = 0.04


@dataclass(frozen=True, eq=False)
class FlowLoadedShell(FourierShell):
    """A :class:`~skfsi.shell.ovalised.FourierShell` with the flow's response to its
    ``m = n`` part: ``response`` is ``A_n`` ((nd, nd), per unit ``c_p`` and ``lam``, the
    harmonic check's normalisation); None: none (the FourierShell).

    ``class_response``: ``A_m`` by wave number ``m`` for the tangents of the symmetry
    classes watched for a secondary bifurcation (:meth:`class_tangent`); None: they hold
    the traction alone."""

    response: np.ndarray | None = None
    class_response: dict | None = None

    def class_tangent(self, q: np.ndarray, lam: float, c) -> Tangent:
        """:meth:`FourierShell.class_tangent` with the flow's response of the class's wave
        numbers: ``K_c - lam c_p P_c^T diag(A_m / 2) P_c`` (at an axisymmetric state each
        wave number's block is half the harmonic check's ``K_m - lam c_p A_m``; the
        perturbation of wave number m changes the ``m = 0`` part's flow in m alone)."""
        K = super().class_tangent(q, lam, c)
        if self.class_response is None:
            return K
        return Tangent((K.K - lam * self._class_block(c)).tocsc())

    def _class_block(self, c) -> sp.csc_matrix:
        """``c_p P_c^T diag(A_m) P_c / 2`` of class ``c`` (sparse; cached per class)."""
        cache = self.__dict__.setdefault("_class_blocks", {})
        if c not in cache:
            missing = [m for m in c.ps if m not in self.class_response]
            if missing:
                raise ValueError(f"class_response has no A_m for m = {missing} ({c.name})")
            P = self._class_basis(c)
            A = sp.block_diag([np.asarray(self.class_response[m]) for m in c.ps], "csc")
            cache[c] = (0.5 * self.c_p * (P.T @ A @ P)).tocsc()
        return cache[c]

    @cached_property
    def _block(self) -> tuple[np.ndarray, np.ndarray, sp.csc_matrix | None]:
        """``(idx, B, Bs)``: the n-block's unknowns, ``B = c_p P_n^T A_n P_n / 2`` on them
        (dense) and as a sparse (ndof, ndof) matrix."""
        idx = np.arange(self._offsets[1], self._offsets[2])
        if self.response is None:
            return idx, np.zeros((idx.size, idx.size)), None
        nd = self.nd
        Pn = self.P[nd : 2 * nd][:, idx].toarray()  # (nd, free dofs of wave number n)
        B = 0.5 * self.c_p * (Pn.T @ np.asarray(self.response) @ Pn)
        i, j = np.meshgrid(idx, idx, indexing="ij")
        Bs = sp.csc_matrix((B.ravel(), (i.ravel(), j.ravel())), shape=(self.ndof, self.ndof))
        return idx, B, Bs

    def evaluate(self, q: np.ndarray, lam: float, tangent: bool = True):
        """:meth:`FourierShell.evaluate` with the flow's response to the ``m = n`` part."""
        r, g, K = super().evaluate(q, lam, tangent)
        if self.response is None:
            return r, g, K
        idx, B, Bs = self._block
        f = B @ q[idx]
        r = r.copy()
        g = g.copy()
        r[idx] -= lam * f
        g[idx] += f
        if K is not None:
            K = Tangent((K.K - lam * Bs).tocsc())
        return r, g, K


def loaded(prob: FourierShell, T, response: np.ndarray | None, layout: tuple[str, ...],
           class_response: dict | None = None):  # fmt: skip
    """``prob`` under the follower traction ``T`` and the flow's response ``response``
    (``A_n``; None: none) and ``class_response`` (:class:`FlowLoadedShell`), its layout
    (the attributes ``layout``) shared."""
    new = FlowLoadedShell(prob.model, prob.n, prob.harmonics, T, prob.nq, prob.pole, prob.edge,
                          response=response, class_response=class_response)  # fmt: skip
    for key in layout:
        if key in prob.__dict__:
            new.__dict__[key] = prob.__dict__[key]
    return new


@dataclass
class ResponseSources:
    """``A_n`` about coupled states along the branch, the nearest in ``w`` served.

    A state at ``w`` is offered (:meth:`offer`) once its coupled fixed point converged;
    it becomes a source where no source lies within ``spacing`` of it (0: every state;
    ``inf``: the first alone, the crossing's). ``classes``: the wave numbers whose ``A_m``
    each source also gives (the watched symmetry classes', :meth:`classes_at`; empty:
    none). ``seconds`` the time spent in
    :class:`~skfsi.coupling.flow_stiffness.FlowStiffness` (``class_seconds`` of it for
    ``classes``), ``ws`` the sources' ``w``.
    """

    model: object
    n: int
    R_over_Rc: float
    shear: bool
    spacing: float = SPACING
    classes: tuple[int, ...] = ()
    ws: list = field(default_factory=list)
    matrices: list = field(default_factory=list)
    class_matrices: list = field(default_factory=list)
    seconds: float = 0.0
    class_seconds: float = 0.0

    def add(self, w: float, q_axi: np.ndarray, solution) -> np.ndarray:
        """``A_n`` (and the ``classes``' ``A_m``) about the coupled state ``(q_axi,
        solution)`` at ``w``, kept."""
        t0 = time.perf_counter()
        F = FlowStiffness(self.model, q_axi, solution, self.R_over_Rc, self.shear)
        A = F(self.n)
        t1 = time.perf_counter()
        self.class_matrices.append({m: F(m) for m in self.classes})
        self.ws.append(float(w))
        self.matrices.append(A)
        self.seconds += time.perf_counter() - t0
        self.class_seconds += time.perf_counter() - t1
        return A

    def _nearest(self, w: float) -> int:
        if not self.ws:
            raise ValueError("no coupled state to take the flow's response about")
        return int(np.argmin(np.abs(np.asarray(self.ws) - w)))

    def at(self, w: float) -> np.ndarray:
        """The nearest source's ``A_n``."""
        return self.matrices[self._nearest(w)]

    def classes_at(self, w: float) -> dict | None:
        """The nearest source's ``A_m`` of the ``classes`` by ``m`` (None: no classes)."""
        return self.class_matrices[self._nearest(w)] if self.classes else None

    def offer(self, cs) -> None:
        """Take ``A_n`` about the converged coupled state ``cs`` if no source is near."""
        if min(abs(w - cs.w) for w in self.ws) > self.spacing:
            self.add(cs.w, cs.q, cs.solution)


def crossing_sources(
    coupled, point, n: int, spacing: float = SPACING, classes: tuple[int, ...] = ()
) -> ResponseSources:
    """The flow's response to the m = n part (and of the wave numbers ``classes``) along
    the coupled branch of the crossing ``point`` (a :class:`~skfsi.shell.harmonic.PathPoint`
    on the coupled path of the :class:`~skfsi.coupling.coupled.CoupledCap` ``coupled``):
    its first source the crossing's state (one flow solve there, for its solution)."""
    src = ResponseSources(point.model, n, coupled.length_scale, coupled.options.shear, spacing,
                          tuple(classes))  # fmt: skip
    coupled.unit_traction(point.q, point.lam)
    src.add(point.w, point.q, coupled.kept_solution())
    return src


def flow_response_shift(snap, R_over_Rc: float, shear: bool) -> dict:
    """The shift of the snap's load by the flow's response to its ``m = n`` part.

    Where the snap holds the response (``snap.response``, :class:`FlowLoadedShell`): the
    load it adds at the snap's ``w``, ``delta lam = lam - snap.lam_held`` (the coupled
    state there without it). At a limit point of ``lam(w)`` this is the shift of the
    limit load to second order (the maximum moves in ``w`` by O(delta r), its load by
    O(delta r^2) more); at a secondary bifurcation it leaves out the bifurcation's move
    in ``w``. ``dlam_over_lam`` is relative to the load without the response.

    Where it leaves the response out, its first-order estimate at the snap: the flow's
    traction of wave number n caused by the shape's ``m = n`` part ``U_n`` (linearised
    about the axisymmetric part's flow, :class:`~skfsi.coupling.flow_stiffness.FlowStiffness`,
    per unit ``c_p`` and ``lam``) is the residual perturbation ``delta r = -lam c_p A_n U_n`` in the
    n-block; with ``psi`` the left null vector of the tangent there and ``g = -dr/dlam``,
    ``delta lam = psi . delta r / psi . g``. This is not the coupled branch's first-order
    shift: ``psi`` is the null vector of the shell's tangent under the traction held, not
    of the coupled problem's (the flow's ``m = 0`` stiffness is left out of it), and at a
    secondary bifurcation that tangent is not singular at all (theta 45 deg, R/h 50,
    level 2: 4.3e-4 where the response adds 6.3e-4; validation/ovalised_map_coupled.py
    has both). Returns ``{"dlam", "dlam_over_lam", "seconds"}``.
    """

    t0 = time.perf_counter()
    prob, q, lam = snap.problem, snap.q, snap.lam
    if snap.response is not None:
        if snap.lam_held is None:
            raise ValueError("the coupled state without the flow's response did not converge")
        dlam = lam - snap.lam_held
        return {"dlam": dlam, "dlam_over_lam": dlam / snap.lam_held, "seconds": 0.0}
    st = snap.state
    A_n = FlowStiffness(prob.model, st.q, st.solution, R_over_Rc, shear)(prob.n)
    U = prob.fields(q)
    dR = np.zeros_like(U)
    # FourierShell's n-block is half the harmonic check's K_n (the mean of cos^2 n phi;
    # 0.5 to 1e-16, tests/test_coupled_ovalised.py), A_n is in K_n's normalisation
    dR[1] = -0.5 * lam * prob.c_p * (A_n @ U[1])
    dr = prob.PT @ dR.ravel()
    r, g, K = prob.evaluate(q, lam)
    psi = _left_null(K.K)
    dlam = float(psi @ dr) / float(psi @ g)
    return {"dlam": dlam, "dlam_over_lam": dlam / lam, "seconds": time.perf_counter() - t0}


def _left_null(K) -> np.ndarray:
    """The left null vector of the (nearly) singular sparse ``K`` (inverse iteration)."""
    from scipy.sparse.linalg import splu

    KT = K.T.tocsc()
    lu = splu(KT, permc_spec="MMD_AT_PLUS_A")
    rng = np.random.default_rng(0)
    x = rng.standard_normal(K.shape[0])
    for _ in range(4):
        x = lu.solve(x)
        x /= np.linalg.norm(x)
    if not np.all(np.isfinite(x)):
        raise ConvergenceError("left null vector at the snap", "singular factor", math.nan)
    return x
