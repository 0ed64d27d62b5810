r"""The flow-shell interface: deformed meridian to obstacle curve, nodal forces to traction.

The shell owns the material coordinate ``s`` (the colatitude of the undeformed cap).
Going to the flow, the deformed meridian ``X(s)`` becomes the obstacle polyline, its
vertices at known ``s``. Coming back, the fluid's force on the obstacle arrives as the
consistent nodal forces ``F_j`` of the flow's velocity nodes on both faces (per radian),
each at a material point ``s_j``; their virtual work on a shell displacement field is

.. math::

    \delta W = \sum_j F_j \cdot \delta X(s_j)
             = \sum_j F_j \cdot N_k(s_j)\, \delta q_k ,

so the shell's consistent load vector is :math:`g_k = \sum_j F_j \cdot N_k(s_j)`: the
transfer conserves the force and the virtual work exactly, and inherits the fast
convergence of the flow's consistent reaction (the rim's ``(L - s)^{-1/2}`` traction is
never sampled pointwise).

The shell's kernel integrates a traction field ``(tn, tt)`` per unit deformed area in the
deformed frame, sampled at its four Gauss points per element, as a follower load. Per
element the four Gauss values of each component of ``F(s) = phi J (tn n + tt t)`` are
the unique ones whose Gauss quadrature reproduces the element's four moments
``sum_j F_j N_k(s_j)`` (``N_k`` the element's cubic Hermite functions): the kernel's load
vector then *is* the consistent one, and its follower stiffness treats the traction as
fixed per deformed area and turning with the shell — the linearisation the partitioned
iteration corrects.
"""

from __future__ import annotations

import numpy as np

from ..geometry import Curve
from ..shell.element import GAUSS_W, GAUSS_X, hermite
from ..shell.loads import Traction
from ..shell.model import CapModel

__all__ = ["meridian", "traction_from_forces", "material_coordinates", "SUBDIVISIONS"]

#: Vertices of the obstacle polyline per shell element (the elements resolve the rim's
#: bending length, so the polyline does too).
SUBDIVISIONS = 6


def _samples(model: CapModel) -> np.ndarray:
    """Material coordinates of the polyline vertices: the nodes and points between them."""
    s = model.s
    t = np.linspace(0.0, 1.0, SUBDIVISIONS, endpoint=False)
    inner = (s[:-1, None] + t[None, :] * np.diff(s)[:, None]).ravel()
    return np.append(inner, s[-1])


def meridian(model: CapModel, q: np.ndarray, scale: float) -> tuple[Curve, np.ndarray]:
    """The deformed shell as the flow's obstacle curve, lengths times ``scale`` (R / Rc).

    Returns the curve and the material coordinates of its vertices. A rod-clamped pole
    region ``[0, s_c]`` is rigid and not meshed by the shell: it is prepended undeformed,
    so that the curve starts on the axis.
    """
    s = _samples(model)
    xr = model.position(q, s)
    if model.s_c > 0.0:
        sc = np.linspace(0.0, model.s_c, max(3, int(np.ceil(model.s_c / 0.01))))[:-1]
        xr = np.hstack([np.vstack([np.cos(sc) - 1.0, np.sin(sc)]), xr])
        s = np.concatenate([sc, s])
    return Curve(scale * xr.T), s


def material_coordinates(curve: Curve, s_vertices: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Material coordinates of points ``nodes`` (2, m) lying on ``curve``.

    The points are located along the polyline by their radius (r grows monotonically
    along every obstacle the flow meshes), then mapped to ``s`` linearly between vertices.
    """
    pts = curve.points
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    ell = np.interp(nodes[1], pts[:, 1], arc)
    return np.interp(ell, arc, s_vertices)


def traction_from_forces(
    model: CapModel, q: np.ndarray, s_nodes: np.ndarray, forces: np.ndarray, scale: float
) -> Traction:
    """Shell traction (per unit ``lam``) equivalent to nodal forces at material points.

    Parameters
    ----------
    model, q : the shell and its current dofs.
    s_nodes : (m,) array
        Material coordinates of the force points (rad).
    forces : (2, m) array
        Axial and radial force at each point, per radian, in the flow's units at unit
        speed (``mu Umax Rc`` with ``Umax = 1``).
    scale : float
        ``(Rc / R)^2``: with ``lam = mu Umax / (Rc dp_b)`` the flow's forces become the
        shell's load per unit ``lam`` in its own units (lengths in R, stress in dp_b).

    Returns
    -------
    Traction
        ``(tn, tt)`` at the Gauss points, per unit deformed area in the deformed frame of
        ``q``, whose kernel load vector equals ``scale * sum_j F_j N_k(s_j)``. Forces on
        the rigid rod region ``s < s_c`` go to the rod and are dropped.
    """
    s_nodes = np.asarray(s_nodes, dtype=float)
    on = s_nodes >= model.s[0]
    s_nodes, F = s_nodes[on], scale * np.asarray(forces, dtype=float)[:, on]
    e, N, _ = model.interpolation(s_nodes)
    n_el = model.elements
    # element moments m[e, c, k] = sum_j F_c(j) N_k(s_j) over the points of element e
    moments = np.zeros((n_el, 2, 4))
    for c in range(2):
        for k in range(4):
            moments[:, c, k] = np.bincount(e, F[c] * N[:, k], minlength=n_el)
    L = np.diff(model.s)
    # Gauss values G with sum_g w_g L G_g N_k(x_g) = m_k: Hermite values at the Gauss
    # points of an element of length L (the slope functions scale with L)
    Fg = np.empty((n_el, 2, GAUSS_X.size))
    for i in range(n_el):
        Ng = np.array([hermite(x, L[i])[0] for x in GAUSS_X])  # (gauss, k)
        A = (Ng * (GAUSS_W * L[i])[:, None]).T  # A[k, g]
        Fg[i] = np.linalg.solve(A, moments[i].T).T
    sg = model.gauss_s.ravel()
    n, t, J = model.frame(q, sg)
    phi = model.position(q, sg)[1]
    Fx, Fr = Fg[:, 0].ravel(), Fg[:, 1].ravel()
    tn = (Fx * n[0] + Fr * n[1]) / (phi * J)
    tt = (Fx * t[0] + Fr * t[1]) / (phi * J)
    shape = model.gauss_s.shape
    return Traction(tn.reshape(shape), tt.reshape(shape))
