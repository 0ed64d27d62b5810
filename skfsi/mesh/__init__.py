"""Meshes of the meridional half-plane of a tube around a zero-thickness obstacle.

:mod:`~skfsi.mesh.structured` holds the numpy block mesher (structured rows graded to
the rim, moved with a fixed topology); lengths are in units of the tube radius ``Rc``.
"""

from .structured import (
    BOUNDARY_TAGS,
    InnerWall,
    MeshSpec,
    TubeMesh,
    read_vtu,
    refine_rim,
    tube_from_mesh,
    tube_mesh,
    write_vtu,
)

__all__ = [
    "BOUNDARY_TAGS",
    "InnerWall",
    "MeshSpec",
    "TubeMesh",
    "read_vtu",
    "refine_rim",
    "tube_from_mesh",
    "tube_mesh",
    "write_vtu",
]
