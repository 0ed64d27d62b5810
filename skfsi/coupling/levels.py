"""The model hierarchy: one entry point for the snapping threshold of a scene at any level.

========  ================================================================  ============
level     model                                                             cost
========  ================================================================  ============
0         closed form ``F(theta, delta, h/R)`` (:mod:`skfsi.theory`)         microseconds
1         the shell under a uniform live pressure, the rigid flat disk's    milliseconds
          converged FE mean pressure drop at the same delta
2         two-way coupling, the Stokes pressure on the deforming shape      seconds
3         level 2 plus the viscous shear (the traction's tangential part)   seconds
========  ================================================================  ============

Each level returns a :class:`Threshold` with the same fields; ``validation/`` charts
their accuracy against level 3 and their cost.
"""

from __future__ import annotations

import csv
import functools
import math
import time
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources

import numpy as np

from .. import scales, theory
from ..checks import ConvergenceError, SkfsiWarning
from ..flow import FlowDomain
from ..limits import STOKES_RE_LIMIT, flow_delta
from ..mesh import MeshSpec
from ..result import Result, outputs, quantity
from ..scene import Scene
from ..shell import CapModel, snap
from ..shell.surface import revolved
from .coupled import CoupledCap, CouplingOptions, coupled_threshold

#: Smallest angle (deg) of a moved flow mesh below which a threshold carries a warning.
MESH_ANGLE_WARN = 10.0

__all__ = [
    "LEVELS",
    "LEVEL_NAMES",
    "THRESHOLD_OUTPUTS",
    "Threshold",
    "predict_threshold",
    "cheapest_level",
]

LEVELS = (0, 1, 2, 3)
LEVEL_NAMES = {
    0: "closed form F(theta, delta, h/R)",
    1: "shell, uniform FE disk pressure",
    2: "two-way coupling, pressure",
    3: "two-way coupling, pressure + shear",
}


@dataclass(frozen=True, eq=False)
class Threshold(Result):
    """The snapping threshold of a scene at one level of the model hierarchy (SI).

    The one threshold type of skfsi: every level returns it, ``skfsi snap --json`` and a
    sweep's records hold its outputs (:meth:`as_dict`). Its outputs are the fields
    declared with :func:`skfsi.result.quantity` (key, unit, meaning: ``skfsi snap --help``
    lists them, :func:`skfsi.result.outputs` returns them); the other fields are the
    arrays and records behind them.

    Attributes
    ----------
    history : tuple of dict
        Levels 2, 3: per coupled path point ``w_over_R``, ``Umax``, ``passes``,
        ``residuals`` (relative interface residual of each pass); along the real path
        then the coupled ovalised states with their wave number ``n``.
    path_w_over_R, path_Umax : arrays
        The path the threshold was found on (levels 1-3): rim displacement / R and the
        flow speed in equilibrium with it, m/s.
    shape : (2, n) array or None
        Meridian ``(x, r)`` at the threshold, m (pole at x = 0, flow towards +x).
    traction : (3, n) array or None
        Levels 2, 3: ``(s, t_n, t_t)`` at the threshold: colatitude (rad) and the normal
        and tangential traction on the shell at the Gauss points, Pa (``t_n < 0``
        pushes downstream).
    rim_reaches_lip : bool or None
        Levels 2, 3 of a valve (a scene with an inner tube): True if the shell reaches
        the inner tube's lip before the flow rate has a maximum along the path — the
        valve then closes without snapping, and ``Q_cr`` is the flow rate of the last
        state before the lip (within ``GAP_MIN`` of it); False if it snaps first. None
        without an inner tube, and for levels 0 and 1 (they do not see the tube).
    lip_gap : float or None
        Levels 2, 3 of a valve: the distance from the shell to the lip at ``Q_cr``, m.

    Notes
    -----
    A new result key is one field here with :func:`~skfsi.result.quantity` (a default
    of None keeps the levels that do not compute it unchanged) and its value in
    :func:`_predict`: ``as_dict``, the JSON of ``skfsi snap``, the ``--help`` epilog and
    the sweep's records and table follow.
    """

    level: int = quantity(
        "",
        "the model level: 0 closed form, 1 shell under the disk's FE "
        "pressure, 2 coupled pressure, 3 coupled pressure and shear",
    )
    model: str = quantity("", "the level's model", init=False)
    Umax_cr: float = quantity("m/s", "critical centreline speed")
    Q_cr: float = quantity("m^3/s", "critical flow rate")
    Q_cr_ml_min: float = quantity("mL/min", "critical flow rate")
    cauchy_cr: float = quantity("", "critical Cauchy number mu Umax_cr R^2 / Bbar")
    w_cr_over_R: float | None = quantity(
        "", "rim displacement at the threshold / R (null for the closed form)"
    )
    seconds: float = quantity("s", "wall time of this level's computation")
    iterations: int = quantity(
        "", "work done: Stokes solves (levels 2, 3), path points (level 1), 0 (level 0)"
    )
    drag_cr: float | None = quantity(
        "N",
        "levels 2, 3: the flow's axial force on the shell at the threshold (its mean "
        "pressure drop is drag_cr / (pi R_p^2))",
        default=None,
    )
    mesh_min_angle_deg: float | None = quantity(
        "deg",
        "levels 2, 3: the smallest angle of any flow mesh of the path (moved ones included)",
        default=None,
    )
    remeshes: int | None = quantity(
        "",
        "levels 2, 3: how often the flow mesh was rebuilt because a move failed",
        default=None,
    )
    axisymmetric_holds: bool | None = quantity(
        "",
        "with --modes (levels 1-3): no wave number n >= 1 becomes unstable before the "
        "threshold (levels 2, 3: with the flow's response to the mode's shape unless "
        "flow_response says false); null: not checked",
        default=None,
    )
    flow_response: bool | None = quantity(
        "",
        "with --modes, levels 2, 3: the flow's own response to the mode's shape is in the "
        "harmonic tangents (--flow-response; false, the default: each state's traction "
        "held as a follower load); null: level 0, 1 or not checked",
        default=None,
    )
    asymmetric_n: int | None = quantity(
        "", "with --modes: the wave number that becomes unstable first (null: none)", default=None
    )
    asymmetric_Q_cr_ml_min: float | None = quantity(
        "mL/min",
        "with --modes: the flow rate where it becomes unstable (null: none before the threshold)",
        default=None,
    )
    asymmetric_Q_over_Q_cr: float | None = quantity(
        "", "with --modes: asymmetric_Q_cr_ml_min / Q_cr_ml_min", default=None
    )
    modes_scanned: int | None = quantity(
        "", "with --modes: the highest wave number checked", default=None
    )
    scan_stopped: str | None = quantity(
        "", "with --modes: where and why the scan over n stopped", default=None
    )
    eigenvalues_at_threshold: dict | None = quantity(
        "E h/R^2",
        "with --modes: each n's smallest eigenvalue of its tangent at the threshold",
        default=None,
    )
    harmonic_seconds: float | None = quantity(
        "s", "with --modes: time of the harmonic check", default=None
    )
    axisymmetric_Q_cr_ml_min: float | None = quantity(
        "mL/min",
        "the axisymmetric fold's flow rate (Q_cr_ml_min of --axisymmetric; without it "
        "Q_cr_ml_min is the snap along the path the shell takes, see snap_n)",
        default=None,
    )
    snap_n: int | None = quantity(
        "",
        "levels 1-3: the wave number of the snap along the path the shell takes: 0 the "
        "axisymmetric fold, n >= 1 the ovalised branch's limit point (or a secondary "
        "bifurcation on it; levels 2, 3 coupled to the flow on its m = 0 part); null: not "
        "followed (level 0, --axisymmetric, or the branch failed: see snap_end)",
        default=None,
    )
    snap_end: str | None = quantity(
        "",
        "how the ovalised branch ended (with snap_n >= 1), or why none was followed",
        default=None,
    )
    snap_seconds: float | None = quantity(
        "s", "time of following the ovalised branch", default=None
    )
    snap_flow_shift: float | None = quantity(
        "",
        "levels 2, 3 along the ovalised branch: the relative first-order shift of the "
        "snap's flow rate by the flow's response to the shape's m = n part (left out of "
        "Q_cr_ml_min; the m = 0 part is coupled)",
        default=None,
    )
    rim_reaches_lip: bool | None = quantity(
        "",
        "levels 2, 3 with an inner tube (--xi): the shell reaches the tube's lip before the "
        "limit point, the valve closes without snapping and Q_cr is where it closes; null "
        "without an inner tube and for levels 0, 1",
        default=None,
    )
    lip_gap: float | None = quantity(
        "m", "levels 2, 3 with an inner tube: the shell's distance to the lip at Q_cr", default=None
    )
    warnings: tuple[str, ...] = quantity(
        "",
        "everything skfsi warned about while computing it (the scene, the path)",
        default=(),
    )
    history: tuple[dict, ...] = ()
    path_w_over_R: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    path_Umax: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    shape: np.ndarray | None = field(default=None, repr=False)
    traction: np.ndarray | None = field(default=None, repr=False)
    #: with ``modes``: the :class:`~skfsi.shell.harmonic.HarmonicCheck` along the path
    harmonic: object | None = field(default=None, repr=False)
    #: levels 1-3: the shell's mid-surface in 3-D at the threshold, m
    #: (:class:`~skfsi.shell.surface.ShellSurface`; the ovalised state where level 1 follows
    #: the ovalised branch, else the axisymmetric state turned about the axis)
    surface: object | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", LEVEL_NAMES[self.level])

    @property
    def name(self) -> str:
        """The level's model (as :attr:`model`)."""
        return self.model



#: The outputs of a :class:`Threshold`: ``skfsi snap --json``'s per-level keys.
THRESHOLD_OUTPUTS = outputs(Threshold)


def _result(scene: Scene, level: int, Umax: float, t0: float, **kw) -> Threshold:
    S = scene.scales
    Umax = float(Umax)
    # the scene checks the Reynolds number of its own flow rate; the threshold's counts
    reynolds = scales.reynolds(scene.fluid.rho, Umax, scene.channel.Rc, scene.fluid.mu)
    if reynolds > STOKES_RE_LIMIT:
        warnings.warn(
            f"Re = {reynolds:.3g} at the level-{level} threshold exceeds {STOKES_RE_LIMIT:g}: "
            "inertia is not negligible there and the Stokes models lose accuracy",
            SkfsiWarning,
            stacklevel=3,
        )
    if kw.get("w_cr_over_R") is not None:
        kw["w_cr_over_R"] = float(kw["w_cr_over_R"])
    return Threshold(
        level=level,
        Umax_cr=Umax,
        Q_cr=S.Q(Umax),
        Q_cr_ml_min=S.Q_ml_min(Umax),
        cauchy_cr=S.cauchy(Umax),
        seconds=time.perf_counter() - t0,
        **kw,
    )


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
        :func:`skfsi.coupling.ovalised.coupled_branch_snap`, with ``snap_flow_shift`` the
        measured first-order effect of the flow's response to its m = n part);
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
    if isinstance(level, bool) or level not in LEVELS:
        raise ValueError(f"level = {level!r} is not one of {LEVELS}")
    if modes is not None:
        from ..shell.harmonic import check_modes

        modes = check_modes(modes)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkfsiWarning)
        res = _predict(
            scene, level, options, elements, t0, modes, axisymmetric, bool(flow_response)
        )
    said = tuple(dict.fromkeys(str(w.message) for w in caught if w.category is SkfsiWarning))
    for message in said:  # re-emit for the caller, once each
        warnings.warn(message, SkfsiWarning, stacklevel=2)
    return replace(res, warnings=said)


def _predict(
    scene, level, options, elements, t0, modes=None, axisymmetric=True, flow_response=False
) -> Threshold:
    sh = scene.shell
    if level < 2 and scene.inner_tube is not None:
        warnings.warn(
            f"level {level}: the inner tube (xi = {scene.xi:.4g}) is not modelled below "
            "level 2: this is the open tube's threshold (levels 2 and 3 mesh the tube)",
            SkfsiWarning,
            stacklevel=3,
        )
    if level == 0:
        Umax = theory.critical_umax(scene)
        q0 = scene.scales.Q_ml_min(Umax)
        return _result(
            scene, 0, Umax, t0, w_cr_over_R=None, iterations=0, axisymmetric_Q_cr_ml_min=q0
        )
    model = CapModel.from_shell(scene.shell, elements)
    S = scene.scales
    if level == 1:
        res = snap(model)
        # the disk's mean pressure drop per unit speed, with the converged FE Gamma
        umax_per_lam = theory.level1_umax_per_lam(scene)
        path = res.path.states
        extra = {}
        scan = modes
        if scan is None and not axisymmetric:
            from ..limits import HARMONIC_MODES

            scan = HARMONIC_MODES
        if scan is not None:
            from ..shell.harmonic import shell_harmonics

            extra = _asymmetric(scene, lambda: shell_harmonics(res, scan), umax_per_lam, 1)
        lam, w, q_shape = res.lam_s, res.w_s, res.limit.q
        surface = None
        extra["axisymmetric_Q_cr_ml_min"] = S.Q_ml_min(res.lam_s * umax_per_lam)
        if not axisymmetric and "harmonic" in extra:
            snap_keys, lam, w, q_shape, surface = _path_snap(extra["harmonic"], model, res)
            extra.update(snap_keys)
        surface = revolved(model, q_shape, per_element=4) if surface is None else surface
        return _result(
            scene,
            1,
            lam * umax_per_lam,
            t0,
            w_cr_over_R=w,
            iterations=len(path),
            path_w_over_R=np.array([st.w for st in path]),
            path_Umax=np.array([st.lam for st in path]) * umax_per_lam,
            shape=np.vstack(model.shape(q_shape)) * sh.R,
            surface=surface.scaled(sh.R),
            **extra,
        )
    flow_delta(scene.delta)
    opts = CouplingOptions(**{**(options or CouplingOptions()).__dict__, "shear": level == 3})
    domain = FlowDomain.from_scene(scene, opts.mesh)
    opts = CouplingOptions(**{**opts.__dict__, "mesh": None})  # the spec lives in the domain
    res = coupled_threshold(model, S.R_over_Rc, opts, domain)
    if res.min_angle_deg < MESH_ANGLE_WARN and not isinstance(domain.spec, MeshSpec):
        # (the structured block mesh has slivers by construction, moved or not)
        warnings.warn(
            f"the flow mesh reached a smallest angle of {res.min_angle_deg:.2g} deg while "
            f"the coupled passes moved it (validated: 22-125 deg); check the threshold "
            "on a finer mesh (--flow-size below 1; options.mesh = GradedSpec(size=...))",
            SkfsiWarning,
            stacklevel=3,
        )
    valve = domain.inner is not None
    if res.rim_reaches_lip:
        warnings.warn(
            f"level {level}: the shell reaches the inner tube's lip (within "
            f"{res.lip_gap:.3g} Rc at w/R = {res.w:.4g}) while the flow rate still rises "
            "along the path: the valve closes without snapping, and Q_cr is the flow rate "
            "at which it closes",
            SkfsiWarning,
            stacklevel=3,
        )
    st = res.state
    extra = {}
    if modes is None and not axisymmetric:
        from ..limits import HARMONIC_MODES

        modes = HARMONIC_MODES
    if modes is not None:
        from ..shell.harmonic import coupled_harmonics

        # crossings refined by coupled solves of their own (a new flow mesh); the unloaded
        # cap's traction for the path below the coupled march (one flow solve)
        problem = CoupledCap(model, S.R_over_Rc, opts, domain)

        def check():
            from .flow_stiffness import flow_stiffness

            rest = problem.unit_traction(np.zeros(model.ndof), 0.0)
            if not flow_response:
                return coupled_harmonics(model, res.path, st, modes, problem.solve_at, rest)
            flow = flow_stiffness(S.R_over_Rc, shear=level == 3)
            rest_solution = problem.kept_solution()
            return coupled_harmonics(
                model, res.path, st, modes, problem.solve_at, rest, flow, rest_solution
            )

        extra = _asymmetric(scene, check, 1.0 / S.lam_per_umax, level)
        if extra:
            extra["flow_response"] = flow_response
        if extra.get("axisymmetric_holds"):
            extra["snap_n"] = 0
            extra["snap_end"] = "no wave number crosses before the threshold"
    extra["axisymmetric_Q_cr_ml_min"] = S.Q_ml_min(S.umax_from_lam(res.lam))
    lam, w, q_shape, surface, flow_solves = res.lam, res.w, st.q, None, res.flow_solves
    found = None
    if not axisymmetric and extra.get("axisymmetric_holds") is False:
        snap_keys, found = _coupled_snap(problem, extra["harmonic"], level, S.R_over_Rc)
        extra.update(snap_keys)
        if found is not None:
            st = found.state
            lam, w, q_shape = found.lam, found.w, st.q
            if found.q is not None:  # the ovalised state: its section through the crest
                q_shape = found.problem.meridian(found.q)
                surface = found.problem.shell_surface(found.q)
            flow_solves += found.flow_solves
    sg = model.gauss_s.ravel()
    to_pa = lam * sh.dp_b  # traction per unit lam is in dp_b
    traction = np.vstack([sg, st.traction.tn.ravel() * to_pa, st.traction.tt.ravel() * to_pa])
    history = tuple(
        {
            "w_over_R": p.w,
            "Umax": S.umax_from_lam(p.lam),
            "passes": p.iterations,
            "residuals": list(p.residuals),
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
    if surface is None:
        surface = revolved(model, st.q, per_element=4)
    return _result(
        scene,
        level,
        S.umax_from_lam(lam),
        t0,
        w_cr_over_R=w,
        iterations=flow_solves,
        history=history,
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


def _path_snap(check, model, res) -> tuple[dict, float, float, np.ndarray, object]:
    """Level 1 along the path the shell takes: ``(keys, lam, w, q, surface)`` of its snap.

    ``q`` is the meridian at ``varphi = 0`` of the ovalised state at its snap (the fold's
    where the snap is axisymmetric), ``surface`` its 3-D mid-surface in units of R (None:
    the axisymmetric ``q`` turned about the axis). A branch that cannot be followed is a
    warning; the fold is then the threshold (``snap_n`` null).
    """
    from ..shell.ovalised import path_snap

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


def _coupled_snap(problem, check, level: int, R_over_Rc: float) -> tuple[dict, object]:
    """Levels 2, 3 along the path the shell takes: the keys of the coupled ovalised
    branch's snap (:func:`skfsi.coupling.ovalised.coupled_branch_snap`) and the snap
    (None: the coupled fold is the threshold; a failure is a warning).

    With the snap, the first-order shift of its load by the flow's response to the
    shape's ``m = n`` part (:func:`~skfsi.coupling.ovalised.flow_response_shift`), left
    out of the threshold and reported as ``snap_flow_shift``.
    """
    from .ovalised import coupled_branch_snap, flow_response_shift

    n = check.first.n
    try:
        found = coupled_branch_snap(problem, check)
    except ConvergenceError as exc:
        warnings.warn(
            f"level {level}: the coupled ovalised branch (n = {n}) could not be followed "
            f"({' '.join(str(exc).split())[:300]}): the axisymmetric fold is reported",
            SkfsiWarning,
            stacklevel=4,
        )
        return {"snap_n": None, "snap_end": f"failed: {exc}"}, None
    keys = {"snap_n": found.n, "snap_end": found.end, "snap_seconds": found.seconds}
    if found.n is None:
        warnings.warn(
            f"level {level}: the coupled ovalised branch (n = {n}) reached no limit point "
            f"({found.end}): the axisymmetric fold is reported",
            SkfsiWarning,
            stacklevel=4,
        )
    if not found.n:
        return keys, None
    if found.q is None:  # b < 0: the crossing is the snap, on the axisymmetric path
        return keys, found
    try:
        keys["snap_flow_shift"] = flow_response_shift(found, R_over_Rc, level == 3)["dlam_over_lam"]
    except (ConvergenceError, ValueError) as exc:
        warnings.warn(
            f"level {level}: the flow's response to the ovalised snap's shape was not "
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


@functools.cache
def _rule() -> list[dict]:
    text = (resources.files("skfsi") / "data" / "level_rule.csv").read_text()
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    return [
        {k: (v if k == "delta" else float(v) if v else math.nan) for k, v in r.items()}
        for r in rows
    ]


def cheapest_level(scene: Scene, within: float) -> tuple[int, float]:
    """The cheapest level whose threshold is within ``within`` (relative) of level 3's.

    From the deviations measured over the Fig. 4 grid (``validation/fig4.py``,
    ``skfsi/data/level_rule.csv``): for the scene's opening angle the largest deviation of
    each level on the two neighbouring angles of the grid (conservative), for
    ``delta <= 0.7`` or ``delta > 0.9``; between 0.7 and 0.9 the larger of the two.
    Returns ``(level, bound)``, the bound being that level's largest measured deviation
    (0 for level 3 itself). Scenes outside the grid's angles (25-75 deg with a coupled
    reference) get level 3.
    """
    within = float(within)
    if not within > 0.0:
        raise ValueError(f"within = {within:g} is outside the allowed range (0, inf)")
    theta = math.degrees(scene.shell.theta)
    rows = _rule()
    angles = sorted({r["theta_deg"] for r in rows})
    if not angles[0] <= theta <= angles[-1]:
        return 3, 0.0
    near = [a for a in angles if a <= theta][-1:] + [a for a in angles if a >= theta][:1]
    classes = (
        ["<= 0.7"]
        if scene.delta <= 0.7
        else ["0.95"]
        if scene.delta > 0.9
        else [
            "<= 0.7",
            "0.95",
        ]
    )
    for level in (0, 1, 2):
        devs = [
            max(abs(r[f"level{level}_min"]), abs(r[f"level{level}_max"]))
            for r in rows
            if r["theta_deg"] in near and r["delta"] in classes
        ]
        if devs and all(math.isfinite(d) for d in devs) and max(devs) <= within:
            return level, max(devs)
    return 3, 0.0
