r"""The two-way coupled shell-flow problem under rim-displacement control.

Unknowns at a prescribed rim displacement ``w``: the shell's dofs ``q``, the load
multiplier ``lam = mu Umax / (Rc dp_b)`` (the flow speed in the shell's units), and the
interface traction ``T``, per unit ``lam``. At Re = 0 the flow's traction on a fixed
shape is linear in ``Umax``, so ``T`` depends on the shape alone: one unit-speed Stokes
solve per shape serves every flow rate, and the fixed point is on ``T`` only,

.. math::

    T = H(T), \qquad H:\ T \xrightarrow{\text{shell at } w}\ (q, \lambda)
    \xrightarrow{\text{Stokes on } X(q)}\ F_j \xrightarrow{\text{transfer}}\ T',

accelerated by :mod:`~skfsi.coupling.acceleration` (a serial-implicit scheme in preCICE's
terms). The shell solve at fixed ``w`` is regular at load maxima, so the snapping
threshold — the maximum of ``lam(w)`` along the coupled path, the limit point under
flow-rate control — is found by following ``w`` and refining that maximum
(:func:`coupled_threshold`).
"""

from __future__ import annotations

import copy
import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError, SkfsiWarning, in_range, positive
from ..flow import FlowDomain, StokesSolver
from ..flow.accuracy import nodal_parts
from ..flow.domain import COUPLED_DEGREE, COUPLED_SIZE
from ..limits import ACCELERATION, COUPLING_TOL, COUPLING_TOL_MAX, OMEGA_RANGE
from ..mesh import GradedSpec, MeshSpec, TubeContact
from ..numerics.continuation import State, equilibrium_at_w, newton_to_load
from ..numerics.march import march
from ..numerics.roots import (
    Root,
    Sample,
    Tolerance,
    Vertex,
    bracketed_root,
    parabolic_maximum,
)
from ..shell.element import GAUSS_W
from ..shell.loads import Traction
from ..shell.model import CapModel
from ..shell.snapping import snap
from .acceleration import SCHEMES, make_acceleration
from .transfer import material_coordinates, meridian, traction_from_forces

__all__ = [
    "CouplingOptions",
    "CouplingError",
    "LipContact",
    "CoupledState",
    "CoupledCap",
    "CoupledExtremum",
    "coupled_threshold",
    "coupled_minimum",
    "RampResult",
    "ramp_threshold",
]


#: How :func:`coupled_threshold` searches the maximum (:attr:`CouplingOptions.search`).
SEARCHES = ("surrogate", "march")
#: Coupled states the surrogate search places before the march takes over.
SURROGATE_STATES = 6
#: The second state's distance below the one-way limit point, relative (the coupled
#: maximum of the Fig. 1c shell is 1.3 % below it at level 3).
SURROGATE_OFFSET = 0.02
#: The confinement delta = R sin(theta) / Rc from which the march is used: in the gap
#: flow of a shell nearly filling the tube the traction changes so much with the shape
#: that the coupled maximum lies far from the one-way limit point (theta 90 deg, delta
#: 0.95: 25 % below it), beyond the surrogate's interpolation; at delta = 0.95 it fell
#: back to the march on all 5 shells of ``validation/coupling_search.py``.
SURROGATE_DELTA_MAX = 0.9

#: How far below the guide's lowest w the reset's search reaches, in tenths of the
#: guide's extent in w (:func:`coupled_minimum`).
RESET_REACH = 5.0
#: Angle bounds (deg) of the flow mesh while the passes of one fixed point move it.
PASS_ANGLES = (3.0, 170.0)


class CouplingError(ConvergenceError):
    """The partitioned iteration did not converge, or the coupled state is not admissible.

    ``history`` holds the relative interface residuals of the failed fixed point.
    """


class LipContact(CouplingError):
    """The deforming shell comes within ``GAP_MIN`` of the valve's inner tube (its lip).

    The open valve's flow mesh cannot take the shape (:class:`~skfsi.mesh.TubeContact`):
    the shell touches the lip, the valve closes. ``gap`` is the distance (Rc) of the
    refused shape from the tube, ``w`` its rim displacement (/ R).
    """

    def __init__(self, where: str, why: str, lam: float, gap: float, w: float) -> None:
        super().__init__(where, why, lam)
        self.gap = gap
        self.w = w


@dataclass(frozen=True)
class CouplingOptions:
    """Numerical settings of the coupled solve (dimensionless).

    Attributes
    ----------
    shear : bool
        Include the viscous shear in the traction (level 3) or only the pressure (level 2).
    acceleration : {"iqn-ils", "aitken", "constant"}
        Relaxation of the fixed point; ``"constant"`` with ``omega = 1`` is plain
        staggering.
    omega : float
        Initial (or, for ``"constant"``, fixed) relaxation factor.
    tol : float
        Convergence of the fixed point: the change of the interface traction in one pass,
        relative to the traction, in the L2 norm on the reference surface. The threshold's
        relative error from the coupling is about this size (``validation/coupling_*``).
    max_iter : int
        Passes allowed per fixed point before :class:`CouplingError`.
    mesh : GradedSpec, MeshSpec or None
        Flow mesh: the graded Delaunay mesh (default ``GradedSpec()``: Gamma to ~1e-4,
        moved by a stiffened harmonic extension, remeshed below its angle bounds) or the
        structured block mesh (``MeshSpec``).
    lam_rtol : float
        The threshold's refinement stops when the parabola through the bracket predicts
        a gain of ``lam`` below this, relative.
    search : {"surrogate", "march"}
        How :func:`coupled_threshold` finds the maximum of ``lam(w)``. ``"surrogate"``
        (default): each coupled state is placed at the maximum of the shell under the
        traction interpolated in ``w`` through the states so far (shell solves only;
        the Fig. 1c threshold in 6 flow solves instead of 10), the march taking over
        where that fails; a valve (an inner tube) and a shell nearly filling the tube
        (delta >= :data:`SURROGATE_DELTA_MAX`) march. ``"march"``: steps in ``w``
        until the maximum is bracketed, then parabolas.
    """

    shear: bool = True
    acceleration: str = ACCELERATION
    omega: float | None = None
    tol: float = COUPLING_TOL
    max_iter: int = 40
    mesh: GradedSpec | MeshSpec | None = None
    lam_rtol: float = 1e-5
    search: str = "surrogate"

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"search = {self.search!r} is not one of {SEARCHES}")
        if self.acceleration not in SCHEMES:
            raise ValueError(f"acceleration = {self.acceleration!r} is not one of {SCHEMES}")
        if not (0.0 < self.tol < COUPLING_TOL_MAX):
            raise ValueError(
                f"tol = {self.tol} is outside the allowed range (0, {COUPLING_TOL_MAX})"
            )
        if isinstance(self.max_iter, bool) or not (1 <= int(self.max_iter) <= 1000):
            raise ValueError(f"max_iter = {self.max_iter} is outside the allowed range [1, 1000]")
        if self.omega is not None:
            in_range("omega", self.omega, *OMEGA_RANGE, why="skfsi.limits.OMEGA_RANGE")
        if not (0.0 < self.lam_rtol < 0.1):
            raise ValueError(f"lam_rtol = {self.lam_rtol} is outside the allowed range (0, 0.1)")


@dataclass
class CoupledState:
    """A converged coupled equilibrium at rim displacement ``w`` (/ R).

    ``lam`` is the load multiplier (``Umax = lam / Scales.lam_per_umax``), ``q`` the
    shell's dofs, ``traction`` the converged interface traction per unit ``lam``,
    ``residuals`` the relative interface residual of each pass.
    """

    w: float
    lam: float
    q: np.ndarray
    traction: Traction
    iterations: int
    residuals: list[float] = field(default_factory=list)
    #: the shell's path tangent (dq/dw, dlam/dw) under the converged traction, frozen
    dq_dw: np.ndarray | None = None
    slope: float = math.nan
    #: the flow's axial force on the converged shape / (mu Umax Rc), at unit speed
    drag: float = math.nan
    #: sign of the w-controlled system's Schur complement: it flips at each fold in w,
    #: so states of one sheet of the path between two folds share it
    fold_sign: float = math.nan
    #: the flow on the converged shape, at unit speed (its pressures, e.g. the valve's)
    solution: object = field(default=None, repr=False)


class CoupledCap:
    """The coupled problem of one shell in one tube (dimensionless).

    Parameters
    ----------
    model : CapModel
        The shell (free rim).
    R_over_Rc : float
        Shell radius in tube radii: lengths go from the shell's units to the flow's.
    options : CouplingOptions
    domain : FlowDomain, optional
        The fluid's domain (lengths in Rc, the pole at x = 0): the open tube meshed with
        ``options.mesh`` (default), or a valve's (:meth:`FlowDomain.from_scene`), whose
        spec then replaces ``options.mesh``.
    """

    def __init__(
        self,
        model: CapModel,
        R_over_Rc: float,
        options: CouplingOptions,
        domain: FlowDomain | None = None,
    ) -> None:
        if model.rim != "free":
            raise ValueError("the coupling needs the free-rim cap (rim = 'free')")
        self.model = model
        self.domain = _domain(domain, options)
        self.length_scale = float(R_over_Rc)
        self.force_scale = 1.0 / self.length_scale**2
        self.options = options
        # Under rim-displacement control the fixed point contracts strongly (the shape is
        # set by w, the traction's magnitude is the unknown lam): a full first step is safe.
        omega = 1.0 if options.omega is None else options.omega
        kw = {("omega" if options.acceleration == "constant" else "omega0"): omega}
        self.acceleration = make_acceleration(options.acceleration, **kw)
        self._solver: StokesSolver | None = None
        self.flow_solves = 0
        self.remeshes = 0
        self.min_angle_deg = math.inf
        self.flow_seconds = 0.0
        self.last_drag = math.nan  # axial force of the last flow solve / (mu Umax Rc)
        self.last_solution = None  # the last flow solve's FlowSolution (unit speed)
        # L2 weights of the reference surface at the Gauss points: sqrt(w_g L sin s)
        L = np.diff(model.s)
        area = GAUSS_W[None, :] * L[:, None] * np.sin(model.gauss_s)
        self._weight = np.sqrt(np.concatenate([area.ravel(), area.ravel()]))

    # --- the flow side ------------------------------------------------------------

    def unit_traction(
        self,
        q: np.ndarray,
        lam: float = math.nan,
        same: bool = False,
        seal: tuple[float, np.ndarray] | None = None,
    ) -> Traction:
        """Traction of unit-speed Stokes flow on the shape ``q``, per unit ``lam``.

        ``same``: a later pass of one fixed point. The flow mesh is then only moved (its
        angle bounds relaxed to :data:`PASS_ANGLES`; an inverted triangle still
        remeshes): a remesh changes the discretisation, and a fixed point whose map
        jumps with it stalls at the size of that jump. ``seal``: the valve sealed by the
        shell's face, ``(s, lip)``: the material point ``s`` on the inner tube's lip
        (``lip``, in Rc), a vertex of the flow's obstacle there (:func:`meridian`).
        """
        t0 = time.perf_counter()
        try:
            curve, s_vertices = meridian(self.model, q, self.length_scale, seal)
            if self._solver is None:
                tube = self.domain.mesh(curve)
                self._solver = StokesSolver(tube, degree=self.domain.degree)
            else:
                # same topology while the mesh's quality allows, else a fresh mesh
                bounds = PASS_ANGLES if same else (None, None)
                tube = self.domain.move(self._solver.tube, curve, *bounds)
                self.remeshes += tube.remeshed
        except ValueError as exc:
            w = self.model.w(q)
            where = f"flow mesh at w/R = {w:.4g}"
            if isinstance(exc, TubeContact):
                why = f"the shell reaches the valve's inner tube: {exc}"
                raise LipContact(where, why, lam, exc.gap, w) from None
            why = f"the deformed shell is not admissible for the flow mesher: {exc}"
            raise CouplingError(where, why, lam) from None
        self.min_angle_deg = min(self.min_angle_deg, tube.quality()["min_angle_deg"])
        sol = self._solver.solve(tube)
        self.flow_solves += 1
        self.last_drag = sol.drag
        self.last_solution = sol
        # the consistent nodal reaction (it converges like the drag, rim included); for
        # the pressure alone its component normal to the faces (skfsi.flow.drag_parts)
        points = sol.nodes
        forces = sol.force if self.options.shear else nodal_parts(sol)[0]
        s_points = material_coordinates(curve, s_vertices, points)
        T = traction_from_forces(self.model, q, s_points, forces, self.force_scale)
        self.flow_seconds += time.perf_counter() - t0
        return T

    def kept_solution(self):
        """The last flow solution without its factors and bases (rebuilt on demand): what
        a converged state keeps of its flow (the pressures), for a few MB, not the LU's
        tens."""
        sol = self.last_solution
        # a copy goes through FlowSolution's __getstate__, which leaves both out
        return None if sol is None else copy.deepcopy(sol)

    # --- the fixed point at one w ----------------------------------------------------

    def _vec(self, T: Traction) -> np.ndarray:
        return np.concatenate([T.tn.ravel(), T.tt.ravel()]) * self._weight

    def traction_of(self, x: np.ndarray) -> Traction:
        """The traction of a weighted vector of :meth:`fixed_point`."""
        return self._traction(x)

    def _traction(self, x: np.ndarray) -> Traction:
        x = x / self._weight
        n = x.size // 2
        shape = self.model.gauss_s.shape
        return Traction(x[:n].reshape(shape), x[n:].reshape(shape))

    def fixed_point(self, label: str, T0: Traction, lam0: float, shell_pass, flow_pass=None):
        """Passes shell -> Stokes -> transfer from the traction ``T0`` until ``options.tol``.

        ``shell_pass(T, k, where)`` solves the shell under ``T`` in pass ``k`` and returns
        ``(q, lam, state)``; ``flow_pass(q, lam, same, state)`` the unit traction on that
        shell (default :meth:`unit_traction`; the sealed valve passes its seal). Returns
        ``(x, q, lam, state, passes, residuals)`` with ``x`` the converged (weighted)
        traction (:meth:`traction_of`); raises :class:`CouplingError` with the residual
        history where the shell fails or the iteration does not converge or diverges.
        """
        if flow_pass is None:

            def flow_pass(q, lam, same, state):
                return self.unit_traction(q, lam, same=same)

        opts = self.options
        x = self._vec(T0)
        lam = lam0
        self.acceleration.start()
        residuals: list[float] = []
        for k in range(1, opts.max_iter + 1):
            where = f"{label}, pass {k}"
            try:
                q, lam_k, state = shell_pass(self._traction(x), k, where)
                self.model.check_physical(q, where, lam_k)
            except ConvergenceError as exc:
                raise CouplingError(where, f"the shell failed: {exc}", lam, residuals) from None
            lam = lam_k
            Hx = self._vec(flow_pass(q, lam, k > 1, state))
            res = float(np.linalg.norm(Hx - x) / np.linalg.norm(Hx))
            residuals.append(res)
            if res < opts.tol:
                return x, q, lam, state, k, residuals
            if not np.isfinite(res) or (k > 3 and res > 1e3 * min(residuals)):
                break  # diverging: stop before the shell is driven somewhere absurd
            x = self.acceleration.update(x, Hx)
        raise CouplingError(
            label,
            f"the {opts.acceleration} iteration did not converge to {opts.tol:g} in "
            f"{len(residuals)} passes",
            lam,
            residuals,
        )

    def solve_at(self, w: float, q0: np.ndarray, lam0: float, T0: Traction) -> CoupledState:
        """Converge the coupled equilibrium at rim displacement ``w`` from a guess.

        Raises :class:`CouplingError` with the residual history if the fixed point does
        not converge in ``options.max_iter`` passes, or if the shell or the flow fails.
        """
        last = {"q": q0, "lam": lam0}

        def shell_pass(T: Traction, k: int, where: str):
            st: State = equilibrium_at_w(self.model.loaded(T), last["q"], last["lam"], w, where)
            last.update(q=st.q, lam=st.lam)
            return st.q, st.lam, st

        x, q, lam, st, k, residuals = self.fixed_point(
            f"coupled equilibrium at w/R = {w:.5g}", T0, lam0, shell_pass
        )
        T = self._traction(x)
        return CoupledState(
            w,
            lam,
            q,
            T,
            k,
            residuals,
            st.dq_dw,
            st.slope,
            self.last_drag,
            st.fold_sign,
            self.kept_solution(),
        )

    def _shell_at_load(self, T: Traction, q: np.ndarray, lam0: float, lam: float, at: str):
        """The shell under ``T`` carried from ``(q, lam0)`` to ``lam`` (load control; the
        path is strongly softening near the threshold)."""
        return newton_to_load(self.model.loaded(T), q, lam0, lam, where=at)

    def solve_at_load(
        self, lam: float, q0: np.ndarray, T0: Traction, lam0: float = 0.0, where: str = ""
    ) -> CoupledState:
        """Converge the coupled equilibrium at a prescribed flow speed ``lam`` (load control).

        The paper's protocol: the flow rate is given and the shape follows. Near the
        threshold the shell's tangent stiffness vanishes and the fixed point stops
        contracting; beyond it there is no nearby equilibrium. Either way a
        :class:`CouplingError` is raised, carrying the residual history.
        """
        last = {"q": q0}

        def shell_pass(T: Traction, k: int, at: str):
            # the first pass carries the shell from lam0; later passes start at lam
            q = self._shell_at_load(T, last["q"], lam0 if k == 1 else lam, lam, at)
            last["q"] = q
            return q, lam, None

        x, q, _, _, k, residuals = self.fixed_point(
            f"coupled equilibrium at lam = {lam:.6g}{where}", T0, lam, shell_pass
        )
        return CoupledState(
            self.model.w(q),
            lam,
            q,
            self._traction(x),
            k,
            residuals,
            drag=self.last_drag,
            solution=self.kept_solution(),
        )


def _domain(domain: FlowDomain | None, options: CouplingOptions) -> FlowDomain:
    """The coupled problem's flow domain: ``domain``, or the open tube of ``options.mesh``
    (default: the coupled discretisation, :data:`skfsi.flow.domain.COUPLED_DEGREE` on
    the graded mesh of size :data:`~skfsi.flow.domain.COUPLED_SIZE`)."""
    if domain is None:
        spec = GradedSpec(size=COUPLED_SIZE) if options.mesh is None else options.mesh
        return FlowDomain(None, spec, COUPLED_DEGREE)
    if not isinstance(domain, FlowDomain):
        raise ValueError(f"domain must be a skfsi.flow.FlowDomain, got {type(domain).__name__}")
    if options.mesh is not None and options.mesh != domain.spec:
        raise ValueError(
            "options.mesh and domain.spec are two different flow meshes: give the spec in "
            "one place (FlowDomain.from_scene(scene, spec))"
        )
    return domain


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


@dataclass
class CoupledExtremum:
    """The maximum (the threshold) or minimum (the reset) of ``lam(w)`` along the coupled
    path, and the path that found it (dimensionless: ``lam`` in ``dp_b``, ``w`` in R).

    The solver's record, not a threshold type of its own: :func:`skfsi.coupling.predict_threshold`
    turns the maximum into the :class:`~skfsi.coupling.Threshold` (SI) of levels 2 and 3.
    """

    lam: float
    w: float
    state: CoupledState
    path: list[CoupledState]
    one_way_lam: float
    one_way_w: float
    flow_solves: int
    remeshes: int
    min_angle_deg: float
    seconds: float
    flow_seconds: float
    #: the valve: the march met the inner tube's lip before any maximum of lam(w) (the
    #: shell closes the valve without snapping; ``lam``, ``w`` are then the last state
    #: the open valve's mesh takes, within ``GAP_MIN`` + one step of the lip)
    rim_reaches_lip: bool = False
    #: distance (Rc) of the returned state's shell from the inner tube's lip (inf: none)
    lip_gap: float = math.inf


def _along_tangent(st, w: float) -> tuple[np.ndarray, float]:
    """``(q, lam)`` of the state ``st`` moved along its own path tangent to ``w``."""
    if st.dq_dw is None or not np.isfinite(st.slope):
        return st.q, st.lam
    return st.q + st.dq_dw * (w - st.w), st.lam + st.slope * (w - st.w)


def _guess(path: list[CoupledState], w: float) -> tuple[np.ndarray, float, Traction]:
    """Predictor at ``w`` from the converged state nearest to it.

    The shape and the load move along that state's own path tangent (the shell's, under
    its converged traction held fixed); the traction, which the tangent does not know,
    is extrapolated linearly through the two nearest states.
    """
    near = sorted(path, key=lambda st: abs(st.w - w))[:2]
    a = near[0]
    q, lam = _along_tangent(a, w)
    if len(near) < 2 or near[1].w == a.w:
        return q, lam, a.traction
    ta, tb = a.traction, near[1].traction
    f = (w - a.w) / (near[1].w - a.w)
    return q, lam, Traction(ta.tn + f * (tb.tn - ta.tn), ta.tt + f * (tb.tt - ta.tt))


def _interpolated(path: list[CoupledState], w: float, order: int = 3) -> Traction:
    """The traction at ``w`` interpolated in ``w`` (Lagrange) through the ``order``
    converged states nearest to it: how the flow's traction follows the shape along the
    coupled path, which the shell under a frozen traction does not see, to second order."""
    near: list[CoupledState] = []
    for st in sorted(path, key=lambda st: abs(st.w - w)):
        if all(abs(st.w - o.w) > 1e-12 * max(1.0, abs(w)) for o in near):
            near.append(st)
        if len(near) == order:
            break
    tn = np.zeros_like(near[0].traction.tn)
    tt = np.zeros_like(near[0].traction.tt)
    for i, st in enumerate(near):
        c = math.prod((w - o.w) / (st.w - o.w) for j, o in enumerate(near) if j != i)
        tn += c * st.traction.tn
        tt += c * st.traction.tt
    return Traction(tn, tt)


def _surrogate_at(model, path: list[CoupledState], w: float, near) -> tuple[State, Traction] | None:
    """The shell at ``w`` under :func:`_interpolated`'s traction, from the state ``near``
    moved along its tangent, and that traction; None where the shell solve fails."""
    T = _interpolated(path, w)
    q0, lam0 = _along_tangent(near, w)
    try:
        st = equilibrium_at_w(model.loaded(T), q0, lam0, w, f"surrogate at w/R = {w:.5g}")
    except ConvergenceError:
        return None
    return st, T


def _surrogate_maximum(
    model, path: list[CoupledState], h: float, rtol: float, reach: float
) -> Root | None:
    """The maximum over ``w`` of the shell's ``lam`` under :func:`_interpolated`'s traction
    (shell solves only: a surrogate of the coupled ``lam(w)`` that every converged state
    makes exact at its own ``w``), searched from the best state in steps of ``h`` and
    refined by parabolas to a gain below ``rtol``; None where a shell solve fails or no
    maximum is found within 40 steps. The root's data: the shell's state and the traction.

    The interpolation is trusted within ``reach`` of the states: where the surrogate still
    rises there, that edge is returned (a step towards the maximum, not the maximum).
    """
    start = max(path, key=lambda st: st.lam)
    lo = min(st.w for st in path) - reach
    hi = max(st.w for st in path) + reach

    def evaluate(w: float, near: Sample):
        out = _surrogate_at(model, path, w, near.data[0])
        return None if out is None else (out[0].lam, out)

    def sample(w: float, near: Sample) -> Sample | None:
        out = evaluate(w, near)
        return None if out is None else Sample(w, out[0], out[1])

    b = Sample(start.w, start.lam, (start, start.traction))
    a, c = sample(b.x - h, b), sample(b.x + h, b)
    for _ in range(40):
        if a is None or c is None:
            return None
        if b.f >= a.f and b.f >= c.f:
            return parabolic_maximum(evaluate, a, b, c, rtol=rtol)
        if c.f > b.f:
            if c.x >= hi:
                return Root(c, 0, converged=False, note="the trusted range's edge")
            a, b = b, c
            c = sample(min(b.x + h, hi), b)
        else:
            if a.x <= lo:
                return Root(a, 0, converged=False, note="the trusted range's edge")
            b, c = a, b
            a = sample(max(b.x - h, lo), b)
    return None


def _by_surrogate(problem: CoupledCap, at, path: list[CoupledState], w1: float, rtol: float):
    """The coupled maximum of ``lam(w)`` by surrogates (:func:`_surrogate_maximum`).

    The first two coupled states at the one-way limit point ``w1`` and
    :data:`SURROGATE_OFFSET` below it; each next one at the
    maximum of the surrogate through the states so far, from the surrogate's shell state
    and traction (so its fixed point starts within the interpolation's error), until the
    surrogate predicts a gain over the best state below ``rtol`` (relative) and the best
    state has a converged one on each side (lower: it is the best; where one side has
    none, a state is added there, as far from it as the nearest). Returns the best
    state, or None (the march takes over) after
    :data:`SURROGATE_STATES` states, where a surrogate fails or reaches the edge of its
    trusted range, or where its maximum is not bracketed by converged states.
    """
    # two states to start: a surrogate through one alone is the shell under that
    # state's traction frozen, whose limit point is not the coupled one
    at(w1)
    at((1.0 - SURROGATE_OFFSET) * w1)
    for _ in range(SURROGATE_STATES - 2):
        best = max(path, key=lambda st: st.lam)
        v = _surrogate_maximum(problem.model, path, 0.02 * w1, 0.01 * rtol, 0.15 * w1)
        if v is None:
            return None
        if v.f - best.lam <= rtol * abs(best.lam):
            # only a maximum bracketed by converged states, as the march's: the
            # surrogate's own maximum may be an artefact of its interpolation far from
            # the states (theta 90 deg, delta 0.95: 45 % below the march's)
            below = [st.w for st in path if st.w < best.w]
            above = [st.w for st in path if st.w > best.w]
            if below and above:
                return best
            # a state on the open side, as far as the nearest on the other (from the
            # surrogate there: one pass where the interpolation holds)
            d = min(abs(x - best.w) for x in below + above)
            w = best.w + (d if not above else -d)
            out = _surrogate_at(problem.model, path, w, best)
            if out is None:
                return None
            st, T = out
            path.append(problem.solve_at(w, st.q, st.lam, T))
            continue
        if v.note:  # the trusted range's edge: a step, the march brackets from there
            return None
        st, T = v.data
        path.append(problem.solve_at(v.x, st.q, st.lam, T))
    return None


def _result(
    problem: CoupledCap,
    best: CoupledState,
    path: list[CoupledState],
    one_way_lam: float,
    one_way_w: float,
    t0: float,
    rim_reaches_lip: bool = False,
) -> CoupledExtremum:
    """The extremum ``best`` of the coupled ``path`` (sorted in w here) with the costs."""
    path.sort(key=lambda st: st.w)
    domain = getattr(problem, "domain", None)
    gap = math.inf
    if domain is not None and domain.inner is not None:
        gap = domain.lip_gap(meridian(problem.model, best.q, problem.length_scale)[0])
    return CoupledExtremum(
        best.lam,
        best.w,
        best,
        path,
        one_way_lam,
        one_way_w,
        problem.flow_solves,
        problem.remeshes,
        problem.min_angle_deg,
        time.perf_counter() - t0,
        problem.flow_seconds,
        rim_reaches_lip,
        gap,
    )


def _extremum(
    at: Callable[[float], CoupledState],
    points: list[CoupledState],
    span: float,
    sign: float,
    refuse: Callable[[float], str | None],
    min_span: float,
    where: str,
    lam_rtol: float,
) -> CoupledState:
    """The maximum (``sign = 1``) or minimum (``-1``) of ``lam(w)`` along the coupled path.

    March from ``points`` in steps of ``span`` (halved where ``at`` fails, down to
    ``min_span``) towards the best state until it has a worse one on each side
    (``refuse(w)``: why not to go to ``w``, or None); then refine by the vertex of the
    parabola through the bracket until the gain it predicts is below ``lam_rtol`` (lam
    is flat there, w need not be). ``at(w)`` is the coupled equilibrium at ``w``.
    """

    def y(st: CoupledState) -> float:
        return sign * st.lam

    kind = "maximum" if sign > 0 else "minimum"
    while True:
        points.sort(key=lambda st: st.w)
        i = max(range(len(points)), key=lambda k: y(points[k]))
        if 0 < i < len(points) - 1:
            break
        if len(points) > 40:
            raise CouplingError(where, f"no {kind} of lam(w) found", points[i].lam)
        w_new = points[-1].w + span if i == len(points) - 1 else points[0].w - span
        why = refuse(w_new)
        if why is not None:
            raise CouplingError(where, why, points[i].lam)
        try:
            points.append(at(w_new))
        except CouplingError:
            span *= 0.5  # past a fold in w, or too large a step for the predictor
            if span < min_span:
                raise
    def evaluate(w: float, near: Sample):
        st = at(w)
        return y(st), st

    def warn(exc: BaseException, v: Vertex, b: Sample) -> None:
        # keep the bracket's best, a converged state, and say what it may miss
        warnings.warn(
            f"{where}: the refinement of the {kind} stopped at w/R = {v.x:.4g} (the "
            f"coupled solve failed: {' '.join(str(exc).split())[:200]}); the result is "
            f"the bracket's best point, which the parabola through the bracket puts "
            f"{100.0 * (v.f - b.f) / abs(b.f):.2g} % from the {kind} (another acceleration "
            "or a looser tol may converge there)",
            SkfsiWarning,
            stacklevel=3,
        )

    bracket = (Sample(p.w, y(p), p) for p in points[i - 1 : i + 2])
    best = parabolic_maximum(
        evaluate, *bracket, rtol=lam_rtol, errors=(CouplingError,), on_error=warn
    )
    return best.data


def coupled_threshold(
    model: CapModel,
    R_over_Rc: float,
    options: CouplingOptions | None = None,
    domain: FlowDomain | None = None,
    *,
    problem: CoupledCap | None = None,
) -> CoupledExtremum:
    """Snapping threshold of the coupled problem: the maximum of ``lam`` over ``w``.

    1. One flow solve on the undeformed cap gives its traction; the shell under that
       frozen (follower) traction gives the one-way limit point ``(w1, lam1)``.
    2. ``options.search = "surrogate"`` (the default; not in a valve, nor for delta >=
       :data:`SURROGATE_DELTA_MAX`): the coupled
       equilibria at ``w1`` and ``0.98 w1``; then, repeatedly, the maximum over ``w`` of
       the shell under the traction interpolated in ``w`` through the converged states
       (quadratic through the three nearest: how the flow follows the shape, which a
       frozen traction misses; shell solves only, within ``0.15 w1`` of the states) is
       where the next coupled equilibrium is converged, from that shell state and
       traction, until the surrogate predicts a gain below ``options.lam_rtol`` over the
       best state. The Fig. 1c shell: 1 + 2 + 2 + 1 flow solves
       (``validation/coupling_search.py``). Where a surrogate or a fixed point fails, or
       after :data:`SURROGATE_STATES` states, the march below goes on from the states.
    3. The march (``"march"``, a valve, or the fallback): the coupled equilibrium is
       converged at ``w = 0.85 w1`` and then in steps of ``0.15 w1`` up (or down, where
       ``lam`` falls at once) until the best state has a lower one on each side, each
       warm-started along the nearest state's tangent (and the quasi-Newton columns of
       the previous ones); the bracketed maximum is refined by parabolic interpolation
       in ``w`` until the parabola predicts a gain below ``options.lam_rtol``.

    In a valve (``domain`` with an inner tube) the march may meet the lip before lam(w)
    has a maximum (the flow mesher refuses a shell within ``GAP_MIN`` of the tube:
    :class:`LipContact`, the step halved down to a hundredth of ``w1``): the valve then
    closes without snapping, and the result says so (``rim_reaches_lip``), its ``lam``
    and ``w`` those of the last state before the lip.

    ``problem``: a :class:`CoupledCap` to use (its flow solver and mesh reused, e.g. by
    the valve's loop); ``model``, ``R_over_Rc``, ``options`` and ``domain`` are then its.
    """
    t0 = time.perf_counter()
    if problem is None:
        options = options or CouplingOptions()
        problem = CoupledCap(model, R_over_Rc, options, domain)
    else:
        model, options = problem.model, problem.options
    return _threshold(problem, model, options, t0)


def _threshold(problem: CoupledCap, model, options, t0: float) -> CoupledExtremum:
    """:func:`coupled_threshold` on a coupled problem (its flow solver reused)."""
    q_rest = np.zeros(model.ndof)
    T_rest = problem.unit_traction(q_rest, 0.0)
    one_way = snap(model.loaded(T_rest))
    w1, lam1 = one_way.w_s, one_way.lam_s
    states_1 = one_way.path.states

    path: list[CoupledState] = []

    def at(w: float) -> CoupledState:
        if path:
            q, lam, T = _guess(path, w)
        else:  # the nearest state of the one-way path, moved along its tangent to w
            q, lam = _along_tangent(min(states_1, key=lambda s: abs(s.w - w)), w)
            T = T_rest
        st = problem.solve_at(w, q, lam, T)
        path.append(st)
        return st

    # a valve marches: its coupled maximum lies far from the one-way limit point (24 %
    # below it for Fig. 1c, xi = 0.6), beyond the surrogate's reach (20 flow solves
    # there against the march's 17)
    valve = getattr(getattr(problem, "domain", None), "inner", None) is not None
    delta = getattr(problem, "length_scale", 0.0) * math.sin(getattr(model, "theta", 0.0))
    if options.search == "surrogate" and not valve and delta < SURROGATE_DELTA_MAX:
        try:
            best = _by_surrogate(problem, at, path, w1, options.lam_rtol)
        except CouplingError:  # a fixed point failed, or the valve's lip: march instead
            best = None
        if best is not None:
            return _result(problem, best, path, lam1, w1, t0)
        # the march as if alone (its predictors from its own states: the surrogate's,
        # near w1, extrapolate badly where the maximum lies far from it)
        path.clear()
    # the first state: at 0.85 w1, or (a valve whose lip is nearer) closer to the start
    for f in (0.85, 0.5, 0.25, 0.1):
        try:
            first = at(f * w1)
            break
        except LipContact:
            if f == 0.1:
                raise
    # 2. bracket: march in w (up, or down if lam falls at once) until the best state
    # has a lower one on each side; 3. refine it by parabolas
    try:
        best = _extremum(
            at,
            [first],
            0.15 * w1,
            1.0,
            lambda w: "lam(w) falls from the unloaded state on" if w <= 0.0 else None,
            0.01 * w1,
            "coupled threshold",
            options.lam_rtol,
        )
    except LipContact:
        # lam(w) still rising where the shell meets the lip: the valve closes unsnapped
        best = max(path, key=lambda st: st.w)
        return _result(problem, best, path, lam1, w1, t0, rim_reaches_lip=True)
    return _result(problem, best, path, lam1, w1, t0)


def coupled_minimum(
    model: CapModel,
    R_over_Rc: float,
    guide: list[State],
    seed: State,
    options: CouplingOptions | None = None,
    domain: FlowDomain | None = None,
    *,
    problem: CoupledCap | None = None,
) -> CoupledExtremum:
    """The minimum of ``lam(w)`` on one sheet of the coupled path: the reset.

    The snapped cap's inverted branch starts at its zero-load equilibrium; under a
    reversed flow (Stokes is reversible: the traction of the reversed flow is minus the
    forward one, i.e. ``lam < 0``) the rim moves back and the load reaches a minimum,
    the reverse flow that snaps the cap back. Rim-displacement control cannot get there
    from the snapping maximum (the path folds in ``w`` on the way, and for the shells
    checked it does not connect to the stable inverted branch at all), so the coupled
    march starts on that sheet (no fold in ``w``):

    1. the coupled equilibrium at ``seed.w`` from ``seed`` (a state of a shell path on
       that sheet, e.g. the minimum under a uniform pressure, ``guide`` its states), its
       lam rescaled by the mean normal traction of its shape; where that solve fails,
       from the guide states a quarter, a half and three quarters of the guide away;
    2. steps in ``w`` of a tenth of the guide's ``w`` range, predicted along the
       nearest converged state's tangent, until the lowest state has a higher one on each
       side; a step that fails, or whose state belongs to another sheet (the sign of the
       w-controlled Schur complement changes at each fold), is halved;
    3. parabolic refinement of the minimum until it predicts a gain below
       ``options.lam_rtol``.

    Returns a :class:`CoupledExtremum` whose ``lam`` and ``w`` are the minimum's
    (``one_way_lam``/``one_way_w``: the seed's). Raises :class:`CouplingError` where the
    flow mesher refuses a shape or no minimum is bracketed.

    ``problem``: a :class:`CoupledCap` to use (e.g. the valve's lifted cap, whose flow
    sees the shell's face in the window); ``model``, ``R_over_Rc``, ``options`` and
    ``domain`` are then its.
    """
    t0 = time.perf_counter()
    if problem is None:
        options = options or CouplingOptions()
        problem = CoupledCap(model, R_over_Rc, options, domain)
    else:
        model, options = problem.model, problem.options
    ws = np.array([st.w for st in guide] + [seed.w])
    span = 0.1 * float(ws.max() - ws.min())
    if not span > 0.0:
        raise CouplingError("coupled reset", "the guide has no extent in w", seed.lam)
    path: list[CoupledState] = []
    # the seed, or (where its coupled solve fails) guide states on the way from the
    # seed to the guide's far end, a quarter of the guide at a time
    ordered = sorted(guide, key=lambda st: abs(st.w - seed.w))
    starts = [seed] + [ordered[int(f * (len(ordered) - 1))] for f in (0.25, 0.5, 0.75)]
    for k, start in enumerate(starts):
        T0 = problem.unit_traction(start.q, 0.0)
        scale = abs(float(np.mean(T0.tn)))
        try:
            first = problem.solve_at(start.w, start.q, start.lam / scale, T0)
            break
        except CouplingError:
            if k == len(starts) - 1 or not guide:
                raise
    path.append(first)
    sheet = first.fold_sign

    def at(w: float) -> CoupledState:
        st = problem.solve_at(w, *_guess(path, w))
        if st.fold_sign != sheet:
            raise CouplingError(
                f"coupled reset at w/R = {w:.5g}", "the state left the sheet of the seed", st.lam
            )
        path.append(st)
        return st

    # the coupled minimum lies off the uniform pressure's by a fraction of the guide:
    # 0.2 of it for the designs near the bistability limit (a short guide: the 120
    # mL/min and theta 25 deg designs of validation/design_valve.py, whose resets
    # 2 spans missed), so the search reaches RESET_REACH spans below it
    w_lo = float(ws.min()) - RESET_REACH * span
    w_hi = float(ws.max()) + 2.0 * span
    best = _extremum(
        at,
        [first],
        span,
        -1.0,
        lambda w: (
            None
            if w_lo < w < w_hi
            else f"no minimum of lam(w) within w/R in [{w_lo:.4g}, {w_hi:.4g}]"
        ),
        0.002 * float(ws.max() - ws.min()),
        "coupled reset",
        options.lam_rtol,
    )
    return _result(problem, best, path, seed.lam / scale, seed.w, t0)
