"""Snapping of a cap under uniform pressure: limit point, snapped state, bistability."""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError, SkfsiWarning
from ..numerics.continuation import (
    Path,
    Problem,
    State,
    arc_length,
    arc_tangent,
    displacement_control,
    follow,
    limit_points,
    load_control,
    min_eigenvalue,
    minimize,
)
from ..result import Result, quantity
from ..scene import Shell
from . import banded
from .model import CapModel, default_elements

#: Below this dp_s / (theta dp_b) (measured: 0.12-0.72 for bistable free-rim caps), the
#: first maximum is suspect: a hemisphere with a rod of s_c = theta/20 gives 0.02.
LOW_PREFACTOR = 0.05

__all__ = [
    "LimitPoint",
    "Snapping",
    "ShellSnap",
    "default_elements",
    "full_path",
    "inverted_state",
    "is_bistable",
    "shell_snap",
    "snap",
]


#: A load maximum whose drop to the next minimum is below this fraction of its load is
#: a wrinkle of the path, not the snap; :func:`snap` follows the path past each maximum
#: until the load has dropped by this much (measured: 3e-4 for theta = 30 deg, R/h = 20).
WRINKLE = 0.01


@dataclass(frozen=True)
class LimitPoint(Result):
    """A load limit point of the path (dimensionless, as :class:`Snapping`).

    Attributes
    ----------
    state : State
        The refined equilibrium.
    kind : {"maximum", "minimum"}
    drop : float
        For a maximum, its load minus that of the next minimum, or, if the path was not
        followed that far, minus the lowest load followed after it (a lower bound, then
        ``complete`` is false). NaN for a minimum.
    complete : bool
        Whether ``drop`` reaches the next minimum.
    """

    state: State
    kind: str = quantity("", "maximum or minimum")
    lam: float = quantity("dp_b", "the load there", init=False)
    w: float = quantity("R", "the control displacement there", init=False)
    drop: float = quantity("dp_b", "a maximum's drop to the next minimum (NaN for a minimum)")
    complete: bool = quantity("", "whether drop reaches the next minimum")

    def __post_init__(self) -> None:
        object.__setattr__(self, "lam", self.state.lam)
        object.__setattr__(self, "w", self.state.w)


    def __repr__(self) -> str:
        d = (
            ""
            if self.kind == "minimum"
            else f", drop={self.drop:.4g}" + ("" if self.complete else "+")
        )
        return f"LimitPoint({self.kind}, lam={self.lam:.6g}, w={self.w:.4g}{d})"


@dataclass(frozen=True, repr=False)
class Snapping(Result):
    """Result of :func:`snap` (dimensionless; pressures in units of ``dp_b``, lengths in R).

    Attributes
    ----------
    lam_s : float
        Snapping pressure ``dp_s / dp_b``: the first load maximum.
    w_s : float
        Control displacement at the limit point / R (the rim's axial displacement for a
        free rim, the apex's for a clamped one).
    path : Path
        The followed equilibria up to (and past) the limit point.
    limit : State
        The limit point.
    min_eig_before : float
        Smallest eigenvalue of the load-controlled tangent at the last path point before
        the limit (positive: the branch is stable up to there); NaN unless asked for.
    limit_points : tuple of LimitPoint
        Every load maximum and minimum along the followed path, in path order.
    warnings : tuple of str
        What makes the first maximum suspect as the snap (a shallow wrinkle, an unusually
        low load); :func:`shell_snap` re-emits them as :class:`~skfsi.SkfsiWarning`.
    """

    model: CapModel
    lam_s: float = quantity("dp_b", "snapping pressure: the first load maximum")
    prefactor: float = quantity("", "dp_s / (theta dp_b), the paper's prefactor", init=False)
    w_s: float = quantity("R", "control displacement at the limit point")
    drop: float = quantity(
        "dp_b", "load drop from the first maximum to the next minimum", init=False
    )
    drop_complete: bool = quantity("", "whether drop reaches the next minimum", init=False)
    path: Path = field(repr=False)
    limit: State = field(repr=False)
    min_eig_before: float = quantity(
        "", "smallest eigenvalue of the tangent just before the limit (NaN unless asked)"
    )
    seconds: float = quantity("s", "wall time")
    limit_points: tuple[LimitPoint, ...] = quantity(
        "", "every load maximum and minimum along the path", default=()
    )
    warnings: tuple[str, ...] = quantity(
        "", "what makes the first maximum suspect as the snap", default=()
    )
    path_points: int = quantity("", "equilibria followed", init=False)
    ndof: int = quantity("", "the shell's unknowns", init=False)

    def __post_init__(self) -> None:
        first = next((lp for lp in self.limit_points if lp.kind == "maximum"), None)
        derived = {
            "prefactor": self.lam_s / self.model.theta,
            "drop": math.nan if first is None else first.drop,
            "drop_complete": None if first is None else first.complete,
            "path_points": len(self.path.states),
            "ndof": self.model.ndof,
        }
        for k, v in derived.items():
            object.__setattr__(self, k, v)

    @property
    def first(self) -> LimitPoint:
        """The first load maximum (the snap, by the classical definition)."""
        return next(lp for lp in self.limit_points if lp.kind == "maximum")


    def __repr__(self) -> str:
        return (
            f"Snapping(lam_s={self.lam_s:.6g}, prefactor={self.prefactor:.5g}, "
            f"w_s={self.w_s:.5g}, drop={self.drop:.3g}, limit_points={len(self.limit_points)}, "
            f"path_points={len(self.path.states)}, warnings={len(self.warnings)})"
        )


def snap(
    model: CapModel,
    steps: int = 12,
    w_end: float | None = None,
    stability: bool = False,
    all_limits: bool = False,
) -> Snapping:
    """Snapping pressure: the first load maximum of the equilibrium path.

    Displacement control (the paper's method) follows the path, arc length takes over
    where it folds in ``w`` (past a maximum, or before one for deep clamped caps), and
    every load limit point along it is refined to round-off
    (:func:`~skfsi.numerics.continuation.limit_points`); the step controls cannot jump one
    unseen. The first maximum is the load at which load control leaves the branch; the
    classical definition, and the one the clamped-cap benchmarks use. It can be a
    shallow wrinkle of the path rather than the large snap (a hemisphere with a rod of
    s_c = theta/20, ``validation/shell_benchmarks.py``; theta = 30 deg, R/h = 20): the
    path is therefore followed past each maximum until the load has dropped by
    ``WRINKLE`` of it (or, with ``all_limits``, to ``w_end``), and a first maximum with
    a smaller drop, or an unusually low one, is reported in ``warnings``.
    With ``stability``, also the smallest eigenvalue of the load-controlled tangent
    just before the limit point (a dense eigenvalue problem: milliseconds).

    ``model`` is a :class:`CapModel`, or a
    :class:`~skfsi.numerics.continuation.Problem` with its ``theta`` and ``rim``.

    Raises
    ------
    ConvergenceError
        If the path has no load maximum before ``w_end`` (default: the rim's travel to
        the mirror-inverted position, ``2 (1 - cos theta)``, or the apex's if clamped).
    """
    t0 = time.perf_counter()
    w_end = 2.0 * (1.0 - math.cos(model.theta)) if w_end is None else w_end

    def established(states: list[State]) -> bool:
        """Has the load dropped by WRINKLE below its highest value so far?"""
        peak = max(s.lam for s in states)
        return not all_limits and peak - states[-1].lam > WRINKLE * abs(peak)

    path, done = displacement_control(model, w_end, steps, stop=established)
    if not done and not established(path.states):
        # a fold in w: arc length from the last point, up to w_end
        path = past_fold(model, path, 1.0, lambda s: s.w >= w_end or established(path.states + [s]))
    found = _classify(limit_points(model, path), path)
    if not any(lp.kind == "maximum" for lp in found):
        end = path.states[-1]
        why = (
            "the load rises all the way, the cap does not snap"
            if end.w >= w_end * (1.0 - 1e-12)
            else f"the path was followed no further (arc length: {ARC_STEPS} steps)"
        )
        raise ConvergenceError(
            "snap",
            f"no load maximum on the path up to w = {end.w:.4g} R (full inversion: "
            f"w = {w_end:.4g} R; {len(path.states)} path points): {why}",
            end.lam,
        )
    first = next(lp for lp in found if lp.kind == "maximum")
    lim = first.state
    before = max(
        (s for s in path.states if s.lam <= lim.lam and s.w <= lim.w),
        key=lambda s: s.lam,
        default=path.states[0],
    )
    eig = min_eigenvalue(model, before.q, before.lam) if stability else float("nan")
    return Snapping(
        model,
        lim.lam,
        lim.w,
        path,
        lim,
        eig,
        time.perf_counter() - t0,
        tuple(found),
        tuple(_judge(model, found, path.states[-1].w)),
    )


#: Most arc-length steps :func:`snap` takes past a fold in w, and their largest length
#: (in R and dp_b units): the step starts from the last displacement-controlled one and
#: may grow to this; the limit-point checks of the step control keep it from jumping one.
ARC_STEPS = 400
ARC_MAX = 0.1


def past_fold(
    model: Problem,
    path: Path,
    direction: float,
    stop: Callable[[State], bool],
    steps: int = ARC_STEPS,
) -> Path:
    """``path`` continued by arc length from its last state, where displacement control
    stopped at a fold in w, until ``stop(state)`` (at most ``steps``).

    ``direction`` is the sign in which ``w`` was followed (it orients the first tangent);
    the first step is the last displacement-controlled chord, kept within 1-10 % of the
    load scale, and may grow to :data:`ARC_MAX`.
    """
    last = path.states[-1]
    t = arc_tangent(last, direction)
    ds = _arc_step(last.lam, _last_chord(path))
    tail = arc_length(model, last, ds, steps, (t[:-1], t[-1]), stop=stop, ds_max=ARC_MAX)
    return Path(path.states[:-1] + tail.states)


def _last_chord(path: Path) -> float | None:
    """Length of the last step of ``path`` in (q, lam), None for a single point."""
    if len(path.states) < 2:
        return None
    a, b = path.states[-2], path.states[-1]
    return float(np.linalg.norm(np.append(b.q - a.q, b.lam - a.lam)))


def _classify(points: list[tuple[int, State]], path: Path) -> list[LimitPoint]:
    """Limit points with the drop of each maximum to the next minimum."""
    out = []
    lams = path.lam
    for k, (i, st) in enumerate(points):
        if st.method == "minimum":
            out.append(LimitPoint(st, "minimum", float("nan"), True))
        elif k + 1 < len(points):
            out.append(LimitPoint(st, "maximum", st.lam - points[k + 1][1].lam, True))
        else:  # no minimum followed: the lowest load after the maximum bounds the drop
            low = min(float(lams[i + 1 :].min()), st.lam)
            out.append(LimitPoint(st, "maximum", st.lam - low, False))
    return out


def _arc_step(lam: float, ds: float | None = None) -> float:
    """Arc-length step: the last converged step, kept within 1 %-10 % of the load scale."""
    lo = 0.01 * max(abs(lam), 0.1)
    return float(np.clip(ds if ds is not None else lo, lo, 0.1))


def _judge(model: CapModel, found: list[LimitPoint], w_last: float) -> list[str]:
    """Why the first maximum may not be the snap, as warning messages.

    It is a wrinkle if the load drops by less than ``WRINKLE`` of it before rising
    again, or if a later maximum on the followed path (up to ``w_last``) is higher:
    under rising pressure the cap then jumps a short way at the first maximum and
    snaps through at a later one.
    """
    msgs = []
    maxima = [lp for lp in found if lp.kind == "maximum"]
    first = maxima[0]
    higher = next((lp for lp in maxima[1:] if lp.lam > first.lam), None)
    shallow = first.complete and first.drop < WRINKLE * abs(first.lam)
    if shallow or higher is not None:
        nxt = higher or (maxima[1] if len(maxima) > 1 else None)
        later = (
            f"no other maximum follows up to w/R = {w_last:.4g}"
            if nxt is None
            else f"{'a higher' if nxt is higher else 'the next'} maximum is dp / dp_b = "
            f"{nxt.lam:.4g} at w/R = {nxt.w:.4g}"
        )
        msgs.append(
            f"the first load maximum (dp / dp_b = {first.lam:.4g} at w/R = {first.w:.4g}) is "
            f"a shallow wrinkle of the path: the load drops by only "
            f"{first.drop / abs(first.lam):.2%} to the next minimum; {later}"
        )
    prefactor = first.lam / model.theta
    if not msgs and model.rim == "free" and prefactor < LOW_PREFACTOR:
        msgs.append(
            f"the first load maximum is unusually low (dp_s / (theta dp_b) = "
            f"{prefactor:.3g}, at w/R = {first.w:.3g}): it may be a shallow wrinkle of the "
            "path rather than the snap; plot the path to check"
        )
    return msgs


def inverted_state(model: CapModel, lam: float = 0.0) -> State:
    """Equilibrium on the inverted branch at load ``lam``.

    The mirrored cap relaxes to a minimum of the elastic energy at zero load; the
    inverted branch is stiff, so load control then carries it to ``lam``.
    """
    q = minimize(model, model.mirrored(), where="inverted state at zero load")
    if lam != 0.0:
        q = load_control(model, lam, steps=4, q0=q).states[-1].q
    model.check_physical(q, "inverted state", lam)
    return State(q, lam, model.w(q), "inverted")


def is_bistable(model: CapModel) -> tuple[bool, State | None]:
    """Does the unloaded cap have a stable inverted equilibrium?

    The mirror image of the cap is an isometry (no stretching) and an equilibrium
    candidate at zero load; Newton relaxes it. The cap is bistable if it converges to a
    stable state (its tangent positive definite) whose rim is still downstream of the
    pole. Returns the state too. For a :class:`CapModel` only.
    """
    if model.rim != "free":
        raise ValueError("bistability is defined for the free-rim cap only")
    try:
        st = inverted_state(model, 0.0)
    except ConvergenceError:
        return False, None
    x_rim = math.cos(model.theta) - 1.0 + model.to_u(st.q)[-4]
    # at zero load the tangent is the Hessian of the elastic energy: symmetric, so
    # stability is its positive definiteness, which a banded Cholesky decides
    stable = banded.is_positive_definite(model.evaluate(st.q, 0.0)[2])
    return bool(stable and x_rim > 0.0), st


def full_path(model: CapModel, w_end: float | None = None, steps: int = 24) -> Path:
    """The dp(w) path from the undeformed cap to ``w_end``, through any folds in w.

    ``w_end`` defaults to full inversion, ``2 (1 - cos theta)`` (``model.theta``).
    """
    w_end = 2.0 * (1.0 - math.cos(model.theta)) if w_end is None else w_end
    return follow(model, w_end, steps)


@dataclass(frozen=True, repr=False)
class ShellSnap(Result):
    """Snapping of a physical :class:`~skfsi.scene.Shell` under uniform live pressure (SI).

    Its outputs are the fields declared with :func:`skfsi.result.quantity` (``as_dict``;
    ``skfsi shell --help`` documents them in lab units); ``snapping`` is the
    dimensionless result with the path, the limit points and the warnings.
    """

    dp_s: float = quantity("Pa", "snapping pressure")
    dp_s_over_E: float = quantity("", "snapping pressure / E")
    dp_s_over_dp_b: float = quantity("", "snapping pressure / Zoelly's dp_b", init=False)
    prefactor: float = quantity("", "c = dp_s / (theta dp_b), the prefactor of the snapping law")
    w_s: float = quantity("m", "rim (free) or apex (clamped) axial displacement at the snap")
    w_s_over_R: float = quantity(
        "", "rim (free) or apex (clamped) axial displacement at the snap / R"
    )
    drop_over_dp_b: float = quantity(
        "", "load drop from the first maximum to the next minimum / dp_b", init=False
    )
    drop_complete: bool = quantity("", "whether that drop reaches the next minimum", init=False)
    bistable: bool | None = quantity(
        "", "whether the inverted cap is stable at zero load (free rim only)"
    )
    w_snapped_over_R: float | None = quantity(
        "", "displacement of the inverted state it jumps to / R (free rim, if found)"
    )
    elements: int = quantity("", "cubic Hermite elements along the meridian", init=False)
    snapping: Snapping = field(repr=False)
    seconds: float = quantity("s", "time of the computation")
    warnings: tuple[str, ...] = quantity(
        "", "why the first maximum may not be the snap", init=False
    )

    def __post_init__(self) -> None:
        snap = self.snapping
        derived = {
            "dp_s_over_dp_b": snap.lam_s,
            "drop_over_dp_b": snap.drop,
            "drop_complete": snap.drop_complete,
            "elements": snap.model.elements,
            "warnings": snap.warnings,
        }
        for k, v in derived.items():
            object.__setattr__(self, k, v)


    def __repr__(self) -> str:
        return (
            f"ShellSnap(dp_s={self.dp_s:.6g} Pa, prefactor={self.prefactor:.5g}, "
            f"w_s_over_R={self.w_s_over_R:.5g}, bistable={self.bistable}, "
            f"warnings={len(self.warnings)})"
        )


def shell_snap(
    shell,
    *,
    elements: int | None = None,
    rim: str = "free",
    bistability: bool = True,
    stability: bool = False,
) -> ShellSnap:
    """Snapping pressure of ``shell`` (a :class:`skfsi.scene.Shell`) under uniform pressure.

    Level 1 of the model hierarchy: the shell alone, loaded by a uniform live pressure
    on its concave side (or, with ``rim="clamped"``, the classical clamped cap under
    pressure on its convex side). ``elements`` defaults to :func:`default_elements`.
    """
    if not isinstance(shell, Shell):
        raise ValueError(f"shell must be a skfsi.Shell, got {type(shell).__name__}")
    t0 = time.perf_counter()
    model = CapModel.from_shell(shell, elements, rim=rim)
    res = snap(model, stability=stability)
    bi = is_bistable(model)[0] if (bistability and rim == "free") else None
    w_snapped = None
    if bistability and rim == "free":
        try:  # the state the cap jumps to: the inverted branch at the same pressure
            w_snapped = inverted_state(model, res.lam_s).w
        except ConvergenceError:
            w_snapped = None
    p_b = shell.dp_b
    for msg in res.warnings:
        warnings.warn(msg, SkfsiWarning, stacklevel=2)
    return ShellSnap(
        dp_s=res.lam_s * p_b,
        dp_s_over_E=res.lam_s * p_b / shell.E,
        prefactor=res.prefactor,
        w_s=res.w_s * shell.R,
        w_s_over_R=res.w_s,
        bistable=bi,
        w_snapped_over_R=w_snapped,
        snapping=res,
        seconds=time.perf_counter() - t0,
    )
