"""The fluid's domain: the tube and, for the valve, the coaxial inner tube — one home.

Lengths are in units of the tube radius ``Rc``; the shell's pole is at ``x = 0`` and the
flow goes towards ``+x``. A :class:`FlowDomain` holds what does not move while a shell
deforms — the tube, the inner tube from its lip to the outlet, the mesh spec — and
meshes any obstacle curve in it (:meth:`FlowDomain.mesh`) or moves an existing mesh to
a new curve (:meth:`FlowDomain.move`). Every flow problem of skfsi goes through it: the
rigid disk or cap (:func:`skfsi.flow.drag`), the rigid valve (:func:`skfsi.flow.valve`)
and the coupled shell (:mod:`skfsi.coupling`).

The mesh protocol, shared by :class:`~skfsi.mesh.GradedMesh` and
:class:`~skfsi.mesh.TubeMesh`: ``mesh.move_obstacle(curve, min_angle_deg=None,
max_angle_deg=None)`` returns the mesh with the obstacle moved to ``curve`` and the same
topology, or a fresh mesh (``remeshed = True``, the graded mesher, when the quality
falls below the bounds), or raises ``ValueError`` (the structured mesher, where a move
would invert a triangle); :meth:`FlowDomain.move` then builds a fresh one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..checks import in_range
from ..geometry import Curve
from ..limits import GAP_MIN, L_VALVE_MAX, L_VALVE_MIN, check_flow_size, flow_mesh_size
from ..mesh import (
    GradedMesh,
    GradedSpec,
    InnerWall,
    MeshSpec,
    SizeScale,
    TubeMesh,
    check_curve,
    check_inner,
    graded_mesh,
    tube_mesh,
)
from ..mesh.delaunay import WARN_ANGLES_DEG, WINDOW_GAP_MIN

__all__ = ["COUPLED_DEGREE", "COUPLED_SIZE", "FlowDomain", "GRADED_DOFS", "VALVE_CUT"]

#: The coupled problem's flow discretisation: Taylor-Hood P2-P1 on the graded mesh of size
#: factor 1. The Fig. 1c shell's thresholds against the converged 118.047 (level 2) and
#: 111.681 mL/min (level 3): -1.6e-4 and -1.0e-4, 0.44 s warm (2 loaded cores). P3-P2 at
#: size 2 is -8e-4 and -7e-5 in 0.26 s: the level-2 pressure, split from the shear along
#: the chords' normals, needs the facets along the shell of size 1 (with them: -1.7e-4
#: and -5.6e-5 in 0.40 s, no faster).
COUPLED_DEGREE = 2
COUPLED_SIZE = 1.0

#: dofs of the graded default mesh (size factor 1) around the delta = 0.6 disk; they grow
#: like size^-2 (``validation/flow_convergence.py``): the estimate checked before meshing.
GRADED_DOFS = 9000.0
#: With an inner tube (size factor 1): ~VALVE_DOFS plus VALVE_DOFS_PER_LENGTH per Rc of
#: tube over the annulus gap 1 - xi, whose elements are ~ feature (1 - xi) across
#: (measured: 53 deg caps, xi = 0.5, 0.76, 0.95, L = 10 and 20: 15.8k-16.0k and 204-250).
VALVE_DOFS = 16000.0
VALVE_DOFS_PER_LENGTH = 250.0
#: The coupled valve's inner tube and annulus meshed this far past the lip (Rc), the rest
#: their outlets' Poiseuille resistances (:meth:`FlowDomain.valve`'s ``cut``; chosen by
#: ``validation/valve_bench.py``'s table of cut lengths against the long tube).
VALVE_CUT = 3.0
#: The shortest meshed inner tube a cut leaves (Rc).
L_VALVE_CUT_MIN = 1.0
#: dofs of a degree relative to P2-P1's on the same mesh (P3-P2: 2.4x, measured).
DEGREE_DOFS = {2: 1.0, 3: 2.4}


#: Fresh graded meshes kept, by (spec, inner tube, curve): a coupled threshold starts from
#: the undeformed shell's mesh every time (the Fig. 1c level-3 threshold: 0.16 s of its
#: ~0.85 s warm), and the mesh moved from it shares its motion's factors. The graded
#: mesher is deterministic (its random points seeded), so a kept mesh is the one it would
#: make; meshes are not changed in place (a move or a remesh makes a new one).
FRESH_MESHES = 8
_FRESH: dict = {}


@dataclass(frozen=True)
class FlowDomain:
    """The tube of radius 1, optionally with a coaxial inner tube, and its mesh spec.

    Attributes
    ----------
    inner : InnerWall or None
        The valve's inner tube, from its lip (``x_start``) to the outlet (``x_end``); the
        outlet then lies at ``x_end`` and inner tube and annulus discharge there at the
        same pressure. None: the open tube, whose outlet lies ``spec.L_out`` downstream of
        the obstacle.
    spec : GradedSpec or MeshSpec
        The graded Delaunay mesher (default) or the structured block mesher (which needs
        a rim on the inner tube's radius and cannot move a mesh with an inner tube).
    degree : int
        Velocity degree of the Taylor-Hood elements on it (2 or 3).
    lip_gap_min : float
        The narrowest gap (Rc) between an obstacle and the inner tube that it meshes
        (:func:`~skfsi.mesh.check_inner`): ``GAP_MIN`` for the open valve, whose
        threshold stops where the rim nears the lip; the lifted valve's window, down to
        :data:`~skfsi.mesh.delaunay.WINDOW_GAP_MIN` (:meth:`with_window`).
    """

    inner: InnerWall | None = None
    spec: GradedSpec | MeshSpec = field(default_factory=GradedSpec)
    degree: int = 2
    lip_gap_min: float = GAP_MIN

    def __post_init__(self) -> None:
        if self.inner is not None and not isinstance(self.inner, InnerWall):
            raise ValueError(
                f"inner must be a skfsi.mesh.InnerWall or None, got {type(self.inner).__name__}"
            )
        if self.degree not in (2, 3):
            raise ValueError(f"degree = {self.degree} is not one of (2, 3)")
        if not isinstance(self.spec, GradedSpec | MeshSpec):
            raise ValueError(
                f"spec must be a skfsi.mesh.GradedSpec or MeshSpec, got {type(self.spec).__name__}"
            )
        if not WINDOW_GAP_MIN <= self.lip_gap_min <= GAP_MIN:
            raise ValueError(
                f"lip_gap_min = {self.lip_gap_min!r} is outside the allowed range "
                f"[{WINDOW_GAP_MIN:g}, {GAP_MIN:g}] Rc"
            )
        if self.lip_gap_min < GAP_MIN and not isinstance(self.spec, GradedSpec):
            raise ValueError("a window narrower than GAP_MIN needs the graded mesher (GradedSpec)")

    def with_window(self, gap_min: float = WINDOW_GAP_MIN) -> FlowDomain:
        """This domain meshing obstacles down to ``gap_min`` (Rc) from the inner tube: the
        lifted valve's window between the cap's face and the lip."""
        return replace(self, lip_gap_min=gap_min)

    @classmethod
    def valve(
        cls,
        xi: float,
        x_lip: float,
        L: float,
        spec: GradedSpec | MeshSpec | None = None,
        degree: int = 2,
        cut: float | None = None,
    ) -> FlowDomain:
        """The tube with an inner tube of radius ``xi``, lip at ``x_lip``, length ``L`` (Rc).

        ``cut`` (Rc): mesh the tube and the annulus only that far past the lip, the rest
        (``L - cut``) their outlets' Poiseuille resistances
        (:attr:`~skfsi.mesh.InnerWall.beyond`); None, or ``cut >= L``: all of it meshed.
        """
        L = in_range(
            "L",
            L,
            L_VALVE_MIN,
            L_VALVE_MAX,
            lo_open=False,
            hi_open=False,
            unit=" Rc",
            why="skfsi.limits.L_VALVE_MIN/MAX: the shortest inner tube validated, the "
            "longest that changes S_bar",
        )
        meshed = L if cut is None else min(L, float(cut))
        if not meshed >= L_VALVE_CUT_MIN:
            raise ValueError(
                f"cut = {cut!r} Rc is below the shortest meshed inner tube, "
                f"{L_VALVE_CUT_MIN:g} Rc (the sensor and the lip's flow need it)"
            )
        inner = InnerWall(xi, float(x_lip), float(x_lip) + meshed, L - meshed)
        return cls(inner, GradedSpec() if spec is None else spec, degree)

    @classmethod
    def from_scene(
        cls, scene, spec: GradedSpec | MeshSpec | None = None, degree: int = COUPLED_DEGREE
    ) -> FlowDomain:
        """The coupled problem's domain of a :class:`~skfsi.Scene`: its inner tube (if any)
        in units of Rc, and by default the coupled discretisation (:data:`COUPLED_DEGREE`
        on the graded mesh of size :data:`COUPLED_SIZE`)."""
        spec = GradedSpec(size=COUPLED_SIZE) if spec is None else spec
        tube = scene.inner_tube
        if tube is None:
            return cls(None, spec, degree)
        Rc = scene.channel.Rc
        cut = VALVE_CUT if isinstance(spec, GradedSpec) else None
        return cls.valve(scene.xi, scene.lip_x / Rc, tube.length / Rc, spec, degree, cut)

    # --- geometry -------------------------------------------------------------------

    @property
    def xi(self) -> float | None:
        """Inner tube radius ``Ri / Rc``, or None."""
        return None if self.inner is None else self.inner.Ri

    def lip_gap(self, curve: Curve) -> float:
        """Distance (Rc) from ``curve`` to the inner tube's lip; inf without one, 0 sealed
        (the rim or a vertex of the face on the lip)."""
        if self.inner is None:
            return math.inf
        if self.inner.seals(curve) or self.inner.junction(curve) is not None:
            return 0.0
        p = curve.points
        a, b = p[:-1], p[1:]
        ab = b - a
        aq = self.inner.lip[None] - a
        t = np.clip(np.sum(aq * ab, axis=1) / np.sum(ab * ab, axis=1), 0.0, 1.0)
        return float(np.min(np.linalg.norm(aq - t[:, None] * ab, axis=1)))

    def check(self, curve: Curve) -> None:
        """Refuse, with a ``ValueError`` saying where and why, an obstacle this domain cannot
        mesh: one that leaves the tube or comes within ``GAP_MIN`` of its wall or of itself
        (:func:`~skfsi.mesh.check_curve`), or of the inner tube without ending on
        its lip (:func:`~skfsi.mesh.check_inner`, which raises its subclass
        :class:`~skfsi.mesh.TubeContact`)."""
        check_curve(curve)
        check_inner(curve, self.inner, self.lip_gap_min)

    def estimated_dofs(self, curve: Curve | None) -> float:
        """Taylor-Hood dofs of :meth:`mesh`, estimated before meshing."""
        spec = self.spec
        # dofs per triangle: P3-P2 ~11.5, P2-P1 ~4.7 (DEGREE_DOFS)
        per = DEGREE_DOFS[self.degree]
        if isinstance(spec, GradedSpec):
            if self.inner is None:
                return per * GRADED_DOFS / spec.size**2
            L = self.inner.x_end - self.inner.x_start
            n = VALVE_DOFS + VALVE_DOFS_PER_LENGTH * L / (1.0 - self.inner.Ri)
            return per * n / spec.size**2
        rim = 0.0 if curve is None else float(curve.rim[1])
        length = 1.0 if curve is None else curve.length
        if self.inner is None:
            return per * flow_mesh_size(rim, length, spec)[1]
        offset = self.inner.x_start - (0.0 if curve is None else float(curve.points[:, 0].min()))
        L = self.inner.x_end - self.inner.x_start
        return per * flow_mesh_size(rim, length, spec, L, offset)[1]

    # --- meshes ---------------------------------------------------------------------

    def mesh(
        self, curve: Curve | None, scale: SizeScale | None = None, keep: bool = True
    ) -> GradedMesh | TubeMesh:
        """A fresh mesh of the domain around the obstacle ``curve`` (None: no obstacle).

        ``scale``: a factor on the graded mesher's size field (an error estimate's
        refinement, :func:`skfsi.flow.accuracy.refinement`). ``keep``: take the mesh from,
        and keep it among, the last :data:`FRESH_MESHES` fresh ones (without a scale).

        Raises ``ValueError`` for an obstacle :meth:`check` refuses, or a mesh estimated
        above ``skfsi.limits.FLOW_DOFS_MAX``.
        """
        if curve is not None:
            self.check(curve)
        spec = self.spec
        graded = isinstance(spec, GradedSpec)
        what = f"size = {spec.size:.3g}" if graded else f"h_rim = {spec.h_rim:.3g}"
        if self.inner is not None:
            L = self.inner.x_end - self.inner.x_start
            what = f"L = {L:.3g}, {what} (xi = {self.inner.Ri:.3g})"
        check_flow_size(what, self.estimated_dofs(curve))
        if isinstance(spec, MeshSpec):
            return tube_mesh(curve, spec, self.inner)
        gap = self.lip_gap_min
        if scale is not None or not keep:
            return graded_mesh(curve, spec, self.inner, scale, gap)
        key = (spec, self.inner, gap, None if curve is None else curve.points.tobytes())
        tube = _FRESH.pop(key, None)
        if tube is None:
            tube = graded_mesh(curve, spec, self.inner, gap_min=gap)
            q = tube.quality()
            lo, hi = WARN_ANGLES_DEG
            if not lo <= q["min_angle_deg"] <= q["max_angle_deg"] <= hi:
                return tube  # not kept: its warning is said again on the next request
        _FRESH[key] = tube  # the most recent last
        while len(_FRESH) > FRESH_MESHES:
            del _FRESH[next(iter(_FRESH))]
        return tube

    def move(
        self,
        tube: GradedMesh | TubeMesh,
        curve: Curve,
        min_angle_deg: float | None = None,
        max_angle_deg: float | None = None,
    ) -> GradedMesh | TubeMesh:
        """``tube`` (a mesh of this domain) with its obstacle moved to ``curve``.

        The same topology while the mesh's quality allows (angle bounds as
        :meth:`skfsi.mesh.GradedMesh.move_obstacle`), else a fresh mesh with
        ``remeshed = True``. Raises ``ValueError`` only for a curve :meth:`check` refuses.
        """
        self.check(curve)
        try:
            return tube.move_obstacle(curve, min_angle_deg, max_angle_deg)
        except ValueError:
            fresh = replace(self.mesh(curve), remeshed=True)  # not the cached one's flag
            return fresh

    def __repr__(self) -> str:
        if self.inner is None:
            return f"FlowDomain(open tube, {type(self.spec).__name__})"
        i = self.inner
        return (
            f"FlowDomain(xi = {i.Ri:.4g}, lip at x = {i.x_start:.4g}, L = "
            f"{i.x_end - i.x_start:.4g}, {type(self.spec).__name__})"
        )
