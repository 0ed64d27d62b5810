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
(:func:`~skfsi.coupling.coupled_threshold`, :mod:`skfsi.coupling.coupled`).

This module holds the problem: its options (:class:`CouplingOptions`), one coupled
equilibrium (:class:`CoupledState`), the coupled cap with its fixed point at a rim
displacement or at a load (:class:`CoupledCap`) and its errors.
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..flow import FlowDomain, StokesSolver
from ..flow.accuracy import nodal_parts
from ..flow.domain import COUPLED_DEGREE, COUPLED_SIZE
from ..mesh import GradedSpec, TubeContact
from ..numerics.continuation import State, equilibrium_at_w, newton_to_load
from ..shell.element import GAUSS_W
from ..shell.loads import Traction
from ..shell.model import CapModel
from .acceleration import make_acceleration
from .options import SEARCHES, CouplingOptions
from .transfer import material_coordinates, meridian, traction_from_forces

__all__ = [
    "CouplingOptions",
    "CouplingError",
    "LipContact",
    "CoupledState",
    "CoupledCap",
    "SEARCHES",
    "PASS_ANGLES",
]


#: Angle bounds (deg) of the flow mesh while the passes of one fixed point move it.
PASS_ANGLES = (3.0, 170.0)
#: A fixed point trusting the contraction (``trust_contraction``) stops at a pass whose
#: bound on the error of its new traction, ``c / (1 - c)`` times its residual with ``c``
#: the largest contraction measured on the problem, is below ``tol`` by this factor.
CONTRACTION_SAFETY = 10.0
#: ... and only while the measured contraction is below this.
CONTRACTION_MAX = 0.1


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
    #: where the contraction's bound ended the fixed point (its residual above ``tol``):
    #: that bound on the traction's relative error (:meth:`CoupledCap.fixed_point`)
    error_bound: float = math.nan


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
        #: the largest contraction of the fixed-point map measured between two passes,
        #: ``|H(x_k) - H(x_k-1)| / |x_k - x_k-1|`` (0: none measured yet)
        self.contraction = 0.0
        self.last_bound = math.nan  # the last fixed point's bound, where it ended on it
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
        # a copy goes through FlowSolution's __getstate__, which leaves both out; shallow:
        # its arrays are shared with the solve's, which no later solve changes (each
        # makes its own), and a deep copy cost ~4 ms a state (the Fig. 1c threshold: 3)
        return None if sol is None else copy.copy(sol)

    def state_solution(self, st: CoupledState):
        """The flow on the state's own shape: :attr:`CoupledState.solution`, or, where the
        contraction's bound ended its fixed point (the kept flow is then its last pass's
        shape, not ``st.q``), one flow solve on ``st.q``. What needs the flow's response
        about the state (:mod:`skfsi.coupling.flow_stiffness`) needs the flow on its shape."""
        if math.isnan(st.error_bound) and st.solution is not None:
            return st.solution
        self.unit_traction(st.q, st.lam)
        return self.kept_solution()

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

    def fixed_point(
        self,
        label: str,
        T0: Traction,
        lam0: float,
        shell_pass,
        flow_pass=None,
        *,
        trust_contraction: bool = False,
    ):
        """Passes shell -> Stokes -> transfer from the traction ``T0`` until ``options.tol``.

        ``shell_pass(T, k, where)`` solves the shell under ``T`` in pass ``k`` and returns
        ``(q, lam, state)``; ``flow_pass(q, lam, same, state)`` the unit traction on that
        shell (default :meth:`unit_traction`; the sealed valve passes its seal). Returns
        ``(x, q, lam, state, passes, residuals)`` with ``x`` the converged (weighted)
        traction (:meth:`traction_of`); raises :class:`CouplingError` with the residual
        history where the shell fails or the iteration does not converge or diverges.

        Every pass after the first measures the map's contraction ``c`` (kept, the
        largest, in :attr:`contraction`). ``trust_contraction``: a pass whose residual
        ``r`` is above ``tol`` but whose new traction ``H(x)`` is within
        ``c / (1 - c) r`` of the fixed point (a contraction's a-posteriori bound) below
        ``tol`` / :data:`CONTRACTION_SAFETY` ends the iteration with ``H(x)`` and the
        shell under it (a shell solve instead of a flow solve; ``c`` <
        :data:`CONTRACTION_MAX`, measured on this or an earlier fixed point of the
        problem).
        """
        if flow_pass is None:

            def flow_pass(q, lam, same, state):
                return self.unit_traction(q, lam, same=same)

        opts = self.options
        x = self._vec(T0)
        lam = lam0
        self.acceleration.start()
        residuals: list[float] = []
        prev = None
        self.last_bound = math.nan
        for k in range(1, opts.max_iter + 1):
            where = f"{label}, pass {k}"
            q, lam, state = self._shell(shell_pass, self._traction(x), k, where, lam, residuals)
            Hx = self._vec(flow_pass(q, lam, k > 1, state))
            res = float(np.linalg.norm(Hx - x) / np.linalg.norm(Hx))
            residuals.append(res)
            self._measure(prev, x, Hx)
            prev = (x, Hx)
            if res < opts.tol:
                return x, q, lam, state, k, residuals
            bound = self._bound(res) if trust_contraction else math.inf
            if CONTRACTION_SAFETY * bound < opts.tol:
                where = f"{label}, the shell under pass {k}'s traction"
                q, lam, state = self._shell(
                    shell_pass, self._traction(Hx), k + 1, where, lam, residuals
                )
                self.last_bound = bound
                return Hx, q, lam, state, k, residuals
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

    def _shell(self, shell_pass, T: Traction, k: int, where: str, lam: float, residuals):
        """``shell_pass(T, k, where)`` of a fixed point, its shape checked; a failure is a
        :class:`CouplingError` with the residuals so far (``lam`` the last pass's)."""
        try:
            q, lam_k, state = shell_pass(T, k, where)
            self.model.check_physical(q, where, lam_k)
        except ConvergenceError as exc:
            raise CouplingError(where, f"the shell failed: {exc}", lam, residuals) from None
        return q, lam_k, state

    def _bound(self, res: float) -> float:
        """The contraction's bound on the error of a pass's new traction (residual
        ``res``), inf while no contraction below :data:`CONTRACTION_MAX` is measured."""
        c = self.contraction
        return c / (1.0 - c) * res if 0.0 < c < CONTRACTION_MAX else math.inf

    def _measure(self, prev, x: np.ndarray, Hx: np.ndarray) -> None:
        """Keep the contraction between the pass before (``prev = (x, H(x))``) and this."""
        if prev is not None:
            dx = float(np.linalg.norm(x - prev[0]))
            if dx > 0.0:
                c = float(np.linalg.norm(Hx - prev[1])) / dx
                self.contraction = max(self.contraction, c)

    def solve_at(
        self,
        w: float,
        q0: np.ndarray,
        lam0: float,
        T0: Traction,
        *,
        trust_contraction: bool = False,
    ) -> CoupledState:
        """Converge the coupled equilibrium at rim displacement ``w`` from a guess.

        Raises :class:`CouplingError` with the residual history if the fixed point does
        not converge in ``options.max_iter`` passes, or if the shell or the flow fails.
        ``trust_contraction``: see :meth:`fixed_point` (the state's flow, ``drag`` and
        ``solution``, is then that of its last pass's shape).
        """
        last = {"q": q0, "lam": lam0}

        def shell_pass(T: Traction, k: int, where: str):
            st: State = equilibrium_at_w(self.model.loaded(T), last["q"], last["lam"], w, where)
            last.update(q=st.q, lam=st.lam)
            return st.q, st.lam, st

        x, q, lam, st, k, residuals = self.fixed_point(
            f"coupled equilibrium at w/R = {w:.5g}",
            T0,
            lam0,
            shell_pass,
            trust_contraction=trust_contraction,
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
            self.last_bound,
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


def _along_tangent(st, w: float) -> tuple[np.ndarray, float]:
    """``(q, lam)`` of the state ``st`` moved along its own path tangent to ``w``."""
    if st.dq_dw is None or not np.isfinite(st.slope):
        return st.q, st.lam
    return st.q + st.dq_dw * (w - st.w), st.lam + st.slope * (w - st.w)
