"""The shell's face on the lip: the unilateral contact and its active set.

:class:`ContactCap`, the shell with its face held on the lip's ring (a Lagrange
multiplier, the consistent tangent of the sliding contact point), and
:func:`contact_equilibrium`, the active set that makes it unilateral
(:mod:`skfsi.shell.contact` describes the model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import newton, newton_to_load
from .banded import BW
from .lip import ContactPoint, Lip, RimReached, _Bordered, _OnTheLip, closest_point

#: A contact force this negative (relative to the largest one seen, or absolute) counts
#: as pulling; a gap this negative (in R) as penetrating: the active set's tolerances.
F_TOL = 1e-12
G_TOL = 1e-12
#: The active set starts in contact where the start's gap is below this (R).
START_GAP = 1e-9


@dataclass(frozen=True, eq=False)
class ContactCap(_OnTheLip):
    """A loaded cap (:class:`~skfsi.shell.model.LoadedCap`) pressed against a lip.

    A :class:`~skfsi.numerics.continuation.Problem` for Newton and load control, with one
    more unknown than the shell: ``x = (q, f)``, ``f`` the lip's ring force (module
    docstring). ``active``: the contact constraint ``g(q) = 0`` is on (else ``f = 0``).
    ``s_guess``: where to start the closest-point search.
    """

    problem: object  # LoadedCap (or CapModel) with a free rim
    lip: Lip
    active: bool = True
    s_guess: float | None = None
    #: the face's offset from the mid-surface towards the lip, h/2 / R (0: mid-surface)
    offset: float = 0.0
    _last: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if getattr(self.problem, "rim", "free") != "free":
            raise ValueError("lip contact needs the free-rim cap (rim = 'free')")
        if not (math.isfinite(self.offset) and self.offset >= 0.0):
            raise ValueError(f"offset = {self.offset} is outside the allowed range [0, inf)")

    @property
    def reach(self) -> float:
        """The mid-surface's normal distance from the lip's centre in contact (R)."""
        return self.offset + self.lip.radius

    def point(self, q: np.ndarray) -> ContactPoint:
        """The closest point of the shell ``q`` (the shell's dofs) to the lip."""
        cp = closest_point(self.problem, q, self.lip, self._last.get("s", self.s_guess))
        self._last["s"] = cp.s
        return cp

    def evaluate(self, x: np.ndarray, lam: float, tangent: bool = True):
        n = self.problem.ndof
        q, f = x[:n], float(x[n])
        r_s, g_s, K = self.problem.evaluate(q, lam, tangent)
        c = self.c_p
        r = np.append(r_s, 0.0)
        g = np.append(g_s, 0.0)
        col = np.zeros(n)
        row = np.zeros(n)
        fixed = self.problem.fixed
        if self.active:
            cp = self.point(q)
            if cp.at_rim:
                raise RimReached(
                    "lip contact",
                    f"the contact point reached the rim (s = {cp.s:.6g} rad): the lip slides "
                    "off the shell's face",
                    lam,
                )
            dofs = cp.dofs()
            b = cp.gap_gradient()
            b_full = np.zeros(n)
            b_full[dofs] = b
            b_full[fixed] = 0.0
            r[:n] -= c * f * b_full
            r[n] = c * (cp.gap - self.reach)
            col = -c * b_full
            row = c * b_full
            if tangent:
                H = -c * f * cp.gap_hessian()
                K = K.copy()
                for i_loc, i in enumerate(dofs):
                    if i in fixed:
                        continue
                    for j_loc, j in enumerate(dofs):
                        if j in fixed:
                            continue
                        K[BW + i - j, j] += H[i_loc, j_loc]
            corner = 0.0
        else:
            r[n] = f
            corner = 1.0
        bordered = _Bordered(K, col[:, None], row[None, :], np.array([[corner]]))
        return r, g, (bordered if tangent else None)

    def reactions(self, x: np.ndarray, lam: float) -> np.ndarray:
        """Support forces on the shell with the lip's force included (pole: index 0)."""
        n = self.problem.ndof
        q, f = x[:n], float(x[n])
        out = np.array(self.problem.reactions(q, lam), dtype=float)
        if self.active:
            cp = self.point(q)
            out[cp.dofs()] -= self.c_p * f * cp.gap_gradient()
        return out


@dataclass
class ContactState:
    """An equilibrium of the shell against the lip at load ``lam``.

    ``q`` the shell's dofs, ``force`` the lip's ring force per radian (dp_b R^2, >= 0),
    ``point`` the closest point of the mid-surface to the lip's centre (its ``s``),
    ``active`` whether they touch, ``switches`` the active-set changes it took, ``reach``
    the contact's normal distance (:attr:`ContactCap.reach`); :attr:`gap` is the face's
    distance from the lip.
    """

    q: np.ndarray
    lam: float
    force: float
    point: ContactPoint
    active: bool
    switches: int = 0
    reach: float = 0.0

    @property
    def x(self) -> np.ndarray:
        return np.append(self.q, self.force)

    @property
    def gap(self) -> float:
        return self.point.gap - self.reach

    @property
    def s(self) -> float:
        return self.point.s


def contact_equilibrium(
    problem,
    lip: Lip,
    q0: np.ndarray,
    lam: float,
    *,
    force0: float = 0.0,
    lam0: float | None = None,
    active: bool | None = None,
    s_guess: float | None = None,
    where: str = "lip contact",
    solve=None,
    offset: float = 0.0,
) -> ContactState:
    """The equilibrium of ``problem`` (a loaded cap) at load ``lam`` against the lip.

    Newton on the shell and the multiplier (:class:`ContactCap`) for an active set
    (``active``; default: active if the start's gap is not positive), checked after
    convergence and switched where it is violated (module docstring); at most three
    solves. ``(q0, force0)`` is an equilibrium at ``lam0`` if given: load steps carry it
    to ``lam`` (:func:`~skfsi.numerics.continuation.newton_to_load`), else one Newton
    solve; ``solve(contact_cap, x0, lam, where)`` replaces either. Raises
    :class:`~skfsi.checks.ConvergenceError` if Newton fails or the set cycles.
    ``offset``: the face's offset (:class:`ContactCap`; 0: the mid-surface touches).
    """
    start_lam = {"lam": lam0}  # after a switch the start is the last solve's, at lam
    if solve is None:

        def solve(cap, x0, lam, where):
            if start_lam["lam"] is None:
                return newton(cap, x0, lam, where=where)
            return newton_to_load(cap, x0, start_lam["lam"], lam, where=where)

    start = closest_point(problem, q0, lip, s_guess)
    reach = offset + lip.radius
    if active is None:
        active = start.gap - reach <= START_GAP or force0 > 0.0
    tried: list[bool] = []
    x0 = np.append(q0, force0 if active else 0.0)
    s = start.s
    for switches in range(3):
        tried.append(active)
        cap = ContactCap(problem, lip, active, s, offset)
        try:
            x = solve(cap, x0, lam, f"{where} ({'in contact' if active else 'apart'})")
        except ConvergenceError:
            # no equilibrium near the start with this set (e.g. apart, the shell would
            # pass through the lip): the other set, once
            if (not active) in tried:
                raise
            active = not active
            x0 = np.append(q0, force0 if active else 0.0)
            continue
        n = problem.ndof
        cp = cap.point(x[:n])
        force = float(x[n])
        scale = max(abs(force), abs(force0), 1.0)
        if active and force < -F_TOL * scale:
            nxt = False
        elif not active and cp.gap - reach < -G_TOL:
            nxt = True
        else:
            return ContactState(
                x[:n].copy(), lam, force if active else 0.0, cp, active, switches, reach
            )
        if nxt in tried:
            raise ConvergenceError(
                where,
                f"the contact's active set cycles at lam = {lam:.6g} (in contact the lip "
                f"pulls, f = {force:.3g}; apart the shell penetrates it): an equilibrium "
                "at the switch itself",
                lam,
            )
        active = nxt
        x0 = x.copy()
        x0[n] = 0.0
        s = cp.s
        start_lam["lam"] = lam
    raise ConvergenceError(where, "the active set did not settle in 3 solves", lam)
