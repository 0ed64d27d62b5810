r"""The valve engineer's inverse problem: the shell whose valve closes at a given flow rate.

Given the channel (``Rc``), the material (``E``, ``nu``), the fluid (``mu``, ``rho``),
the valve's inner tube (``xi``) and a target flow rate ``Q``, :func:`design_valve` finds
a pole-held spherical cap that closes the valve at ``Q`` — snaps onto the inner tube's
lip, in the valve, at the level the hierarchy trusts — and seals it there, while it stays
bistable (``theta / sqrt(h/R)`` above the measured threshold of
:func:`skfsi.limits.bistability_threshold`), thin (``h/R <= THIN_SHELL_LIMIT = 0.05``)
and in the Stokes regime (``Re <= 2``); it reports its margins, its sensitivities, and
from the valve's own loop the seal, the pressure jump ``S``, the lift-off and the reset.

Unknowns and defaults
---------------------
A shell has three lengths, ``R``, ``h``, ``theta``; a flow rate fixes one combination.
Exactly one of them is solved for, the others are given or take these defaults:

* ``delta = R sin(theta) / Rc``, the rim's radius, is a design variable: a rim on the
  lip's radius (delta = xi) is held by no frictionless lip (the snapped cap slips into
  the inner tube, ``docs/guide/valve.md``), so the designer starts at
  ``xi +`` :data:`~skfsi.limits.DESIGN_OVERLAP` and widens the overlap by that step until
  the valve's loop seals (below); a given delta must be at least xi;
* ``xi`` defaults to :data:`~skfsi.limits.DESIGN_XI` = 0.76 (the paper's valve), the lip
  to the mirror image of the undeformed cap's circle of radius Ri, ``L = VALVE_L`` Rc;
* ``theta`` defaults to :data:`~skfsi.limits.DESIGN_THETA_DEG` = 35 deg;
* the free parameter is ``h`` unless ``h`` is given; then ``theta`` (at the given
  ``R``, or at the designer's delta); with ``h`` and ``theta`` given, ``R``. Fixing all
  three leaves nothing to design (``skfsi snap`` evaluates a given shell).

Search, confirm, seal
---------------------
1. Level 1 (the shell under the rigid disk's uniform FE pressure, milliseconds) on a
   grid of the free parameter across its admissible range (thin, bistable, delta in
   :data:`~skfsi.limits.DESIGN_DELTA_RANGE`, theta in
   :data:`~skfsi.limits.DESIGN_THETA_RANGE_DEG`, ``h/R >=``
   :data:`~skfsi.limits.DESIGN_H_OVER_R_MIN`) brackets the target; Illinois in
   ``(ln p, ln Q)`` (:func:`skfsi.numerics.bracketed_root`) solves it to 1e-5. No
   crossing: the target is infeasible and the error names the binding constraint.
2. The confirming level — 3 (coupled, pressure and shear: the hierarchy's prediction)
   by default, or with ``within`` the cheapest of 2, 3 within it of level 3
   (:func:`skfsi.coupling.cheapest_level`), or ``level`` — in the valve (the inner tube
   in the flow; ``in_valve=False``, and level 1, the open channel) corrects it: secant
   steps in ``(ln p, ln Q_cr)`` (:func:`skfsi.numerics.secant`) whose first slope is
   level 1's, until ``Q_cr`` is within :data:`~skfsi.limits.DESIGN_RTOL` (0.5 %) of the
   target, at most :data:`~skfsi.limits.DESIGN_EVALUATIONS_MAX` evaluations; a result
   beyond :data:`~skfsi.limits.DESIGN_ACCEPT` (5 %) is an error, never a silent answer.
3. The valve's loop on the design (:func:`skfsi.coupling.valve.predict_loop` at the
   confirming level, the seat ``contact``, ``lip``): the sealed state at the snap, its
   seal force and S, the lift-off, the reset (the minimum of the flow rate along the
   inverted branch in the valve, under reverse flow), the hysteresis. A loop without a
   sealed state at the snap is not a design: the next overlap is tried, and where none
   is left (or delta is given or decided by a fixed R and theta) the design is refused
   with the loop's reason (the friction or the overlap that would seal it).

``Q_cr_ml_min`` is the valve's closing flow rate; ``open_channel_Q_cr_ml_min`` the same
shell's threshold without the inner tube at the confirming level, and level 0's and 1's
(which have no tube) are the open channel's too. The sensitivities ``d ln Q_cr / d ln
x`` are level-1 central differences (2 %) for h, R, theta and Rc, the others held; those
to E (+1) and mu (-1) are exact (dp_b is linear in E, the Stokes traction in mu Umax);
the 3 % error in h is level 1's ratio applied to the confirmed ``Q_cr``. The shell's own
reset (:func:`shell_reset`: its inverted branch under uniform pressure, followed by
displacement control from the zero-load state; level 1's reverse flow is ``lam_r`` times
its flow per unit ``lam``) guides the loop's and is reported as
``reset_Q_level1_ml_min``; with ``reset_level = 1`` it is the reset, and the loop is not
run (the seal keys null, said in a warning).
"""

from ..shell.reset import ShellReset, shell_reset
from .designer import design_valve
from .result import Design
from .spec import DesignSpec, stokes_flow_limit

__all__ = [
    "DesignSpec",
    "Design",
    "ShellReset",
    "design_valve",
    "shell_reset",
    "stokes_flow_limit",
]
