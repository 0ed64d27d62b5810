r"""Unstructured quality meshes of the tube around slit obstacles: a size field, Delaunay.

The domain is ``[x_in, x_out] x [0, 1]`` (lengths in Rc) with zero-thickness slits: the
obstacle meridian (from the pole on the axis to its free rim) and, for the valve, a
coaxial inner tube from its lip to the outlet (free at the lip, or continuing the
obstacle when the snapped cap closes it). The mesh is conforming to the slits and is
built in six steps:

1. a size field ``h(p)`` (:class:`GradedSpec`): graded towards each singular point (the
   rim, the tube's lip) as ``h = f c (d + d0)^a``, ``d0`` setting the slope ``g`` at the
   tip; bounded by the local feature size ``kappa f (d_slit + d_wall)`` (narrow gaps get
   a few elements across), along curved faces by ``f^2 curvature / kappa_curve`` (the
   straight chords' geometric error then falls like f^4) and by ``f h_far``. ``f``
   (``size``) is the global factor: halving it halves every element, and the tip
   element shrinks like ``f^(1/(1-a))`` down to :data:`H_FLOOR`;
2. points on every boundary and slit at the spacing ``h`` (the integral of ``ds / h``);
3. interior points, one per leaf of a quadtree split until the cells are smaller than
   ``h``, jittered, thinned to the density of equilateral triangles of side ``h`` and
   kept away from the boundaries;
4. Persson-Strang smoothing steps (repulsive bars of length ``h``, boundary points
   fixed, no point allowed to cross a slit) with ``scipy.spatial.Delaunay``, renewed
   once a point has moved by 0.2 h (:data:`RETRIANGULATE`);
5. a cleanup of the triangles left outside the angle bounds (drop a flat triangle's
   interior apex, add an equilateral apex on a boundary edge or a centroid);
6. conformity: a boundary segment missing from the triangulation is split and the
   interior points in its diametral circle removed, until all are edges. Then the slits
   are cut open: their nodes get a second copy for the triangles on the downstream
   (right) side, except the free ends (rim, lips), which both faces share.

Quality (``tests/test_mesh.py`` asserts it for every obstacle family at the default
size): minimum angle >= :data:`MIN_ANGLE_DEG`, maximum angle <= :data:`MAX_ANGLE_DEG`,
aspect ratio < 6; the convergence sequences (f = 2 ... 0.35) keep >= 22 deg, <= 125 deg.

The (L - s)^-1/2 traction singularity at the rim: with a > 3/4 the P2 interpolation
error of the d^(1/2) velocity is O(f^2) in energy, as for a smooth field; the drag, the
variationally consistent reaction, converges like f^5 to f^6.5 (measured,
``validation/flow_convergence.py``) without integrating the singular traction; the
tip element ~f^6.7 makes the traction integrals converge too.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import Delaunay, cKDTree
from skfem import MeshTri

from ..checks import SkfsiWarning, positive
from ..geometry import Curve
from ..limits import GAP_MIN
from .kernels import crossings, edges, flip_to_delaunay, lipschitz_along, self_gap, size_field
from .motion import moved_nodes
from .quality import TubeGeometry, angles, orientation, with_names
from .rosette import rosette
from .structured import InnerWall

__all__ = [
    "GradedSpec",
    "SizeScale",
    "graded_sizes",
    "GradedMesh",
    "graded_mesh",
    "check_curve",
    "check_inner",
    "TubeContact",
    "MIN_ANGLE_DEG",
    "MAX_ANGLE_DEG",
    "RETURN_RATIO",
    "WINDOW_GAP_MIN",
]

#: Minimum angle (deg) guaranteed by the tests on every mesh of :func:`graded_mesh`.
MIN_ANGLE_DEG = 20.0
#: A fresh mesh outside these angles (deg) carries a :class:`~skfsi.SkfsiWarning`: the
#: tests hold every mesh they make within [MIN_ANGLE_DEG, MAX_ANGLE_DEG]; a few degrees
#: short is a cleanup that ran out of rounds, far short a size field the mesher cannot
#: follow (a refinement's scale once left 0.6 deg without a word).
WARN_ANGLES_DEG = (15.0, 140.0)
#: Anchors of the graded envelope of a scaled size field (``_Geometry.fields``).
ENVELOPE_K = 8
#: Maximum angle (deg) guaranteed likewise.
MAX_ANGLE_DEG = 130.0
#: Displacement (in units of the local size h) after which a smoothing step renews the
#: Delaunay triangulation (DistMesh's ``ttol``): the steps move points by 0.4 h at
#: first, 0.1 h after eight steps, so about every other step retriangulates.
RETRIANGULATE = 0.2
#: Radius of the innermost ring at a singular point for ``size = 1`` (``GradedSpec.tip``).
TIP = 1e-6
#: Range of ``GradedSpec.tip`` (Rc): below 1e-12 the ring's nodes lose digits against
#: their coordinates ~1; above 1e-3 the tip's element would cost more than 1e-3 of Gamma.
TIP_MIN, TIP_MAX = 1e-12, 1e-3
#: Two points of a meridian are "different parts" of it (a rim curled back onto the
#: cap) when the arclength between them exceeds this many times their distance: a
#: smooth arc's chord is >= 2/pi of its length up to a half turn, so only a curve that
#: turns back on itself qualifies. Their distance then bounds the local size (a gap gets
#: ~1 / feature elements across, as between a slit and the wall) and must be >= GAP_MIN
#: times the obstacle's radius.
RETURN_RATIO = 3.0
#: Smallest size (Rc) of the field towards a point graded without a rosette (the
#: T-junction): qhull's in-circle tests lose points ~1e-7 apart at |x| ~ 5.
H_FLOOR = 1e-6
#: The narrowest window (Rc) between a lifted valve's cap and the inner tube's lip that
#: the mesher is asked to resolve (:func:`check_inner`'s ``gap_min``): the rosette at the
#: lip shrinks with the gap and the feature size puts ~1/kappa elements across it. The
#: window's leak falls like gap^2 (the knife-edge lip: ``tests/test_valve_mesh.py``), so
#: at 1e-5 Rc it is ~1e-8 of the flow on the Fig. 1c valve, far below any tolerance; the
#: valve's loop stops its march to the lip by the leak (``skfsi.coupling.valve``).
WINDOW_GAP_MIN = 1e-5
#: Smallest angle (deg) between the inner tube's wall and the sealed cap's walls meeting
#: it at the lip (either side): a sharper corner is a cap lying on the tube, which the
#: conforming Delaunay step cannot recover (it splits the two walls without end).
JUNCTION_ANGLE_MIN = 10.0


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
    (:func:`_quadtree_points`' Lipschitz bound), it can.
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


# --------------------------------------------------------------------------- geometry


@dataclass
class _Slit:
    """A polyline slit: its vertices, per segment a boundary name, which ends are free.

    ``before``: for a slit attached by its start to another (the flap of a cap sealed on
    the lip by its face), the vertex preceding the start on that other slit: the cut's
    left/right test at the start uses it. ``cut``: False for a one-sided wall (the fluid
    on its right is not meshed), whose nodes are not duplicated.
    """

    points: np.ndarray  # (n, 2), ordered
    names: list[str]  # per segment: "obstacle" or "inner_tube"
    free_start: bool
    free_end: bool
    before: np.ndarray | None = None
    cut: bool = True


def _segment_distance(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points q (n, 2) to segments a-b (n, k, 2), (n, k)."""
    ab = b - a
    aq = q[:, None, :] - a
    t = np.clip(np.sum(aq * ab, axis=-1) / np.maximum(np.sum(ab * ab, axis=-1), 1e-300), 0, 1)
    return np.linalg.norm(aq - t[..., None] * ab, axis=-1)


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


def _self_gap(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per vertex, the distance to the other parts of the polyline (inf: none), and where.

    "Other" parts: points further along the curve than :data:`RETURN_RATIO` times their
    distance. Returns ``(gap (n,), foot points (n, 2))``; O(n^2), n is a few hundred (the
    numba kernel :func:`~skfsi.mesh.kernels.self_gap`: 4 ms a call in numpy, a coupled
    threshold checks its curve ~20 times).
    """
    n = len(pts)
    gap, foot = np.full(n, np.inf), pts.copy()
    d = np.diff(pts, axis=0)
    if n < 4 or all(np.all(c >= 0) or np.all(c <= 0) for c in d.T):
        # monotone in x and in r (every undeformed cap, most deformed ones): the tangent
        # keeps to one quadrant, so the arc between two points is at most sqrt(2) times
        # their distance, below RETURN_RATIO: no returns, and no O(n^2) search
        return gap, foot
    return self_gap(np.ascontiguousarray(pts, dtype=float), RETURN_RATIO)


def check_curve(curve: Curve, x_in: float | None = None, x_out: float | None = None) -> None:
    """Refuse, with a ``ValueError`` saying where and why, a meridian the graded mesher cannot take.

    It must start on the axis, stay inside the tube with a gap of at least
    :data:`~skfsi.limits.GAP_MIN` to the wall (and within ``(x_in, x_out)`` if given, the
    meshed length of a mesh it moves in), not intersect itself (:class:`Curve` refuses
    that) and not come closer to itself than ``GAP_MIN`` times its largest radius (see
    :data:`RETURN_RATIO`: a small shell, delta = 0.1, may fold to 0.1 of its own size).
    r need not grow from the axis to the rim: a rim may curl back towards the axis.
    """
    p = curve.points
    s = curve.arclengths
    if abs(p[0, 1]) > 1e-12:
        raise ValueError(f"the obstacle meridian must start on the axis, got r = {p[0, 1]:.6g}")
    if np.any(p[:, 1] < 0):
        raise ValueError("the obstacle meridian leaves the half-plane r >= 0")
    k = int(np.argmax(p[:, 1]))
    if p[k, 1] > 1.0 - GAP_MIN:
        where = "its rim" if k == len(p) - 1 else f"arclength {s[k]:.4g} of {s[-1]:.4g}"
        raise ValueError(
            f"the obstacle reaches r = {p[k, 1]:.6g} at (x, r) = ({p[k, 0]:.4g}, {p[k, 1]:.4g}), "
            f"{where}: it must stay inside the tube (r < 1 in units of Rc) with a gap to the "
            f"wall of at least GAP_MIN = {GAP_MIN}, not {1 - p[k, 1]:.3g} (contact with the "
            "wall is not modelled)"
        )
    if x_in is not None and (p[:, 0].min() <= x_in or p[:, 0].max() >= x_out):
        raise ValueError(
            f"the obstacle (x in [{p[:, 0].min():.4g}, {p[:, 0].max():.4g}]) leaves the meshed "
            f"length of the tube [{x_in:.4g}, {x_out:.4g}]"
        )
    gap, foot = _self_gap(p)
    k = int(np.argmin(gap))
    size = float(p[:, 1].max())  # the obstacle's radius: self-contact scales with it
    if gap[k] < GAP_MIN * size:
        raise ValueError(
            f"the obstacle meridian comes within {gap[k]:.3g} Rc < GAP_MIN = {GAP_MIN} times "
            f"its radius {size:.4g} of itself: "
            f"(x, r) = ({p[k, 0]:.4g}, {p[k, 1]:.4g}) at arclength {s[k]:.4g} of {s[-1]:.4g} "
            f"and ({foot[k, 0]:.4g}, {foot[k, 1]:.4g}) (self-contact is not modelled)"
        )


def _inside(polygon: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Even-odd test: which points q (n, 2) lie inside the closed ``polygon`` (m, 2)."""
    a, b = polygon, np.roll(polygon, -1, axis=0)
    out = np.zeros(len(q), dtype=bool)
    for lo in range(0, len(q), 2048):
        x, y = q[lo : lo + 2048, 0:1], q[lo : lo + 2048, 1:2]
        up = (a[None, :, 1] > y) != (b[None, :, 1] > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = a[None, :, 0] + (y - a[None, :, 1]) * (b[None, :, 0] - a[None, :, 0]) / (
                b[None, :, 1] - a[None, :, 1]
            )
        out[lo : lo + 2048] = np.count_nonzero(up & (x < xc), axis=1) % 2 == 1
    return out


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


class _Geometry:
    """The tube, its slits and the size field for one spec."""

    def __init__(
        self,
        curve: Curve | None,
        spec: GradedSpec,
        inner: InnerWall | None,
        scale: SizeScale | None = None,
    ) -> None:
        self.spec = spec
        self.scale = scale
        self.curve = curve
        self.inner = inner
        slits: list[_Slit] = []
        singular = []  # (slit, vertex) of the points with a rosette
        graded = []  # points graded towards by the size field alone (the T-junction)
        xs = [0.0] if curve is None else list(curve.points[:, 0])
        self.sealed = False
        #: the curve's vertex on the lip when the cap seals the tube with its face
        self.junction: int | None = None
        #: the closed tube's interior (polygon), at rest and not meshed, or None
        self.excluded: np.ndarray | None = None
        if curve is not None:
            pts = curve.points
            self.sealed = inner is not None and inner.seals(curve)
            self.junction = None if inner is None or self.sealed else inner.junction(curve)
            if self.junction is not None:
                # the snapped valve on the lip by its face: the cap up to the lip and the
                # tube are one wall, whose inside (the closed tube, fluid at rest at the
                # outlet's pressure) is not meshed; the cap beyond the lip is a flap in
                # the annulus, a slit attached to that wall at the lip (a T-junction)
                k = self.junction
                tube = np.array([[inner.x_start, inner.Ri], [inner.x_end, inner.Ri]])
                slits.append(
                    _Slit(
                        np.vstack([pts[: k + 1], tube[1:]]),
                        ["obstacle"] * k + ["inner_tube"],
                        False,
                        False,
                        cut=False,
                    )
                )
                slits.append(
                    _Slit(pts[k:], ["obstacle"] * (len(pts) - 1 - k), False, True, pts[k - 1])
                )
                self.excluded = np.vstack([pts[: k + 1], tube[1:], [[inner.x_end, 0.0]]])
                graded.append(pts[k])  # the wedge between flap and tube: graded too
            elif self.sealed:
                # the snapped valve: the cap continues into the tube, one wall from the
                # axis to the outlet; the joint is a re-entrant corner of the annulus
                tube = np.array([[inner.x_start, inner.Ri], [inner.x_end, inner.Ri]])
                slits.append(
                    _Slit(
                        np.vstack([pts, tube[1:]]),
                        ["obstacle"] * (len(pts) - 1) + ["inner_tube"],
                        False,
                        False,
                    )
                )
            else:
                slits.append(_Slit(pts, ["obstacle"] * (len(pts) - 1), False, True))
            # (slit, vertex): the rim, free (of the flap at a junction) or the joint of the
            # sealed valve
            if self.junction is not None:
                singular.append((1, len(pts) - 1 - self.junction))
            else:
                singular.append((0, len(pts) - 1))
        if inner is not None:
            xs.append(inner.x_start)
            if not self.sealed and self.junction is None:
                # free at its lip, ending on the outlet
                tube = np.array([[inner.x_start, inner.Ri], [inner.x_end, inner.Ri]])
                slits.append(_Slit(tube, ["inner_tube"], True, False))
                singular.append((len(slits) - 1, 0))
        self.slits = slits
        self.singular_at = singular
        self.singular = np.array([slits[k].points[j] for k, j in singular]).reshape(-1, 2)
        self.graded = np.array(graded, dtype=float).reshape(-1, 2)
        self.x_in = min(xs) - spec.L_in
        # the inner tube reaches the outlet: inner tube and annulus discharge there
        self.x_out = inner.x_end if inner is not None else max(xs) + spec.L_out
        self._dist = [_PolylineDistance(s.points) for s in slits]
        # the slits packed for the numba size field (kernels.size_field)
        dists = self._dist
        self._packed = (
            np.ascontiguousarray(
                np.concatenate([d.pts for d in dists]) if dists else np.zeros((0, 2))
            ),
            np.concatenate([d.vertex_sizes(spec) for d in dists]) if dists else np.zeros(0),
            np.concatenate([d.along for d in dists]) if dists else np.zeros(0),
            np.concatenate([[0], np.cumsum([len(d.pts) for d in dists])]).astype(np.int64),
            np.array([d.straight for d in dists], dtype=np.bool_),
            np.concatenate([np.argsort(d.pts[:, 0], kind="stable") for d in dists]).astype(np.int64)
            if dists
            else np.zeros(0, dtype=np.int64),
        )
        self._par = np.array(
            [
                spec.size,
                spec.h_far,
                spec.feature,
                spec.curvature,
                spec.growth,
                spec.c,
                spec.grading,
                spec.sigma,
            ]
        )
        #: all slit segments (k, 2, 2), for the crossing test of the smoothing
        self.segments = (
            np.concatenate([np.stack([s.points[:-1], s.points[1:]], axis=1) for s in slits])
            if slits
            else np.zeros((0, 2, 2))
        )
        # how far the curved slits' distance (from their nearest vertices' segments) may
        # overestimate the exact one: their longest segment (the straight ones are exact)
        self.slack = max(
            [
                float(np.hypot(*np.diff(d.pts, axis=0).T).max())
                for d in self._dist
                if not d.straight
            ],
            default=0.0,
        )
        # the size field's singular points: the rosettes' tips, then the graded points,
        # whose radial part stops shrinking at JUNCTION_FLOOR (no rosette: qhull's
        # precision)
        self._tips = np.ascontiguousarray(np.vstack([self.singular, self.graded]))
        g_floor = np.full(len(self.graded), junction_floor(spec))
        self._floor = np.concatenate([np.zeros(len(self.singular)), g_floor])
        self._envelope = None if scale is None else self._graded_envelope()
        self.rosettes = [self._rosette(i) for i in range(len(self.singular))]
        # outside the rosettes the radial part is evaluated at d >= the rosette's radius
        self._floor = np.concatenate([[r.radius for r in self.rosettes], g_floor])

    def inside_rings(self, p: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Triangles ``t`` of the points ``p`` that lie inside a rosette's outer ring (their
        vertices are its points: :attr:`ring_points`), (n,) bool."""
        out = np.zeros(len(t), dtype=bool)
        ids = getattr(self, "ring_points", None)
        if ids is None or not len(ids):
            return out
        on = np.zeros(len(p), dtype=bool)
        on[ids[ids < len(p)]] = True
        cand = on[t].all(axis=1)
        if cand.any():
            centre = p[t[cand]].mean(axis=1)
            near = np.zeros(cand.sum(), dtype=bool)
            for r in self.rosettes:
                near |= np.hypot(*(centre - r.tip).T) < r.radius
            out[np.flatnonzero(cand)[near]] = True
        return out

    def arms(self, i: int) -> list[np.ndarray]:
        """The slits through singular point ``i``, as polylines from it outwards."""
        k, j = self.singular_at[i]
        pts = self.slits[k].points
        out = []
        if j > 0:
            out.append(pts[j::-1])
        if j < len(pts) - 1:
            out.append(pts[j:])
        return out

    def _rosette(self, i: int):
        """The rosette of singular point ``i`` (:mod:`~skfsi.mesh.rosette`).

        Its radius: at most half the distance to any other boundary (the wall, the axis,
        the tube's ends, the other slits, a part of its own slit that comes back to it)
        and 0.4 of that to another singular point, and no larger than where the size
        field's radial part still decides the size all around the ring.
        """
        tip = self.singular[i]
        spec = self.spec
        gaps = [1.0 - tip[1], self.x_out - tip[0], tip[0] - self.x_in]
        if tip[1] > 0:
            gaps.append(tip[1])
        k0, j0 = self.singular_at[i]
        for k, sl in enumerate(self.slits):
            pts = sl.points
            if k == k0:
                # its own slit counts where it comes back: far along it, near in space
                s_v = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
                d = np.hypot(*(pts - tip).T)
                d = np.where(np.abs(s_v - s_v[j0]) > RETURN_RATIO * d, d, np.inf)
            else:
                seg = np.stack([pts[:-1], pts[1:]], axis=1)
                d = _segment_distance(tip[None], seg[None, :, 0], seg[None, :, 1])[0]
            gaps.append(float(d.min()))
        others = [np.hypot(*(tip - q)) for m, q in enumerate(self._tips) if m != i]
        rho_max = min(0.5 * min(gaps), 0.4 * min(others, default=np.inf))
        rho_tip = min(spec.h_tip, 0.25 * rho_max)
        # the largest radius up to which the other bounds of the field do not undercut the
        # radial part anywhere on the ring
        radii = np.geomspace(4.0 * rho_tip, rho_max, 24)
        ang = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
        ring = (
            tip[None, None]
            + radii[:, None, None] * np.stack([np.cos(ang), np.sin(ang)], axis=-1)[None]
        )
        q = ring.reshape(-1, 2)
        inside = (q[:, 1] > 0) & (q[:, 1] < 1) & (q[:, 0] > self.x_in) & (q[:, 0] < self.x_out)
        h_other = np.full(len(q), np.inf)
        h_other[inside] = self.fields(q[inside], exclude=i)[0]
        radial = self._radial(i)
        ok = np.all(h_other.reshape(radii.size, -1) >= 0.95 * radial(radii)[:, None], axis=1)
        n_ok = int(np.argmin(ok)) if not ok.all() else ok.size
        rho_out = radii[max(n_ok - 1, 0)]
        return rosette(tip, self.arms(i), rho_out, rho_tip, radial)

    def _radial(self, i: int):
        """The radial part of the field around singular point ``i``, ``h(rho)``, with the
        size scale's smallest factor on the circle of radius ``rho`` (and at most the
        geometric bound ``(1 - sigma) rho``)."""
        spec, scale = self.spec, self.scale
        if scale is None:
            return spec.radial
        tip = self.singular[i]
        ang = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
        unit = np.stack([np.cos(ang), np.sin(ang)], axis=-1)

        def radial(rho):
            rho = np.atleast_1d(np.asarray(rho, dtype=float))
            q = (tip[None, None] + rho[:, None, None] * unit[None]).reshape(-1, 2)
            h = spec.radial(rho) * scale(q).reshape(rho.size, -1).min(axis=1)
            return np.minimum(h, (1.0 - spec.sigma) * rho)  # a scale does not coarsen it

        return radial

    def meshed(self, q: np.ndarray) -> np.ndarray:
        """Which points (n, 2) lie in the meshed fluid (not in :attr:`excluded`)."""
        if self.excluded is None:
            return np.ones(len(q), dtype=bool)
        return ~_inside(self.excluded, q)

    def slit_distance(self, q: np.ndarray) -> np.ndarray:
        if not self._dist:
            return np.full(len(q), np.inf)
        return self._field(q)[1]

    def boundary_distance(self, q: np.ndarray, d_slit: np.ndarray | None = None) -> np.ndarray:
        """Distance to the tube's sides (inlet, outlet, wall, axis) and the slits."""
        box = np.minimum(
            np.minimum(q[:, 0] - self.x_in, self.x_out - q[:, 0]), np.minimum(q[:, 1], 1 - q[:, 1])
        )
        out = np.minimum(box, self.slit_distance(q) if d_slit is None else d_slit)
        for r in getattr(self, "rosettes", ()):  # their outer rings are boundaries too
            out = np.minimum(out, np.hypot(*(q - r.tip).T) - r.radius)
        return out

    def h(self, q: np.ndarray) -> np.ndarray:
        """The size field at points q (n, 2)."""
        return self.fields(q)[0]

    def fields(self, q: np.ndarray, exclude: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The size field and the distance to the nearest slit at points q (n, 2).

        ``exclude``: leave out the radial part of that singular point (its rosette's radius
        is found from the rest of the field).
        """
        q = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
        h, d_slit = self._field(q, exclude)
        if self.scale is not None:
            h = h * self.scale(q)
            if len(q):
                tree, H = self._envelope
                d, j = tree.query(q, k=ENVELOPE_K)
                h = np.minimum(h, np.min(H[j] + self.spec.slope * d, axis=1))
        return h, d_slit

    def _graded_envelope(self):
        """The scaled field graded like the unscaled one: at most ``H_a + slope |q - a|``
        over anchors ``a`` (the scale's points and the slits' vertices, ``H_a`` the scaled
        field there). A scale multiplies the field's slope by its own factor (a factor 2
        next to a curved slit made the sizes grow 1.2 h per h away from it, twice the
        mesher's bound, and left 0.6 deg triangles); the envelope keeps the bound."""
        anchors = np.concatenate([self.scale.points, self._packed[0]])
        H = self._field(anchors)[0] * self.scale(anchors)
        return cKDTree(anchors), H

    def _field(self, q: np.ndarray, exclude: int | None = None):
        """The size field without the scale, and the slit distance (the numba kernel)."""
        q = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
        return size_field(
            q,
            *self._packed,
            self._tips,
            np.asarray(self._floor, dtype=float),
            -1 if exclude is None else exclude,
            self._par,
        )


# --------------------------------------------------------------------------- points


def _place_along(path: np.ndarray, geo: _Geometry) -> np.ndarray:
    """Points along a polyline at spacing ~h, its vertices' ends included: (m, 2)."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    s_v = np.concatenate([[0.0], np.cumsum(seg)])
    L = s_v[-1]

    def at(s):
        return np.column_stack([np.interp(s, s_v, path[:, 0]), np.interp(s, s_v, path[:, 1])])

    # sample finely enough to integrate ds / h: split intervals longer than h / 4
    # (the size field is evaluated at the new midpoints only)
    # (the size field is evaluated at the new points only; an interval is split at once
    # into as many pieces as its ends' sizes ask for)
    s = np.unique(np.concatenate([np.linspace(0, L, 33), s_v]))
    hs = geo.h(at(s))
    for _ in range(60):
        ds = np.diff(s)
        pieces = np.ceil(ds / (0.25 * np.minimum(hs[:-1], hs[1:])) - 1e-9).astype(np.int64)
        long = np.flatnonzero(pieces > 1)
        if not len(long):
            break
        m = np.minimum(pieces[long], 64)  # a steep field: again where the new sizes say
        rep = np.repeat(np.arange(len(long)), m - 1)
        frac = (np.arange(rep.size) - np.repeat(np.cumsum(m - 1) - (m - 1), m - 1) + 1) / m[rep]
        new = s[long][rep] + frac * ds[long][rep]
        order = np.argsort(np.concatenate([s, new]), kind="stable")
        s = np.concatenate([s, new])[order]
        hs = np.concatenate([hs, geo.h(at(new))])[order]
    cum = np.concatenate([[0.0], np.cumsum(np.diff(s) * 0.5 * (1 / hs[:-1] + 1 / hs[1:]))])
    n = max(1, int(round(cum[-1])))
    return at(np.interp(np.linspace(0, cum[-1], n + 1), cum, s))


def _quadtree_points(geo: _Geometry, rng: np.random.Generator) -> np.ndarray:
    """Interior points: one per quadtree leaf smaller than h, thinned to equilateral density."""
    spec = geo.spec
    lip = spec.slope
    n0 = int(np.ceil(geo.x_out - geo.x_in))
    size = (geo.x_out - geo.x_in) / n0
    ny = int(np.ceil(1.0 / size))
    cx, cy = np.meshgrid(geo.x_in + size * (np.arange(n0) + 0.5), size * (np.arange(ny) + 0.5))
    cells = np.column_stack([cx.ravel(), cy.ravel()])
    leaves, leaf_size = [], []
    while len(cells):
        keep = cells[:, 1] - size / 2 < 1.0
        for r in geo.rosettes:  # cells inside a rosette's outer ring: its own rings
            keep &= np.hypot(*(cells - r.tip).T) + 0.71 * size > r.radius
        cells = cells[keep]
        hc = geo.h(cells)
        split = size * (1 + 0.71 * lip) > hc
        leaves.append(cells[~split])
        leaf_size.append(np.full((~split).sum(), size))
        size /= 2
        c = cells[split]
        off = size / 2
        cells = np.concatenate([c + [dx, dy] for dx in (-off, off) for dy in (-off, off)])
    s = np.concatenate(leaf_size)
    # jittered leaf centres: a square lattice is cocircular everywhere, which both slows
    # qhull down and leaves the smoothing with right angles to undo
    pts = np.concatenate(leaves) + (rng.random((len(s), 2)) - 0.5) * 0.4 * s[:, None]
    hp = geo.h(pts)
    # density of equilateral triangles of side h: 2 / (sqrt(3) h^2) points per unit area
    keep = rng.random(len(pts)) < 1.1547 * s**2 / hp**2
    keep &= (pts[:, 0] > geo.x_in) & (pts[:, 0] < geo.x_out) & (pts[:, 1] > 0) & (pts[:, 1] < 1)
    pts, hp = pts[keep], hp[keep]
    pts, hp = pts[geo.meshed(pts)], hp[geo.meshed(pts)]
    return pts[geo.boundary_distance(pts) > 0.6 * hp]


def _boundary(geo: _Geometry):
    """Boundary points and the constrained segments between them.

    Returns ``(points (m, 2), segments (k, 2), segment names, tags (m, 2), chains)``:
    ``tags[i] = (slit index or -1, position along that slit)`` and per slit its free-end
    flags.
    """
    pts: list[np.ndarray] = []
    tags: list[tuple[int, float]] = []
    index: dict[tuple, int] = {}
    segs, names = [], []

    def add(q, tag) -> int:
        key = (round(float(q[0]), 12), round(float(q[1]), 12))
        if key not in index:
            index[key] = len(pts)
            pts.append(np.asarray(q, dtype=float))
            tags.append(tag)
        elif tag[0] >= 0:
            tags[index[key]] = tag  # the pole: on the axis and on the slit
        return index[key]

    def chain(path, name, slit=-1, offset=0.0):
        placed = _place_along(path, geo)
        ids = [add(q, (slit, offset + k)) for k, q in enumerate(placed)]
        for a, b in zip(ids[:-1], ids[1:], strict=True):
            segs.append((a, b))
            names.append(name)
        return len(placed) - 1

    x_in, x_out = geo.x_in, geo.x_out
    chains = []
    parts = [_RosettePart(r) for r in geo.rosettes]
    for k, sl in enumerate(geo.slits):
        if geo.junction is not None and k == 0:
            # the valve sealed on the lip by its face: obstacle then inner tube, one wall
            # without a rosette (the junction is graded by the size field), the joint a
            # vertex
            n_obst = geo.junction + 1
            m = chain(sl.points[:n_obst], "obstacle", k)
            chain(sl.points[n_obst - 1 :], "inner_tube", k, float(m))
            chains.append((sl.free_start, sl.free_end))
            continue
        # the slit as pieces: chains placed by the size field between the rosettes'
        # outer rings, and each rosette's own points on it (its arms)
        here = sorted((j, i) for i, (kk, j) in enumerate(geo.singular_at) if kk == k)
        pos = 0.0
        start = sl.points[0]
        j_prev = 0
        for j, i in here:
            ros, part = geo.rosettes[i], parts[i]
            arms = ros.arms
            if j > 0:  # the arm back along the slit: the chain from the last stop to it
                arm = arms[0]
                cross = ros.points[arm[0]]
                path = _truncate(sl.points[j_prev : j + 1], start, cross)
                name = sl.names[max(j - 1, 0)]
                pos += chain(path, name, k, pos)
                part.glob[arm[0]] = index[_key(cross)]
                pos = part.add_arm(arm, k, pos, name, inward=True)
            if j < len(sl.points) - 1:  # the arm forwards: the rosette's points outwards
                arm = arms[-1]
                name = sl.names[min(j, len(sl.names) - 1)]
                pos = part.add_arm(arm, k, pos, name, inward=False)
                start = ros.points[arm[0]]
                part.glob[arm[0]] = add(start, (k, pos))
                j_prev = j
        if not here or here[-1][0] < len(sl.points) - 1:
            name = sl.names[-1]
            chain(_truncate(sl.points[j_prev:], start, sl.points[-1]), name, k, pos)
        chains.append((sl.free_start, sl.free_end))
    # the rosettes' outer rings: fixed points (boundaries of the rest of the mesh)
    for r, part in zip(geo.rosettes, parts, strict=True):
        for loc in r.outer:
            if part.glob[loc] < 0:
                part.glob[loc] = add(r.points[loc], (-1, 0.0))
    geo.ring_points = np.concatenate(
        [part.glob[part.r.outer] for part in parts] or [np.zeros(0, dtype=np.int64)]
    )
    # the axis is cut at the pole
    stops = sorted(
        [x_in, x_out] + ([float(geo.curve.points[0, 0])] if geo.curve is not None else [])
    )
    for a, b in zip(stops[:-1], stops[1:], strict=True):
        if geo.excluded is not None and a > x_in:
            continue  # downstream of the pole the axis lies in the closed tube
        chain(np.array([[a, 0.0], [b, 0.0]]), "axis")
    chain(np.array([[x_in, 0.0], [x_in, 1.0]]), "inlet")
    # the outlet, cut where the inner tube ends on it
    cuts = [0.0] + ([geo.inner.Ri] if geo.inner is not None else []) + [1.0]
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        if geo.excluded is not None and a == 0.0:
            continue  # the closed tube's outlet
        chain(np.array([[x_out, a], [x_out, b]]), "outlet")
    chain(np.array([[x_in, 1.0], [x_out, 1.0]]), "wall")
    return np.array(pts), np.array(segs, dtype=np.int64), names, np.array(tags), chains, parts


def _key(q) -> tuple[float, float]:
    return (round(float(q[0]), 12), round(float(q[1]), 12))


def _truncate(path: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The part of the polyline ``path`` from its point ``a`` to its point ``b``."""
    seg = np.stack([path[:-1], path[1:]], axis=1)
    ia = int(np.argmin(_segment_distance(a[None], seg[None, :, 0], seg[None, :, 1])[0]))
    ib = int(np.argmin(_segment_distance(b[None], seg[None, :, 0], seg[None, :, 1])[0]))
    inner = path[ia + 1 : ib + 1]
    out = np.vstack([a[None], inner, b[None]])
    keep = np.concatenate([[True], np.hypot(*np.diff(out, axis=0).T) > 1e-14])
    return out[keep]


class _RosettePart:
    """A rosette's points in the mesh: global indices (-1: not yet numbered), the slit
    tags of its arms' points and the slit segments along its arms."""

    def __init__(self, r) -> None:
        self.r = r
        self.glob = np.full(len(r.points), -1, dtype=np.int64)
        self.tags = np.full((len(r.points), 2), -1.0)
        self.tags[:, 1] = 0.0
        self.segs: list[tuple[int, int, str]] = []

    def add_arm(self, arm: np.ndarray, k: int, pos: float, name: str, inward: bool) -> float:
        """Tag an arm's points along slit ``k`` from position ``pos``: inwards from the
        outer ring's crossing (the end of the chain before it), or outwards from the tip.
        Returns the position reached."""
        order = arm if inward else arm[::-1]
        self.tags[order] = np.column_stack([np.full(len(order), k), pos + np.arange(len(order))])
        self.segs += [(int(a), int(b), name) for a, b in zip(order[:-1], order[1:], strict=True)]
        return pos + len(order) - 1


def _merge_rosettes(p, t, segs, seg_names, tags, parts):
    """Put each rosette into the triangulation of the rest: the triangles inside its outer
    ring (all three vertices on it) give way to its own, its inner points are appended,
    the slit segments along its arms added, and ``tags`` extended to every point."""
    n = len(p)
    tags = np.concatenate([tags, np.tile([-1.0, 0.0], (n - len(tags), 1))])
    new_p, new_t, new_tags = [p], [], [tags]
    segs, seg_names = [segs], list(seg_names)
    for part in parts:
        r = part.r
        ring = part.glob[r.outer]
        on = np.zeros(n, dtype=bool)
        on[ring] = True
        centre = p[t].mean(axis=1)
        inside = on[t].all(axis=1) & (np.hypot(*(centre - r.tip).T) < r.radius)
        t = t[~inside]
        n_all = max(n, int(t.max()) + 1)
        have = _edges(t) @ np.array([n_all, 1])
        nxt = np.roll(ring, -1)
        key = np.minimum(ring, nxt) * n_all + np.maximum(ring, nxt)
        missing = [tuple(e) for e in np.column_stack([ring, nxt])[~np.isin(key, have)]]
        if missing:
            raise RuntimeError(
                f"graded_mesh: {len(missing)} edges of the rosette at {r.tip} are not edges "
                "of the mesh around it"
            )
        fresh = part.glob < 0
        part.glob[fresh] = n + np.arange(int(fresh.sum()))
        n += int(fresh.sum())
        new_p.append(r.points[fresh])
        new_tags.append(part.tags[fresh])
        new_t.append(part.glob[r.triangles])
        segs.append(
            np.array(
                [(part.glob[a], part.glob[b]) for a, b, _ in part.segs], dtype=np.int64
            ).reshape(-1, 2)
        )
        seg_names += [name for *_, name in part.segs]
    t = np.concatenate([t, *new_t])
    rings = [
        RosetteNodes(
            int(part.glob[len(part.r.points) - 1]),
            [part.glob[ring] for ring in part.r.rings],
            [part.glob[arm[:-1]] for arm in part.r.arms],
        )
        for part in parts
    ]
    p = np.concatenate(new_p)
    return p, t, np.concatenate(segs), seg_names, np.concatenate(new_tags), rings


@dataclass(frozen=True)
class RosetteNodes:
    """A rosette in a mesh, node numbers: its tip, its rings (outer first, each counter-
    clockwise) and per arm the crossings of the rings (outer first)."""

    tip: int
    rings: list
    arms: list


def _edges(t: np.ndarray) -> np.ndarray:
    """The unique edges (k, 2) of triangles t (n, 3), smaller index first."""
    t = np.ascontiguousarray(t, dtype=np.int64)
    return edges(t, int(t.max()) + 1)


#: The last point set triangulated and its triangles: the smoothing's last step, the
#: cleanup and the conformity check often triangulate the same points in a row.
_LAST_TRIANGULATION: tuple[np.ndarray, np.ndarray] | None = None


def _triangulate(p: np.ndarray, previous: np.ndarray | None = None) -> np.ndarray:
    """Delaunay triangles (n, 3), counter-clockwise, without degenerate ones.

    ``previous``: a triangulation of the same points before a small move, repaired by
    edge flips if none of its triangles turned over (:func:`kernels.flip_to_delaunay`).
    """
    global _LAST_TRIANGULATION
    last = _LAST_TRIANGULATION
    if last is not None and last[0].shape == p.shape and np.array_equal(last[0], p):
        return last[1].copy()
    t = None
    if previous is not None and len(previous) and previous.max() < len(p):
        t, ok = flip_to_delaunay(p, previous, 4 * len(p) + 100)
        t = t if ok else None
    if t is None:
        t = _delaunay(p)
    _LAST_TRIANGULATION = (p.copy(), t.copy())
    return t


def _meshed_triangles(p: np.ndarray, geo: _Geometry, previous: np.ndarray | None = None):
    """The Delaunay triangles of ``p`` in the meshed fluid (those of the closed tube left
    out); ``previous`` as :func:`_triangulate`'s (not with a closed tube: its triangles
    were left out of it)."""
    t = _triangulate(p, previous if geo.excluded is None else None)
    return t if geo.excluded is None else t[geo.meshed(p[t].mean(axis=1))]


def _delaunay(p: np.ndarray) -> np.ndarray:
    t = Delaunay(p).simplices
    area = orientation(p.T, t.T)
    scale = np.max(np.abs(area)) * 1e-14
    t = t[np.abs(area) > scale]
    area = area[np.abs(area) > scale]
    t[area < 0] = t[area < 0][:, [0, 2, 1]]
    return t


def _crosses(
    geo: _Geometry, a: np.ndarray, b: np.ndarray, d_b: np.ndarray | None = None
) -> np.ndarray:
    """Does the move from ``a`` to ``b`` (m, 2 each) cross a slit? (m,) bool.

    A segment-segment test against every slit segment, for the moves that end within
    their own length of a slit (the only ones that can cross it; ``d_b`` the ends'
    distance to the slits if known, a vertex-based bound whose slack ``geo.slack``
    covers): right for any
    non-self-intersecting slit, a curled rim and the inner tube included. A move that
    passes exactly through a slit's vertex crosses; one along a slit does not.
    """
    out = np.zeros(len(a), dtype=bool)
    if not geo.slits or len(a) == 0:
        return out
    step = np.hypot(*(b - a).T)
    d_b = geo.slit_distance(b) if d_b is None else d_b
    near = np.flatnonzero(d_b <= step + geo.slack)
    if len(near) == 0:
        return out
    seg = geo.segments
    out[near] = crossings(
        np.ascontiguousarray(a[near]),
        np.ascontiguousarray(b[near]),
        np.ascontiguousarray(seg[:, 0]),
        np.ascontiguousarray(seg[:, 1]),
    )
    return out


def _smooth(
    p: np.ndarray, n_fixed: int, geo: _Geometry, steps: int, check: bool = True
) -> np.ndarray:
    """Persson-Strang steps: repulsive bars of rest length ~h; boundary points fixed.

    At least ``steps`` steps, then (``check``) on until the angles are within the bounds
    (with a margin), at most ``4 steps`` (a deformed hemisphere's wiggly pole needs more
    than 2). A point that would cross a slit (:func:`_crosses`), leave the tube or come
    closer than 0.3 h to a boundary stays where it was.

    As in DistMesh, the triangulation (qhull, most of a step's time) is renewed only
    once a point has moved by more than :data:`RETRIANGULATE` of its size since the
    last one, or for the angle check; the bars in between are the last ones.
    """
    p = p.copy()
    h = geo.h(p)
    inner = np.arange(n_fixed, len(p))
    t = p_tri = None
    for k in range(4 * steps if check else steps):
        checking = check and k >= steps and k % 2 == 0
        if t is None or checking or np.max(np.hypot(*(p - p_tri).T) / h) > RETRIANGULATE:
            t = _meshed_triangles(p, geo, t)
            p_tri = p.copy()
            bars = _edges(t)
        if checking:
            ang = np.degrees(angles(p.T, t.T))[:, ~geo.inside_rings(p, t)]
            if ang.min() > MIN_ANGLE_DEG + 2 and ang.max() < MAX_ANGLE_DEG - 5:
                break  # the few triangles left outside the margin are _cleanup's
        d = p[bars[:, 0]] - p[bars[:, 1]]
        L = np.hypot(d[:, 0], d[:, 1])
        hb = 0.5 * (h[bars[:, 0]] + h[bars[:, 1]])
        L0 = 1.2 * hb * np.sqrt(np.sum(L**2) / np.sum(hb**2))
        fv = (np.maximum(L0 - L, 0.0) / L)[:, None] * d
        n = len(p)
        move = np.column_stack(
            [
                np.bincount(bars[:, 0], fv[:, c], n) - np.bincount(bars[:, 1], fv[:, c], n)
                for c in (0, 1)
            ]
        )
        q = p[inner] + 0.2 * move[inner]
        hq, d_slit = geo.fields(q)
        ok = geo.boundary_distance(q, d_slit) > 0.3 * hq
        ok &= ~_crosses(geo, p[inner], q, d_slit)
        p[inner[ok]] = q[ok]
        h[inner[ok]] = hq[ok]
    return p


def _cleanup(p: np.ndarray, n_fixed: int, geo: _Geometry, rounds: int = 8) -> np.ndarray:
    """Repair the triangles still outside the angle bounds, then re-smooth.

    Smoothing leaves a few bad triangles where an interior point is pinned next to the
    boundary (it may not cross it nor come closer than 0.3 h), or where the random
    thinning left a hole next to a finely divided boundary. Per bad triangle:

    * a flat one whose largest angle is at an interior point: drop that point;
    * one on a boundary edge: a point at the apex of the equilateral triangle on it;
    * otherwise: a point at the centroid.

    A new point is kept only inside the tube, reached from the triangle's centroid without
    crossing a slit and no closer than 0.3 h to a boundary.
    """
    for _ in range(rounds):
        t = _meshed_triangles(p, geo)
        ang = np.degrees(angles(p.T, t.T))  # (3, n): at the vertices t[:, k]
        bad = (ang.min(axis=0) < MIN_ANGLE_DEG + 2) | (ang.max(axis=0) > MAX_ANGLE_DEG - 5)
        bad &= ~geo.inside_rings(p, t)  # the rosettes' own triangles replace those
        if not bad.any():
            break
        drop, add = set(), []
        for tri, a in zip(t[bad], ang[:, bad].T, strict=True):
            big = int(np.argmax(a))
            if a[big] > MAX_ANGLE_DEG - 5 and tri[big] >= n_fixed:
                drop.add(int(tri[big]))
                continue
            centre = p[tri].mean(axis=0)
            cand = centre
            on_boundary = tri < n_fixed
            if on_boundary.sum() >= 2:
                # the longest edge between boundary points: build on it
                pairs = [(k, (k + 1) % 3) for k in range(3)]
                pairs = [(u, v) for u, v in pairs if on_boundary[u] and on_boundary[v]]
                u, v = max(pairs, key=lambda e: np.hypot(*(p[tri[e[0]]] - p[tri[e[1]]])))
                a_, b_ = p[tri[u]], p[tri[v]]
                mid, e = 0.5 * (a_ + b_), b_ - a_
                n = np.array([-e[1], e[0]])
                n *= np.sign(np.dot(centre - mid, n)) or 1.0
                cand = mid + 0.866 * n
            add.append((cand, centre))
        new = np.zeros((0, 2))
        if add:
            cand = np.array([c for c, _ in add])
            centre = np.array([c for _, c in add])
            ok = _acceptable(geo, cand, centre)
            # where the apex is not acceptable, the centroid may be
            new = np.concatenate(
                [cand[ok], centre[~ok][_acceptable(geo, centre[~ok], centre[~ok])]]
            )
        if len(new):
            # two bad triangles on one edge ask for the same apex: a duplicate point
            # would be left out of the triangulation, a node of no element
            new = np.unique(new, axis=0)
            new = new[cKDTree(p).query(new)[0] > 1e-3 * geo.h(new)]
        if not drop and not len(new):
            break
        p = np.concatenate([np.delete(p, sorted(drop), axis=0), new])
        p = _smooth(p, n_fixed, geo, 3, check=False)
    return p


def _acceptable(geo: _Geometry, q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """New points inside the tube, off the boundary, reached from ``ref`` crossing no slit."""
    if len(q) == 0:
        return np.zeros(0, dtype=bool)
    ok = (q[:, 0] > geo.x_in) & (q[:, 0] < geo.x_out) & (q[:, 1] > 0) & (q[:, 1] < 1)
    ok &= geo.boundary_distance(q) > 0.3 * geo.h(q)
    ok &= geo.meshed(q)
    return ok & ~_crosses(geo, ref, q)


def _conform(p: np.ndarray, segs: np.ndarray, tags: np.ndarray, geo: _Geometry):
    """Triangulate, splitting missing boundary segments until all are Delaunay edges.

    The boundary points are ``p[:len(tags)]``. Returns ``(p, t, segs, tags, parent)``:
    ``parent[k]`` the original segment a (split) segment comes from, for its name.
    """
    parent = np.arange(len(segs))
    for _ in range(30):
        t = _triangulate(p)
        n = len(p)
        lo, hi = np.sort(segs, axis=1).T
        missing = ~np.isin(lo * n + hi, _edges(t) @ np.array([n, 1]))  # int64 edge keys
        if not missing.any():
            return p, t, segs, tags, parent
        nb = len(tags)
        bad = segs[missing]
        mid = 0.5 * (p[bad[:, 0]] + p[bad[:, 1]])
        on_curve = tags[bad[:, 0], 0] >= 0
        if on_curve.any():  # a midpoint of a chord of a curved slit goes onto the curve
            mid[on_curve] = _project_to_slits(geo, mid[on_curve], tags[bad[on_curve, 0], 0])
        rad = 0.5 * np.hypot(*(p[bad[:, 0]] - p[bad[:, 1]]).T)
        tree = cKDTree(p[nb:])
        drop = set()
        for m, r in zip(mid, rad, strict=True):
            drop.update(tree.query_ball_point(m, 1.05 * r))
        interior = np.delete(p[nb:], sorted(drop), axis=0)
        new = nb + np.arange(len(bad))
        tag_mid = np.column_stack(
            [tags[bad[:, 0], 0], 0.5 * (tags[bad[:, 0], 1] + tags[bad[:, 1], 1])]
        )
        tag_mid[tags[bad[:, 0], 0] != tags[bad[:, 1], 0], 0] = -1
        p = np.concatenate([p[:nb], mid, interior])
        tags = np.concatenate([tags, tag_mid])
        segs = np.concatenate(
            [segs[~missing], np.column_stack([bad[:, 0], new]), np.column_stack([new, bad[:, 1]])]
        )
        parent = np.concatenate([parent[~missing], parent[missing], parent[missing]])
    raise RuntimeError("graded_mesh: the boundary could not be recovered by the Delaunay mesh")


def _project_to_slits(geo: _Geometry, q: np.ndarray, slit: np.ndarray) -> np.ndarray:
    """Nearest points on the slits' polylines."""
    out = q.copy()
    for k in np.unique(slit.astype(int)):
        sel = slit == k
        pts = geo.slits[k].points
        a, b = pts[:-1], pts[1:]
        ab = b - a
        aq = q[sel][:, None, :] - a[None]
        tt = np.clip(np.sum(aq * ab, -1) / np.sum(ab * ab, -1), 0, 1)
        foot = a[None] + tt[..., None] * ab[None]
        j = np.argmin(np.linalg.norm(q[sel][:, None, :] - foot, axis=-1), axis=1)
        out[sel] = foot[np.arange(sel.sum()), j]
    return out


# --------------------------------------------------------------------------- the mesh


@dataclass(eq=False)
class GradedMesh(TubeGeometry):
    """A conforming Delaunay mesh of the tube with slit obstacles (see :func:`graded_mesh`).

    The same public members as :class:`~skfsi.mesh.TubeMesh`.

    Attributes
    ----------
    mesh : skfem.MeshTri
        ``p[0] = x``, ``p[1] = r`` (in Rc), boundaries ``inlet``, ``outlet``, ``wall``,
        ``axis``, ``obstacle_up``, ``obstacle_down`` and ``inner_tube`` if any.
    curve : Curve or None
    spec : GradedSpec
    inner : InnerWall or None
    remeshed : bool
        True if :meth:`move_obstacle` had to build a fresh mesh (quality fell below the
        bound); the topology then differs from the mesh it was called on.
    """

    mesh: MeshTri
    curve: Curve | None
    spec: GradedSpec
    inner: InnerWall | None = None
    remeshed: bool = False
    #: obstacle nodes (both faces' copies) and their arclength fractions on the curve:
    #: where :meth:`move_obstacle` puts them on a new curve
    obstacle_nodes: np.ndarray = field(default=None, repr=False)
    obstacle_frac: np.ndarray = field(default=None, repr=False)
    #: the rosettes' nodes (:class:`RosetteNodes`), turned with their arms by a move
    rings: list = field(default_factory=list, repr=False)
    #: the reference shape and the factors of its extension (:mod:`~skfsi.mesh.motion`),
    #: made on the first move and shared by the meshes moved from it
    motion_cache: object = field(default=None, repr=False)
    #: the narrowest gap (Rc) to the inner tube a move may leave (:func:`check_inner`)
    gap_min: float = GAP_MIN

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["motion_cache"] = None  # factors do not pickle; remade on the next move
        return state

    def move_obstacle(
        self,
        curve: Curve,
        min_angle_deg: float | None = None,
        max_angle_deg: float | None = None,
    ) -> GradedMesh:
        """The mesh with its obstacle moved to ``curve``; a fresh one if the quality drops.

        Same topology while quality allows (:func:`skfsi.mesh.motion.moved_nodes`).

        Parameters
        ----------
        curve : Curve
            The new meridian, inside the tube (any shape :func:`check_curve` accepts: r need
            not grow from the axis to the rim).
        min_angle_deg, max_angle_deg : float, optional
            The bounds outside which a fresh mesh is made (default
            :data:`~skfsi.mesh.motion.MOVE_MIN_ANGLE_DEG` and ``MOVE_MAX_ANGLE_DEG``). A
            fixed-point iteration that must see one discretisation while it converges (the
            coupling's passes at one rim displacement) relaxes them: an inverted triangle
            always remeshes.

        Returns
        -------
        GradedMesh
            Same ``mesh.t`` and boundaries as this one unless ``remeshed``.
        """
        if self.curve is None:
            raise ValueError("move_obstacle needs a mesh around an obstacle")
        check_curve(curve, self.x_in, self.x_out)
        check_inner(curve, self.inner, self.gap_min)
        p = moved_nodes(self, curve, min_angle_deg, max_angle_deg)
        if p is None:
            fresh = graded_mesh(curve, self.spec, self.inner, gap_min=self.gap_min)
            fresh.remeshed = True
            return fresh
        m = self.mesh
        mesh = with_names(MeshTri(np.ascontiguousarray(p), m.t, validate=False), m.boundaries, m)
        # motion_cache copied: the reference and its factors serve the next move too
        return replace(self, mesh=mesh, curve=curve, remeshed=False)


def graded_mesh(
    curve: Curve | None,
    spec: GradedSpec | None = None,
    inner: InnerWall | None = None,
    scale: SizeScale | None = None,
    gap_min: float = GAP_MIN,
) -> GradedMesh:
    """Mesh the tube (radius 1) around the obstacle ``curve`` (lengths in Rc; None: empty).

    ``curve`` may be any meridian that :func:`check_curve` accepts (r need not grow from
    the axis to the rim: a rim that curls back towards the axis is meshed as well);
    ``inner`` adds the coaxial inner tube (the valve) from its lip to the outlet; the
    obstacle either keeps clear of it or ends on its lip (the snapped valve, see
    :func:`check_inner`, down to ``gap_min`` from it: the mesh keeps it for its moves).
    """
    spec = GradedSpec() if spec is None else spec
    if curve is not None:
        check_curve(curve)
    check_inner(curve, inner, gap_min)
    geo = _Geometry(curve, spec, inner, scale)
    bp, segs, names, tags, chains, parts = _boundary(geo)
    interior = _quadtree_points(geo, np.random.default_rng(12345))
    p = _smooth(np.concatenate([bp, interior]), len(bp), geo, spec.smoothing)
    p = _cleanup(p, len(bp), geo)
    p, t, segs, tags, parent = _conform(p, segs, tags, geo)
    if geo.excluded is not None:
        p, t, segs, tags, kept, renumber = _drop_excluded(p, t, segs, tags, geo)
        parent = parent[kept]
        for part in parts:  # the rosettes' points on the rest of the mesh, renumbered
            part.glob = np.where(part.glob >= 0, renumber[np.maximum(part.glob, 0)], -1)
    names = [names[k] for k in parent]
    p, t, segs, names, tags, rings = _merge_rosettes(p, t, segs, names, tags, parts)
    out = _cut_slits(p, t, segs, names, tags, chains, geo, rings)
    out.gap_min = gap_min
    q = out.quality()
    lo, hi = WARN_ANGLES_DEG
    if q["min_angle_deg"] < lo or q["max_angle_deg"] > hi:
        warnings.warn(
            f"the graded flow mesh has angles of {q['min_angle_deg']:.2g}-"
            f"{q['max_angle_deg']:.3g} deg (validated: {MIN_ANGLE_DEG:g}-{MAX_ANGLE_DEG:g} "
            f"deg; size = {spec.size:.3g}{', with a size scale' if scale is not None else ''})"
            "; its results may be less accurate than their estimate says",
            SkfsiWarning,
            stacklevel=2,
        )
    return out


def _drop_excluded(p, t, segs, tags, geo: _Geometry):
    """The conforming triangulation without the closed tube's triangles and their nodes.

    Conformity makes every triangle lie on one side of the walls, so its centroid decides.
    Nodes no triangle uses any more are removed and the rest renumbered (the boundary
    nodes stay first); segments left without triangles (none, on a conforming mesh) too.
    Returns ``(p, t, segs, tags, kept, renumber)``, ``kept`` the segments kept,
    ``renumber`` the old node numbers' new ones (-1: removed).
    """
    t = t[geo.meshed(p[t].mean(axis=1))]
    used = np.zeros(len(p), dtype=bool)
    used[t.ravel()] = True
    nb = len(tags)
    used_segs = used[segs].all(axis=1)
    new = np.cumsum(used) - 1
    renumber = np.where(used, new, -1)
    return p[used], new[t], new[segs[used_segs]], tags[used[:nb]], used_segs, renumber


class TubeContact(ValueError):
    """An obstacle that touches, crosses or comes within ``GAP_MIN`` of the inner tube.

    ``gap``: the distance (Rc) from the obstacle to the tube (0 where they cross).
    """

    def __init__(self, message: str, gap: float) -> None:
        super().__init__(message)
        self.gap = gap


def check_inner(curve: Curve | None, inner: InnerWall | None, gap_min: float = GAP_MIN) -> None:
    """Refuse, with a ``ValueError`` saying where and why, an obstacle the inner tube cannot take.

    Either the obstacle ends on the tube's lip (:meth:`InnerWall.seals`: the snapped
    valve, cap and tube one wall), or it keeps a distance of at least ``gap_min``
    (in Rc; default :data:`~skfsi.limits.GAP_MIN`, the open valve's; the lifted valve's
    window between the cap's face and the lip is meshed down to
    :data:`WINDOW_GAP_MIN`) from the tube and ends upstream of the outlet.
    Its rim need not lie on the tube's radius. Or a vertex of the obstacle short of its
    rim lies on the lip (:meth:`InnerWall.junction`: the cap sealing the tube with its
    face): the part up to it must not cross the tube, the part beyond it (the flap) must
    stay in the annulus, off the tube's wall by ``GAP_MIN`` where it is more than
    :data:`RETURN_RATIO` times that distance along itself from the lip.
    """
    if inner is None or curve is None or inner.seals(curve):
        return
    p = curve.points
    if p[:, 0].max() >= inner.x_end - GAP_MIN:
        raise ValueError(
            f"the obstacle reaches x = {p[:, 0].max():.4g} Rc: it must end upstream of the "
            f"outlet, where the inner tube ends (x = {inner.x_end:.4g} Rc)"
        )
    k = inner.junction(curve)
    if k is not None:
        _check_junction(p, k, inner)
        return
    a = np.array([inner.x_start, inner.Ri])
    b = np.array([inner.x_end, inner.Ri])
    # the curve's segments against the tube's: a crossing has the two ends of a curve
    # segment on both sides of r = Ri, where the segment meets r = Ri within the tube
    below = p[:, 1] - inner.Ri
    k = np.flatnonzero(below[:-1] * below[1:] <= 0.0)
    if k.size:
        t = below[k] / np.where(below[k] == below[k + 1], 1.0, below[k] - below[k + 1])
        x_cross = p[k, 0] + t * (p[k + 1, 0] - p[k, 0])
        inside = (x_cross >= inner.x_start) & (x_cross <= inner.x_end)
        if inside.any():
            raise TubeContact(
                f"the obstacle crosses the inner tube (r = {inner.Ri:.4g} Rc) at "
                f"x = {x_cross[inside][0]:.4g} Rc, downstream of its lip at "
                f"x = {inner.x_start:.4g} Rc",
                0.0,
            )
    seg = np.stack([p[:-1], p[1:]], axis=1)
    d_lip = float(_segment_distance(a[None], seg[None, :, 0], seg[None, :, 1]).min())
    ends = (np.broadcast_to(a, (len(p), 1, 2)), np.broadcast_to(b, (len(p), 1, 2)))
    d_wall = _segment_distance(p, *ends)[:, 0]
    j = int(np.argmin(d_wall))
    if min(d_lip, float(d_wall[j])) < gap_min:
        if d_lip <= d_wall[j]:
            gap, where = d_lip, f"its lip at (x, r) = ({a[0]:.4g}, {a[1]:.4g})"
        else:
            gap = float(d_wall[j])
            what = "its rim" if j == len(p) - 1 else "the obstacle"
            where = f"its wall, from {what} at (x, r) = ({p[j, 0]:.4g}, {p[j, 1]:.4g})"
        raise TubeContact(
            f"the obstacle comes within {gap:.3g} Rc of the inner tube ({where}): the gap "
            f"must be at least {_gap_name(gap_min)} Rc, or the obstacle must end on the lip "
            "(the sealed valve)",
            gap,
        )


def _gap_name(gap_min: float) -> str:
    if gap_min == GAP_MIN:
        return f"GAP_MIN = {GAP_MIN}"
    if gap_min == WINDOW_GAP_MIN:
        return f"WINDOW_GAP_MIN = {WINDOW_GAP_MIN:g}"
    return f"{gap_min:.3g}"


def _check_junction(p: np.ndarray, k: int, inner: InnerWall) -> None:
    """:func:`check_inner` for an obstacle whose vertex ``k`` lies on the lip."""
    x0, Ri = inner.x_start, inner.Ri

    def crosses(q: np.ndarray) -> float | None:
        # where a polyline meets r = Ri strictly downstream of the lip
        below = q[:, 1] - Ri
        j = np.flatnonzero(below[:-1] * below[1:] < 0.0)
        t = below[j] / (below[j] - below[j + 1])
        x = q[j, 0] + t * (q[j + 1, 0] - q[j, 0])
        x = x[x > x0 + 1e-12]
        return float(x[0]) if x.size else None

    x = crosses(p[: k + 1])
    if x is not None:
        raise TubeContact(
            f"the obstacle, sealed on the lip by its face, crosses the inner tube (r = {Ri:.4g} "
            f"Rc) at x = {x:.4g} Rc before reaching the lip",
            0.0,
        )
    # the walls meeting at the lip: the cap from either side against the tube
    for name, q in (("the cap's part before the lip", p[k - 1]), ("the flap", p[k + 1])):
        d = q - p[k]
        angle = abs(math.degrees(math.atan2(d[1], d[0])))
        if angle < JUNCTION_ANGLE_MIN:
            raise TubeContact(
                f"{name} meets the inner tube's wall at the lip at {angle:.3g} deg, below "
                f"JUNCTION_ANGLE_MIN = {JUNCTION_ANGLE_MIN:g} deg: it lies on the wall",
                0.0,
            )
    flap = p[k:]
    inside = (flap[1:, 0] > x0) & (flap[1:, 1] <= Ri)
    x = crosses(flap)
    if x is not None or inside.any():
        x = x if x is not None else float(flap[1:][inside][0, 0])
        raise TubeContact(
            f"the obstacle's part beyond the lip (the flap) enters the inner tube "
            f"(r = {Ri:.4g} Rc) at x = {x:.4g} Rc",
            0.0,
        )
    a, b = np.array([x0, Ri]), np.array([inner.x_end, Ri])
    ends = (np.broadcast_to(a, (len(flap), 1, 2)), np.broadcast_to(b, (len(flap), 1, 2)))
    d_wall = _segment_distance(flap, *ends)[:, 0]
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(flap, axis=0).T))])
    thin = (d_wall < GAP_MIN) & (along > RETURN_RATIO * d_wall)
    if thin.any():
        j = int(np.flatnonzero(thin)[0])
        raise TubeContact(
            f"the obstacle's flap beyond the lip comes within {d_wall[j]:.3g} Rc of the inner "
            f"tube's wall at (x, r) = ({flap[j, 0]:.4g}, {flap[j, 1]:.4g}), {along[j]:.3g} Rc "
            f"along it from the lip: the gap must be at least GAP_MIN = {GAP_MIN} Rc",
            float(d_wall[j]),
        )


def _left_of(v: np.ndarray, a_dir: np.ndarray, b_dir: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Is direction c - v in the sector counter-clockwise from b_dir to a_dir (at v)?"""
    phi_b = np.arctan2(b_dir[..., 1], b_dir[..., 0])
    phi_a = np.arctan2(a_dir[..., 1], a_dir[..., 0])
    d = c - v
    phi_c = np.arctan2(d[..., 1], d[..., 0])
    two_pi = 2 * np.pi
    return np.mod(phi_c - phi_b, two_pi) < np.mod(phi_a - phi_b, two_pi)


def _cut_slits(p, t, segs, seg_names, tags, chains, geo: _Geometry, rings=()) -> GradedMesh:
    """Duplicate the slits' nodes for the right-hand (downstream) side; name the boundaries.

    At a slit node ``v`` with neighbours ``a`` (towards the slit's start) and ``b``, the
    triangles whose centroid lies counter-clockwise from ``b - v`` to ``a - v`` are on
    the left (upstream face of the obstacle, outer side of the inner tube) and keep
    ``v``; the others get its copy. The pole's ``a`` is the axis upstream; a slit
    attached by its start to another (the flap at the lip) takes that slit's vertex
    before the junction (``_Slit.before``); a one-sided wall (``_Slit.cut`` False) keeps
    its nodes.
    """
    tri_mid = p[t].mean(axis=1)
    # the triangles at each node: a sort of the incidences instead of a scan per node
    flat = t.ravel()
    order = np.argsort(flat, kind="stable")
    tri_of = order // 3
    first = np.searchsorted(flat[order], np.arange(len(p) + 1))
    nodes, a_dir, b_dir = [], [], []
    for k, ((free_start, free_end), slit) in enumerate(zip(chains, geo.slits, strict=True)):
        if not slit.cut:
            continue  # a one-sided wall keeps its nodes
        on = np.flatnonzero(tags[:, 0] == k)
        path = on[np.argsort(tags[on, 1])]
        j = np.arange(1 if free_start else 0, len(path) - 1 if free_end else len(path))
        if not len(j):
            continue
        v = path[j]
        prev = np.where(j > 0, path[np.maximum(j - 1, 0)], -1)
        nxt = np.where(j + 1 < len(path), path[np.minimum(j + 1, len(path) - 1)], -1)
        # the pole's "previous" direction is the axis upstream (a flap's: the wall it is
        # attached to, before the junction), the tube's end's the outlet
        start = np.array([-1.0, 0.0]) if slit.before is None else slit.before - p[path[0]]
        a = np.where(prev[:, None] >= 0, p[prev] - p[v], start)
        b = np.where(nxt[:, None] >= 0, p[nxt] - p[v], np.array([1.0, 0.0]))
        nodes.append(v)
        a_dir.append(a)
        b_dir.append(b)
    t = t.copy()
    new_p = [p]
    copy_of: dict[int, int] = {}
    if nodes:
        v, a, b = np.concatenate(nodes), np.concatenate(a_dir), np.concatenate(b_dir)
        count = first[v + 1] - first[v]
        which = np.repeat(np.arange(v.size), count)
        starts = np.repeat(first[v], count)
        offset = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        tris = tri_of[starts + offset]
        right = ~_left_of(p[v[which]], a[which], b[which], tri_mid[tris])
        cut = np.unique(which[right])  # the nodes with triangles on the right: a copy each
        copies = np.full(v.size, -1)
        copies[cut] = len(p) + np.arange(cut.size)
        tr, wr = tris[right], which[right]
        col = np.argmax(t[tr] == v[wr][:, None], axis=1)
        t[tr, col] = copies[wr]
        new_p.append(p[v[cut]])
        copy_of = dict(zip(v[cut].tolist(), copies[cut].tolist(), strict=True))
    p = np.concatenate(new_p)
    mesh = MeshTri(np.ascontiguousarray(p.T), np.ascontiguousarray(t.T), validate=False)
    named = _name_boundaries(mesh, segs, seg_names, copy_of)
    mesh = with_names(mesh, named)
    obst_nodes, obst_frac = _obstacle_fractions(mesh, geo, named)
    return GradedMesh(
        mesh, geo.curve, geo.spec, geo.inner, False, obst_nodes, obst_frac, list(rings)
    )


def _name_boundaries(mesh, segs, seg_names, copy_of) -> dict[str, np.ndarray]:
    """The boundary facets of each name: a segment's facet on the left of a slit, and its
    copy's on the right (``obstacle_up`` and ``obstacle_down`` for the obstacle)."""
    f = mesh.boundary_facets()
    n = mesh.p.shape[1]
    ends = np.sort(mesh.facets[:, f], axis=0)
    keys = ends[0].astype(np.int64) * n + ends[1]
    order = np.argsort(keys)
    keys, f = keys[order], f[order]
    copy = np.arange(n)
    if copy_of:
        copy[np.array(list(copy_of))] = np.array(list(copy_of.values()))
    segs = np.asarray(segs, dtype=np.int64)
    names = np.asarray(seg_names)
    named: dict[str, list[np.ndarray]] = {}
    for side, (u, v) in enumerate(((segs[:, 0], segs[:, 1]), (copy[segs[:, 0]], copy[segs[:, 1]]))):
        key = np.minimum(u, v) * n + np.maximum(u, v)
        j = np.clip(np.searchsorted(keys, key), 0, len(keys) - 1)
        found = keys[j] == key
        if side == 1:  # a one-sided wall (the sealed cap's inner part) has no copies
            found &= (u != segs[:, 0]) | (v != segs[:, 1])
        for name in np.unique(names[found]):
            sel = found & (names == name)
            label = name
            if name == "obstacle":
                label = "obstacle_up" if side == 0 else "obstacle_down"
            named.setdefault(str(label), []).append(f[j[sel]])
    return {k: np.unique(np.concatenate(v)).astype(np.int64) for k, v in named.items()}


def _obstacle_fractions(mesh, geo, named):
    """The obstacle's nodes (both faces) and their arclength fractions along the curve."""
    if geo.curve is None:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    nodes = np.unique(
        np.concatenate([mesh.facets[:, named[k]].ravel() for k in ("obstacle_up", "obstacle_down")])
    )
    q = mesh.p[:, nodes].T
    return nodes, geo.curve.locate(q) / geo.curve.length
