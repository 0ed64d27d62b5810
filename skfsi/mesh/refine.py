"""Isotropic refinement of a structured tube mesh towards the rim: :func:`refine_rim`.

Apart from :mod:`~skfsi.mesh.structured` (its mesher, whose meshes it refines), with the
classification of the refined mesh's boundaries by geometry.
"""

from __future__ import annotations

import numpy as np
from skfem import MeshTri

from ..checks import positive
from ..geometry import Curve
from .structured import TubeMesh

__all__ = ["refine_rim"]


def refine_rim(tube: TubeMesh, levels: int, radius: float = 0.1) -> TubeMesh:
    """Refine isotropically towards the rim: ``levels`` red-green passes of shrinking discs.

    Pass ``k`` halves the elements with a vertex within ``radius / 2^k`` of the rim.
    Unlike the grading of :func:`tube_mesh`, whose rows near the rim stay thin all the
    way to the inlet and the outlet, this keeps the elements near the singular rim
    shape-regular: the drag then converges geometrically in the number of levels
    (x4 per two levels) and Richardson's extrapolation is clean, at the price of more
    dofs per digit (``validation/flow_disks.py``). The named boundaries are rebuilt
    from geometry, the faces of the slit by the side of their element.
    """
    if tube.inner is not None:
        raise ValueError("refine_rim does not support meshes with an inner tube")
    if isinstance(levels, bool) or not isinstance(levels, int | np.integer) or levels < 0:
        raise ValueError(f"levels = {levels!r} is outside the allowed range [0, inf)")
    positive("radius", radius)
    m = tube.mesh
    rim = tube.rim
    for k in range(levels):
        d = np.hypot(m.p[0] - rim[0], m.p[1] - rim[1])
        m = m.refined(np.flatnonzero((d[m.t] < radius * 0.5**k).any(axis=0)))
    m = MeshTri(np.ascontiguousarray(m.p), np.ascontiguousarray(m.t), validate=False)
    m = m.with_boundaries(_classify_boundaries(m, tube.curve, tube.x_in, tube.x_out))
    return TubeMesh(
        m,
        tube.curve,
        tube.spec,
        np.array([]),
        np.array([]),
        (np.empty((0, 0)), np.empty((0, 0))),
    )


def _classify_boundaries(
    mesh: MeshTri, curve: Curve | None, x_in: float, x_out: float
) -> dict[str, np.ndarray]:
    f = mesh.boundary_facets()
    ends = mesh.p[:, mesh.facets[:, f]]  # (2, 2, n): coordinate, end, facet
    tol = 1e-9

    def on(coord: int, value: float) -> np.ndarray:
        return f[np.all(np.abs(ends[coord] - value) < tol, axis=0)]

    named = {"inlet": on(0, x_in), "outlet": on(0, x_out), "wall": on(1, 1.0), "axis": on(1, 0.0)}
    rest = np.setdiff1d(f, np.concatenate(list(named.values())))
    if curve is not None:
        centre = mesh.p[:, mesh.t[:, mesh.f2t[0, rest]]].mean(axis=1)
        x_curve = np.interp(centre[1], curve.points[:, 1], curve.points[:, 0])
        named["obstacle_up"] = rest[centre[0] < x_curve]
        named["obstacle_down"] = rest[centre[0] >= x_curve]
    return named
