"""The tube meshes in VTU files (meshio, imported when a file is written or read):
:func:`write_vtu`, :func:`read_vtu` and :func:`tube_from_mesh`.
"""

from __future__ import annotations

import numpy as np
from skfem import MeshTri

from ..geometry import Curve
from .structured import BOUNDARY_TAGS, MeshSpec, TubeMesh

__all__ = ["read_vtu", "tube_from_mesh", "write_vtu"]


def write_vtu(path: str, tube: TubeMesh, point_data: dict[str, np.ndarray] | None = None) -> None:
    """Write the mesh (z = 0), its named boundaries and vertex fields to a VTU file.

    The boundaries go in as line cells tagged by the cell field ``boundary`` (1, 2, ...
    in the order of ``BOUNDARY_TAGS``): the slit faces share their midpoints, so they
    could not be recovered from the geometry alone.
    """
    import meshio

    m = tube.mesh
    pts = np.column_stack([m.p.T, np.zeros(m.p.shape[1])])
    lines, tags = [], []
    for k, name in enumerate(BOUNDARY_TAGS, start=1):
        if name in m.boundaries:
            f = m.facets[:, m.boundaries[name]].T
            lines.append(f)
            tags.append(np.full(len(f), k))
    cells = [("triangle", m.t.T)]
    cell_data = {"boundary": [np.zeros(m.t.shape[1], dtype=np.int64)]}
    if lines:
        cells.append(("line", np.vstack(lines)))
        cell_data["boundary"].append(np.concatenate(tags))
    meshio.write(path, meshio.Mesh(pts, cells, point_data=point_data or {}, cell_data=cell_data))


def read_vtu(path: str) -> tuple[MeshTri, dict[str, np.ndarray]]:
    """Read a mesh written by :func:`write_vtu`: the MeshTri with its boundaries, point data."""
    import meshio

    r = meshio.read(path)
    p = np.ascontiguousarray(r.points[:, :2].T)
    t = np.ascontiguousarray(r.cells_dict["triangle"].T)
    mesh = MeshTri(p, t, validate=False)
    lines = r.cells_dict.get("line")
    if lines is not None:
        tags = r.cell_data_dict["boundary"]["line"]
        index = {tuple(sorted(f)): k for k, f in enumerate(mesh.facets.T)}
        named = {}
        for k, name in enumerate(BOUNDARY_TAGS, start=1):
            sel = lines[tags == k]
            if len(sel):
                named[name] = np.array(sorted(index[tuple(sorted(f))] for f in sel))
        mesh = mesh.with_boundaries(named)
    return mesh, dict(r.point_data)


def tube_from_mesh(mesh: MeshTri) -> TubeMesh:
    """Wrap a mesh read back from disk; the obstacle curve is rebuilt from its upstream face."""
    f = mesh.facets[:, mesh.boundaries["obstacle_up"]]
    nodes = np.unique(f)
    pts = mesh.p[:, nodes].T
    curve = Curve(pts[np.argsort(pts[:, 1])])
    return TubeMesh(
        mesh,
        curve,
        MeshSpec(),
        np.array([]),
        np.array([]),
        (np.empty((0, 0)), np.empty((0, 0))),
    )
