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

The steps live in modules of their own, re-exported here: the size field in
:mod:`~skfsi.mesh.sizing`, the tube with its slits and rosettes in
:mod:`~skfsi.mesh.slits`, the obstacle's admissible gaps (:func:`check_curve`,
:func:`check_inner`) in :mod:`~skfsi.mesh.clearance`, the points (steps 2-3) in
:mod:`~skfsi.mesh.placement`, the smoothing and cleanup (4-5) in
:mod:`~skfsi.mesh.smoothing`, the triangulation and boundary recovery (6) in
:mod:`~skfsi.mesh.triangulation`; this module assembles the mesh (the rosettes merged,
the slits cut open, the boundaries named) and moves it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from skfem import MeshTri

from ..checks import SkfsiWarning
from ..geometry import Curve
from ..limits import GAP_MIN
from .clearance import RETURN_RATIO, WINDOW_GAP_MIN, TubeContact, check_curve, check_inner
from .motion import moved_nodes
from .placement import _boundary, _quadtree_points
from .quality import TubeGeometry, with_names
from .sizing import TIP, TIP_MAX, TIP_MIN, GradedSpec, SizeScale, graded_sizes  # noqa: F401
from .slits import _Geometry
from .smoothing import MAX_ANGLE_DEG, MIN_ANGLE_DEG, _cleanup, _smooth
from .structured import InnerWall
from .triangulation import _conform, _edges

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


#: A fresh mesh outside these angles (deg) carries a :class:`~skfsi.SkfsiWarning`: the
#: tests hold every mesh they make within [MIN_ANGLE_DEG, MAX_ANGLE_DEG]; a few degrees
#: short is a cleanup that ran out of rounds, far short a size field the mesher cannot
#: follow (a refinement's scale once left 0.6 deg without a word).
WARN_ANGLES_DEG = (15.0, 140.0)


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
