r"""The ovalised shell: the bifurcated branch of a harmonic bifurcation, to its own snap.

Where the harmonic check (:mod:`.harmonic`) finds a wave number ``n`` that becomes unstable
before the axisymmetric fold, the cap leaves the axisymmetric path there. This module
follows the path it takes instead:

* :class:`FourierShell` is the nonlinear shell truncated to the wave numbers ``0, n, ...,
  (K - 1) n`` of the cos family (``U_x, U_r ~ cos m varphi``, ``V ~ sin m varphi``): the
  residual and its exact tangent from :func:`~skfsi.shell.harmonic_element.fourier_forms`
  (sparse triplets, banded LU: :mod:`.fourier_algebra`), a problem of the continuation engine
  (:mod:`skfsi.numerics.continuation`) like the axisymmetric
  :class:`~skfsi.shell.model.CapModel`, with its own tangent storage (:data:`ALGEBRA`);
* :func:`ovalised_branch` switches onto the bifurcated branch at the first crossing
  (Koiter's asymptotic state, :func:`~skfsi.shell.harmonic.koiter`, as the predictor) and
  follows it by pseudo-arclength until its load passes a maximum (the ovalised shell's own
  snap), a secondary bifurcation occurs, or the branch returns to the axisymmetric one.

Boundary conditions per wave number are the harmonic check's
(:func:`~skfsi.shell.harmonic.mode_constraints`): at a point-held pole the rod holds the
pole point and clamps its tangent plane in every harmonic ``m >= 1`` (``U_x = U_x' = U_r =
V = 0``, with regularity), and the axisymmetric model's pole (``u_x = u_x' = u_r = 0``) in
``m = 0``. The point-held pole of a thin shell carries a boundary layer; validation/
ovalised_convergence.py shows the limit load's sensitivity to it (a rod of radius ``s_c``).

**Secondary bifurcations.** A limit point of the branch is a zero of the tangent's
eigenvalue in the branch's own symmetry class (the cos family of the multiples of ``n``).
The state, ``2 pi / n`` periodic and symmetric under ``varphi -> -varphi``, leaves the
perturbations split into classes by the residue ``j`` of their wave numbers modulo ``n``
(wave numbers ``|j + k n|``, ``0 <= j <= n / 2``) and by family (cos or sin): these other
classes (the odd harmonics 1, 3, 5, ... of an ``n = 2`` branch among them: ``n = 1`` is the
tilt the pole resists) are watched along the branch by the sign of their tangent's
determinant, truncated at least as finely as the branch's own (wave numbers up to ``K n``).
The sin family of the multiples of ``n`` holds the rotation of the pattern about the axis
(an exact null vector of the untruncated problem): its tangent is bordered with that
vector, whose determinant changes sign only where another eigenvalue crosses.

The follower load is a uniform pressure (level 1) or the axisymmetric state's traction
held as a follower load: the flow's own response to the non-axisymmetric shape is not
modelled.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..checks import ConvergenceError
from ..numerics.continuation import State, _arc_correct
from .fourier_algebra import ALGEBRA, Tangent
from .fourier_follow import DS_MAX, LIMIT_TOL, SECONDARY_RTOL, Followed, follow_branch
from .fourier_shell import FourierShell, SymmetryClass, default_nq, symmetry_classes
from .harmonic import _band_matvec, koiter, mode_matrices
from .harmonic_element import COS, NODE_DOFS, SIN

__all__ = [
    "ALGEBRA",
    "COS",
    "SIN",
    "Branch",
    "DS_MAX",
    "FourierShell",
    "Followed",
    "LIMIT_TOL",
    "SECONDARY_RTOL",
    "SymmetryClass",
    "branch_start",
    "follow_branch",
    "Tangent",
    "HARMONICS",
    "PathSnap",
    "default_nq",
    "mode_amplitude",
    "mode_norm",
    "path_snap",
    "ovalised_branch",
    "symmetry_classes",
]


#: Harmonics kept by default (0, n, ..., (K - 1) n). validation/ovalised_convergence.py,
#: theta = 60 deg, R/h = 50: the limit load over the fold 0.7182 (K = 4), 0.6524 (6),
#: 0.6475 (8), 0.6472 (10); with K = 4 and 6 a spurious secondary bifurcation in the odd
#: class (at 0.42 and 0.52 of the fold) that K = 8 and 10 do not have (theirs, in the odd
#: sin class, lies just below the limit point: 0.6470, 0.6465).
HARMONICS = 8

# --- the branch ----------------------------------------------------------------------------


@dataclass(frozen=True, repr=False)
class Branch:
    """The bifurcated (ovalised) branch of wave number ``n``, from its bifurcation on.

    Attributes
    ----------
    n, harmonics, nq : int
        The wave number, the harmonics kept (``0, n, ..., (K - 1) n``), the quadrature.
    lam_c : float
        The bifurcation load (``dp / dp_b``); ``b`` Koiter's coefficient there.
    lam, xi, w : arrays
        Along the branch: the load, the amplitude of the mode (its largest normal
        deflection over h, as Koiter's ``xi``), the axisymmetric part's control
        displacement / R.
    end : str
        "limit point", "secondary bifurcation", "returned to the axisymmetric path" or
        "steps exhausted".
    lam_snap : float or None
        The first instability along the branch: its limit point's load (the ovalised
        shell's own snap) or the secondary bifurcation's (the bracket's lower end,
        refined where possible); None if neither was reached.
    secondary : str or None
        The class of a secondary bifurcation (``end == "secondary bifurcation"``).
    """

    n: int
    harmonics: int
    nq: int
    lam_c: float
    b: float
    lam: np.ndarray
    xi: np.ndarray
    w: np.ndarray
    end: str
    lam_snap: float | None
    xi_snap: float | None
    w_snap: float | None
    secondary: str | None
    seconds: float
    evaluations: int
    states: list = field(default_factory=list)
    problem: FourierShell | None = None
    snap_state: object = None
    #: the amplitude of a stress-free imperfection of the mode's shape / h (0: perfect;
    #: :func:`~skfsi.shell.imperfect.imperfect_branch`)
    imperfection: float = 0.0

    def __repr__(self) -> str:
        snap = "none" if self.lam_snap is None else f"{self.lam_snap:.6g}"
        return (
            f"Branch(n = {self.n}, K = {self.harmonics}, lam_c {self.lam_c:.6g}, "
            f"{self.end}: lam {snap}, {len(self.lam)} states)"
        )


def _koiter_fields(point, k, xi: float, harmonics: int, nd: int) -> tuple[np.ndarray, np.ndarray]:
    """Koiter's asymptotic state at amplitude ``xi`` and its derivative in ``xi``: fields."""
    A = np.zeros((harmonics, nd))
    dA = np.zeros((harmonics, nd))
    u = point.model.to_u(point.q)
    for d in range(4):
        A[0, d::NODE_DOFS] = u[d::4]
    A[0] += xi**2 * k.v0
    dA[0] = 2.0 * xi * k.v0
    A[1] = xi * k.mode
    dA[1] = k.mode
    if harmonics > 2:
        A[2] = xi**2 * k.v2n
        dA[2] = 2.0 * xi * k.v2n
    return A, dA


def branch_start(prob: FourierShell, point, k, xi0: float):
    """The branch's first state, at mode amplitude about ``xi0``, and its tangent there.

    Koiter's asymptotic state (:func:`_koiter_fields`) is the predictor; the
    pseudo-arclength corrector of the continuation engine, with zero step along Koiter's
    tangent, places it on the branch. Returns ``(State, tangent)``.
    """

    A, dA = _koiter_fields(point, k, xi0, prob.harmonics, prob.nd)
    x0 = np.append(prob.from_fields(A), k.lam_c * (1.0 + k.b * xi0**2))
    t = np.append(prob.from_fields(dA), 2.0 * k.lam_c * k.b * xi0)
    t /= np.linalg.norm(t)
    x, history = _arc_correct(prob, x0, t, 0.0)
    if x is None:
        raise ConvergenceError(
            f"ovalised branch (n = {prob.n}): the start at xi = {xi0}",
            "Newton failed",
            k.lam_c,
            history,
        )
    nn = prob.ndof
    return State(x[:nn], float(x[nn]), prob.w(x[:nn]), "branch start"), t


def mode_amplitude(prob: FourierShell, point, k) -> Callable[[np.ndarray], float]:
    """``xi(q)``: the amplitude of Koiter's mode ``k.mode`` in the wave-number-n field of
    ``q`` (its mass-weighted projection; the mode's largest normal deflection is h)."""

    Mn = mode_matrices(point.forms(), prob.n)[1]
    wM = _band_matvec(Mn, k.mode)
    norm = float(k.mode @ wM)

    def amplitude(q: np.ndarray) -> float:
        return float(prob.fields(q)[1] @ wM) / norm

    return amplitude


def mode_norm(prob: FourierShell, k) -> float:
    """The norm of the unknowns of Koiter's mode of amplitude h (the branch's step scale)."""
    mode = np.zeros((prob.harmonics, prob.nd))
    mode[1] = k.mode
    return float(np.linalg.norm(prob.from_fields(mode)))


def _counted(prob: FourierShell) -> list[int]:
    """Count ``prob``'s evaluations (in the returned one-element list)."""
    count = [0]
    evaluate = prob.evaluate

    def counted(q, lam, tangent=True):
        count[0] += 1
        return evaluate(q, lam, tangent)

    object.__setattr__(prob, "evaluate", counted)
    return count


def ovalised_branch(
    point,
    n: int,
    harmonics: int = HARMONICS,
    *,
    nq: int | None = None,
    koiter_result=None,
    xi0: float = 0.5,
    ds: float | None = None,
    steps: int = 120,
    watch: bool = True,
    lam_stop: float | None = None,
    ds_max: float | None = None,
    problem: FourierShell | None = None,
) -> Branch:
    """Follow the branch that bifurcates from the axisymmetric path at ``point`` in mode ``n``.

    ``point`` is the crossing (a :class:`~skfsi.shell.harmonic.PathPoint` where ``mu_n``
    = 0, e.g. ``check.first.crossing`` of :func:`~skfsi.shell.harmonic.shell_harmonics`).
    Koiter's asymptotic state at amplitude ``xi0`` (in h) is the predictor; the corrector
    places it on the branch (pseudo-arclength normal to Koiter's tangent), then
    pseudo-arclength continuation (:func:`~skfsi.shell.continuation.arc_length`, step
    ``ds`` in units of R and lam, default half the norm of the mode of amplitude h, growing
    to four times that) follows the branch until

    * Koiter's ``b < 0`` (an unstable-symmetric bifurcation: the branch's load falls from
      it): the bifurcation itself is the snap, nothing is followed;
    * its load passes a maximum: the limit point, refined
      (:func:`~skfsi.shell.continuation.limit_points`), is the ovalised shell's snap;
    * with ``watch``, the determinant of a symmetry class the truncation leaves out
      (:func:`symmetry_classes`) changes sign: a secondary bifurcation, bracketed by two
      states (the lower one's load reported);
    * the mode's amplitude falls below ``xi0 / 4``: the branch returns to the
      axisymmetric path;
    * the load exceeds ``lam_stop`` (e.g. a multiple of the axisymmetric fold), or the
      steps run out.

    ``problem``: the FourierShell to follow (default one of wave number ``n`` under
    ``point.load``), e.g. one with a displacement-dependent load of its own.
    """

    t0 = time.perf_counter()
    model = point.model
    k = koiter(point, n) if koiter_result is None else koiter_result
    prob = problem
    if prob is None:
        prob = FourierShell(model, int(n), int(harmonics), point.load, nq)
    count = _counted(prob)
    if k.b < 0.0:
        # unstable-symmetric: the branch falls from the bifurcation, which is the snap
        x = np.array([0.0])
        return Branch(
            int(n), prob.harmonics, prob.nq, k.lam_c, k.b, np.array([k.lam_c]), x,
            np.array([point.w]), "unstable bifurcation (b < 0)", k.lam_c, 0.0, point.w,
            None, time.perf_counter() - t0, 0, [], prob, None,
        )  # fmt: skip
    amplitude = mode_amplitude(prob, point, k)
    start, t = branch_start(prob, point, k, xi0)
    if ds is None:  # half the mode of amplitude h per step, four times that at most
        ds = 0.5 * mode_norm(prob, k)
    fol = follow_branch(
        prob, start, t, ds, steps, amplitude, watch=watch, xi_return=0.25 * xi0,
        lam_stop=lam_stop, ds_max=(DS_MAX if ds_max is None else ds_max) * ds,
    )  # fmt: skip
    states, snap_state = fol.states, fol.snap
    lam_snap = xi_snap = w_snap = None
    if snap_state is not None:
        lam_snap, xi_snap, w_snap = snap_state.lam, amplitude(snap_state.q), snap_state.w
    return Branch(
        int(n),
        prob.harmonics,
        prob.nq,
        k.lam_c,
        k.b,
        np.array([s.lam for s in states]),
        np.array([amplitude(s.q) for s in states]),
        np.array([s.w for s in states]),
        fol.end,
        lam_snap,
        xi_snap,
        w_snap,
        fol.secondary,
        time.perf_counter() - t0,
        count[0],
        states,
        prob,
        snap_state,
    )


@dataclass(frozen=True, repr=False)
class PathSnap:
    """The first instability along the path the shell takes, from its harmonic check.

    Attributes
    ----------
    n : int or None
        0: the axisymmetric fold (no wave number crosses before it, or the bifurcated
        branch returns to the axisymmetric path); ``n >= 1``: the ovalised branch's limit
        point or a secondary bifurcation on it; None: the branch was followed to neither
        (``end`` says why) and the fold is reported.
    lam, lam_fold : float
        The snap's load and the axisymmetric fold's (``dp / dp_b``, or the coupled load).
    end : str
        How the branch ended (:attr:`Branch.end`), or why none was followed.
    xi : float or None
        The mode's amplitude at the snap, over h.
    w : float
        The axisymmetric part's control displacement at the snap / R.
    branch : Branch or None
    seconds : float
    """

    n: int | None
    lam: float
    lam_fold: float
    end: str
    xi: float | None
    w: float
    branch: Branch | None
    seconds: float

    @property
    def ratio(self) -> float:
        """The snap's load over the axisymmetric fold's."""
        return self.lam / self.lam_fold

    def __repr__(self) -> str:
        return f"PathSnap(n = {self.n}, {self.ratio:.4g} of the fold: {self.end})"


def path_snap(check, harmonics: int = HARMONICS, koiter_result=None, **kw) -> PathSnap:
    """The snap along the path the shell takes, given its harmonic check ``check``.

    ``check`` is a :class:`~skfsi.shell.harmonic.HarmonicCheck` of an axisymmetric path up
    to its fold. Where no wave number crosses first, the fold is the snap (``n = 0``, no
    further cost). Else the branch of the first crossing is followed
    (:func:`ovalised_branch`, keywords passed on; its load bounded by twice the fold's);
    its limit point, or a secondary bifurcation on it, is the snap.
    """
    t0 = time.perf_counter()
    fold = check.fold
    if check.first is None:
        return PathSnap(0, fold.lam, fold.lam, "no wave number crosses before the fold", None,
                        fold.w, None, 0.0)  # fmt: skip
    first = check.first
    kw.setdefault("lam_stop", 2.0 * fold.lam)
    br = ovalised_branch(first.crossing, first.n, harmonics, koiter_result=koiter_result, **kw)
    if br.lam_snap is not None:
        n, lam, xi, w = first.n, br.lam_snap, br.xi_snap, br.w_snap
    elif br.end.startswith("returned"):
        n, lam, xi, w = 0, fold.lam, None, fold.w
    else:
        n, lam, xi, w = None, fold.lam, None, fold.w
    return PathSnap(n, lam, fold.lam, br.end, xi, w, br, time.perf_counter() - t0)
