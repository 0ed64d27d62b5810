"""Write the reference meshes of this folder with skfsi's mesher (see README.md)."""

import math
from pathlib import Path

from skfsi.flow import obstacle_curve
from skfsi.geometry import cap, inverted_cap
from skfsi.mesh import InnerWall, MeshSpec, graded_mesh, tube_mesh, write_vtu

HERE = Path(__file__).parent

for name, theta in (("disk_delta0.6", None), ("cap_theta40_delta0.6", math.radians(40))):
    tube = tube_mesh(obstacle_curve(0.6, theta), MeshSpec())
    write_vtu(str(HERE / f"{name}.vtu"), tube)
    q = tube.quality()
    print(
        f"{name}: {q['vertices']} vertices, {q['triangles']} triangles, "
        f"min angle {q['min_angle_deg']:.2f} deg, max aspect {q['max_aspect_ratio']:.0f}"
    )

# the coaxial valve, xi = 0.76, rigid cap theta = 53 deg, inner tube 10 Rc long, starting
# where the inverted cap's rim lies (the paper's SI)
xi, theta = 0.76, math.radians(53)
R = xi / math.sin(theta)
depth = R * (1 - math.cos(theta))
states = {"open": cap(R, theta), "closed": inverted_cap(R, theta)}
for state, curve in states.items():
    tube = tube_mesh(curve, MeshSpec(), InnerWall(xi, depth, depth + 10.0))
    name = f"valve_xi0.76_{state}"
    write_vtu(str(HERE / f"{name}.vtu"), tube)
    print(f"{name}: {tube.quality()['triangles']} triangles")

# the graded Delaunay meshes (skfsi.mesh.graded_mesh, default GradedSpec: Gamma to
# ~1e-4), the disk and the hemisphere at delta = 0.6
for name, theta in (("graded_disk_delta0.6", None), ("graded_cap_theta90_delta0.6", math.pi / 2)):
    tube = graded_mesh(obstacle_curve(0.6, theta))
    write_vtu(str(HERE / f"{name}.vtu"), tube)
    q = tube.quality()
    print(
        f"{name}: {q['vertices']} vertices, {q['triangles']} triangles, angles "
        f"{q['min_angle_deg']:.1f} to {q['max_angle_deg']:.1f} deg"
    )
