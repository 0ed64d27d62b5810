"""The designed valve's loop: the seal, S, the lift-off and the reset (or, without the
loop, the shell's own reset under uniform pressure)."""

from __future__ import annotations

from .. import theory
from ..coupling.valve import predict_loop
from ..scene import Scene
from ..shell import CapModel
from ..shell.reset import shell_reset
from .evaluate import _quiet, _valve_scene
from .spec import DesignSpec


def _loop(spec: DesignSpec, shell: tuple[float, float, float], options):
    """The valve's loop of the design (:func:`~skfsi.coupling.valve.predict_loop` on its
    valve scene at the confirming level, the seat ``spec.contact``, ``spec.lip``), or
    None (level 1, or ``reset_level`` 1)."""
    if spec.level < 2 or spec.reset_level == 1:
        return None
    valve = _valve_scene(spec, *shell)
    return _quiet(predict_loop, valve, spec.level, options, contact=spec.contact, lip=spec.lip)[0]


def _reset(spec: DesignSpec, scene: Scene, head, loop) -> dict:
    """The seal, the lift-off, S and the reset of the designed valve: from its loop
    (``loop``: a :class:`~skfsi.coupling.valve.LoopResult`), or without it the shell's
    own reset (level 1, :func:`shell_reset`) and no seal keys."""
    model = CapModel.from_shell(scene.shell)
    rs = shell_reset(model)
    reset_q1 = (
        -abs(scene.scales.Q_ml_min(rs.lam_min * theory.level1_umax_per_lam(scene)))
        if rs.stays_inverted
        else None
    )
    out = {
        "_bistable": rs.stays_inverted,
        "reset_stability": rs.stable_before,
        "reset_Q_level1_ml_min": reset_q1,
        "w_inverted_zero_over_R": rs.w_inverted_zero,
    }
    if loop is None:
        why = "level 1: no valve" if spec.level == 1 else "reset_level = 1 asked for"
        return {
            **out,
            "seals": None,
            "seal_force_N": None,
            "seal_mode": None,
            "lift_Q_ml_min": None,
            "seal_margin": None,
            "S_bar": None,
            "S_Pa_per_m": None,
            "stays_inverted": rs.stays_inverted,
            "reset_Q_ml_min": reset_q1,
            "reset_level": 1,
            "reset_w_over_R": rs.w_min,
            "loop_snap_Q_ml_min": None,
            "loop_flow_solves": 0,
            "loop_notes": [],
            "reset_note": f"the shell's own reset under uniform pressure ({why}; the loop not run)",
            "hysteresis_ml_min": head.Q_cr_ml_min - reset_q1 if reset_q1 is not None else None,
        }
    seals = bool(loop.seal_force_snap_N is not None and loop.seal_force_snap_N > 0.0)
    lift = loop.lift_Q_ml_min if seals else None
    reset = loop.reset_Q_ml_min
    # unknown where the loop did not find the reset (its note says why)
    inverted = None if reset is None else bool(reset < 0.0)
    return {
        **out,
        "seals": seals,
        "seal_force_N": loop.seal_force_snap_N if seals else None,
        "seal_mode": loop.seal_mode if seals else None,
        "lift_Q_ml_min": lift,
        "seal_margin": None if lift is None else 1.0 - lift / head.Q_cr_ml_min,
        "S_bar": loop.S_bar if seals else None,
        "S_Pa_per_m": loop.S_Pa_per_m if seals else None,
        "stays_inverted": inverted,
        "reset_Q_ml_min": reset,
        "reset_level": loop.level,
        "reset_w_over_R": loop.w_reset_over_R,
        "loop_snap_Q_ml_min": loop.snap_Q_ml_min,
        "loop_flow_solves": loop.flow_solves,
        "loop_notes": list(loop.notes),
        "reset_note": f"the valve's loop at level {loop.level} (skfsi loop, contact "
        f"{loop.contact}, lip wall {loop.lip_mm:g} mm): the minimum of the flow rate along "
        "the inverted branch in the valve",
        "hysteresis_ml_min": None if reset is None else head.Q_cr_ml_min - reset,
    }
