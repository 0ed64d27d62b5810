r"""Drag to a tolerance on one mesh: the dual-weighted residual, the corrected drag, refinement.

:func:`drag_to_tolerance` meshes the tube with :func:`skfsi.mesh.graded_mesh` at a size
factor chosen from ``rtol`` (:func:`start_size`: the measured error model of the
element), solves Stokes flow, and estimates the drag's error from the adjoint (the
obstacle at unit axial speed, one back-substitution) weighted by the residual of the
element one degree higher (:func:`skfsi.flow.estimate.drag_error`), plus the chords'
geometric error on curved faces. The drag reported, ``gamma``, is the adjoint-corrected
one: the mesh's drag plus the estimated error, the next degree's drag on that mesh
(and the curve's instead of the chords'). Its own error is the remainder of the
dual-weighted residual, :attr:`~skfsi.flow.estimate.DragError.corrected_bound`
(:data:`~skfsi.flow.estimate.REMAINDER` x the correction: the degree-k+1 drag's error
is a steady fraction, 0.05-0.21, of the degree-k one's on these meshes, graded for the
degree k + 1 (:data:`GRADING`); effectivity 1-3 on the 23 rows of
``validation/flow_convergence.py``, ``flow_effectivity.csv``).
It stops on the first mesh whose corrected drag's estimate meets ``rtol``; otherwise
the next mesh's sizes are set from the estimate's element indicators
(:func:`refinement`: the sizes that spread the allowed error evenly over the triangles
for the element's rate), and the mesh is made again.

The uncorrected drag stays in the result (``gamma_uncorrected``) with its own bound
(``gamma_uncorrected_error_estimate``: :data:`SAFETY` times the estimated error,
:attr:`~skfsi.flow.estimate.DragError.bound`, effectivity about :data:`SAFETY`).
``gamma_corrected`` is ``gamma`` (the key of the earlier versions, which reported the
uncorrected drag as ``gamma``).

The two-mesh estimate of the previous versions (two size factors sqrt 2 apart and an
assumed rate) is kept as an independent check in ``validation/flow_convergence.py``: it
needs two solves and overestimated the error 4-10x.

:func:`drag_parts` splits the drag into its pressure and shear parts.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..checks import ConvergenceError, positive
from ..geometry import Curve, obstacle_curve
from ..limits import FLOW_DELTA
from ..mesh import MIN_ANGLE_DEG, GradedSpec, SizeScale, graded_sizes
from ..mesh.delaunay import TIP_MAX, TIP_MIN
from ..result import Result, output, quantity
from .domain import FlowDomain
from .estimate import REMAINDER, SAFETY, DragError, drag_error
from .solution import OBSTACLE_FACES, FlowSolution
from .solver import solve_stokes

__all__ = [
    "DEGREE",
    "DragEstimate",
    "SAFETY",
    "drag_parts",
    "drag_to_tolerance",
    "nodal_parts",
    "refinement",
    "start_size",
]

#: Velocity degree of the Taylor-Hood elements for a tolerance (``validation/flow_elements.py``,
#: the accuracy-against-cost chart: P3-P2 reaches 1e-4 and 1e-5 in half the time of P2-P1 or
#: less, and ties with it at 1e-3).
DEGREE = 3
#: Meshes tried before the tolerance is declared out of reach.
MAX_STEPS = 5
#: Error model ``rel. error ~ C (0.4 / (1 - delta))^q f^p`` per degree (C, p, q), for the
#: first size factor: the discretisation part of the estimate (``eta``) at f = 2.5 and 1.8
#: with the rosette to 1e-9, on the 11 cases of ``validation/flow_convergence.py`` (disks
#: and caps of 30-90 deg at delta 0.3-0.9), graded by :data:`GRADING`: C the delta = 0.6
#: disk's x 1.2, q from the delta = 0.9 disk's (the largest at its delta); the curved
#: faces' chords apart, which CHORDS sets. P3 (a = 0.9): C = 7.6e-8 ... 1.8e-7 at delta
#: 0.3-0.6, 5.0e-8 ... 4.6e-7 at 0.9.
ERROR_MODEL = {2: (1.4e-4, 3.7, 0.4), 3: (2.1e-7, 7.0, 0.69)}
#: The grading exponent of the mesh for a velocity degree: the reported drag is the
#: corrected one, the degree-(k+1) drag of the mesh, whose rate at the rim's d^(1/2)
#: singularity needs ``a > 1 - 1/(2(k+1))`` (0.833 for P3, 0.875 for P4;
#: :class:`~skfsi.mesh.GradedSpec`): below it, the P4 drag's error fell only in proportion
#: to the P3 one's (0.13-0.18 of it on the delta = 0.6 disk at a = 0.85, f = 1.75-2.4), at
#: 0.9 like 0.06-0.11 (the corrected error at rtol = 1e-5: 3.9e-6 at 0.85, 1.4e-6 at 0.9
#: for as many dofs).
GRADING = {2: 0.85, 3: 0.9}
#: The chords of a curved face change the drag by ~c (h kappa)^2 with c = 0.015 ... 1.5
#: (caps of 30-90 deg at delta 0.3-0.9, P3; the largest at 90 deg, delta 0.9): the
#: facets' length along a face of curvature kappa is ``h = sqrt(CHORDS * rtol) / kappa``.
CHORDS = 0.5
#: The first mesh aims its reported bound (REMAINDER x the model) at this fraction of rtol:
#: a miss costs a second mesh, a whole solve more, where aiming lower costs few dofs (the
#: corrected error falls like dofs^-3.5: 0.45 against the 0.7 of before, 9 % more on the
#: delta = 0.6 disk at 1e-5, 6140 dofs); the corrected drag's error is then 0.005-0.29 rtol
#: on the 23 rows of ``validation/flow_convergence.py`` (the effectivity of its estimate
#: 1.04-2.90), the delta = 0.6 disk's at 1e-5 1.5e-6 (8.3e-6 of Gamma = 5.4030304).
AIM = 0.45
#: A refined mesh aims at this fraction (the indicators' prediction is rougher).
REFINE_AIM = 0.5
#: Range of size factors.
SIZE_RANGE = (0.2, 5.0)
#: A first mesh below the mesher's MIN_ANGLE_DEG is made again this much finer, up to
#: RETRIES times: at a few sizes the mesher leaves one triangle short of it (the delta = 0.6
#: disk at f = 3.73-3.77, rtol = 1e-3's first size: 18.6-19.6 deg upstream of the rim, 184
#: triangles where f = 3.78 makes 174 at 22.1 deg).
FINER, RETRIES = 1.03, 3
#: The rosette's innermost ring for a tolerance: the rim's own element costs an error of
#: ~0.7 its size (delta = 0.6 disk, P3, tip 1e-3 ... 1e-6: -0.77 ... -0.60 x tip), which
#: the estimate does not see: 1 % of rtol.
TIP_PER_RTOL = 1e-2


@dataclass
class DragEstimate(Result):
    """The drag on the chosen mesh and its estimated error.

    Attributes
    ----------
    solution : FlowSolution
        The solve on the last mesh.
    gamma : float
        The adjoint-corrected Gamma of the last mesh: its drag plus the estimated error,
        the drag of the element one degree higher on the same mesh (and the curve's
        instead of the chords').
    gamma_error_estimate : float
        Estimated relative error of ``gamma``
        (:attr:`~skfsi.flow.estimate.DragError.corrected_bound`).
    gamma_uncorrected : float
        The mesh's own Gamma (the consistent reaction of its solve).
    gamma_uncorrected_error_estimate : float
        Estimated relative error of ``gamma_uncorrected`` (:data:`SAFETY` times the
        estimate, :attr:`~skfsi.flow.estimate.DragError.bound`).
    gamma_pressure, gamma_shear : float
        The parts of ``gamma_uncorrected`` from the pressure and from the viscous
        traction (:func:`drag_parts`).
    mesh_min_angle_deg : float
    size : float
        The size factor of the last mesh.
    seconds : float
        Wall time of all meshes, solves and estimates.
    error : DragError
        The last estimate (its parts and indicators).
    history : list of dict
        Per mesh: ``size``, ``gamma`` (corrected), ``gamma_uncorrected``, ``dofs``,
        ``estimate`` (of the corrected), ``estimate_uncorrected`` and the stages' wall times
        (``seconds_mesh``, ``seconds_assemble``, ``seconds_solve``, ``seconds_post``,
        ``seconds_estimate``).
    """

    solution: FlowSolution
    gamma: float = quantity("", "the adjoint-corrected Gamma of the last mesh")
    gamma_error_estimate: float = quantity("", "estimated relative error of gamma")
    gamma_uncorrected: float = quantity("", "the mesh's own Gamma, before the correction")
    gamma_uncorrected_error_estimate: float = quantity(
        "", "estimated relative error of gamma_uncorrected"
    )
    gamma_pressure: float = quantity("", "the part of gamma_uncorrected from the pressure")
    gamma_shear: float = quantity("", "the part of gamma_uncorrected from the viscous traction")
    mesh_min_angle_deg: float = quantity("deg", "smallest angle of the last mesh's triangles")
    size: float = quantity("", "the size factor of the last mesh")
    seconds: float = quantity("s", "time of all meshes, solves and estimates")
    error: DragError | None = field(default=None, repr=False)
    history: list = field(default_factory=list)

    @output("", "velocity and pressure unknowns of the last mesh")
    def dofs(self) -> int:
        return self.solution.dofs

    @output("", "gamma, under the key of the earlier versions")
    def gamma_corrected(self) -> float:
        """``gamma`` (the corrected drag), under the key of the earlier versions."""
        return self.gamma


def start_size(rtol: float, degree: int = DEGREE, delta: float = 0.9) -> float:
    """The first size factor: where the error model of ``degree`` at ``delta`` (the
    obstacle's radius) predicts a corrected drag's bound (:data:`REMAINDER` x the
    correction) of ``AIM * rtol``."""
    C, p, q = ERROR_MODEL[degree]
    C *= (0.4 / max(1.0 - delta, 0.05)) ** q
    return float(np.clip((AIM * rtol / (REMAINDER * C)) ** (1.0 / p), *SIZE_RANGE))


def refinement(sol: FlowSolution, err: DragError, target: float, scale=None):
    """The next mesh's size scale and curvature factor, from the estimate's indicators.

    Returns ``(SizeScale, factor)``: a :class:`~skfsi.mesh.SizeScale` on top of ``scale``
    (the current mesh's) and the factor on ``GradedSpec.curvature``.

    A triangle's share ``e_K`` of the discretisation error falls like ``alpha^(2k)`` when the
    sizes around it are scaled by ``alpha``, while it becomes ``alpha^-2`` triangles: the
    fewest triangles for a total ``target`` (absolute, of the drag) give every triangle
    ``alpha_K ~ e_K^(-1/(2k+2))`` (the same error from each). The chords' error of a
    curved face falls like the square of the facets' length: their curvature term is
    scaled for its share of the target. The target is shared in proportion to the two
    parts' estimates, at least a fifth to each.
    """

    mesh = sol.tube.mesh
    k = sol.degree
    p, t = mesh.p, mesh.t
    centre = p[:, t].mean(axis=1).T
    e = np.abs(err.indicators)
    E = float(e.sum())
    G = float(sum(np.abs(v).sum() for v in err.facet_indicators.values()))
    share = min(max(E / max(E + G, np.finfo(float).tiny), 0.2), 0.8) if G > 0 else 1.0
    alpha = np.ones_like(e)
    lo, hi = 0.25, 2.0
    if E > 0:
        tgt = share * target
        w = np.maximum(e, 1e-30 * E)

        def error_for(log_lam):
            a = np.clip((math.exp(log_lam) / w) ** (1.0 / (2 * k + 2)), lo, hi)
            return float(np.sum(w * a ** (2 * k))), a

        a_lo, a_hi = -200.0, 200.0
        for _ in range(80):  # bisection in log lambda: the error grows with lambda
            mid = 0.5 * (a_lo + a_hi)
            if error_for(mid)[0] > tgt:
                a_hi = mid
            else:
                a_lo = mid
        alpha = error_for(a_lo)[1]
    # the sizes asked for, graded as the mesher grades its own field: jumps of alpha
    # between neighbours (up to hi / lo) leave slivers the mesher cannot repair
    h = _edge_lengths(mesh)
    alpha = graded_sizes(mesh, h * alpha, sol.tube.spec.slope) / h
    curvature = 1.0
    if G > 0:
        curvature = float(np.clip(math.sqrt((1.0 - share) * target / G), 0.1, hi))
    old = np.ones(len(e)) if scale is None else scale(centre)
    return SizeScale(centre, old * alpha), curvature


def _edge_lengths(mesh) -> np.ndarray:
    """Mean edge length of each triangle (m,): the size ``h`` the mesher aimed at."""
    p, t = mesh.p, mesh.t
    return sum(np.hypot(*(p[:, t[i]] - p[:, t[(i + 1) % 3]])) for i in range(3)) / 3.0


def drag_to_tolerance(
    delta: float | None = None,
    theta: float | None = None,
    rtol: float = 1e-3,
    curve: Curve | None = None,
    spec=None,
    degree: int | None = None,
) -> DragEstimate:
    """Gamma of a rigid obstacle to the relative tolerance ``rtol``, with its error estimate.

    Parameters
    ----------
    delta, theta : float
        The disk (``theta = None``) or cap of :func:`skfsi.geometry.obstacle_curve`.
    rtol : float
        Target of the estimated relative error of the corrected Gamma (default 1e-3).
    curve : Curve, optional
        Any meridian instead (e.g. a deformed shell), lengths in Rc.
    spec : GradedSpec, optional
        The mesh parameters besides the size factor and the rosette's tip (default
        ``GradedSpec()``).
    degree : int, optional
        Velocity degree of the Taylor-Hood elements (2 or 3; default :data:`DEGREE`).
    """

    positive("rtol", rtol)
    degree = DEGREE if degree is None else degree
    if degree not in ERROR_MODEL:
        raise ValueError(f"degree = {degree} is not one of {tuple(ERROR_MODEL)}")
    if curve is None:
        delta = FLOW_DELTA.check(delta)
        curve = obstacle_curve(delta, theta)
    size = start_size(rtol, degree, float(curve.points[:, 1].max()))
    spec = _first_spec(spec, size, rtol, degree)
    t0 = time.perf_counter()
    history: list[dict] = []
    scale = None
    for _ in range(MAX_STEPS):
        t_mesh = time.perf_counter()
        tube, spec = _mesh(curve, spec, scale)
        size = spec.size if scale is None else size
        t_mesh = time.perf_counter() - t_mesh
        sol = solve_stokes(tube, degree=degree)
        err = drag_error(sol)
        est = err.corrected_bound / abs(sol.drag)
        history.append(_step(size, sol, err, est, t_mesh))
        if est <= rtol:
            break
        # the next mesh: the allowed error spread over the triangles, with a margin (the
        # indicators split the correction, REMAINDER of which is the corrected drag's error)
        scale, factor = refinement(sol, err, REFINE_AIM * rtol * abs(sol.drag) / REMAINDER, scale)
        spec = replace(spec, curvature=spec.curvature * factor)
    else:
        raise ConvergenceError(
            f"drag to rtol = {rtol:g}",
            f"the estimate is {est:.2g} after {MAX_STEPS} meshes (the last {sol.dofs} dofs)",
        )
    pressure, shear = drag_parts(sol)
    scale16 = 16.0 * sol.R_p
    return DragEstimate(
        sol,
        (sol.drag + err.total) / scale16,
        est,
        sol.gamma,
        err.bound / abs(sol.drag),
        pressure / scale16,
        shear / scale16,
        tube.quality()["min_angle_deg"],
        size,
        time.perf_counter() - t0,
        err,
        history,
    )


def _mesh(curve: Curve, spec, scale):
    """A fresh mesh (not a kept one: its seconds are part of the answer's) of ``spec``
    and ``scale``, and its spec: the first mesh (no ``scale``) made :data:`FINER` again
    while it is below the mesher's :data:`~skfsi.mesh.MIN_ANGLE_DEG`."""
    tube = FlowDomain(None, spec).mesh(curve, scale=scale, keep=False)
    for _ in range(RETRIES if scale is None else 0):
        if tube.quality()["min_angle_deg"] >= MIN_ANGLE_DEG:
            break
        spec = replace(spec, size=spec.size / FINER)
        tube = FlowDomain(None, spec).mesh(curve, keep=False)
    return tube, spec


def _first_spec(spec, size: float, rtol: float, degree: int = DEGREE):
    """The first graded mesh of :func:`drag_to_tolerance`: ``spec`` (default
    ``GradedSpec(grading=GRADING[degree])``) at the size factor ``size``, its rosette's
    tip and its curvature term set for ``rtol``."""

    base = GradedSpec(grading=GRADING[degree]) if spec is None else spec
    tip = float(np.clip(TIP_PER_RTOL * rtol, TIP_MIN, TIP_MAX))
    return replace(
        base,
        size=size,
        tip=min(tip, base.h_tip) if spec is not None else tip,
        # the curvature term h = size^2 curvature / kappa, for the chords' share of rtol
        curvature=min(base.curvature, math.sqrt(CHORDS * rtol) / size**2),
    )


def _step(size: float, sol: FlowSolution, err: DragError, est: float, t_mesh: float) -> dict:
    """One mesh's row of :attr:`DragEstimate.history`."""
    return (
        {
            "size": size,
            "gamma": (sol.drag + err.total) / (16.0 * sol.R_p),
            "gamma_uncorrected": sol.gamma,
            "dofs": sol.dofs,
            "estimate": est,
            "estimate_uncorrected": err.bound / abs(sol.drag),
            "seconds_mesh": t_mesh,
        }
        | {f"seconds_{k}": v for k, v in sol.seconds.items()}
        | {"seconds_estimate": err.seconds}
    )


def drag_parts(sol: FlowSolution, method: str = "projected") -> tuple[float, float]:
    """(pressure part, shear part) of the drag ``sol.drag``; they sum to it.

    ``method = "projected"`` (the default) splits the consistent nodal reaction: on a
    rigid no-slip wall the viscous traction is purely tangential (``2 du_n/dn = 0`` by
    continuity) and the pressure purely normal, so the component of each obstacle
    node's force along the local normal of the meridian is pressure, the rest shear.
    This split inherits the convergence of the reaction, singular rim included (the
    rim's force is pressure and suction along the same two directions), where the
    traction integrals converge only like h_tip^(1/2).

    ``"viscous"``: the viscous traction integrated over both faces is the shear part;
    ``"pressure"``: the pressure integral is the pressure part (``sol.drag_shear``).
    """
    if method == "projected":
        pressure = 2.0 * math.pi * float(nodal_parts(sol)[0][0].sum())
        return pressure, sol.drag - pressure
    if method == "viscous":
        shear = sol.drag_traction - sol.drag_pressure
        return sol.drag - shear, shear
    if method == "pressure":
        return sol.drag_pressure, sol.drag - sol.drag_pressure
    raise ValueError(f"method = {method!r} is not one of ('projected', 'viscous', 'pressure')")


def nodal_parts(sol: FlowSolution) -> tuple[np.ndarray, np.ndarray]:
    """The consistent nodal forces ``sol.force`` split into pressure and shear, (2, m) each.

    The pressure part of each obstacle node's force is its component along the local
    normal of the meridian, the shear part the rest (see :func:`drag_parts`): the split
    that the coupling's pressure-only level hands to the shell.
    """
    n = _node_normals(sol.tube, sol.nodes)
    fn = np.sum(sol.force * n, axis=0) * n
    return fn, sol.force - fn


def _node_normals(tube, nodes: np.ndarray) -> np.ndarray:
    """Unit normals (2, m) of the mesh's obstacle faces at its velocity nodes.

    The normal of the facet (a chord of the meridian) at a midside node, the
    length-weighted mean of the two facets' at a vertex: these are the normals of the
    discrete geometry on which the reaction was computed, so the projection error is
    O(h^2 kappa^2), not the O(h kappa) of the exact curve's normals.
    """
    from scipy.spatial import cKDTree

    m = tube.mesh
    f = np.concatenate([m.boundaries[face] for face in OBSTACLE_FACES])
    a, b = m.p[:, m.facets[0, f]], m.p[:, m.facets[1, f]]
    d = b - a
    # one orientation: all along the curve, from the axis to the rim (by the arclengths
    # of the facets' ends, not by r, which a curled rim's meridian does not grow in)
    ds = tube.curve.locate(b.T) - tube.curve.locate(a.T)
    d *= np.where(ds < 0, -1.0, 1.0)
    normal = np.vstack([-d[1], d[0]])  # length-weighted (|d| = facet length)
    pts = np.concatenate([a, b, 0.5 * (a + b)], axis=1).T
    acc = np.concatenate([normal, normal, normal], axis=1).T
    tree = cKDTree(pts)
    # group coincident points (a vertex shared by facets and faces)
    _, first = tree.query(pts)
    summed = np.zeros_like(acc)
    np.add.at(summed, first, acc)
    _, j = tree.query(nodes.T)
    n = summed[first[j]].T
    return n / np.linalg.norm(n, axis=0)
