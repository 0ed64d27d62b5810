"""The model hierarchy: one entry point for the snapping threshold of a scene at any level.

The four levels (0 the closed form, 1 the shell under a uniform live pressure, 2 the
two-way coupling with the Stokes pressure, 3 with the shear too), their models and costs
are tabled in :mod:`skfsi.hierarchy`.

Each level returns a :class:`Threshold` with the same fields; ``validation/`` charts
their accuracy against level 3 and their cost. The levels are the
:class:`~skfsi.hierarchy.ModelLevel` objects of :mod:`skfsi.hierarchy` (what each follows,
its confinement range); here each has its set-up from a scene, one function per kind in
:data:`_THRESHOLD`: the closed form, the shell under the disk's pressure, and the coupled
levels (:func:`coupled_setup`: the shear of the level, the scene's flow domain).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .. import theory
from ..checks import ConvergenceError, SkfsiWarning
from ..flow import FlowDomain
from ..hierarchy import LEVEL_NAMES, LEVELS, ModelLevel, cheapest_level, model_level
from ..limits import HARMONIC_MODES
from ..mesh import MeshSpec
from ..scene import Scene
from ..shell import CapModel, snap
from ..shell.harmonic import check_modes, coupled_harmonics, shell_harmonics
from ..shell.ovalised import path_snap
from ..shell.surface import revolved
from .coupled import CoupledCap, CouplingOptions, coupled_threshold
from .flow_stiffness import flow_stiffness
from .ovalised import coupled_branch_snap, flow_response_shift
from .threshold import THRESHOLD_OUTPUTS, Threshold, _result

#: Smallest angle (deg) of a moved flow mesh below which a threshold carries a warning.
MESH_ANGLE_WARN = 10.0

__all__ = [
    "LEVELS",
    "LEVEL_NAMES",
    "THRESHOLD_OUTPUTS",
    "Threshold",
    "predict_threshold",
    "cheapest_level",
    "coupled_setup",
]


def predict_threshold(
    scene: Scene,
    level: int = 3,
    *,
    options: CouplingOptions | None = None,
    elements: int | None = None,
    modes: int | None = None,
    axisymmetric: bool = True,
    flow_response: bool = False,
) -> Threshold:
    """Snapping threshold of ``scene`` at ``level`` (0-3) of the model hierarchy.

    Parameters
    ----------
    scene : Scene
        The shell, channel and fluid (its flow rate is not used: it is the unknown).
    level : int
        0: closed form; 1: shell under the disk's uniform FE pressure; 2: two-way coupled,
        pressure only; 3: two-way coupled with shear.
    options : CouplingOptions, optional
        Numerical settings of levels 2, 3 (``shear`` is set by the level).
    elements : int, optional
        Shell elements (default :func:`skfsi.shell.default_elements`).
    modes : int, optional
        Levels 1-3: also check the path for harmonic bifurcation, wave numbers 1 to
        ``modes`` and on while the eigenvalue at the threshold still falls
        (:mod:`skfsi.shell.harmonic`; at most :data:`skfsi.limits.HARMONIC_MODES_MAX`).
    axisymmetric : bool
        True (default): the threshold is the axisymmetric path's fold at every level.
        False: the threshold along the path the shell takes: the path is checked for
        harmonic bifurcation (``modes``, default :data:`skfsi.limits.HARMONIC_MODES`) and
        where a wave number crosses first the ovalised branch is followed to its own snap
        (level 1: :func:`skfsi.shell.ovalised.path_snap`; levels 2, 3: the coupled
        ovalised branch, its m = 0 part coupled to the flow,
        :func:`skfsi.coupling.ovalised.coupled_branch_snap`, the flow's response to its
        m = n part included, ``snap_flow_shift`` the load it adds at the snap);
        ``axisymmetric_Q_cr_ml_min`` keeps the fold. The default stays True for its cost
        (levels 2, 3: about 7 times the fold and its check where a mode crosses,
        ``validation/coupled_ovalised.py``); the CLI's ``skfsi snap`` follows the real path
        unless ``--axisymmetric``.
    flow_response : bool
        Levels 2, 3 with ``modes``: add the flow's own response to each mode's shape to the
        harmonic tangents (:mod:`skfsi.coupling.flow_stiffness`). False (default) holds each
        state's traction as a follower load: on the shells measured
        (``validation/harmonic_flow.py``) the response moves the first crossing by 0.1 % or
        less and costs about 100 times the check.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a skfsi.Scene, got {type(scene).__name__}")
    model_of = model_level(level)
    if modes is not None:
        modes = check_modes(modes)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkfsiWarning)
        asked = _Asked(options, elements, t0, modes, axisymmetric, bool(flow_response))
        res = _predict(scene, model_of, asked)
    said = tuple(dict.fromkeys(str(w.message) for w in caught if w.category is SkfsiWarning))
    for message in said:  # re-emit for the caller, once each
        warnings.warn(message, SkfsiWarning, stacklevel=2)
    return replace(res, warnings=said)


@dataclass(frozen=True)
class _Asked:
    """What :func:`predict_threshold` was asked beyond the scene and the level."""

    options: CouplingOptions | None
    elements: int | None
    t0: float
    modes: int | None
    axisymmetric: bool
    flow_response: bool


def _predict(scene: Scene, level: ModelLevel, asked: _Asked) -> Threshold:
    if not level.coupled and scene.inner_tube is not None:
        warnings.warn(
            f"level {level.number}: the inner tube (xi = {scene.xi:.4g}) is not modelled below "
            "level 2: this is the open tube's threshold (levels 2 and 3 mesh the tube)",
            SkfsiWarning,
            stacklevel=3,
        )
    return _THRESHOLD[level.number](scene, level, asked)


def _closed_form(scene: Scene, level: ModelLevel, asked: _Asked) -> Threshold:
    """Level 0: the closed form's threshold (:func:`skfsi.theory.critical_umax`)."""
    Umax = theory.critical_umax(scene)
    q0 = scene.scales.Q_ml_min(Umax)
    return _result(
        scene, 0, Umax, asked.t0, w_cr_over_R=None, iterations=0, axisymmetric_Q_cr_ml_min=q0
    )


def _uniform_pressure(scene: Scene, level: ModelLevel, asked: _Asked) -> Threshold:
    """Level 1: the shell's fold under the rigid disk's uniform FE pressure (and, along
    the path the shell takes, the ovalised branch's snap)."""
    sh, S = scene.shell, scene.scales
    model = CapModel.from_shell(sh, asked.elements)
    res = snap(model)
    # the disk's mean pressure drop per unit speed, with the converged FE Gamma
    umax_per_lam = theory.level1_umax_per_lam(scene)
    path = res.path.states
    extra = {}
    scan = asked.modes
    if scan is None and not asked.axisymmetric:
        scan = HARMONIC_MODES
    if scan is not None:
        extra = _asymmetric(scene, lambda: shell_harmonics(res, scan), umax_per_lam, 1)
    lam, w, q_shape = res.lam_s, res.w_s, res.limit.q
    surface = None
    extra["axisymmetric_Q_cr_ml_min"] = S.Q_ml_min(res.lam_s * umax_per_lam)
    if not asked.axisymmetric and "harmonic" in extra:
        snap_keys, lam, w, q_shape, surface = _path_snap(extra["harmonic"], model, res)
        extra.update(snap_keys)
    surface = revolved(model, q_shape, per_element=4) if surface is None else surface
    return _result(
        scene,
        1,
        lam * umax_per_lam,
        asked.t0,
        w_cr_over_R=w,
        iterations=len(path),
        path_w_over_R=np.array([st.w for st in path]),
        path_Umax=np.array([st.lam for st in path]) * umax_per_lam,
        shape=np.vstack(model.shape(q_shape)) * sh.R,
        surface=surface.scaled(sh.R),
        **extra,
    )


def coupled_setup(
    scene: Scene, level: ModelLevel | int, options: CouplingOptions | None = None
) -> tuple[CouplingOptions, FlowDomain]:
    """The coupled levels' set-up from a scene: ``(options, domain)``.

    The scene's confinement checked against the level's range, ``options`` (default
    :class:`CouplingOptions`) with the level's ``shear``, and the scene's
    :class:`~skfsi.flow.FlowDomain` meshed by ``options.mesh``; the options returned hold
    no mesh (its spec lives in the domain).
    """
    level = model_level(level) if isinstance(level, int) else level
    if not level.coupled:
        coupled = tuple(lv for lv in LEVELS if model_level(lv).coupled)
        raise ValueError(f"level = {level.number} is not one of {coupled} (the coupled levels)")
    level.check_delta(scene.delta)
    opts = replace(options or CouplingOptions(), shear=level.shear)
    domain = FlowDomain.from_scene(scene, opts.mesh)
    return replace(opts, mesh=None), domain


def _coupled(scene: Scene, level: ModelLevel, asked: _Asked) -> Threshold:
    """Levels 2, 3: the coupled path's fold (:func:`coupled_threshold`), with the
    harmonic check and, along the path the shell takes, the coupled ovalised snap."""
    S = scene.scales
    model = CapModel.from_shell(scene.shell, asked.elements)
    opts, domain = coupled_setup(scene, level, asked.options)
    res = coupled_threshold(model, S.R_over_Rc, opts, domain)
    _coupled_warnings(res, domain, level)
    extra, problem = _coupled_modes(scene, level, model, res, opts, domain, asked)
    extra["axisymmetric_Q_cr_ml_min"] = S.Q_ml_min(S.umax_from_lam(res.lam))
    st = res.state
    lam, w, q_shape, surface, flow_solves = res.lam, res.w, st.q, None, res.flow_solves
    found = None
    if not asked.axisymmetric and extra.get("axisymmetric_holds") is False:
        snap_keys, found = _coupled_snap(problem, extra["harmonic"], level, S.R_over_Rc)
        extra.update(snap_keys)
        if found is not None:
            st = found.state
            lam, w, q_shape = found.lam, found.w, st.q
            if found.q is not None:  # the ovalised state: its section through the crest
                q_shape = found.problem.meridian(found.q)
                surface = found.problem.shell_surface(found.q)
            flow_solves += found.flow_solves
    if surface is None:
        surface = revolved(model, st.q, per_element=4)
    sh, valve = scene.shell, domain.inner is not None
    sg = model.gauss_s.ravel()
    to_pa = lam * sh.dp_b  # traction per unit lam is in dp_b
    traction = np.vstack([sg, st.traction.tn.ravel() * to_pa, st.traction.tt.ravel() * to_pa])
    return _result(
        scene,
        level.number,
        S.umax_from_lam(lam),
        asked.t0,
        w_cr_over_R=w,
        iterations=flow_solves,
        history=_history(res, found, S),
        path_w_over_R=np.array([p.w for p in res.path]),
        path_Umax=np.array([S.umax_from_lam(p.lam) for p in res.path]),
        shape=np.vstack(model.shape(q_shape)) * sh.R,
        surface=surface.scaled(sh.R),
        drag_cr=float(st.drag * scene.fluid.mu * S.umax_from_lam(lam) * scene.channel.Rc),
        mesh_min_angle_deg=float(res.min_angle_deg),
        remeshes=res.remeshes,
        traction=traction,
        **extra,
        rim_reaches_lip=res.rim_reaches_lip if valve else None,
        lip_gap=res.lip_gap * scene.channel.Rc if valve else None,
    )


def _coupled_warnings(res, domain: FlowDomain, level: ModelLevel) -> None:
    """What a coupled threshold warns of: a moved flow mesh's poor angles, a valve that
    closes before it snaps."""
    if res.min_angle_deg < MESH_ANGLE_WARN and not isinstance(domain.spec, MeshSpec):
        # (the structured block mesh has slivers by construction, moved or not)
        warnings.warn(
            f"the flow mesh reached a smallest angle of {res.min_angle_deg:.2g} deg while "
            f"the coupled passes moved it (validated: 22-125 deg); check the threshold "
            "on a finer mesh (--flow-size below 1; options.mesh = GradedSpec(size=...))",
            SkfsiWarning,
            stacklevel=4,
        )
    if res.rim_reaches_lip:
        warnings.warn(
            f"level {level.number}: the shell reaches the inner tube's lip (within "
            f"{res.lip_gap:.3g} Rc at w/R = {res.w:.4g}) while the flow rate still rises "
            "along the path: the valve closes without snapping, and Q_cr is the flow rate "
            "at which it closes",
            SkfsiWarning,
            stacklevel=4,
        )


def _coupled_modes(scene, level: ModelLevel, model, res, opts, domain, asked: _Asked):
    """The harmonic check along the coupled path (``asked.modes``; along the path the shell
    takes, :data:`~skfsi.limits.HARMONIC_MODES` by default): ``(keys, problem)``, the
    problem the crossings were refined on (None: no check)."""
    S = scene.scales
    modes = asked.modes
    if modes is None and not asked.axisymmetric:
        modes = HARMONIC_MODES
    if modes is None:
        return {}, None

    # crossings refined by coupled solves of their own (a new flow mesh, made at the
    # first); the path below the coupled march under the traction blended from the
    # unloaded cap's that the threshold's one-way limit point came from (the open tube's
    # on its 2x coarser mesh: the Fig. 1c shell's and the 45 deg cap's crossings move by
    # <= 7e-6 in w/R, 3e-5 in lam, against a flow solve and an LU on the coupled mesh)
    problem = CoupledCap(model, S.R_over_Rc, opts, domain)
    st = res.state

    def check():
        if not asked.flow_response:
            rest = res.rest_traction
            if rest is None:
                rest = problem.unit_traction(np.zeros(model.ndof), 0.0)
            return coupled_harmonics(model, res.path, st, modes, problem.solve_at, rest)
        # the flow's response needs the unloaded cap's flow on this mesh (one flow solve)
        rest = problem.unit_traction(np.zeros(model.ndof), 0.0)
        rest_solution = problem.kept_solution()
        # the threshold's states whose fixed point the contraction's bound ended keep the
        # flow of their last pass's shape: the flow on their own shape for the response
        # (the threshold's state is one of its path's: re-solved once)
        own = {id(s): replace(s, solution=problem.state_solution(s)) for s in res.path}
        path = list(own.values())
        st_ = own.get(id(st)) or replace(st, solution=problem.state_solution(st))
        flow = flow_stiffness(S.R_over_Rc, shear=level.shear)
        return coupled_harmonics(
            model, path, st_, modes, problem.solve_at, rest, flow, rest_solution
        )

    extra = _asymmetric(scene, check, 1.0 / S.lam_per_umax, level.number)
    if extra:
        extra["flow_response"] = asked.flow_response
    if extra.get("axisymmetric_holds"):
        extra["snap_n"] = 0
        extra["snap_end"] = "no wave number crosses before the threshold"
    return extra, problem


def _history(res, found, S) -> tuple[dict, ...]:
    """Per coupled path point its ``w_over_R``, ``Umax``, passes and residuals; then the
    coupled ovalised states with their wave number ``n`` (``found``: the snap, or None)."""
    history = tuple(
        {
            "w_over_R": p.w,
            "Umax": S.umax_from_lam(p.lam),
            "passes": p.iterations,
            "residuals": list(p.residuals),
            # where the contraction's bound, not the residual, ended its fixed point
            "error_bound": None if math.isnan(p.error_bound) else p.error_bound,
        }
        for p in res.path
    )
    if found is not None:  # the coupled ovalised states, their m = 0 part's w
        history += tuple(
            {
                "w_over_R": p.w,
                "Umax": S.umax_from_lam(p.lam),
                "passes": p.iterations,
                "residuals": list(p.residuals),
                "n": found.n,
            }
            for p in found.states
        )
    return history


#: Each level's set-up from a scene: a plain function of ``(scene, level, asked)``.
_THRESHOLD: dict[int, Callable[[Scene, ModelLevel, _Asked], Threshold]] = {
    0: _closed_form,
    1: _uniform_pressure,
    2: _coupled,
    3: _coupled,
}
assert tuple(_THRESHOLD) == LEVELS


def _path_snap(check, model, res) -> tuple[dict, float, float, np.ndarray, object]:
    """Level 1 along the path the shell takes: ``(keys, lam, w, q, surface)`` of its snap.

    ``q`` is the meridian at ``varphi = 0`` of the ovalised state at its snap (the fold's
    where the snap is axisymmetric), ``surface`` its 3-D mid-surface in units of R (None:
    the axisymmetric ``q`` turned about the axis). A branch that cannot be followed is a
    warning; the fold is then the threshold (``snap_n`` null).
    """

    try:
        ps = path_snap(check)
    except ConvergenceError as exc:
        warnings.warn(
            f"level 1: the ovalised branch (n = {check.first.n}) could not be followed "
            f"({exc}): the axisymmetric fold is reported",
            SkfsiWarning,
            stacklevel=4,
        )
        failed = {"snap_n": None, "snap_end": f"failed: {exc}"}
        return failed, res.lam_s, res.w_s, res.limit.q, None
    keys = {"snap_n": ps.n, "snap_end": ps.end, "snap_seconds": ps.seconds}
    if ps.n is None:
        warnings.warn(
            f"level 1: the ovalised branch (n = {check.first.n}) reached no limit point "
            f"({ps.end}): the axisymmetric fold is reported",
            SkfsiWarning,
            stacklevel=4,
        )
    if not ps.n:
        return keys, res.lam_s, res.w_s, res.limit.q, None
    br = ps.branch
    if br.snap_state is None:  # b < 0: the snap is the bifurcation, on the axisymmetric path
        return keys, ps.lam, ps.w, check.first.crossing.q, None
    q = br.snap_state.q
    return keys, ps.lam, ps.w, br.problem.meridian(q), br.problem.shell_surface(q)


def _coupled_snap(problem, check, level: ModelLevel, R_over_Rc: float) -> tuple[dict, object]:
    """Levels 2, 3 along the path the shell takes: the keys of the coupled ovalised
    branch's snap (:func:`skfsi.coupling.ovalised.coupled_branch_snap`) and the snap
    (None: the coupled fold is the threshold; a failure is a warning).

    With the snap, the load the flow's response to the shape's ``m = n`` part adds there
    (:func:`~skfsi.coupling.ovalised.flow_response_shift`; included in the threshold),
    reported as ``snap_flow_shift``.
    """

    n = check.first.n
    try:
        found = coupled_branch_snap(problem, check)
    except ConvergenceError as exc:
        warnings.warn(
            f"level {level.number}: the coupled ovalised branch (n = {n}) could not be followed "
            f"({' '.join(str(exc).split())[:300]}): the axisymmetric fold is reported",
            SkfsiWarning,
            stacklevel=4,
        )
        return {"snap_n": None, "snap_end": f"failed: {exc}"}, None
    keys = {"snap_n": found.n, "snap_end": found.end, "snap_seconds": found.seconds}
    if found.n is None:
        warnings.warn(
            f"level {level.number}: the coupled ovalised branch (n = {n}) reached no limit point "
            f"({found.end}): the axisymmetric fold is reported",
            SkfsiWarning,
            stacklevel=4,
        )
    if not found.n:
        return keys, None
    if found.q is None:  # b < 0: the crossing is the snap, on the axisymmetric path
        return keys, found
    try:
        shift = flow_response_shift(found, R_over_Rc, level.shear)
        keys["snap_flow_shift"] = shift["dlam_over_lam"]
    except (ConvergenceError, ValueError) as exc:
        warnings.warn(
            f"level {level.number}: the flow's response to the ovalised snap's shape was not "
            f"measured ({exc})",
            SkfsiWarning,
            stacklevel=4,
        )
    return keys, found


def _asymmetric(scene: Scene, run, umax_per_lam: float, level: int) -> dict:
    """The Threshold fields of the harmonic check ``run()`` (``umax_per_lam``: Umax per lam).

    A check that fails is a warning, not the threshold's failure (its fields stay None).
    """
    try:
        check = run()
    except ConvergenceError as exc:
        warnings.warn(
            f"the harmonic check along the level-{level} path failed: {exc}",
            SkfsiWarning,
            stacklevel=4,
        )
        return {}
    for note in check.notes:
        warnings.warn(f"harmonic check, level {level}: {note}", SkfsiWarning, stacklevel=4)
    q = None
    if check.first is not None:
        q = scene.scales.Q_ml_min(check.first.crossing.lam * umax_per_lam)
    q_cr = scene.scales.Q_ml_min(check.fold.lam * umax_per_lam)
    return {
        "harmonic": check,
        "axisymmetric_holds": check.axisymmetric_holds,
        "asymmetric_n": check.asymmetric_n,
        "asymmetric_Q_cr_ml_min": q,
        "asymmetric_Q_over_Q_cr": None if q is None else q / q_cr,
        "modes_scanned": check.n_scanned,
        "scan_stopped": check.scan_stopped,
        "eigenvalues_at_threshold": check.eigenvalues_at_fold(),
        "harmonic_seconds": check.seconds,
    }
