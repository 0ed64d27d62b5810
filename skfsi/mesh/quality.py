"""Triangle quality measures shared by the meshers: angles, aspect ratio, sizes, orientation."""

from __future__ import annotations

import numpy as np

__all__ = ["TubeGeometry", "angles", "orientation", "quality_report", "with_names"]


def with_names(mesh, boundaries, like=None):
    """``mesh`` with the named boundary facets, keeping the facet numbering it has (or
    that of ``like``, a mesh of the same triangles): scikit-fem's ``with_boundaries`` makes
    a copy that numbers the facets again (a few ms a mesh)."""
    src = mesh if like is None else like
    if like is not None and not np.array_equal(like.t, mesh.t):
        src = mesh
    src.facets  # noqa: B018 (numbers the facets once)
    out = mesh.with_boundaries(boundaries)
    for name in ("_facets", "_t2f", "_f2t"):  # scikit-fem's caches of the connectivity
        if getattr(src, name, None) is not None and getattr(out, name, None) is None:
            object.__setattr__(out, name, getattr(src, name))
    return out


def angles(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The three interior angles (rad) of each triangle, (3, n), opposite vertices t[0..2]."""
    a, b, c = (p[:, t[k]] for k in range(3))
    la, lb, lc = (np.linalg.norm(u, axis=0) for u in (b - c, c - a, a - b))
    with np.errstate(invalid="ignore", divide="ignore"):
        ang_a = np.arccos(np.clip((lb**2 + lc**2 - la**2) / (2 * lb * lc), -1, 1))
        ang_b = np.arccos(np.clip((la**2 + lc**2 - lb**2) / (2 * la * lc), -1, 1))
    return np.vstack([ang_a, ang_b, np.pi - ang_a - ang_b])


def orientation(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Twice the signed area of each triangle (positive counter-clockwise)."""
    a, b, c = (p[:, t[k]] for k in range(3))
    return (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]


def quality_report(p: np.ndarray, t: np.ndarray) -> dict[str, float]:
    """Minimum and maximum angle (deg), maximum aspect ratio, extreme sizes and counts.

    The aspect ratio is the longest edge over its height (2/sqrt(3) = 1.15 for an
    equilateral triangle); it grows without bound both for needles and for flat,
    nearly 180 degree triangles.
    """
    ang = np.degrees(angles(p, t))
    a, b, c = (p[:, t[k]] for k in range(3))
    longest = np.max([np.linalg.norm(u, axis=0) for u in (b - c, c - a, a - b)], axis=0)
    area = 0.5 * np.abs(orientation(p, t))
    with np.errstate(divide="ignore"):
        aspect = longest**2 / (2.0 * area)
    return {
        "min_angle_deg": float(ang.min()),
        "max_angle_deg": float(ang.max()),
        "max_aspect_ratio": float(aspect.max()),
        "h_min": float(longest.min()),
        "h_max": float(longest.max()),
        "triangles": int(t.shape[1]),
        "vertices": int(p.shape[1]),
    }


class TubeGeometry:
    """What every tube mesh offers beside its ``mesh`` and obstacle ``curve``: the inlet
    and outlet abscissae, the rim and the quality report (a mixin of
    :class:`~skfsi.mesh.TubeMesh` and :class:`~skfsi.mesh.GradedMesh`)."""

    @property
    def x_in(self) -> float:
        return float(self.mesh.p[0].min())

    @property
    def x_out(self) -> float:
        return float(self.mesh.p[0].max())

    @property
    def rim(self) -> np.ndarray:
        return self.curve.rim if self.curve is not None else np.zeros(2)

    def quality(self) -> dict[str, float]:
        """Minimum and maximum angle (deg), maximum aspect ratio, sizes and counts."""
        return quality_report(self.mesh.p, self.mesh.t)
