"""Numpy mesher for the meridional half-plane of a tube with a zero-thickness obstacle.

The domain is ``[x_in, x_out] x [0, 1]`` (lengths in the tube radius ``Rc``). The
obstacle meridian, from the axis to its rim, together with the segment from the rim
to the wall, forms one grid column. The column splits the domain into an upstream and
a downstream block of structured quadrilaterals, each cut into two triangles. Below
the rim the column's nodes are duplicated, one copy per block: the obstacle is a slit
whose two faces are distinct boundaries, so the pressure can jump across it. The rim
node is shared.

Grading: along the column, element sizes grow geometrically away from the rim (the
pressure is singular there, ~ d^-1/2); in x, each grid row starts at the column with
the column's local spacing (near-square elements) and grows geometrically towards
the inlet or the outlet.

Because node positions are a smooth function of the obstacle curve while the
connectivity is fixed, :meth:`TubeMesh.move_obstacle` re-places the nodes for a new
curve with the same topology (for a coupling loop that re-solves without re-meshing).
Its refinement towards the rim is :mod:`~skfsi.mesh.refine`, its files
:mod:`~skfsi.mesh.vtu`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from skfem import MeshTri

from ..checks import positive
from ..geometry import Curve
from .inner_wall import InnerWall
from .quality import TubeGeometry, orientation

__all__ = [
    "InnerWall",
    "MeshSpec",
    "TubeMesh",
    "tube_mesh",
    "BOUNDARY_TAGS",
]

#: Largest element along an inner tube, in units of the annulus gap Rc - Ri.
MAX_ALONG_TUBE = 4.0

#: Relative difference of a cell's diagonals below which they tie (a-c is taken): far
#: above the ~1e-15 that round-off of the node positions makes, far below the
#: differences of genuinely skewed cells.
DIAGONAL_TIE = 1e-9

#: Named boundaries, in the order of their integer tags in VTU files.
BOUNDARY_TAGS = ("inlet", "outlet", "wall", "axis", "obstacle_up", "obstacle_down", "inner_tube")


@dataclass(frozen=True)
class MeshSpec:
    """Mesh parameters, lengths in units of the tube radius Rc.

    The defaults give the delta = 0.6 disk's drag to ~2e-4 in ~0.2 s; for reference
    values refine the result with :func:`refine_rim` instead of shrinking ``h_rim``
    (below ~5e-4 the thin rows near the rim row stall the convergence).

    Attributes
    ----------
    h_rim : float
        Element size at the rim.
    growth : float
        Geometric growth of element sizes away from the rim, > 1.
    h_max : float
        Largest element size along the obstacle and the rim-to-wall segment.
    L_in, L_out : float
        Inlet and outlet lengths, measured from the obstacle's extreme points.
    n_x : int or None
        Elements per grid row in each block (default: enough for the rim row to grow
        at ``growth`` from ``h_rim``).
    """

    h_rim: float = 0.0005
    growth: float = 1.4
    h_max: float = 0.08
    L_in: float = 3.0
    L_out: float = 3.0
    n_x: int | None = None

    def __post_init__(self) -> None:
        positive("h_rim", self.h_rim)
        positive("h_max", self.h_max)
        positive("L_in", self.L_in)
        positive("L_out", self.L_out)
        if not self.growth > 1.0:
            raise ValueError(f"growth = {self.growth} is outside the allowed range (1, inf)")
        if self.h_rim > self.h_max:
            raise ValueError(f"h_rim = {self.h_rim} must not exceed h_max = {self.h_max}")

    def refined(self, factor: float = 2.0) -> MeshSpec:
        """All sizes divided by ``factor`` and the growth rate brought closer to 1."""
        return MeshSpec(
            self.h_rim / factor,
            self.growth ** (1.0 / factor),
            self.h_max / factor,
            self.L_in,
            self.L_out,
            None if self.n_x is None else int(round(self.n_x * factor)),
        )


def _two_sided(length: np.ndarray, h_a: np.ndarray, h_b: float, n: int) -> np.ndarray:
    """Per row, n+1 points on [0, length]: geometric from both ends (n even)."""
    half = n // 2
    a = _geometric_rows(np.broadcast_to(h_a, length.shape).copy(), length / 2, half)
    b = _geometric_rows(np.full(length.shape, h_b), length / 2, n - half)
    return np.concatenate([a, length[:, None] - b[:, ::-1][:, 1:]], axis=1)


def _count(length: float, h0: float, growth: float) -> int:
    """Elements for a geometric progression from h0 at ``growth`` to cover ``length``."""
    return max(2, int(np.ceil(np.log1p(length * (growth - 1) / h0) / np.log(growth))))


def _graded(length: float, h0: float, growth: float, h_max: float) -> np.ndarray:
    """Points 0 = d_0 < d_1 < ... < d_n = length: sizes h0 * growth^k, capped at h_max."""
    sizes = []
    total, h = 0.0, h0
    while total + h < length:
        sizes.append(h)
        total += h
        h = min(h * growth, h_max)
    if not sizes:
        return np.array([0.0, length])
    # spread the remainder so the last element is not a sliver
    d = np.concatenate([[0.0], np.cumsum(sizes)])
    return d * (length / d[-1]) if length - d[-1] < 0.5 * sizes[-1] else np.append(d, length)


def _geometric_rows(h0: np.ndarray, length: np.ndarray, n: int) -> np.ndarray:
    """Per row j, n+1 points from 0 to length[j] with first spacing h0[j], geometric.

    The ratio q solves h0 (q^n - 1) / (q - 1) = L; rows whose uniform spacing is already
    below h0 get q < 1 (coarsening towards the far end would be pointless: q = 1).

    The bisection is on ``g = log q`` and the points are ``h0 expm1(k g) / expm1(g)``:
    ``q**k - 1`` near q = 1 loses the digits that ``q - 1`` lacks, so the last bit of
    ``pow`` (which differs between numpy builds) moved nodes by up to 4e-9; the expm1
    form is accurate to a few ulps for every g, and g = 0 is the uniform row exactly.
    """
    h0 = np.minimum(h0, length / n)
    lo, hi = np.zeros_like(h0), np.full_like(h0, np.log(2.0))
    for _ in range(80):  # bisection on g, vectorised over rows
        g = 0.5 * (lo + hi)
        with np.errstate(over="ignore", invalid="ignore"):
            s = np.where(g == 0, n * h0, h0 * np.expm1(n * g) / np.expm1(g))
        big = s > length
        hi = np.where(big, g, hi)
        lo = np.where(big, lo, g)
    g = 0.5 * (lo + hi)[:, None]
    k = np.arange(n + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        pts = np.where(g == 0, h0[:, None] * k, h0[:, None] * np.expm1(k * g) / np.expm1(g))
    return pts * (length / pts[:, -1])[:, None]


@dataclass(eq=False)
class TubeMesh(TubeGeometry):
    """A triangle mesh of the tube with a slit obstacle, and how it was built.

    Attributes
    ----------
    mesh : skfem.MeshTri
        Coordinates ``p[0] = x`` (axial), ``p[1] = r`` (radial), in units of Rc, with
        boundaries ``inlet``, ``outlet``, ``wall``, ``axis``, ``obstacle_up`` (the
        upstream face), ``obstacle_down``.
    curve : Curve
        The obstacle meridian.
    """

    mesh: MeshTri
    curve: Curve | None
    spec: MeshSpec
    _t_curve: np.ndarray = field(repr=False)  # curve nodes as arclength fractions
    _r_above: np.ndarray = field(repr=False)  # column above the rim as fractions of the gap
    _rows: tuple[np.ndarray, np.ndarray] = field(repr=False)  # x-fractions per row

    def move_obstacle(
        self,
        curve: Curve,
        min_angle_deg: float | None = None,
        max_angle_deg: float | None = None,
    ) -> TubeMesh:
        """The same mesh topology with the obstacle moved to ``curve``.

        (The mesh protocol of :class:`skfsi.flow.FlowDomain`; the angle bounds do not
        apply: the block mesh's rows are slivers by construction.) The column nodes are
        re-placed at the same arclength fractions of the new curve, the rim-to-wall
        segment at the same fractions of the new gap, and every grid row at the same
        x-fractions between the column and the inlet or outlet (which stay where they
        are). Raises ``ValueError`` if the new curve leaves the tube or a triangle is
        inverted.
        """
        if self.inner is not None:
            raise ValueError("move_obstacle does not support meshes with an inner tube")
        if self._t_curve.size == 0 or self.curve is None:
            raise ValueError(
                "move_obstacle needs a mesh built by tube_mesh around an obstacle "
                "(not one refined by refine_rim or read from a file)"
            )
        _check_curve(curve, self.x_in, self.x_out)
        col = _column(curve, self._t_curve, self._r_above)
        p = _place(col, self.x_in, self.x_out, *self._rows)
        p = p[:, self._keep]
        # scikit-fem sorts the vertices of each triangle: compare with the original signs
        flipped = np.sign(orientation(p, self.mesh.t)) != np.sign(
            orientation(self.mesh.p, self.mesh.t)
        )
        if np.any(flipped):
            raise ValueError(
                f"move_obstacle inverts {int(np.sum(flipped))} triangles: "
                "the new curve is too far from the one the mesh was built for"
            )
        return TubeMesh(
            MeshTri(np.ascontiguousarray(p), self.mesh.t, validate=False).with_boundaries(
                self.mesh.boundaries
            ),
            curve,
            self.spec,
            self._t_curve,
            self._r_above,
            self._rows,
            _keep=self._keep,
        )

    _keep: np.ndarray = field(default=None, repr=False)
    inner: InnerWall | None = None
    #: True for a fresh mesh that replaced one a move could not take (see FlowDomain.move)
    remeshed: bool = False


def _check_curve(curve: Curve, x_in: float | None = None, x_out: float | None = None) -> None:
    p = curve.points
    if np.any(p[:, 1] >= 1.0):
        raise ValueError(
            f"the obstacle reaches r = {p[:, 1].max():.6g}: its rim must be "
            "inside the tube (r < 1 in units of Rc)"
        )
    if np.any(np.diff(p[:, 1]) <= 0):
        raise ValueError(
            "the obstacle meridian must have r increasing from the axis to the rim for this mesher"
        )
    if x_in is not None and (p[:, 0].min() <= x_in or p[:, 0].max() >= x_out):
        raise ValueError("the obstacle leaves the meshed length of the tube")


def _column(curve: Curve | None, t_curve: np.ndarray, r_above: np.ndarray) -> np.ndarray:
    """Column nodes: the curve at arclength fractions, then the segment rim -> wall.

    Without a curve (an empty tube) the column is the segment from the axis to the wall.
    """
    if curve is None:
        return np.column_stack([np.zeros(r_above.size), r_above])
    on = curve.at(t_curve * curve.length)
    xr, rr = curve.rim
    above = np.column_stack([np.full(r_above.size, xr), rr + r_above * (1.0 - rr)])
    return np.vstack([on, above[1:]])


def _place(
    col: np.ndarray, x_in: float, x_out: float, up: np.ndarray, down: np.ndarray
) -> np.ndarray:
    """All node coordinates: upstream block then downstream block (with duplicates)."""
    xs_up = col[:, 0][:, None] - up * (col[:, 0] - x_in)[:, None]  # (rows, n+1), 0 at column
    xs_dn = col[:, 0][:, None] + down * (x_out - col[:, 0])[:, None]
    rr = np.repeat(col[:, 1][:, None], up.shape[1], axis=1)
    rd = np.repeat(col[:, 1][:, None], down.shape[1], axis=1)
    pu = np.stack([xs_up[:, ::-1], rr])  # i = 0 at the inlet ... n at the column
    pd = np.stack([xs_dn, rd])  # i = 0 at the column ... n at the outlet
    # r of rows is taken from the column: rows are horizontal lines at the inlet/outlet
    return np.concatenate([pu.reshape(2, -1), pd.reshape(2, -1)], axis=1)


def tube_mesh(
    curve: Curve | None, spec: MeshSpec | None = None, inner: InnerWall | None = None
) -> TubeMesh:
    """Mesh the tube (radius 1) around the obstacle ``curve`` (lengths in Rc; None: empty).

    ``inner`` adds a coaxial inner tube from its lip, downstream of the obstacle, to the
    outlet (a second slit, along the rim's grid row: this mesher needs the rim on the
    tube's radius; :func:`~skfsi.mesh.graded_mesh` takes any rim); such meshes do not
    support :meth:`TubeMesh.move_obstacle`.
    """
    spec = MeshSpec() if spec is None else spec
    _check_inner(curve, inner)
    t_curve, r_above = _column_grading(curve, spec)
    col = _column(curve, t_curve, r_above)
    J = t_curve.size - 1  # rim row
    M = col.shape[0] - 1  # wall row
    # local column spacing sets the first x-spacing of each row
    seg = np.hypot(*np.diff(col, axis=0).T)
    h0 = np.minimum(
        np.concatenate([[seg[0]], np.minimum(seg[:-1], seg[1:]), [seg[-1]]]), spec.h_max
    )
    x_in = col[:, 0].min() - spec.L_in
    x_out = col[:, 0].max() + spec.L_out
    n_x = spec.n_x
    if n_x is None:
        far = max(spec.L_in, spec.L_out)
        h_first = spec.h_rim if curve is not None else spec.h_max / 2
        n_x = int(np.ceil(np.log1p(far * (spec.growth - 1) / h_first) / np.log(spec.growth)))
    up = _geometric_rows(h0, col[:, 0] - x_in, n_x) / (col[:, 0] - x_in)[:, None]
    down, n_d, tube_i, x_out = _downstream_rows(col, h0, curve, inner, spec, n_x, x_out)
    p_all = _place(col, x_in, x_out, up, down)
    nu = (M + 1) * (n_x + 1)  # upstream node count; block index (j, i)

    def up_id(j, i):
        return j * (n_x + 1) + i

    def dn_id(j, i):
        return nu + j * (n_d + 1) + i

    # merge: downstream column nodes at and above the rim are the upstream ones. A cap
    # whose rim closes an inner tube keeps a separate rim node for the tube's inside:
    # cap and tube are then one wall, and no pressure dof (P1, at vertices) couples the
    # closed tube to the outside through the rim point (a shared one lets ~3 % of the
    # flow leak into the tube, see tests/test_flow.py).
    sealed = tube_i is not None and tube_i[0] == 0
    first = J + 1 if sealed else J
    remap = np.arange(p_all.shape[1])
    for j in range(first, M + 1):
        remap[dn_id(j, 0)] = up_id(j, n_x)
    keep = np.setdiff1d(np.arange(p_all.shape[1]), [dn_id(j, 0) for j in range(first, M + 1)])
    new_index = -np.ones(p_all.shape[1], dtype=np.int64)
    new_index[keep] = np.arange(keep.size)
    remap = new_index[remap]

    p = p_all[:, keep]
    dup = {}
    if tube_i is not None:
        # the inner tube's nodes strictly between its lips get a second copy, used by
        # the elements above the tube (the annulus side)
        lip_a, lip_b = tube_i
        for i in range(lip_a + 1, lip_b):
            dup[int(remap[dn_id(J, i)])] = p.shape[1] + len(dup)
        extra = p[:, list(dup)]
        p = np.concatenate([p, extra], axis=1)
        if sealed:  # above the tube, the closed rim's elements use the shared rim node
            dup[int(remap[dn_id(J, 0)])] = int(remap[up_id(J, n_x)])
    t = _triangles(p, remap, dup, (up_id, n_x), (dn_id, n_d), M, J)
    # C order: scikit-fem would otherwise copy (and log about it)
    p, t = np.ascontiguousarray(p), np.ascontiguousarray(t)
    mesh = MeshTri(p, t, validate=False)
    named = _named_boundaries(mesh, remap, up_id, dn_id, J, M, n_x, n_d, sealed)
    if tube_i is not None:
        lip_a, lip_b = tube_i
        inside = [int(remap[dn_id(J, i)]) for i in range(lip_a, lip_b + 1)]
        outside = [dup.get(inside[0], inside[0]), *(dup[v] for v in inside[1:-1]), inside[-1]]
        named["inner_tube"] = np.union1d(_facets_along(mesh, inside), _facets_along(mesh, outside))
    mesh = mesh.with_boundaries(named)
    rows = (up, down)
    return TubeMesh(mesh, curve, spec, t_curve, r_above, rows, _keep=keep, inner=inner)


def _check_inner(curve: Curve | None, inner: InnerWall | None) -> None:
    """The inner tube that :func:`tube_mesh` can mesh: from the obstacle's rim radius,
    at or downstream of its rim, not overlapping it."""
    if inner is None:
        return
    if curve is None or abs(curve.rim[1] - inner.Ri) > 1e-9:
        raise ValueError(
            "the structured mesher needs the inner tube's radius Ri on the obstacle's rim "
            "radius (the graded mesher, GradedSpec, takes any rim)"
        )
    if inner.x_start < curve.rim[0] - 1e-12:
        raise ValueError("the inner tube must start at or downstream of the obstacle's rim")
    if (
        np.any(curve.points[:, 0] > inner.x_start + 1e-12)
        and inner.x_start > curve.rim[0] + 1e-12
    ):
        raise ValueError("the inner tube overlaps the obstacle")


def _column_grading(curve: Curve | None, spec: MeshSpec) -> tuple[np.ndarray, np.ndarray]:
    """``(t_curve, r_above)``: the column's parameters along the obstacle (graded from
    the rim towards the axis) and above the rim (graded towards the wall), 0 to 1."""
    if curve is None:
        t_curve = np.array([0.0])
        r_above = _graded(1.0, spec.h_max / 2, spec.growth, spec.h_max)
    else:
        _check_curve(curve)
        L = curve.length
        # column: graded from the rim towards the axis, and from the rim towards the wall
        d = _graded(L, spec.h_rim, spec.growth, spec.h_max)
        t_curve = (L - d[::-1]) / L
        gap = 1.0 - curve.rim[1]
        r_above = _graded(gap, min(spec.h_rim, gap / 4), spec.growth, spec.h_max) / gap
    return t_curve, r_above


def _downstream_rows(col, h0, curve, inner, spec: MeshSpec, n_x: int, x_out: float):
    """``(down, n_d, tube_i, x_out)``: the rows from the column to the outlet, as
    fractions; with an inner tube, through its two lips (``tube_i``: their grid columns)
    and ending at its end."""
    tube_i = None
    if inner is None:
        down = _geometric_rows(h0, x_out - col[:, 0], n_x) / (x_out - col[:, 0])[:, None]
        n_d = n_x
    else:
        # downstream rows: column -> tube start -> tube end -> outlet, with grid columns at
        # the tube's two lips (singular like the rim) common to all rows
        x_out = inner.x_end  # the tube ends on the outlet
        h_lip = spec.h_rim
        attached = inner.x_start <= curve.rim[0] + 1e-12
        parts, n1 = [], 0
        start = col[:, 0]
        if not attached:
            L1 = inner.x_start - col[:, 0]
            n1 = 2 * _count(L1.max() / 2, h_lip, spec.growth)
            parts.append(col[:, 0][:, None] + _two_sided(L1, h0, h_lip, n1))
            start = np.full(col.shape[0], inner.x_start)
        L2 = inner.x_end - start
        # along the tube, sizes grow from both lips up to MAX_ALONG_TUBE: in the narrow
        # annulus of a valve (1 - xi = 0.05), longer elements lose the lubrication flow
        half = _graded(L2.max() / 2, h_lip, spec.growth, MAX_ALONG_TUBE * (1 - inner.Ri))
        frac = np.concatenate([half, L2.max() - half[::-1][1:]]) / L2.max()
        n2 = frac.size - 1
        seg2 = start[:, None] + frac[None, :] * L2[:, None]
        parts.append(seg2 if not parts else seg2[:, 1:])
        xd = np.concatenate(parts, axis=1)
        n_d = xd.shape[1] - 1
        down = (xd - col[:, 0][:, None]) / (x_out - col[:, 0])[:, None]
        tube_i = (n1, n1 + n2)
    return down, n_d, tube_i, x_out


def _triangles(p, remap, dup, upstream, downstream, M: int, J: int) -> np.ndarray:
    """The two triangles of each grid cell (upstream and downstream blocks, ``(ids,
    n_i)``), split along the shorter diagonal; the cells above the inner tube use the
    duplicated nodes ``dup``."""
    dn_id = downstream[0]
    tris = []
    for ids, n_i in (upstream, downstream):
        j, i = np.meshgrid(np.arange(M), np.arange(n_i), indexing="ij")
        a, b = ids(j, i), ids(j, i + 1)
        c, e = ids(j + 1, i + 1), ids(j + 1, i)
        a, b, c, e = (remap[v].ravel() for v in (a, b, c, e))
        if ids is dn_id and dup:
            above = (j == J).ravel()
            a = np.where(above, [dup.get(int(v), int(v)) for v in a], a)
            b = np.where(above, [dup.get(int(v), int(v)) for v in b], b)
        pa, pb, pc, pe = (p[:, v] for v in (a, b, c, e))
        # the shorter diagonal, a-c on a tie within DIAGONAL_TIE: the diagonals of the
        # cells along a circle's rows tie exactly, and an exact comparison flipped with
        # the last bit of sin/cos (numpy 1.24 vs 2.4: 24 cells of the 40 deg cap)
        ac, be = np.linalg.norm(pa - pc, axis=0), np.linalg.norm(pb - pe, axis=0)
        short = ac <= be * (1.0 + DIAGONAL_TIE)
        t1 = np.where(short, [a, b, c], [a, b, e])
        t2 = np.where(short, [a, c, e], [b, c, e])
        tris += [t1, t2]
    return np.concatenate(tris, axis=1)


def _facets_along(mesh: MeshTri, nodes: list[int]) -> np.ndarray:
    """Boundary facets joining consecutive ``nodes``."""
    f = mesh.facets
    fset = {tuple(sorted(f[:, k])): k for k in mesh.boundary_facets()}
    out = []
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        k = fset.get(tuple(sorted((int(a), int(b)))))
        if k is not None:
            out.append(k)
    return np.array(sorted(out), dtype=np.int64)


def _named_boundaries(
    mesh, remap, up_id, dn_id, J, M, n_x, n_d, sealed: bool = False
) -> dict[str, np.ndarray]:
    """Boundary facets by the grid indices of their nodes (the slit faces share midpoints)."""

    def facets(nodes: list[int]) -> np.ndarray:
        return _facets_along(mesh, nodes)

    face_up = [remap[up_id(j, n_x)] for j in range(J + 1)]
    face_dn = [
        remap[dn_id(j, 0)] if j < J or sealed else remap[up_id(j, n_x)] for j in range(J + 1)
    ]
    inlet = [remap[up_id(j, 0)] for j in range(M + 1)]
    outlet = [remap[dn_id(j, n_d)] for j in range(M + 1)]
    wall = [remap[up_id(M, i)] for i in range(n_x + 1)] + [
        remap[dn_id(M, i)] for i in range(1, n_d + 1)
    ]
    axis_up = [remap[up_id(0, i)] for i in range(n_x + 1)]
    axis_dn = [remap[dn_id(0, i)] for i in range(n_d + 1)]
    return {
        "inlet": facets(inlet),
        "outlet": facets(outlet),
        "wall": facets(wall),
        "axis": np.union1d(facets(axis_up), facets(axis_dn)),
        "obstacle_up": facets(face_up),
        "obstacle_down": facets(face_dn),
    }
