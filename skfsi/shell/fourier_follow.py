"""Following a branch of :class:`~skfsi.shell.fourier_shell.FourierShell` to its first
instability: its load maximum, or a secondary bifurcation in a watched symmetry class.

:func:`follow_branch` is the path of the perfect ovalised branch
(:func:`~skfsi.shell.ovalised.ovalised_branch`) and of the imperfect cap
(:func:`~skfsi.shell.imperfect.imperfect_branch`): pseudo-arclength on the continuation
engine, the classes' determinant signs watched at every state, the limit point refined in
the arc length, a secondary bifurcation bisected.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import State, _arc_correct, arc_length, limit_point_arc
from ..numerics.roots import Sample, Tolerance, bracketed_root
from .fourier_shell import FourierShell, SymmetryClass

__all__ = ["DS_MAX", "LIMIT_TOL", "SECONDARY_RTOL", "WATCH_EVERY", "Followed", "follow_branch"]


#: Relative load tolerance of a secondary bifurcation between two branch states.
SECONDARY_RTOL = 1e-3

#: The watched classes are tested at every this many states along the branch (the first
#: and every one the path may end at included); where one changes sign the states skipped
#: since the last test are tested in order, and the path ends at the first changed: the
#: same states and snap as a test at every state, unless a class changes sign twice within
#: the skipped ones. A class test (the class tangent and its LU) costs about a step's
#: corrector (theta 60 deg, R/h 50, K = 8: two classes of 26 ms each per state).
WATCH_EVERY = 2


def _secondary(prob: FourierShell, a, b, c: SymmetryClass, signs: dict):
    """The secondary bifurcation in class ``c`` between branch states ``a`` and ``b``.

    Bisection (:func:`skfsi.numerics.roots.bracketed_root`) on the class determinant's
    sign in the arc length along ``a``'s tangent, each point placed on the branch by the
    engine's pseudo-arclength corrector, until the bracket's loads agree to
    :data:`SECONDARY_RTOL`; the state on the stable side (``a``'s) is returned.
    """

    n = prob.ndof
    x0 = np.append(a.q, a.lam)
    t = a.tangent
    if t is None:  # the branch's first state: the chord to the next
        t = np.append(b.q, b.lam) - x0
        t /= np.linalg.norm(t)
    s0 = signs[c]

    def evaluate(h: float, near):
        x, history = _arc_correct(prob, x0, t, h, prob.chord)
        if x is None:
            raise ConvergenceError("secondary bifurcation", "corrector failed", a.lam, history)
        st = State(x[:n], float(x[n]), prob.w(x[:n]), "secondary bifurcation")
        return (1.0 if prob.class_sign(st.q, st.lam, c) == s0 else -1.0), st

    hb = float(t @ (np.append(b.q, b.lam) - x0))
    lo, hi = Sample(0.0, 1.0, a), Sample(hb, -1.0, b)
    tol = Tolerance(done=lambda p, q: abs(p.data.lam - q.data.lam) <= SECONDARY_RTOL * a.lam)
    root = bracketed_root(evaluate, lo, hi, tol, method="bisect", where="secondary bifurcation")
    ends = root.bracket or (lo, hi)
    return next(e.data for e in ends if e.f > 0.0)


#: The largest arc-length step along the branch, in units of its first (``ds``). With 4 the
#: steps grew past the tangent's 20 deg turn and a quarter of them were rejected (theta 60
#: deg, R/h 50, K = 8: 29 corrector runs, 171 evaluations); 2.5: 17 runs, 106 evaluations.
DS_MAX = 2.5

#: Arc-length tolerance of the branch's limit point (in R and lam units): the load's error is
#: of its square (the load is stationary there), and two fewer corrector solves than 1e-10.
LIMIT_TOL = 1e-7


def _limit_point(prob: FourierShell, a, b):
    """The branch's load maximum between states ``a`` and ``b`` (``d lam / d s`` changes sign),
    refined in the arc length by :func:`skfsi.numerics.continuation.limit_point_arc`."""

    st = limit_point_arc(prob, a, b, tol=LIMIT_TOL)
    st.method = "maximum"
    return st


@dataclass
class Followed:
    """A branch followed by :func:`follow_branch`: its states, how it ended, its snap."""

    states: list
    end: str
    secondary: str | None
    snap: object


class _Watch:
    """:func:`follow_branch`'s stop test: the load's maximum, the return, ``lam_stop``, and
    the watched classes' signs, these at every :data:`WATCH_EVERY`-th state (and at every
    state the path may end at), the skipped states tested back where a class changed.

    ``seen`` says how the path ended (``end``, the ``class`` and its name ``secondary``,
    ``limit`` where the step passed the maximum too, ``first``: the index in the states
    after the start where a back-tested class changed, the path cut there).
    """

    def __init__(self, prob, classes, signs, amplitude, xi_return, lam_stop) -> None:
        self.prob, self.classes, self.signs = prob, classes, signs
        self.amplitude, self.xi_return, self.lam_stop = amplitude, xi_return, lam_stop
        self.seen: dict = {"secondary": None, "class": None, "end": "steps exhausted",
                           "first": None}  # fmt: skip
        self.followed: list = []  # the states after the start, as the test saw them
        self.untested: list = []  # their indices whose classes are not yet tested

    def changed(self, st):
        """The first watched class whose determinant's sign at ``st`` is not the start's."""
        for c in self.classes:
            s = self.prob.class_sign(st.q, st.lam, c)
            if s != self.signs[c] and s != 0:
                return c
        return None

    def back_test(self) -> bool:
        """Test the untested states in order; the first with a class changed ends the path."""
        while self.untested:
            i = self.untested.pop(0)
            c = self.changed(self.followed[i])
            if c is not None:
                self.untested.clear()
                self.seen.update(end="secondary bifurcation", secondary=c.name, limit=False)
                self.seen.update({"class": c, "first": i})
                return True
        return False

    def __call__(self, st) -> bool:
        seen = self.seen
        self.followed.append(st)
        i = len(self.followed) - 1
        limit = st.tangent is not None and st.tangent[-1] <= 0.0
        if self.xi_return is not None and not limit and self.amplitude(st.q) < self.xi_return:
            if not self.back_test():
                seen["end"] = "returned to the axisymmetric path"
            return True
        above = self.lam_stop is not None and st.lam > self.lam_stop
        if not (limit or above) and i % WATCH_EVERY:
            self.untested.append(i)
            return False
        # the classes are watched on the step that passes the limit point too: a secondary
        # bifurcation just below it (theta 60 deg, R/h 50, K = 8: the odd sin class at
        # 6.5e-4 below the maximum; the odd cos class at 24 elements) must not hide behind it
        c = self.changed(st)
        if c is not None:
            if not self.back_test():  # a skipped state changed first, else this one
                seen.update(end="secondary bifurcation", secondary=c.name, limit=limit)
                seen["class"] = c
            return True
        self.untested.clear()  # unchanged here: unchanged at the skipped ones (one change)
        if limit:
            seen["end"] = "limit point"
            return True
        if above:
            seen["end"] = f"load above {self.lam_stop:.6g}"
            return True
        return False

    def states(self, path, start) -> list:
        """The path's states up to where it ended (``path`` None: the steps failed past it;
        the first state is always tested, so a back-tested one follows one of the list)."""
        first = self.seen["first"]
        if path is None:
            return [start, *self.followed[: first + 1]]
        return path.states if first is None else path.states[: first + 2]


def follow_branch(
    prob: FourierShell,
    start,
    t: np.ndarray,
    ds: float,
    steps: int,
    amplitude: Callable[[np.ndarray], float],
    *,
    watch: bool = True,
    xi_return: float | None = None,
    lam_stop: float | None = None,
    ds_max: float | None = None,
    classes: list[SymmetryClass] | None = None,
) -> Followed:
    """Pseudo-arclength from ``start`` (direction ``t``) to the branch's first instability.

    The path of :func:`ovalised_branch` and of the imperfect cap
    (:func:`~skfsi.shell.imperfect.imperfect_branch`): it stops where its load passes a
    maximum (refined: the limit point), where the determinant of a watched symmetry class
    (:attr:`FourierShell.watched_classes`, with ``watch``) changes sign (a secondary
    bifurcation, refined by bisection; it wins where it comes before the maximum), where
    the mode's amplitude falls below ``xi_return`` (the branch returns to the
    axisymmetric path), or above ``lam_stop``, or when the steps run out. ``classes``
    replaces the watched classes.
    """

    nn = prob.ndof
    if classes is None:
        classes = prob.watched_classes if watch else []
    signs = {c: prob.class_sign(start.q, start.lam, c) for c in classes}
    stop = _Watch(prob, classes, signs, amplitude, xi_return, lam_stop)
    try:
        path = arc_length(prob, start, ds, steps, direction=(t[:nn], t[nn]), stop=stop,
                          ds_max=ds_max)  # fmt: skip
    except ConvergenceError:
        # the steps past an untested state failed: where its classes changed, the path
        # ended there (as if tested at once); else the failure stands
        if not (stop.untested and stop.back_test()):
            raise
        path = None
    else:
        stop.back_test()  # the steps ran out past untested states
    states = stop.states(path, start)
    seen = stop.seen
    snap_state = None
    prev = states[-2] if len(states) > 1 else None
    if seen["end"] == "limit point" or seen.get("limit"):
        snap_state = _limit_point(prob, prev, states[-1])
        c = seen["class"]
        if c is not None and prob.class_sign(snap_state.q, snap_state.lam, c) == signs[c]:
            # the class changes sign past the maximum: the limit point comes first
            seen["class"] = seen["secondary"] = None
    if seen["class"] is not None:
        # the secondary bifurcation, below the maximum where the step passed both
        end = states[-1] if snap_state is None else snap_state
        snap_state = _secondary(prob, prev, end, seen["class"], signs)
    end = (
        "secondary bifurcation" if seen["class"] is not None
        else "limit point" if snap_state is not None else seen["end"]
    )  # fmt: skip
    return Followed(states, end, seen["secondary"], snap_state)
