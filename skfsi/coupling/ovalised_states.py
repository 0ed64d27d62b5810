"""The coupled ovalised states of :func:`skfsi.coupling.ovalised.coupled_branch_snap`.

:class:`CoupledOvalised` makes them as the branch's march asks: at a rim displacement
``w`` of the state's axisymmetric (``m = 0``) part, the
:class:`~skfsi.shell.ovalised.FourierShell` under the flow's traction on that part held as
a follower load (and the flow's response to the ``m = n`` part,
:class:`~skfsi.coupling.flow_response.FlowLoadedShell`), coupled to the flow by the
partitioned fixed point of :meth:`~skfsi.coupling.coupled.CoupledCap.fixed_point`; and
it watches the symmetry classes the truncation leaves out.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import State, equilibrium_at_w
from ..shell.harmonic_element import NODE_DOFS
from ..shell.loads import Traction
from ..shell.ovalised import FourierShell
from .coupled import CoupledCap, CoupledState, CouplingError
from .flow_response import ResponseSources, loaded

__all__ = ["CoupledOvalised", "axisymmetric_part", "refuse_below"]

#: FourierShell attributes that do not depend on the load: shared between the shells of
#: the coupled passes (each pass holds another traction on the same layout).
_LAYOUT = ("ms", "nd", "_basis", "PT", "ndof", "free", "_offsets", "control_dof")


def axisymmetric_part(prob: FourierShell, q: np.ndarray) -> np.ndarray:
    """The ``m = 0`` part of the FourierShell state ``q`` as dofs of ``prob.model``."""
    A0 = prob.fields(q)[0]
    model = prob.model
    u = np.zeros(model.ndof)
    for d in range(4):
        u[d::4] = A0[d::NODE_DOFS]
    Rot = model._rim_rotation
    if Rot is not None:  # back to the model's rotated slope dofs at a clamped rim
        i = 4 * model.elements
        u[[i + 1, i + 3]] = Rot.T @ u[[i + 1, i + 3]]
    return u


def _two_nearest(states: list[State], x: float) -> tuple[State, State]:
    """The two states nearest to ``x`` in the control, at distinct values of it."""
    order = sorted(states, key=lambda s: abs(s.w - x))
    return order[0], next(b for b in order[1:] if b.w != order[0].w)


def _along(states: list[State], x: float) -> tuple[np.ndarray, float]:
    """Linear in the control through the two nearest of ``states``."""
    a, b = _two_nearest(states, x)
    f = (x - a.w) / (b.w - a.w)
    return a.q + f * (b.q - a.q), a.lam + f * (b.lam - a.lam)


@dataclass
class CoupledOvalised:
    """The coupled ovalised states of :func:`coupled_branch_snap` as its march makes them.

    ``guides`` the predictor's states (guesses), ``T_start`` the crossing's traction,
    ``xi_min`` the amplitude below which a state has fallen back to the axisymmetric path,
    ``classes`` / ``ref`` the watched symmetry classes and their signs at the branch's
    start; ``path`` the coupled states, ``coupled_guides`` their FourierShell states and
    ``branch_states`` each one's ``(state, shell)`` by ``id``.
    """

    coupled: CoupledCap
    prob: FourierShell
    n: int
    T_start: Traction
    guides: list
    xi_min: float
    amplitude: Callable[[np.ndarray], float]
    classes: list
    ref: dict
    coupled_guides: list = field(default_factory=list)
    branch_states: dict = field(default_factory=dict)
    path: list = field(default_factory=list)
    response: ResponseSources | None = None

    @classmethod
    def start(cls, coupled: CoupledCap, br, point, n: int, watch: bool) -> CoupledOvalised:
        """The march's start from the predictor ``br`` of the crossing ``point``."""
        # The control: the rim displacement w of the m = 0 part (monotone along the
        # branches measured; the mode's largest dof is not near the branch's start, and
        # pinning it gave Newton a nearly singular system near the snap at theta = 60 deg,
        # level 3).
        if not all(b.w > a.w for a, b in zip(br.states, br.states[1:], strict=False)):
            where = f"coupled ovalised branch (n = {n})"
            raise CouplingError(where, "w does not grow along the predictor", br.lam_snap)
        if not isinstance(point.load, Traction):
            raise ValueError("the crossing's load must be a coupled state's Traction")
        prob = br.problem
        # the symmetry classes the branch leaves out (not the pattern's rotation's:
        # FourierShell.watched_classes): their determinants' signs at the predictor's
        # first state (small amplitude, no secondary bifurcation yet)
        classes = prob.watched_classes if watch else []
        ref = {c: prob.class_sign(br.states[0].q, br.states[0].lam, c) for c in classes}
        return cls(
            coupled, prob, n, point.load,
            # the predictor's states: guesses for the coupled ones
            [s for s in br.states if s.lam > 0.0] + [br.snap_state],
            0.25 * (br.xi[0] if br.xi.size else 0.5), _amplitude(br, prob), classes, ref,
        )  # fmt: skip

    def guess(self, x: float) -> tuple[np.ndarray, float]:
        """The predictor at ``x``, moved by the nearest coupled state's offset from it
        (the coupled traction's effect; the predictor alone before the first)."""
        q, lam = _along(self.guides, x)
        if self.coupled_guides:
            c = min(self.coupled_guides, key=lambda s: abs(s.w - x))
            qc, lc = _along(self.guides, c.w)
            q, lam = q + (c.q - qc), lam + (c.lam - lc)
        return q, lam

    def traction_guess(self, w: float) -> Traction:
        """The nearest coupled states' traction, extrapolated linearly in ``w``."""
        if not self.path:
            return self.T_start
        near = sorted(self.path, key=lambda s: abs(s.w - w))
        T0 = near[0].traction
        if len(near) > 1 and near[1].w != near[0].w:
            f = (w - near[0].w) / (near[1].w - near[0].w)
            ta, tb = near[0].traction, near[1].traction
            T0 = Traction(ta.tn + f * (tb.tn - ta.tn), ta.tt + f * (tb.tt - ta.tt))
        return T0

    def at(self, w: float) -> CoupledState:
        """The coupled ovalised state at rim displacement ``w`` (of its m = 0 part), kept."""
        src = self.response
        cs, st, p = self.solve(
            w, *((None, None) if src is None else (src.at(w), src.classes_at(w)))
        )
        self.coupled_guides.append(st)
        self.branch_states[id(cs)] = (st, p)
        self.path.append(cs)
        if self.response is not None:
            self.response.offer(cs)
        return cs

    def solve(self, w: float, A_n: np.ndarray | None, A_c: dict | None = None, start=None):
        """``(coupled state, shell state, shell)`` at ``w`` under the flow's response
        ``A_n`` to the m = n part (None: left out) and ``A_c`` of the watched classes'
        wave numbers, from ``start`` ``(q, lam, T)`` (default :meth:`guess`,
        :meth:`traction_guess`)."""
        coupled, prob = self.coupled, self.prob
        q0, lam0, T0 = start or (*self.guess(w), self.traction_guess(w))
        last = {"q": q0, "lam": lam0}

        def shell_pass(T: Traction, k: int, where: str):
            p = loaded(prob, T, A_n, _LAYOUT, A_c)
            st = equilibrium_at_w(p, last["q"], last["lam"], w, where)
            if self.amplitude(st.q) < self.xi_min:
                why = "the state fell back to the axisymmetric path"
                raise ConvergenceError(where, why, st.lam)
            p.check_physical(st.q, where, st.lam)
            last.update(q=st.q, lam=st.lam, p=p)
            return axisymmetric_part(prob, st.q), st.lam, st

        label = f"coupled ovalised state (n = {self.n}) at w/R = {w:.5g}"
        try:
            x, q_axi, lam, st, k, residuals = coupled.fixed_point(label, T0, lam0, shell_pass)
        except CouplingError:
            if not self.path:
                raise
            # once more from the predictor alone, under its own traction (an equilibrium
            # there at the predictor's own w): the coupled offset misled the shell's Newton
            q0, lam0 = _along(self.guides, w)
            last.update(q=q0, lam=lam0)
            x, q_axi, lam, st, k, residuals = coupled.fixed_point(
                label, self.T_start, lam0, shell_pass
            )
        cs = CoupledState(
            w, lam, q_axi, coupled.traction_of(x), k, residuals, st.dq_dw, st.slope,
            coupled.last_drag, st.fold_sign, coupled.kept_solution(),
        )  # fmt: skip
        return cs, st, last["p"]

    def event_secondary(self, cs: CoupledState) -> float:
        """-1 where a watched class's sign has changed at ``cs`` (named in ``cs``), else 1."""
        st, p = self.branch_states[id(cs)]
        for c in self.classes:
            sg = p.class_sign(st.q, st.lam, c)
            if sg != 0 and sg != self.ref[c]:
                cs.secondary = c.name
                return -1.0
        return 1.0

    def step(self, w: float, prev) -> CoupledState:
        """The march's step: the state at ``w`` with its rise over ``prev``'s load."""
        cs = self.at(w)
        cs.rise = math.inf if prev is None else cs.lam - prev.lam
        return cs


def refuse_below(w_min: float):
    """``refuse(x)`` for the march of :func:`_extremum`: not below the predictor's start."""

    def refuse(w: float) -> str | None:
        if w <= w_min:
            return f"no maximum of the coupled ovalised branch below its start ({w_min:.4g})"
        return None

    return refuse


def _amplitude(br, prob: FourierShell):
    """The mode's amplitude over h of a FourierShell state: the norm of its n-field,
    scaled to the branch's amplitude (Koiter's xi) at the predictor's last state."""
    ref = br.states[-1]
    scale = br.xi[-1] / float(np.linalg.norm(prob.fields(ref.q)[1]))

    def amplitude(q: np.ndarray) -> float:
        return scale * float(np.linalg.norm(prob.fields(q)[1]))

    return amplitude
