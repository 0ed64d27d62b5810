r"""The meshed tube: its extent, the slits in it (obstacle, inner tube), the singular
points with their rosettes, the closed tube left out, and the size field over it all.

``_Geometry`` is what every step of :func:`~skfsi.mesh.delaunay.graded_mesh` reads: the
boundary distance and slit crossings of the smoothing, the size field ``h(q)`` (numpy,
``kernels.size_field`` on the slits packed once, times a :class:`SizeScale` kept
graded by an envelope), the rosettes at the rim and the lip. Lengths in Rc.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..geometry import Curve
from .clearance import RETURN_RATIO, _segment_distance
from .kernels import size_field
from .rosette import rosette
from .sizing import GradedSpec, SizeScale, _PolylineDistance, junction_floor
from .structured import InnerWall

#: Anchors of the graded envelope of a scaled size field (``_Geometry.fields``).
ENVELOPE_K = 8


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
        slits, singular, graded = self._walls(curve, inner)
        xs = [0.0] if curve is None else list(curve.points[:, 0])
        if inner is not None:
            xs.append(inner.x_start)
        self.slits = slits
        self.singular_at = singular
        self.singular = np.array([slits[k].points[j] for k, j in singular]).reshape(-1, 2)
        self.graded = np.array(graded, dtype=float).reshape(-1, 2)
        self.x_in = min(xs) - spec.L_in
        # the inner tube reaches the outlet: inner tube and annulus discharge there
        self.x_out = inner.x_end if inner is not None else max(xs) + spec.L_out
        self._dist = [_PolylineDistance(s.points) for s in slits]
        self._packed, self._par = _packed_slits(self._dist, spec)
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

    def _walls(self, curve: Curve | None, inner: InnerWall | None):
        """The slits of the obstacle and the inner tube as they meet; sets :attr:`sealed`,
        :attr:`junction` and :attr:`excluded`.

        Returns ``(slits, singular, graded)``: the :class:`_Slit` list, the ``(slit,
        vertex)`` of the points with a rosette, the points graded towards by the size
        field alone (the T-junction).
        """
        slits: list[_Slit] = []
        singular = []  # (slit, vertex) of the points with a rosette
        graded = []  # points graded towards by the size field alone (the T-junction)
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
            if not self.sealed and self.junction is None:
                # free at its lip, ending on the outlet
                tube = np.array([[inner.x_start, inner.Ri], [inner.x_end, inner.Ri]])
                slits.append(_Slit(tube, ["inner_tube"], True, False))
                singular.append((len(slits) - 1, 0))
        return slits, singular, graded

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
        """The size field without the scale, and the slit distance (:func:`kernels.size_field`)."""
        q = np.ascontiguousarray(q, dtype=float).reshape(-1, 2)
        return size_field(
            q,
            *self._packed,
            self._tips,
            np.asarray(self._floor, dtype=float),
            -1 if exclude is None else exclude,
            self._par,
        )


def _packed_slits(dists: list[_PolylineDistance], spec: GradedSpec):
    """The slits packed for the size field (:func:`kernels.size_field`), and the
    spec's parameters in its order: ``(packed, par)``."""
    packed = (
        np.ascontiguousarray(np.concatenate([d.pts for d in dists]) if dists else np.zeros((0, 2))),
        np.concatenate([d.vertex_sizes(spec) for d in dists]) if dists else np.zeros(0),
        np.concatenate([d.along for d in dists]) if dists else np.zeros(0),
        np.concatenate([[0], np.cumsum([len(d.pts) for d in dists])]).astype(np.int64),
        np.array([d.straight for d in dists], dtype=np.bool_),
        np.concatenate([np.argsort(d.pts[:, 0], kind="stable") for d in dists]).astype(np.int64)
        if dists
        else np.zeros(0, dtype=np.int64),
    )
    par = np.array(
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
    return packed, par
