"""The designer: :func:`design_valve` and its steps, one candidate rim overlap after
another until the designed valve seals."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace

from .. import schema, theory
from ..checks import ConvergenceError, SkfsiWarning
from ..coupling import CouplingOptions, cheapest_level
from ..limits import DESIGN_DELTA_RANGE, DESIGN_OVERLAP, STOKES_RE_LIMIT
from ..progress import Progress
from ..scales import ML_PER_MIN, MM
from .confirm import _confirm
from .evaluate import _design_cache, _scene
from .geometry import _describe, _Free
from .report import _design_warnings, _margins, _other_levels, _sensitivities
from .result import Design
from .seal import _loop, _reset
from .search import _level1_solve
from .spec import GRID_POINTS, DesignSpec, stokes_flow_limit


def design_valve(spec: DesignSpec, options=None, progress: bool | None = None) -> Design:
    """Solve the inverse problem of ``spec`` (module docstring); a :class:`Design`.

    ``options`` (:class:`~skfsi.coupling.CouplingOptions`) are the numerical settings
    of the confirming levels 2/3. Raises ``ValueError`` for an infeasible target (the
    message names the failed constraint) and :class:`ConvergenceError` if the
    confirming correction does not reach :data:`~skfsi.limits.DESIGN_ACCEPT`.
    ``progress`` forces the progress line (:class:`skfsi.progress.Progress`: the step
    being done) on or off; by default it is on where stderr and stdout are terminals.

    The steps, each a function of its own: the Stokes limit of the channel
    (:func:`stokes_flow_limit`), the level-1 search (:func:`_level1_solve`), the
    confirming correction (:func:`_confirm`), the design at the other levels
    (:func:`_other_levels`), the sensitivities (:func:`_sensitivities`), the reset
    (:func:`_reset`), the margins (:func:`_margins`) and the warnings
    (:func:`_design_warnings`).
    """
    if not isinstance(spec, DesignSpec):
        raise ValueError(f"spec must be a DesignSpec, got {type(spec).__name__}")
    t0 = time.perf_counter()
    q_re = stokes_flow_limit(spec.Rc, spec.mu, spec.rho)
    if spec.Q > q_re:
        raise ValueError(
            f"Q = {spec.Q_ml_min:.6g} mL/min is infeasible: above {q_re / ML_PER_MIN:.4g} "
            f"mL/min the channel's Reynolds number 2 rho Umax Rc / mu exceeds the Stokes "
            f"limit {STOKES_RE_LIMIT:g} (skfsi.limits.STOKES_RE_LIMIT) whatever the shell"
        )
    options = options or CouplingOptions()
    with Progress(None, "design", enabled=progress, keep=False) as bar, _design_cache():
        return _design(spec, options, bar, t0)


def _uses_delta(spec: DesignSpec) -> bool:
    """Whether the free geometry takes ``delta`` (else the fixed R, theta decide it)."""
    return not (
        (spec.R is not None and spec.theta is not None)
        or spec.free == "R"
        or (spec.free == "theta" and spec.R is not None)
    )


def _delta_candidates(spec: DesignSpec) -> list[float | None]:
    """The confinements the designer tries in turn: the given delta (or None where the
    fixed R, theta decide it), else ``xi + k DESIGN_OVERLAP``, k = 1, 2, ... within
    :data:`~skfsi.limits.DESIGN_DELTA_RANGE`."""
    if spec.delta is not None or not _uses_delta(spec):
        return [spec.delta]
    hi = DESIGN_DELTA_RANGE[1]
    out = [spec.xi + k * DESIGN_OVERLAP for k in range(1, 100)]
    return [d for d in out if d <= hi] or [hi]


def _design(spec: DesignSpec, options, bar: Progress, t0: float) -> Design:
    """:func:`design_valve`'s steps, saying each on the progress line ``bar``: the design
    at each candidate delta (:func:`_design_at`) until its valve seals in the loop."""
    tried = []
    for delta in _delta_candidates(spec):
        sp = spec if delta is None or delta == spec.delta else replace(spec, delta=delta)
        values, th = _design_at(sp, options, bar)
        if values["seals"] is not False:  # sealed, or not checked (no loop): a design
            return _finish(sp, values, th, t0, tried)
        tried.append((values["delta"], values["loop_notes"]))
    deltas = ", ".join(f"{d:.4g}" for d, _ in tried)
    why = " ".join(" ".join(n for n in tried[-1][1] if "sealed" in n).split()) or "no seal"
    if spec.delta is not None or not _uses_delta(spec):
        what = (
            "choose a delta that overlaps the lip more (--delta), or leave it to the designer"
            if _uses_delta(spec)
            else "free R or theta so that the designer can widen the rim's overlap with the lip"
        )
    else:
        what = "a seat with friction or a thicker lip wall (--lip-mm), or a smaller xi"
    raise ValueError(
        f"Q = {spec.Q_ml_min:.6g} mL/min: the designed valve does not seal in its loop at "
        f"delta = {deltas} (xi = {spec.xi:.4g}): {why}; {what}"
    )


def _resolved(spec: DesignSpec, free: _Free, p1: float) -> DesignSpec:
    """``spec`` with its level (3, or ``within``'s: the cheapest of 2, 3 for the valve)
    and ``in_valve`` decided (``within`` then spent: None)."""
    level = spec.level
    if level is None and spec.within is not None:
        level, _ = cheapest_level(_scene(spec, *free.shape(p1)), spec.within)
        # level 0 confirms nothing; levels 0 and 1 have no inner tube
        level = max(1 if spec.in_valve is False else 2, level)
    level = 3 if level is None else level
    in_valve = level >= 2 if spec.in_valve is None else spec.in_valve
    return replace(spec, level=level, in_valve=in_valve, within=None)


def _design_at(spec: DesignSpec, options, bar: Progress) -> tuple[dict, object]:
    """One design at ``spec``'s delta: the level-1 search, the confirming correction, the
    other levels, the sensitivities, the valve's loop, the margins. ``(values, th)``."""
    bar.note(f"level-1 search ({GRID_POINTS} shells)")
    free, p1, slope = _level1_solve(spec)
    name = free.name
    if not (math.isfinite(slope) and abs(slope) > 1e-3):
        raise ConvergenceError(
            "design", f"Q_cr hardly depends on {name} at {_describe(spec, name, p1)}", slope
        )
    within = spec.within
    spec = _resolved(spec, free, p1)
    where = " in the valve" if spec.in_valve else ""
    bar.note(f"confirming at level {spec.level}{where}")
    p, th, history = _confirm(spec, free, p1, slope, options, bar)
    R, h, theta = free.shape(p)
    shell = (R, h, theta)
    scene = _scene(spec, *shell)
    bar.note("the design at the other levels, in the open channel and the valve")
    q0, th1, th_open, th_valve, q3, th_h = _other_levels(spec, shell, th, options)
    bar.note("sensitivities (level 1)")
    sens, h_plus, h_minus = _sensitivities(spec, shell, th, th1)
    head = th if th_valve is None else th_valve
    bar.note(f"the valve's loop (level {spec.level})")
    loop = _loop(spec, shell, options)
    values = {
        **_inputs(spec, within, name, shell, scene),
        "Q_cr_ml_min": head.Q_cr_ml_min,
        "axisymmetric_Q_cr_ml_min": head.axisymmetric_Q_cr_ml_min,
        "snap_n": head.snap_n,
        "snap_end": head.snap_end,
        "Q_cr": head.Q_cr,
        "Q_cr_rel_error": head.Q_cr / spec.Q - 1.0,
        "cauchy_cr": head.cauchy_cr,
        "w_cr_over_R": head.w_cr_over_R,
        "Q_cr_level0_ml_min": q0,
        "Q_cr_level1_ml_min": th1.Q_cr_ml_min,
        "Q_cr_level3_ml_min": q3,
        "Q_cr_valve_ml_min": None if th_valve is None else th_valve.Q_cr_ml_min,
        "open_channel_Q_cr_ml_min": th_open.Q_cr_ml_min,
        "valve_rim_reaches_lip": None if th_valve is None else th_valve.rim_reaches_lip,
        "level1_solution": {name: p1},
        "confirm_history": history,
        **_margins(spec, scene, head),
        "sensitivity": sens,
        "sensitivity_level": 1,
        "Q_cr_h_plus_3pct_ml_min": h_plus * head.Q_cr / th.Q_cr,
        "Q_cr_h_minus_3pct_ml_min": h_minus * head.Q_cr / th.Q_cr,
        "S_bar_theory": theory.valve_S_bar(spec.xi),
        **_reset(spec, scene, head, loop),
        "harmonic_level": th_h.level,
        "axisymmetric_holds": th_h.axisymmetric_holds,
        "asymmetric_n": th_h.asymmetric_n,
        "asymmetric_Q_cr_ml_min": th_h.asymmetric_Q_cr_ml_min,
    }
    values["_spec"] = spec
    values["_said"] = [*th.warnings] + (
        [f"in the valve: {m}" for m in th_valve.warnings]
        if th_valve is not None and th_valve is not th
        else []
    )
    return values, th


def _inputs(spec: DesignSpec, within, name: str, shell: tuple, scene) -> dict:
    """The design's inputs as it reports them (the scene's in lab units, by the schema's
    columns: ``Rc_mm``, ``E_MPa``, ...) and the designed shell."""
    R, h, theta = shell
    echo = {
        schema.field(k).flag.replace("-", "_"): schema.field(k).to_lab(getattr(spec, k))
        for k in ("Rc", "E", "nu", "mu", "rho", "xi")
    }
    return {
        "Q_target_ml_min": spec.Q_ml_min,
        **echo,
        "free": name,
        "R_mm": R / MM,
        "h_mm": h / MM,
        "theta_deg": math.degrees(theta),
        "R": R,
        "h": h,
        "theta": theta,
        "delta": scene.delta,
        "rim_overlap": scene.delta - spec.xi,
        "R_over_h": R / h,
        "level": spec.level,
        "within": within,
        "in_valve": spec.in_valve,
        "contact": spec.contact,
        "lip_mm": spec.lip / MM,
        "axisymmetric": spec.axisymmetric,
    }


def _finish(spec: DesignSpec, values: dict, th, t0: float, tried: list) -> Design:
    """The :class:`Design` of ``values``, its warnings said (``tried``: the candidate
    deltas whose valve did not seal, said too)."""
    spec = values.pop("_spec")
    said = values.pop("_said")
    values["seconds"] = time.perf_counter() - t0
    values["bistable"] = values.pop("_bistable")
    for d, notes in tried:
        said.append(
            f"at delta = {d:.4g} the designed valve did not seal in its loop ("
            + " ".join(" ".join(notes).split())
            + f"); the rim's overlap widened to delta = {values['delta']:.4g}"
        )
    said += _design_warnings(spec, values)
    for m in said:
        warnings.warn(m, SkfsiWarning, stacklevel=5)  # design_valve's caller
    return Design(spec=spec, threshold=th, warnings=tuple(dict.fromkeys(said)), **values)
