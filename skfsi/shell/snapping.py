"""Snapping of a cap under uniform pressure: limit point, snapped state, bistability."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..checks import ConvergenceError, SkfsiWarning
from .continuation import (
    Path,
    State,
    _tangent,
    arc_length,
    displacement_control,
    follow,
    limit_point,
    limit_point_arc,
    load_control,
    min_eigenvalue,
    minimize,
)
from .model import RESOLUTION, CapModel

#: Below this dp_s / (theta dp_b) (measured: 0.12-0.72 for bistable free-rim caps), the
#: first maximum is suspect: a hemisphere with a rod of s_c = theta/20 gives 0.02.
LOW_PREFACTOR = 0.05

__all__ = [
    "Snapping",
    "ShellSnap",
    "default_elements",
    "full_path",
    "inverted_state",
    "is_bistable",
    "shell_snap",
    "snap",
]


def default_elements(theta: float, h_over_R: float) -> int:
    """Elements that resolve the bending length sqrt(h R): dp_s to ~1e-5.

    ``validation/shell_convergence.py`` shows the error collapsing onto one curve in
    the elements per bending length ``N sqrt(h/R) / theta`` (no membrane locking) and
    falling below 1e-4 from about 4 on; 5 is used, and at least 32 elements, which the
    pole singularity needs for thick shells (h/R = 0.05: 9e-5).
    """
    return int(max(32, math.ceil(RESOLUTION * theta / math.sqrt(h_over_R))))


@dataclass(frozen=True)
class Snapping:
    """Result of :func:`snap` (dimensionless; pressures in units of ``dp_b``, lengths in R).

    Attributes
    ----------
    lam_s : float
        Snapping pressure ``dp_s / dp_b``.
    w_s : float
        Control displacement at the limit point / R (the rim's axial displacement for a
        free rim, the apex's for a clamped one).
    path : Path
        The followed equilibria up to (and a little past) the limit point.
    limit : State
        The limit point.
    min_eig_before : float
        Smallest eigenvalue of the load-controlled tangent at the last path point before
        the limit (positive: the branch is stable up to there); NaN unless asked for.
    """

    model: CapModel
    lam_s: float
    w_s: float
    path: Path
    limit: State
    min_eig_before: float
    seconds: float

    @property
    def prefactor(self) -> float:
        """``dp_s / (theta dp_b)``, the paper's prefactor (0.16 on average)."""
        return self.lam_s / self.model.theta


def snap(
    model: CapModel,
    steps: int = 12,
    w_end: float | None = None,
    stability: bool = False,
) -> Snapping:
    """Snapping pressure: the first load maximum of the equilibrium path.

    Displacement control (the paper's method) follows the path to its first load
    maximum, arc length takes over where the path folds in ``w``, and the maximum is
    refined to round-off. The first maximum is the load at which load control leaves
    the branch; the classical definition, and the one the clamped-cap benchmarks use.
    It can be a shallow wrinkle of the path rather than the large snap (a hemisphere
    with a rod of s_c = theta/20: ``validation/shell_benchmarks.py``); the returned
    path shows which.
    With ``stability``, also the smallest eigenvalue of the load-controlled tangent
    just before the limit point (a dense eigenvalue problem: milliseconds).

    Raises
    ------
    ConvergenceError
        If no maximum is found before ``w_end`` (default: the mirror-inverted rim,
        ``2 (1 - cos theta)``, or the apex's ``2 (1 - cos theta)`` if clamped).
    """
    t0 = time.perf_counter()
    w_end = 2.0 * (1.0 - math.cos(model.theta)) if w_end is None else w_end
    path, _ = displacement_control(model, w_end, steps, stop_after_max=True)
    st = path.states
    k = next((i for i in range(len(st) - 1) if st[i].slope > 0 >= st[i + 1].slope), None)
    lim = None
    if k is not None:
        try:
            lim = limit_point(model, st[k], st[k + 1])
        except (ConvergenceError, ValueError):
            # the maximum sits next to a fold in w, where w-control is ill-posed
            del path.states[k + 1 :]
    if lim is None:
        # Displacement control stopped at a fold in w before any load maximum (deep
        # clamped caps: the apex turns back while a ring dimple forms).
        lim = _limit_by_arc_length(model, path)
    before = max(
        (s for s in path.states if s.lam <= lim.lam and s.w <= lim.w),
        key=lambda s: s.lam,
        default=path.states[0],
    )
    eig = min_eigenvalue(model, before.q, before.lam) if stability else float("nan")
    return Snapping(model, lim.lam, lim.w, path, lim, eig, time.perf_counter() - t0)


def _limit_by_arc_length(model: CapModel, path: Path) -> State:
    """First load maximum beyond the end of a displacement-controlled ``path``.

    Arc length starts from the last path point whose tangent still climbs in load (the
    last step may have stepped over a fold and a maximum at once).
    """
    st = path.states
    start = len(st) - 1
    while start > 0:
        a, prev = st[start], st[start - 1]
        chord = np.append(a.q - prev.q, a.lam - prev.lam)
        t = _tangent(model, a.q, a.lam, chord / np.linalg.norm(chord))
        if t[-1] > 0:
            break
        start -= 1
    else:
        raise ConvergenceError("snap", "the path does not rise in load", st[-1].lam)
    del st[start + 1 :]
    a.tangent = t
    return _arc_to_max(model, a, path, float(np.linalg.norm(chord)))


def _arc_step(lam: float, ds: float | None = None) -> float:
    """Arc-length step: the last converged step, kept within 1 %-10 % of the load scale."""
    lo = 0.01 * max(abs(lam), 0.1)
    return float(np.clip(ds if ds is not None else lo, lo, 0.1))


def _arc_to_max(model: CapModel, a: State, path: Path, ds: float | None = None) -> State:
    """From ``a`` (tangent climbing in load) by arc length to the next maximum, refined."""
    memo = [a.lam]
    tail = arc_length(
        model,
        a,
        _arc_step(a.lam, ds),
        400,
        (a.tangent[:-1], a.tangent[-1]),
        stop=lambda s: _passed_max(s, memo),
    )
    seq = tail.states
    j = next(
        (i for i in range(len(seq) - 1) if seq[i].tangent[-1] > 0 >= seq[i + 1].tangent[-1]), None
    )
    if j is None:
        raise ConvergenceError(
            "snap",
            f"no load maximum found up to w = {seq[-1].w:.4g} "
            f"({len(path.states) + len(seq)} path points); the cap does not snap",
            seq[-1].lam,
        )
    path.states.extend(seq[1 : j + 2])
    return limit_point_arc(model, seq[j], seq[j + 1])


def _passed_max(s: State, memo: list[float]) -> bool:
    """Arc-length stop test: the load has started to decrease."""
    passed = s.lam < memo[0]
    memo[0] = s.lam
    return passed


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
    stable state whose rim is still downstream of the pole. Returns the state too.
    """
    if model.rim != "free":
        raise ValueError("bistability is defined for the free-rim cap only")
    try:
        st = inverted_state(model, 0.0)
    except ConvergenceError:
        return False, None
    x_rim = math.cos(model.theta) - 1.0 + model.to_u(st.q)[-4]
    stable = min_eigenvalue(model, st.q, 0.0) > 0.0
    return bool(stable and x_rim > 0.0), st


def full_path(model: CapModel, w_end: float | None = None, steps: int = 24) -> Path:
    """The dp(w) path from the undeformed cap to ``w_end``, through any folds in w."""
    w_end = 2.0 * (1.0 - math.cos(model.theta)) if w_end is None else w_end
    return follow(model, w_end, steps)


@dataclass(frozen=True)
class ShellSnap:
    """Snapping of a physical :class:`~skfsi.scene.Shell` under uniform live pressure (SI).

    Attributes
    ----------
    dp_s : float
        Snapping pressure, Pa.
    dp_s_over_E : float
        ``dp_s / E``.
    prefactor : float
        ``dp_s / (theta dp_b)``.
    w_s : float
        Control displacement at the limit point, m (``w_s_over_R`` in units of R).
    bistable : bool or None
        Whether the inverted cap is stable at zero load (None for a clamped rim).
    w_snapped_over_R : float or None
        Rim displacement / R of the inverted equilibrium at the snapping pressure, the
        state the cap jumps to (None where there is none nearby, or for a clamped rim).
    snapping : Snapping
        The dimensionless result, with the path.
    """

    dp_s: float
    dp_s_over_E: float
    prefactor: float
    w_s: float
    w_s_over_R: float
    bistable: bool | None
    w_snapped_over_R: float | None
    snapping: Snapping
    seconds: float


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
    t0 = time.perf_counter()
    n = default_elements(shell.theta, shell.h_over_R) if elements is None else elements
    model = CapModel(
        theta=shell.theta, h_over_R=shell.h_over_R, nu=shell.nu, s_c=shell.s_c, elements=n, rim=rim
    )
    res = snap(model, stability=stability)
    bi = is_bistable(model)[0] if (bistability and rim == "free") else None
    w_snapped = None
    if bistability and rim == "free":
        try:  # the state the cap jumps to: the inverted branch at the same pressure
            w_snapped = inverted_state(model, res.lam_s).w
        except ConvergenceError:
            w_snapped = None
    p_b = shell.dp_b
    if rim == "free" and res.prefactor < LOW_PREFACTOR:
        warnings.warn(
            f"the first load maximum is unusually low (dp_s / (theta dp_b) = "
            f"{res.prefactor:.3g}, at w/R = {res.w_s:.3g}): it may be a shallow wrinkle of the "
            "path rather than the snap; plot the path to check",
            SkfsiWarning,
            stacklevel=2,
        )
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
