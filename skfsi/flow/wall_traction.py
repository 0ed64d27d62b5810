r"""The traction along the obstacle's meridian per unit wall displacement of wave number m.

:func:`traction_response` assembles, from :class:`~skfsi.flow.shape_derivative.ShapeDerivative`'s
perturbations (the flow's linear response to a shape perturbation, by domain mapping), the
matrix that takes the wall's displacement at stations ``s`` along the meridian to the
traction density there: the obstacle's perturbed consistent reaction, summed over both
faces onto the upstream face's P2 trace and turned into a density by its r-weighted mass
matrix (:class:`_Trace`). Apart from :mod:`skfsi.flow.shape_derivative`, which it uses, as
the coupling's operator built on the linearisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from skfem import BilinearForm, ElementTriP2, FacetBasis

from .fourier import FourierStokes
from .shape_derivative import Extension, ShapeDerivative

__all__ = ["TractionResponse", "traction_response"]


class _Trace:
    """The P2 trace on the obstacle's upstream face: both faces' nodal forces summed onto
    it and turned into a density by the face's r-weighted mass matrix."""

    def __init__(self, tube, system: FourierStokes) -> None:
        mesh = tube.mesh
        up = mesh.boundaries["obstacle_up"]
        fb = FacetBasis(mesh, ElementTriP2(), facets=up, intorder=6)

        @BilinearForm
        def mass(u, v, w):
            return u * v * w.x[1]

        M = mass.assemble(fb).tocsr()
        self.dofs = system.th.facet_scalar_dofs(up)  # sorted
        from scipy.sparse.linalg import splu

        self.M = M[self.dofs][:, self.dofs].tocsc()
        self.lu = splu(self.M)
        pos = system.scalar_doflocs(self.dofs)
        # every obstacle dof onto the upstream face's dof at its position (the slit's copies)
        obst = system.obstacle
        q = system.scalar_doflocs(obst)
        d2 = (q[0][:, None] - pos[0][None]) ** 2 + (q[1][:, None] - pos[1][None]) ** 2
        self.onto = np.argmin(d2, axis=1)
        if np.sqrt(d2[np.arange(obst.size), self.onto]).max() > 1e-9:
            raise ValueError("the obstacle's two faces do not share their node positions")
        # facets: arclengths of their ends and their three dofs (ends, midpoint)
        curve = tube.curve
        ends = mesh.facets[:, up]
        self.s_ends = np.sort(
            curve.locate(mesh.p[:, ends.ravel()].T).reshape(2, -1), axis=0
        )  # (2, nf)
        flip = curve.locate(mesh.p[:, ends[0]].T) > curve.locate(mesh.p[:, ends[1]].T)
        ends = np.where(flip, ends[::-1], ends)
        mid = system.th.nv + up  # P2's facet dof (one per facet)
        local = np.searchsorted(self.dofs, np.vstack([ends, mid[None]]))
        self.local = local  # (3, nf): start, end, midpoint
        self.curve = curve

    def density(self, f: np.ndarray) -> np.ndarray:
        """Nodal forces (k, n_obstacle) -> traction density (k, n_face) (per unit r ds)."""
        net = np.zeros((f.shape[0], self.dofs.size))
        for k in range(f.shape[0]):
            np.add.at(net[k], self.onto, f[k])
        return np.array([self.lu.solve(net[k]) for k in range(f.shape[0])])

    def sample(self, t: np.ndarray, s: np.ndarray) -> np.ndarray:
        """The P2 trace ``t`` (k, n_face) at arclengths ``s``."""
        s = np.asarray(s, dtype=float)
        j = np.clip(np.searchsorted(self.s_ends[1], s), 0, self.s_ends.shape[1] - 1)
        a, b = self.s_ends[0, j], self.s_ends[1, j]
        xi = (s - a) / (b - a)
        N = np.array([(1 - xi) * (1 - 2 * xi), xi * (2 * xi - 1), 4 * xi * (1 - xi)])
        idx = self.local[:, j]
        return np.einsum("knj,nj->kj", t[:, idx], N)


@dataclass(frozen=True)
class TractionResponse:
    """The traction of wave number m caused by a displacement of wave number m.

    Attributes
    ----------
    s : (J,) array
        Arclengths from the axis along the obstacle (Rc).
    matrix : (3, J, 3, J) array
        ``matrix[a, i, b, j]``: traction component ``a`` (0 normal, 1 tangential, 2
        circumferential) at ``s[i]`` per unit displacement component ``b`` (0 axial, 1
        radial, 2 circumferential) at ``s[j]``, the displacement linear in s between the
        points. Traction per unit reference area, the net of both faces, in mu Umax / Rc
        per Rc of displacement; the change of the traction *vector* (its base-state value
        carried by the deforming wall included), in the base shape's frame.
    t0 : (3, J) array
        The base state's traction there (same components).
    m : int
    """

    s: np.ndarray
    matrix: np.ndarray
    t0: np.ndarray
    m: int

    @property
    def dense(self) -> np.ndarray:
        """``matrix`` as (3 J, 3 J), component-major."""
        J = self.s.size
        return self.matrix.reshape(3 * J, 3 * J)


def _frame(curve, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit tangent (towards the rim) and normal (its left: upstream for a disk) at s."""
    ss = curve.arclengths
    seg = np.clip(np.searchsorted(ss, s, side="right") - 1, 0, len(ss) - 2)
    d = np.diff(curve.points, axis=0)[seg]
    tau = (d / np.hypot(d[:, 0], d[:, 1])[:, None]).T  # (2, J): (z, r)
    n = np.array([-tau[1], tau[0]])
    return tau, n


def traction_response(base, m: int, s: np.ndarray, kind: str = "stiffened") -> TractionResponse:
    """The dense map from the obstacle's displacement of wave number m at arclengths ``s``
    to the traction of wave number m there (:class:`TractionResponse`).

    ``base``: the axisymmetric FlowSolution (P2-P1) of the state; ``s`` increasing, in
    ``[0, L]`` (Rc); ``kind``: the extension (:func:`extension`). The displacement at the
    pole (s = 0) must satisfy the axis conditions of wave number m (m = 1: ``d_z = 0``,
    ``d_r + d_phi = 0``; m >= 2: zero).
    """
    s = np.asarray(s, dtype=float)
    curve = base.tube.curve
    if s.ndim != 1 or s.size < 2 or np.any(np.diff(s) <= 0):
        raise ValueError("s must be an increasing 1-D array of at least 2 arclengths")
    if s[0] < 0 or s[-1] > curve.length * (1 + 1e-12):
        raise ValueError(f"s must lie in [0, {curve.length:.6g}] Rc, got [{s[0]:.6g}, {s[-1]:.6g}]")
    sd = ShapeDerivative(base, m)
    sys = sd.system
    trace = _Trace(base.tube, sys)
    mesh = base.tube.mesh
    held = sd.obstacle_vertices
    s_held = curve.locate(mesh.p[:, held].T)
    J = s.size
    tau, n = _frame(curve, s)
    out = np.zeros((3, J, 3, J))
    hats = np.eye(J)
    ext = Extension(base.tube, m, held, kind)
    Vs = np.zeros((3 * J, 3, mesh.p.shape[1]))
    for j in range(J):
        w = np.interp(s_held, s, hats[j])
        for c in range(3):
            vals = np.zeros((3, held.size))
            vals[c] = w
            Vs[3 * j + c] = ext(vals)
    _, forces = sd.solve_many(Vs)
    for j in range(J):
        for c in range(3):
            t = trace.sample(trace.density(forces[3 * j + c]), s)  # (3, J): z, r, phi
            out[0, :, c, j] = t[0] * n[0] + t[1] * n[1]
            out[1, :, c, j] = t[0] * tau[0] + t[1] * tau[1]
            out[2, :, c, j] = t[2]
    f0 = base.force if base.force.shape[1] else None
    if f0 is None:
        raise ValueError("the base FlowSolution has no nodal forces (solve with forces=True)")
    t0 = trace.sample(trace.density(np.vstack([f0, 0 * f0[:1]])), s)
    T0 = np.array([t0[0] * n[0] + t0[1] * n[1], t0[0] * tau[0] + t0[1] * tau[1], t0[2]])
    return TractionResponse(s, out, T0, int(m))
