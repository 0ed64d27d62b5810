r"""The graded mesher's size field: its parameters, a factor on it, and per-slit bounds.

:class:`GradedSpec` holds the field ``h = f min(c d^a, h_far, kappa (d_slit + d_wall))``
graded towards each singular point (:meth:`GradedSpec.radial`), :class:`SizeScale` a
factor on it from an error estimate's per-triangle sizes (graded first by
:func:`graded_sizes`); ``_PolylineDistance`` a slit's own bounds (its curvature, its gap
to its other parts) graded along it. Lengths in Rc; the field itself is evaluated by
``skfsi.mesh.slits._Geometry`` with ``kernels.size_field``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import cKDTree

from ..checks import positive
from .clearance import _self_gap
from .kernels import lipschitz_along

__all__ = ["GradedSpec", "SizeScale", "graded_sizes", "TIP", "TIP_MIN", "TIP_MAX", "H_FLOOR"]


#: Radius of the innermost ring at a singular point for ``size = 1`` (``GradedSpec.tip``).
TIP = 1e-6
#: Range of ``GradedSpec.tip`` (Rc): below 1e-12 the ring's nodes lose digits against
#: their coordinates ~1; above 1e-3 the tip's element would cost more than 1e-3 of Gamma.
TIP_MIN, TIP_MAX = 1e-12, 1e-3
#: Smallest size (Rc) of the field towards a point graded without a rosette (the
#: T-junction): qhull's in-circle tests lose points ~1e-7 apart at |x| ~ 5.
H_FLOOR = 1e-6


def junction_floor(spec: GradedSpec) -> float:
    """The distance below which the size field stops shrinking towards a point graded
    without a rosette (the sealed valve's T-junction at the lip): where the radial part's
    slope reaches ``growth`` (``(a f c / growth)^(1 / (1 - a))``, ``a <= 0.85``; 2.2e-4
    at ``f = 1``), at least :data:`H_FLOOR` (qhull's precision)."""
    a = min(spec.grading, 0.85)
    return max((a * spec.size * spec.c / spec.growth) ** (1.0 / (1.0 - a)), H_FLOOR)


@dataclass(frozen=True)
class GradedSpec:
    """Size field of :func:`graded_mesh`, lengths in units of the tube radius Rc.

    ``h = size * min(c d^a, h_far, kappa (d_slit + d_wall))``, ``d`` the distance to the
    nearest rim or lip, and at most ``(1 - sigma) d`` near it; there the elements are the
    rings of a :mod:`~skfsi.mesh.rosette` down to the radius ``tip``.

    Attributes
    ----------
    size : float
        The global factor ``f``: all sizes scale with it (halve it to refine).
    grading : float
        Exponent ``a`` in (0, 1] of the grading towards the singular points: ``a > 3/4``
        keeps the P2 rate at the rim's d^(1/2) velocity singularity (``1 - 1/(2k)`` for
        P_k), ``a = 1`` grades geometrically all the way out.
    c : float
        Size at unit distance from the rim (for ``size = 1``).
    sigma : float
        Ratio of consecutive rings where the geometric bound ``(1 - sigma) d`` decides the
        size (hp methods use 0.15-0.2; below ~0.35 the rings' triangles fall below 20 deg:
        0.38 keeps them at 22-120 deg).
    tip : float or None
        Radius of the innermost ring (Rc); None: ``TIP * size^5``, below the error of the
        rest of the mesh (the singular point's own element costs an error ~ its size).
    growth : float
        Largest gradient of the size field away from curved faces and narrow gaps.
    feature : float
        ``kappa``: elements across a gap between the slit and the wall ~ 1/kappa.
    h_far : float
        Largest element (the far field is Poiseuille flow, exact in P2).
    curvature : float
        Along a curved face, ``h <= size^2 curvature / kappa`` (kappa the curvature):
        the chord error of the straight-sided elements then falls like ``size^4``.
    L_in, L_out : float
        Inlet and outlet lengths, from the obstacle's (or inner tube's) extreme points.
    smoothing : int
        Persson-Strang smoothing steps.
    """

    size: float = 1.0
    grading: float = 0.85
    c: float = 0.15
    sigma: float = 0.38
    tip: float | None = None
    growth: float = 0.45
    feature: float = 0.25
    h_far: float = 0.3
    curvature: float = 0.01
    L_in: float = 3.0
    L_out: float = 3.0
    smoothing: int = 10

    def __post_init__(self) -> None:
        for name in ("size", "c", "growth", "feature", "h_far", "curvature", "L_in", "L_out"):
            positive(name, getattr(self, name))
        if not 0.0 < self.grading <= 1.0:
            raise ValueError(f"grading = {self.grading} is outside the allowed range (0, 1]")
        if not 0.0 < self.sigma < 1.0:
            raise ValueError(f"sigma = {self.sigma} is outside the allowed range (0, 1)")
        if self.tip is not None and not TIP_MIN <= self.tip <= TIP_MAX:
            raise ValueError(
                f"tip = {self.tip} is outside the allowed range [{TIP_MIN:g}, {TIP_MAX:g}]"
            )

    def refined(self, factor: float = 2.0) -> GradedSpec:
        """All element sizes divided by ``factor`` (an explicit ``tip`` too)."""
        tip = None if self.tip is None else max(self.tip / factor**5, TIP_MIN)
        return replace(self, size=self.size / factor, tip=tip)

    @property
    def h_tip(self) -> float:
        """Radius of the innermost ring around a singular point (Rc)."""
        if self.tip is not None:
            return self.tip
        return float(np.clip(TIP * self.size**5, TIP_MIN, TIP_MAX))

    @property
    def slope(self) -> float:
        """The size field's Lipschitz bound: its largest gradient anywhere (the rings'
        ``1 - sigma``, the gaps' ``2 feature``, elsewhere ``growth``), at most 1."""
        return min(max(self.growth, 2 * self.feature, 1.0 - self.sigma), 1.0)

    def radial(self, d: np.ndarray) -> np.ndarray:
        """The size field's part graded towards a singular point, at distances ``d``."""
        d = np.asarray(d, dtype=float)
        return self.size * np.minimum(self.c * d**self.grading, (1.0 - self.sigma) * d / self.size)


class SizeScale:
    """A factor on the size field, from values at points (an error estimate's
    per-triangle sizes for the next mesh): ``scale(q)`` is the geometric mean of the
    factors at the ``k`` nearest points, weighted by inverse distance.

    Parameters
    ----------
    points : (n, 2) array
        Where the factors are given (e.g. the old mesh's triangle centroids).
    factors : (n,) array
        Positive; clipped to [``lo``, ``hi``].
    """

    def __init__(
        self, points: np.ndarray, factors: np.ndarray, k: int = 6, lo: float = 0.2, hi: float = 4.0
    ) -> None:
        self.points = np.asarray(points, dtype=float)
        self.log = np.log(np.clip(np.asarray(factors, dtype=float), lo, hi))
        self.k = min(k, len(self.points))
        self.tree = cKDTree(self.points)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1, 2)
        if not len(q):
            return np.ones(0)
        d, j = self.tree.query(q, k=self.k)
        d, j = d.reshape(len(d), -1), j.reshape(len(j), -1)
        w = 1.0 / np.maximum(d, 1e-12)
        return np.exp(np.sum(w * self.log[j], axis=1) / np.sum(w, axis=1))


def graded_sizes(mesh, sizes: np.ndarray, growth: float, sweeps: int = 500) -> np.ndarray:
    """Per-triangle sizes ``sizes`` (m,) lowered until they grow at most like ``growth``
    between neighbours: ``H_i <= H_j + growth |c_i - c_j|`` over the triangles sharing an
    edge (``c`` the centroids), the smallest such sizes not above ``sizes``.

    An error estimate's per-triangle sizes jump by up to the refinement's clip ratio between
    neighbouring triangles; a size field that steep cannot be meshed with good angles (the
    90 deg cap at delta 0.9 refined to rtol 1e-4: a 0.6 deg triangle where the factor on the
    field fell from 2 to 0.25 within two triangles). Graded like the mesher's own field
    (:func:`skfsi.mesh.placement._quadtree_points`' Lipschitz bound), it can.
    """
    H = np.asarray(sizes, dtype=float).copy()
    f2t = mesh.f2t
    inner = f2t[1] >= 0
    a, b = f2t[0, inner], f2t[1, inner]
    centre = mesh.p[:, mesh.t].mean(axis=1)
    step = growth * np.hypot(*(centre[:, a] - centre[:, b]))
    for _ in range(sweeps):  # Jacobi sweeps of the edge inequalities, both ways
        new = H.copy()
        np.minimum.at(new, a, H[b] + step)
        np.minimum.at(new, b, H[a] + step)
        if np.all(new >= H * (1.0 - 1e-12)):
            break
        H = new
    return H


class _PolylineDistance:
    """A slit polyline's data for the size field (:func:`kernels.size_field`): its vertex
    curvature, its chord parameters if straight (the disk, the inner tube: the nearest
    segments from the projection onto the line), the gap to its own other parts."""

    def __init__(self, pts: np.ndarray) -> None:
        self.pts = pts
        self.curvature = _curvature(pts)
        d = pts[-1] - pts[0]
        rel = pts - pts[0]
        self.along = rel @ d / np.dot(d, d)  # vertex parameters on the chord
        cross = np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0])
        self.straight = bool(
            np.all(cross <= 1e-12 * np.dot(d, d)) and np.all(np.diff(self.along) > 0)
        )
        self.gap = np.full(len(pts), np.inf) if self.straight else _self_gap(pts)[0]
        seg = np.hypot(*np.diff(pts, axis=0).T)
        self.arclength = np.concatenate([[0.0], np.cumsum(seg)])

    def vertex_sizes(self, spec: GradedSpec) -> np.ndarray:
        """Per vertex the size bound of its curvature and self-gap (inf: none), graded
        along the slit by ``spec.growth``: ``h_j <= h_k + growth s_jk`` for all ``k``.

        The size field takes the bound of the point's nearest vertex only; without the
        grading along the slit a face whose curvature changes fast (a deformed shell's
        pole) would end its fine facets in one step, and triangles of 5 deg fill the
        jump.
        """
        f = spec.size
        with np.errstate(divide="ignore"):
            h = np.where(self.curvature > 0, f * f * spec.curvature / self.curvature, np.inf)
        h = np.minimum(h, f * spec.feature * self.gap)
        return lipschitz_along(h, self.arclength, spec.growth)


def _curvature(pts: np.ndarray, window: int = 2) -> np.ndarray:
    """Curvature at each polyline vertex: turning angle over +-window segments / their length.

    The window smooths the noise of a deformed shell's meridian; the largest value
    over the window is kept so that a kink is not averaged away.
    """
    if len(pts) < 3:
        return np.zeros(len(pts))
    seg = np.diff(pts, axis=0)
    ang = np.unwrap(np.arctan2(seg[:, 1], seg[:, 0]))
    length = np.hypot(seg[:, 0], seg[:, 1])
    n = len(pts)
    i = np.arange(n)
    lo = np.clip(i - window, 0, n - 2)
    hi = np.clip(i + window - 1, 0, n - 2)
    cum = np.concatenate([[0.0], np.cumsum(length)])
    arc = cum[hi + 1] - cum[lo]
    kappa = np.abs(ang[hi] - ang[lo]) / np.maximum(arc, 1e-300)
    out = kappa.copy()  # the largest over j - window ... j + window (clipped at the ends)
    for shift in range(1, window + 1):
        out[shift:] = np.maximum(out[shift:], kappa[:-shift])
        out[:-shift] = np.maximum(out[:-shift], kappa[shift:])
    return out
