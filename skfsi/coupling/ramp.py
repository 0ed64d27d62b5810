"""The paper's protocol for the threshold: a flow-rate ramp under load control, the snap
detected, the threshold bisected (:func:`ramp_threshold`; the path-following threshold,
:func:`~skfsi.coupling.coupled_threshold`, needs no ramp).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..checks import positive
from ..flow import FlowDomain
from ..numerics.march import march
from ..numerics.roots import Sample, Tolerance, bracketed_root
from ..shell.model import CapModel
from .problem import CoupledCap, CoupledState, CouplingError, CouplingOptions

__all__ = ["RampResult", "ramp_threshold"]


@dataclass
class RampResult:
    """The paper's protocol: the threshold bracketed by a flow-rate ramp and bisection.

    ``lam_stable`` is the largest speed at which a coupled equilibrium near the unloaded
    shape was found, ``lam_snapped`` the smallest at which none was (the shell snaps);
    ``overshoot`` is the first ramp level past the threshold, which a ramp without
    bisection would report.
    """

    lam_stable: float
    lam_snapped: float
    overshoot: float
    w_stable: float
    flow_solves: int
    seconds: float
    log: list[tuple[float, str, int, float]]


def ramp_threshold(
    model: CapModel,
    R_over_Rc: float,
    lam_step: float,
    bisections: int = 6,
    options: CouplingOptions | None = None,
    domain: FlowDomain | None = None,
) -> RampResult:
    """Snapping threshold by the paper's protocol: ramp the flow, detect the snap, bisect.

    The flow speed ``lam`` rises by ``lam_step`` from zero; at each level the coupled
    equilibrium is converged from the last stable one (load control). The first level
    without a nearby equilibrium — Newton fails, the fixed point diverges, or the rim
    jumps by more than a quarter of its travel to full inversion — has snapped; the
    threshold is then bisected ``bisections`` times between it and the last stable
    level. ``log`` records ``(lam, "stable" | "snapped", passes, w)`` (w NaN where the
    coupled iteration failed).
    """
    lam_step = positive("lam_step", lam_step)
    t0 = time.perf_counter()
    options = options or CouplingOptions(acceleration="aitken", omega=0.5)
    problem = CoupledCap(model, R_over_Rc, options, domain)
    jump = 0.25 * 2.0 * (1.0 - math.cos(model.theta))
    q = np.zeros(model.ndof)
    stable = CoupledState(0.0, 0.0, q, problem.unit_traction(q, 0.0), 0)
    log: list[tuple[float, str, int, float]] = []

    def attempt(lam: float) -> CoupledState | None:
        try:
            st = problem.solve_at_load(lam, stable.q, stable.traction, stable.lam)
        except CouplingError as exc:
            log.append((lam, "snapped", len(exc.history), math.nan))
            return None
        if abs(st.w - stable.w) > jump:
            log.append((lam, "snapped", st.iterations, st.w))
            return None
        log.append((lam, "stable", st.iterations, st.w))
        return st

    def level(lam: float, near: Sample | None = None):
        nonlocal stable
        st = attempt(lam)
        if st is not None:
            stable = st
        return (1.0 if st is not None else -1.0), st

    rest = stable
    ramp = march(  # from the unloaded shell (lam = 0), so that the first level may snap
        lambda lam, prev: rest if lam == 0.0 else level(lam)[1],
        lam_step * np.arange(0, 101),
        {"snapped": lambda st: 1.0 if st is not None else -1.0},
    )
    snapped = ramp.first("snapped")
    if snapped is None:
        raise CouplingError("flow-rate ramp", "no snap within 100 ramp steps", ramp.x[-1])
    overshoot = snapped.b.x
    # the paper bisects a fixed number of times: a bracket of lam_step / 2^bisections
    root = bracketed_root(
        level,
        Sample(snapped.a.x, 1.0, stable),
        Sample(overshoot, -1.0),
        Tolerance(xtol=1.5 * (overshoot - snapped.a.x) / 2.0**bisections),
        method="bisect",
        where="flow-rate ramp",
    )
    lo, hi = root.bracket[0].x, root.bracket[1].x
    return RampResult(
        lo, hi, overshoot, stable.w, problem.flow_solves, time.perf_counter() - t0, log
    )
