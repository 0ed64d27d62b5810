"""Write the reference meshes of this folder with skfsi's mesher (see README.md)."""

import math
from pathlib import Path

from skfsi.flow import obstacle_curve
from skfsi.mesh import MeshSpec, tube_mesh, write_vtu

HERE = Path(__file__).parent

for name, theta in (("disk_delta0.6", None), ("cap_theta40_delta0.6", math.radians(40))):
    tube = tube_mesh(obstacle_curve(0.6, theta), MeshSpec())
    write_vtu(str(HERE / f"{name}.vtu"), tube)
    q = tube.quality()
    print(
        f"{name}: {q['vertices']} vertices, {q['triangles']} triangles, "
        f"min angle {q['min_angle_deg']:.2f} deg, max aspect {q['max_aspect_ratio']:.0f}"
    )
