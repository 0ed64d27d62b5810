r"""The valve as one coupled system: open, snapped onto the lip, lifted off, reset.

A pole-held cap sits upstream of the lip of a coaxial inner tube
(:class:`~skfsi.flow.FlowDomain` of a scene with an :class:`~skfsi.InnerTube`). Its
quasi-static states under a flow rate ``Q`` (all Stokes: the traction of a shape is
``Q`` times that of the unit flow, and reversing the flow reverses it):

* **open** — the cap on its original branch, the flow through the annulus and, past
  the rim and through the window between rim and lip, the inner tube
  (:class:`~skfsi.coupling.CoupledCap` on the valve's domain). Its threshold
  (:func:`~skfsi.coupling.coupled_threshold`) is the snap, or the rim reaches the lip
  first (``rim_reaches_lip``);
* **sealed** — the snapped cap rests on the lip: a unilateral frictionless contact of
  the shell with the rigid lip ring (:mod:`skfsi.shell.contact`: the closest point
  slides along the face, a Lagrange multiplier, the ring force ``f >= 0``), coupled
  with the flow in the annulus only; the closed tube's fluid is at rest at the outlet's
  pressure and is not meshed (the mesher's T-junction: the cap up to the lip and the
  tube one wall, the cap beyond the lip a flap in the annulus). :class:`SealedCap`;
* **lifted** — the inverted cap off the lip: the open domain again, on the inverted
  branch. As ``Q`` falls, the seal force of the sealed branch reaches zero at the
  *lift-off*, found by a secant in ``Q`` on the (bilateral) contact force. Below it the
  window between the cap's face and the lip opens (:class:`LiftedCap`: the flow sees
  the face there, meshed down to a gap of ``WINDOW_GAP_MIN``) and the valve leaks: the
  branch is followed from the lift-off's window, closed to a leak of
  :data:`LEAK_RTOL` of the flow, down to the reset;
* **reset** — under a reversed flow the inverted cap moves back until the load passes
  a minimum along that branch (:func:`~skfsi.coupling.coupled_minimum` on the valve's
  domain, the inner tube included), where it snaps back onto its original branch.

:func:`valve_loop` follows the whole loop (:mod:`skfsi.design`'s reset is
:func:`~skfsi.coupling.coupled_minimum` on the valve's domain). Pressures: ``dp_total``
from the inlet to the outlet (across the whole valve), ``dp_inner`` the pressure drop
along the coaxial section, measured as the mean pressure over the annulus at
:data:`SENSOR_OFFSET` downstream of the lip less the outlet's, both relative to the
outlet. After the snap that is the annulus's drop (the paper's ``dp_a``); before it the
annulus's pressure there is above the inner tube's by the window's drop (rigid Fig. 1c
cap, 0.3 Rc past the lip: 222.1 against 181.9 mu Umax / Rc, ``valve_rigid.csv``), so
it is not the paper's ``dp_b``, which its sensor read in the inner tube.

The parts, one module each, their names re-exported here: the seat and the sealed state
(:mod:`~skfsi.coupling.sealed`), the valve's flow measures and the lifted window
(:mod:`~skfsi.coupling.valve_flow`), the loop's stages (:mod:`~skfsi.coupling.loop`);
here the scene's loop in SI (:func:`predict_loop`, :class:`LoopResult`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..limits import flow_delta
from ..result import Result, quantity
from ..scene import Scene
from ..shell.model import CapModel
from .coupled import CouplingOptions
from .levels import coupled_setup
from .loop import (
    LEAK_RTOL,
    LIFT_MIN,
    LIFT_TOL,
    OVERSHOOT,
    SEALED_DOWN,
    WINDOW_STEPS,
    LoopPoint,
    ValveLoop,
    valve_loop,
)
from .sealed import (
    CONTACTS,
    SealedCap,
    SealedState,
    contact_offset,
    lip_of,
    seal_force_newtons,
)
from .valve_flow import SENSOR_OFFSET, LiftedCap, tube_share, valve_pressures

__all__ = [
    "CONTACTS",
    "LEAK_RTOL",
    "LIFT_MIN",
    "LIFT_TOL",
    "OVERSHOOT",
    "SEALED_DOWN",
    "SENSOR_OFFSET",
    "WINDOW_STEPS",
    "LiftedCap",
    "SealedState",
    "tube_share",
    "SealedCap",
    "valve_pressures",
    "lip_of",
    "contact_offset",
    "seal_force_newtons",
    "LoopPoint",
    "ValveLoop",
    "valve_loop",
    "LoopResult",
    "predict_loop",
]



@dataclass(frozen=True, eq=False)
class LoopResult(Result):
    """The valve's pressure-flow loop of a scene (SI), from :func:`predict_loop`.

    Per state, in the loop's order (arrays): ``Q_ml_min`` the flow rate (negative:
    reversed), ``branch`` (``open``, ``sealed``, ``lifted``, ``reset``: see
    :mod:`skfsi.coupling.valve`), ``w_over_R`` the rim displacement / R,
    ``dp_inner_Pa`` the pressure drop along the coaxial section (the annulus at the
    sensor plane less the outlet), ``dp_total_Pa`` across the whole valve (inlet less
    outlet), ``seal_force_N`` the lip's ring force on the cap, ``leak_ml_min`` the flow
    through the window between cap and lip into the inner tube (:func:`tube_share`
    times the flow rate: the leak of the lifted cap; 0 sealed).

    Scalars: ``snap_Q_ml_min`` (the snap, or where the valve closes if
    ``rim_reaches_lip``), ``lift_Q_ml_min`` (the seal opens; None if it never seals),
    ``reset_Q_ml_min`` (the reverse flow that snaps the cap back; None if not found),
    ``S_Pa_per_m`` and ``S_bar`` (the jump of ``dp_total`` at the snap over the tube's
    length ``L``, and over ``mu Umax / Rc^2``), ``w_snap_over_R``, ``w_reset_over_R``,
    ``level``, ``flow_solves``, ``seconds``, ``notes``; the seat: ``contact`` (face or
    mid-surface), ``lip_mm`` (the lip's wall thickness, its edge a full round),
    ``seal_force_snap_N`` (the seal force at the snap; None: no sealed state there) and
    ``seal_mode`` (where the sealed cap touches at the snap: ``face``, ``pin`` the rim on
    a sharp lip, ``round`` the rim on the round edge).
    """

    Q_ml_min: np.ndarray = quantity(
        "mL/min", "per state, in the loop's order: the flow rate (array)"
    )
    branch: tuple[str, ...] = quantity(
        "", "per state: open, sealed (on the lip), lifted (inverted, off it), reset"
    )
    w_over_R: np.ndarray = quantity("", "per state: rim displacement / R")
    dp_inner_Pa: np.ndarray = quantity(
        "Pa",
        "per state: the annulus's mean pressure 0.25 Rc past the lip less the outlet's "
        "(once sealed, the pressure drop along the coaxial section)",
    )
    dp_total_Pa: np.ndarray = quantity(
        "Pa", "per state: pressure drop across the whole valve, inlet to outlet"
    )
    seal_force_N: np.ndarray = quantity("N", "per state: the lip's ring force on the cap")
    snap_Q_ml_min: float = quantity(
        "mL/min", "the open valve snaps onto the lip (or closes, see next)"
    )
    lift_Q_ml_min: float | None = quantity(
        "mL/min", "falling flow rate at which the seal force reaches zero"
    )
    reset_Q_ml_min: float | None = quantity(
        "mL/min", "reverse flow (negative) at which the cap snaps back"
    )
    rim_reaches_lip: bool = quantity(
        "", "the shell reaches the lip before snapping: closes unsnapped"
    )
    S_Pa_per_m: float | None = quantity(
        "Pa/m",
        "jump of the whole valve's pressure drop at the snap per tube length (null: no "
        "sealed state at the snap)",
    )
    S_bar: float | None = quantity(
        "", "S / (mu Umax / Rc^2), the deformable valve (two-way coupled FE; null: unsealed)"
    )
    w_snap_over_R: float = quantity("", "rim displacement / R at the snap")
    w_reset_over_R: float | None = quantity(
        "", "rim displacement / R of the inverted cap at the reset"
    )
    level: int = quantity(
        "", "2 (coupled, pressure) or 3 (coupled, pressure and shear; --level)"
    )
    flow_solves: int = quantity("", "Stokes solves of the whole loop")
    seconds: float = quantity("s", "time of the computation")
    notes: tuple[str, ...] = quantity(
        "", "what the quasi-static model could not follow, and why", default=()
    )
    leak_ml_min: np.ndarray | None = quantity(
        "mL/min",
        "per state: the flow through the window between cap and lip into the inner tube "
        "(the lifted cap's leak; 0 sealed)",
        default=None,
    )
    contact: str = quantity(
        "",
        "the shell's contact with the lip: face (default) or mid-surface (--contact)",
        default="face",
    )
    lip_mm: float = quantity(
        "mm",
        "the lip's wall thickness, centred on Ri, its edge a full round (--lip-mm)",
        default=0.0,
    )
    seal_force_snap_N: float | None = quantity(
        "N", "the lip's ring force on the sealed cap at the snap (null: no seal)", default=None
    )
    seal_mode: str | None = quantity(
        "",
        "where the sealed cap touches the lip at the snap: face, pin (its rim on a sharp "
        "lip) or round (its rim on the lip's round edge); null: no seal",
        default=None,
    )


def _check_loop(scene, level, contact: str, lip: float) -> None:
    """Refuse, naming the parameter, what :func:`predict_loop` cannot follow."""

    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a skfsi.Scene, got {type(scene).__name__}")
    if scene.inner_tube is None:
        raise ValueError("the valve's loop needs an inner tube (xi; --xi on the command line)")
    if isinstance(level, bool) or level not in (2, 3):
        raise ValueError(f"level = {level!r} is not one of (2, 3)")
    if contact not in CONTACTS:
        raise ValueError(f"contact = {contact!r} is not one of {CONTACTS}")
    Ri = scene.inner_tube.Ri
    if not (math.isfinite(lip) and 0.0 <= lip < min(Ri, 2.0 * (scene.channel.Rc - Ri))):
        raise ValueError(
            f"lip = {lip / 1e-3:g} mm is outside the allowed range [0, "
            f"{min(Ri, 2.0 * (scene.channel.Rc - Ri)) / 1e-3:.6g}) mm (the wall, centred on "
            "Ri, inside the channel)"
        )
    flow_delta(scene.delta)


def predict_loop(
    scene,
    level: int = 3,
    options: CouplingOptions | None = None,
    progress=None,
    contact: str = "face",
    lip: float = 0.0,
):
    """The valve's quasi-static loop of ``scene`` (it needs an inner tube) at level 2 or 3.

    See :func:`valve_loop`; the flow mesh is ``options.mesh`` (default graded);
    ``contact`` the shell's contact with the lip (:data:`CONTACTS`: its face, default, or
    its mid-surface), ``lip`` the lip's wall thickness (m; 0: sharp), centred on ``r = Ri``
    (the flow's zero-thickness tube is its mid-plane, and the flow does not see it), its
    edge a full round of radius ``lip / 2`` whose upstream-most point is the lip.
    Returns a :class:`LoopResult`.
    """
    _check_loop(scene, level, contact, lip)
    opts, domain = coupled_setup(scene, level, options)
    sh, S = scene.shell, scene.scales
    model = CapModel.from_shell(sh)
    L = scene.inner_tube.length / scene.channel.Rc
    wall = lip
    rho = 0.5 * wall / scene.channel.Rc
    loop = valve_loop(model, S.R_over_Rc, opts, domain, L, progress, contact, rho)
    pts = loop.points
    umax = np.array([S.umax_from_lam(p.lam) for p in pts])
    stress = scene.fluid.mu * umax / scene.channel.Rc
    umax_snap = S.umax_from_lam(loop.snap)
    sealed = loop.S_bar is not None

    def q(lam):
        return None if lam is None else S.Q_ml_min(S.umax_from_lam(lam))

    return LoopResult(
        Q_ml_min=np.array([S.Q_ml_min(u) for u in umax]),
        branch=tuple(p.branch for p in pts),
        w_over_R=np.array([p.w for p in pts]),
        dp_inner_Pa=np.array([p.dp_inner for p in pts]) * stress,
        dp_total_Pa=np.array([p.dp_total for p in pts]) * stress,
        seal_force_N=np.array([seal_force_newtons(p.force, sh.dp_b, sh.R) for p in pts]),
        leak_ml_min=np.array(
            [p.tube_share * S.Q_ml_min(u) for p, u in zip(pts, umax, strict=True)]
        ),
        snap_Q_ml_min=q(loop.snap),
        lift_Q_ml_min=q(loop.lift),
        reset_Q_ml_min=q(loop.reset),
        rim_reaches_lip=loop.rim_reaches_lip,
        # no sealed state at the snap: no jump (null, not NaN: nothing to warn about)
        S_Pa_per_m=(
            loop.S_bar * scene.fluid.mu * umax_snap / scene.channel.Rc**2 if sealed else None
        ),
        S_bar=loop.S_bar if sealed else None,
        w_snap_over_R=loop.w_snap,
        w_reset_over_R=loop.w_reset,
        level=level,
        flow_solves=loop.flow_solves,
        seconds=loop.seconds,
        notes=tuple(loop.notes),
        contact=contact,
        lip_mm=wall / 1e-3,
        seal_force_snap_N=None
        if loop.seal_snap is None
        else seal_force_newtons(loop.seal_snap, sh.dp_b, sh.R),
        seal_mode=loop.seal_mode,
    )
