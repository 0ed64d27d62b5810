"""Meshes of the meridional half-plane of a tube around a zero-thickness obstacle.

:mod:`~skfsi.mesh.structured` holds the numpy block mesher (structured rows graded to
the rim, moved with a fixed topology); :mod:`~skfsi.mesh.delaunay` the unstructured
quality mesher (a graded size field, Delaunay, bounded angles);
:mod:`~skfsi.mesh.quality` the triangle quality measures; :mod:`~skfsi.mesh.refine` the
structured mesh refined towards the rim, :mod:`~skfsi.mesh.vtu` the meshes in VTU files.
Lengths are in units of the tube radius ``Rc``.
"""

from .delaunay import (
    MAX_ANGLE_DEG,
    MIN_ANGLE_DEG,
    GradedMesh,
    GradedSpec,
    SizeScale,
    TubeContact,
    check_curve,
    check_inner,
    graded_mesh,
    graded_sizes,
)
from .quality import quality_report
from .refine import refine_rim
from .structured import BOUNDARY_TAGS, InnerWall, MeshSpec, TubeMesh, tube_mesh
from .vtu import read_vtu, tube_from_mesh, write_vtu

__all__ = [
    "BOUNDARY_TAGS",
    "GradedMesh",
    "GradedSpec",
    "SizeScale",
    "graded_sizes",
    "MAX_ANGLE_DEG",
    "MIN_ANGLE_DEG",
    "TubeContact",
    "check_curve",
    "check_inner",
    "graded_mesh",
    "quality_report",
    "InnerWall",
    "MeshSpec",
    "TubeMesh",
    "read_vtu",
    "refine_rim",
    "tube_from_mesh",
    "tube_mesh",
    "write_vtu",
]
