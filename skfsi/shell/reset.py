"""The reset of a bistable cap: the load minimum of its inverted branch.

The snapped cap sits on the inverted branch, which crosses ``lam = 0`` at the inverted
equilibrium (stable for a bistable cap). Under a reversed load (``lam < 0``) the rim
moves back, the load reaches a minimum and the cap snaps back: :func:`shell_reset`
finds it for a shell problem (a uniform pressure, or any loaded cap); the coupled
versions (the open channel, the valve) follow the same sheet with the flow
(:func:`skfsi.coupling.coupled_minimum`, :mod:`skfsi.coupling.valve`), guided by it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..checks import ConvergenceError
from ..numerics.continuation import displacement_control, limit_points, min_eigenvalue
from .snapping import is_bistable, past_fold

__all__ = ["ShellReset", "shell_reset", "RESET_ARC_STEPS"]

#: Most arc-length steps along the inverted branch when a fold in w interrupts the
#: displacement control towards the reset.
RESET_ARC_STEPS = 1500


@dataclass(frozen=True)
class ShellReset:
    """The cap's inverted branch under a reversed load (dimensionless, lam in dp_b).

    ``w_inverted_zero``: the rim displacement / R of the inverted equilibrium at zero
    load, where the inverted branch crosses lam = 0 (None if there is none: the cap is
    not bistable); ``lam_min``/``w_min``/``state_min``: the first load minimum along
    the branch from there with w falling (the reverse load that snaps the inverted cap
    back); ``stable_before``: the smallest eigenvalue of the load-controlled tangent
    at the last path point before the minimum (positive: the branch is the stable one);
    ``path``: the followed states; ``segment``: those from the zero-load state to just
    past the minimum (one sheet of the path: no fold in w).
    """

    lam_min: float
    w_min: float
    state_min: object
    w_inverted_zero: float | None
    stable_before: float
    path: object
    segment: list = field(repr=False)

    @property
    def stays_inverted(self) -> bool:
        return self.w_inverted_zero is not None and self.lam_min < 0.0


def shell_reset(model) -> ShellReset:
    """The reset of a bistable cap: the load minimum of its inverted branch.

    The snapped cap sits on the inverted branch. It starts at the inverted equilibrium
    at zero load (:func:`skfsi.shell.is_bistable`: the relaxed mirror image, stable);
    under a reversed load (lam < 0) the rim moves back (w falls) and the load reaches
    a minimum, where the branch loses its stability and the cap snaps back. That
    branch is followed by displacement control from the zero-load state towards
    smaller w (arc length takes over at a fold in w) until the load rises again, and
    the minimum is refined (:func:`~skfsi.shell.limit_points`).

    Why not continue the snapping path past its maximum: for the designer's default
    shell (theta = 35 deg, h/R = 0.0133) that path, followed by arc length, falls
    through zero at an unstable zero-load state (w/R = 0.255), has a minimum of
    dp / dp_b = -0.0828 at w/R = 0.147 on an unstable sheet (a negative eigenvalue on
    both sides) and comes back through zero at a wavy unstable shape (w/R = 0.115); it
    never reaches the stable inverted equilibrium (w/R = 0.347), whose branch has its
    minimum at -0.0881, w/R = 0.176, with the eigenvalue crossing zero there.
    """
    bistable, inv = is_bistable(model)
    if not bistable or inv is None:
        return ShellReset(math.inf, math.nan, None, None, math.nan, None, [])

    def past_minimum(states) -> bool:
        low = min(s.lam for s in states)
        return low < states[0].lam and states[-1].lam > low + 1e-3 * abs(low)

    path, _ = displacement_control(model, 0.0, 30, start=inv, stop=past_minimum)
    if not past_minimum(path.states):
        path = past_fold(
            model, path, -1.0, lambda st: past_minimum(path.states + [st]), RESET_ARC_STEPS
        )
    mins = [(i, st) for i, st in limit_points(model, path, -1.0) if st.method == "minimum"]
    if not mins:
        end = path.states[-1]
        raise ConvergenceError(
            "reset",
            f"no load minimum on the inverted branch from w/R = {inv.w:.4g} down to "
            f"w/R = {end.w:.4g} ({len(path.states)} path points)",
            end.lam,
        )
    i_min, st_min = mins[0]
    before = path.states[max(i_min - 1, 0)]
    return ShellReset(
        lam_min=float(st_min.lam),
        w_min=float(st_min.w),
        state_min=st_min,
        w_inverted_zero=float(inv.w),
        stable_before=float(min_eigenvalue(model, before.q, before.lam)),
        path=path,
        segment=path.states[: i_min + 2],
    )
