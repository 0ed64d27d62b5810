"""What a design reports besides its threshold: the other levels, the sensitivities, the
margins from its constraints and the warnings."""

from __future__ import annotations

import math
from dataclasses import replace

from ..limits import (
    DESIGN_ACCEPT,
    DESIGN_DELTA_RANGE,
    HARMONIC_MODES,
    STOKES_RE_LIMIT,
    THIN_SHELL_LIMIT,
    VALVE_L,
    bistability_threshold,
)
from ..scales import reynolds
from ..scene import Scene
from .evaluate import _q_level
from .spec import BISTABILITY_MARGIN_MIN, H_ERROR, SENSITIVITY_STEP, DesignSpec


def _other_levels(spec: DesignSpec, shell: tuple[float, float, float], th, options):
    """The design at the other levels: its level-0 Q_cr (mL/min) and level-1 threshold
    (the open channel: they have no tube), its threshold at the confirming level in the
    open channel and in the valve (None at level 1), its level-3 Q_cr in the valve
    (mL/min; None for a level-1 design) and the threshold whose path the harmonic check
    followed (level 3 in the valve, or the level-1 design's own)."""
    q0 = _q_level(spec, *shell, 0).Q_cr_ml_min
    th1 = _q_level(spec, *shell, 1)
    if spec.level == 1:
        return q0, th1, th, None, None, th
    if spec.in_valve:
        th_valve = th
        th_open = _q_level(spec, *shell, spec.level, options)
    else:
        th_open = th
        th_valve = _q_level(spec, *shell, spec.level, options, valve=True)
    if spec.level == 3:
        th_h = th_valve if th_valve.modes_scanned else th
        if not th_valve.modes_scanned:
            th_h = _q_level(spec, *shell, 3, options, HARMONIC_MODES, True)
    else:
        th_h = _q_level(spec, *shell, 3, options, HARMONIC_MODES, True)
    return q0, th1, th_open, th_valve, th_h.Q_cr_ml_min, th_h


def _sensitivities(spec: DesignSpec, shell: tuple[float, float, float], th, th1):
    """``d ln Q_cr / d ln x`` (level-1 central differences for R, theta, Rc, for h from
    the thresholds with h 3 % thicker and thinner that are reported anyway; exact for E,
    mu, rho) and the confirmed Q_cr (mL/min) with h 3 % thicker and thinner."""
    R, h, theta = shell

    def lnq1(**change) -> float:
        sp = spec
        args = {"R": R, "h": h, "theta": theta}
        if "Rc" in change:
            sp = replace(spec, Rc=change.pop("Rc"))
        args.update(change)
        return math.log(_q_level(sp, args["R"], args["h"], args["theta"], 1).Q_cr)

    ln1 = math.log(th1.Q_cr)
    up, down = lnq1(h=h * (1 + H_ERROR)), lnq1(h=h * (1 - H_ERROR))
    # the 3 % step: its truncation error (the cube of the step) is below 1e-4 here
    sens = {"h": (up - down) / (math.log1p(H_ERROR) - math.log1p(-H_ERROR))}
    eps = math.log1p(SENSITIVITY_STEP)
    for key, value in (("R", R), ("theta", theta), ("Rc", spec.Rc)):
        hi = lnq1(**{key: value * (1 + SENSITIVITY_STEP)})
        lo = lnq1(**{key: value / (1 + SENSITIVITY_STEP)})
        sens[key] = (hi - lo) / (2.0 * eps)
    # exact: dp_b and hence the threshold's flow speed are linear in E; Stokes' traction
    # is linear in mu Umax, so Umax_cr ~ 1/mu; rho does not enter at Re = 0
    sens.update(E=1.0, mu=-1.0, rho=0.0)
    h_plus = th.Q_cr_ml_min * math.exp(up - ln1)
    h_minus = th.Q_cr_ml_min * math.exp(down - ln1)
    return sens, h_plus, h_minus


def _margins(spec: DesignSpec, scene: Scene, th) -> dict:
    """The design's distances from its constraints: thin, Stokes at Q_cr, bistable, within
    the flow models' confinement (each ``> 0``: met)."""
    sh = scene.shell
    hr = sh.h_over_R
    thr = bistability_threshold(spec.nu)
    Re = reynolds(spec.rho, th.Umax_cr, spec.Rc, spec.mu)
    delta = scene.delta
    return {
        "h_over_R": hr,
        "h_over_R_max": THIN_SHELL_LIMIT,
        "thin_margin": 1.0 - hr / THIN_SHELL_LIMIT,
        "Re": Re,
        "Re_max": STOKES_RE_LIMIT,
        "Re_margin": 1.0 - Re / STOKES_RE_LIMIT,
        "bistability": sh.bistability,
        "bistability_min": thr,
        "bistability_margin": sh.bistability / thr - 1.0,
        "delta_max": DESIGN_DELTA_RANGE[1],
        "delta_margin": 1.0 - delta / DESIGN_DELTA_RANGE[1],
    }


def _design_warnings(spec: DesignSpec, values: dict) -> list[str]:
    """What the design's numbers warn about: not bistable in the shell model's check,
    level 3 or the valve's threshold off the target, a non-axisymmetric mode first, a
    bistability margin an error in h may take, a loop not run."""
    said = []
    q3 = values["Q_cr_level3_ml_min"]
    if not values["bistable"]:
        said.append("the designed shell is not bistable in the shell model's own check")
    if q3 is not None and spec.level < 3 and abs(q3 / spec.Q_ml_min - 1.0) > DESIGN_ACCEPT:
        said.append(
            f"level 3 (the viscous shear included: the hierarchy's prediction) closes this "
            f"valve at {q3:.4g} mL/min, {100.0 * (q3 / spec.Q_ml_min - 1.0):+.0f} % off the "
            "target; --level 3 (the default) designs on it"
        )
    q_valve = values["Q_cr_valve_ml_min"]
    if (
        not spec.in_valve
        and q_valve is not None
        and abs(q_valve / spec.Q_ml_min - 1.0) > DESIGN_ACCEPT
    ):
        said.append(
            f"in the valve (the inner tube xi = {spec.xi:.4g}, its lip at the mirror image of "
            f"the undeformed cap's circle of radius Ri, L = {VALVE_L:g} Rc) this shell closes "
            f"at {q_valve:.4g} mL/min (level {spec.level}), "
            f"{100.0 * (q_valve / spec.Q_ml_min - 1.0):+.0f} % off the open channel's target: "
            "the flow into the inner tube through the window between rim and lip loads the "
            "cap (validation/valve_threshold.py); --in-valve (the default) designs on it"
        )
    said += _asymmetric_warnings(spec, values)
    if abs(values["Q_cr_rel_error"]) > spec.rtol:
        ns = sorted({r["snap_n"] for r in values["confirm_history"] if r.get("snap_n")})
        why = (
            f"along the real path the snap's wave number changes between the evaluations "
            f"(n = {', '.join(map(str, ns))}): the threshold jumps where it does, and the "
            "target may lie in the jump"
            if len(ns) > 1
            else "the correction did not converge to it"
        )
        said.append(
            f"the design's threshold {values['Q_cr_ml_min']:.4g} mL/min is "
            f"{values['Q_cr_rel_error']:+.1%} off the target, beyond rtol = {spec.rtol:g} "
            f"(within the {DESIGN_ACCEPT:.0%} accepted): {why}; confirm_history lists them"
        )
    if values["bistable"] and values["bistability_margin"] < BISTABILITY_MARGIN_MIN:
        said.append(
            f"bistability margin {values['bistability_margin']:.2%}: a {H_ERROR:.0%} error in "
            f"h (theta/sqrt(h/R) moves by {BISTABILITY_MARGIN_MIN:.1%}) may leave the shell "
            "unable to stay snapped"
        )
    if values["seals"] is None:
        said.append(
            "the valve's loop was not run ("
            + ("level 1 has no valve" if spec.level == 1 else "reset_level = 1")
            + "): whether the snapped cap seals is not known (skfsi loop on the design checks it)"
        )
    elif values["stays_inverted"] is False:
        said.append(
            "in the valve's loop the inverted cap does not stay inverted at zero flow: the "
            "valve reopens by itself"
        )
    elif values["stays_inverted"] is None:
        said.append(
            "the valve's loop did not find the reset, so whether the snapped cap stays "
            "inverted at zero flow is not known: "
            + " ".join(n for n in values["loop_notes"] if "reset" in n)
        )
    return said


def _asymmetric_warnings(spec: DesignSpec, values: dict) -> list[str]:
    """What the harmonic check and the real path say: a wave number crossing first, and
    the ovalised snap the design is on (or why it is not)."""
    if values["axisymmetric_holds"] is None:
        return [f"the harmonic check along the level-{values['harmonic_level']} path did not run"]
    if values["axisymmetric_holds"] is not False:
        return []
    q3 = values["Q_cr_level3_ml_min"]
    q_b = values["asymmetric_Q_cr_ml_min"]
    n, fold = values["snap_n"], values["axisymmetric_Q_cr_ml_min"]
    if values["harmonic_level"] == values["level"]:
        q_l = fold
    else:
        q_l = q3 if values["harmonic_level"] == 3 else values["Q_cr_level1_ml_min"]
    first = (
        f"a non-axisymmetric mode comes first: at level {values['harmonic_level']} the wave "
        f"number n = {values['asymmetric_n']} becomes unstable at {q_b:.4g} mL/min, "
        f"{q_b / q_l:.0%} of that level's axisymmetric fold {q_l:.4g} mL/min (the traction held, "
        "the flow's response to the mode not modelled)"
    )
    if n:
        return [
            f"{first}; the ovalised branch (n = {n}) snaps at {values['Q_cr_ml_min']:.4g} "
            f"mL/min ({values['snap_end']}), {values['Q_cr_ml_min'] / fold:.0%} of the "
            f"axisymmetric fold {fold:.4g} mL/min, and the design is on that snap; the "
            "valve's loop (the seal, S, the lift-off, the reset) follows the axisymmetric "
            f"branches, whose snap is the fold"
        ]
    if spec.axisymmetric:
        why = "--axisymmetric designs on the fold; the default follows the ovalised branch"
    else:
        why = f"the ovalised branch could not be followed ({values['snap_end']})"
    return [
        f"{first}: the shell may tilt or wrinkle before it snaps, and the axisymmetric "
        f"threshold is no longer a prediction past that flow rate ({why})"
    ]
