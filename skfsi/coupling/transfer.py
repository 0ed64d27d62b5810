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
deformed frame, sampled at its four Gauss points per element, as a follower load. The
field handed to it is the L2 projection of the nodal forces onto the shell's own C1
cubic Hermite space: each component of ``F(s) = phi J (tn n + tt t)`` is the field
``f = M^-1 g`` (``M`` the Hermite mass matrix), whose moments are exactly ``g``. Gauss
quadrature integrates ``f N_k`` exactly, so the kernel's load vector *is* the consistent
one, while the field stays smooth where the flow's nodes are sparser than the shell's
elements (an element-by-element fit would spike there). The follower stiffness treats
the traction as fixed per deformed area and turning with the shell — the linearisation
the partitioned iteration corrects.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from ..geometry import Curve
from ..shell.element import GAUSS_W, GAUSS_X, hermite
from ..shell.loads import Traction
from ..shell.model import CapModel

__all__ = [
    "meridian",
    "traction_from_forces",
    "material_coordinates",
    "model_dofs",
    "pole_region",
    "SUBDIVISIONS",
]

#: Vertices of the obstacle polyline per shell element (the elements resolve the rim's
#: bending length, so the polyline does too).
SUBDIVISIONS = 6


def _samples(model: CapModel) -> np.ndarray:
    """Material coordinates of the polyline vertices: the nodes and points between them."""
    s = model.s
    t = np.linspace(0.0, 1.0, SUBDIVISIONS, endpoint=False)
    inner = (s[:-1, None] + t[None, :] * np.diff(s)[:, None]).ravel()
    return np.append(inner, s[-1])


#: The colatitude (rad) over which the seal's displacement of the mid-surface onto the lip
#: fades towards the pole (:func:`meridian`).
SEAL_BLEND = 0.2


def meridian(
    model: CapModel,
    q: np.ndarray,
    scale: float,
    seal: tuple[float, np.ndarray] | None = None,
) -> tuple[Curve, np.ndarray]:
    """The deformed shell as the flow's obstacle curve, lengths times ``scale`` (R / Rc).

    Returns the curve and the material coordinates of its vertices. A rod-clamped pole
    region ``[0, s_c]`` is rigid and not meshed by the shell: it is prepended undeformed,
    so that the curve starts on the axis. ``seal = (s, point)``: the material point
    ``s`` becomes a vertex placed exactly at ``point`` (``(x, r)`` after scaling, the
    valve's lip); a sample within 1e-6 rad of it is replaced. The mid-surface's contact
    point lies off the lip by the parts' thickness (the face's offset h/2, the lip
    edge's radius; 0 to Newton's tolerance for the mid-surface on a sharp lip): that
    displacement moves the flap beyond it rigidly and fades towards the pole over
    :data:`SEAL_BLEND` rad (a raised cosine), so that the curve stays smooth.
    """
    s = _samples(model)
    if seal is not None:
        s_seal = float(seal[0])
        s = np.sort(np.append(s[np.abs(s - s_seal) > 1e-6], s_seal))
    xr = model.position(q, s)
    if seal is not None:
        k = int(np.searchsorted(s, s_seal))
        shift = np.asarray(seal[1], dtype=float) / scale - xr[:, k]
        width = min(SEAL_BLEND, 0.5 * s_seal)
        d = np.clip((s_seal - s) / width, 0.0, 1.0)
        xr += shift[:, None] * (0.5 + 0.5 * np.cos(np.pi * d))[None, :]
        xr[:, k] = np.asarray(seal[1], dtype=float) / scale
    if model.s_c > 0.0:
        sc, pole = pole_region(model.s_c)
        xr = np.hstack([pole, xr])
        s = np.concatenate([sc, s])
    return Curve(scale * xr.T), s


def pole_region(s_c: float) -> tuple[np.ndarray, np.ndarray]:
    """The rigid, rod-clamped pole region ``[0, s_c)``: its colatitudes and its undeformed
    meridian ``(x, r)`` / R (2, k), which the shell does not mesh (empty for s_c = 0)."""
    if not s_c > 0.0:
        return np.zeros(0), np.zeros((2, 0))
    sc = np.linspace(0.0, s_c, max(3, int(np.ceil(s_c / 0.01))))[:-1]
    return sc, np.vstack([np.cos(sc) - 1.0, np.sin(sc)])


def material_coordinates(curve: Curve, s_vertices: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """Material coordinates of points ``nodes`` (2, m) lying on ``curve``.

    The points are located along the polyline by their nearest-point projection
    (:meth:`~skfsi.geometry.Curve.locate`: any meridian, a rim curling back towards the
    axis included), then mapped to ``s`` linearly between vertices.
    """
    pts = curve.points
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
    ell = curve.locate(np.asarray(nodes, dtype=float).T)
    return np.interp(ell, arc, s_vertices)


def model_dofs(model: CapModel) -> np.ndarray:
    """Per element, the global (value, slope) dofs of its two nodes, (elements, 4)."""
    return 2 * np.arange(model.elements)[:, None] + np.arange(4)[None, :]


@functools.lru_cache(maxsize=16)
def _gauss_basis(model: CapModel) -> tuple[np.ndarray, tuple]:
    """Hermite functions at the Gauss points (elements, 4, 4), the mass matrix's Cholesky."""
    L = np.diff(model.s)
    Ng = np.array([[hermite(x, Le)[0] for x in GAUSS_X] for Le in L])
    n = 2 * (model.elements + 1)
    M = np.zeros((n, n))
    for i, d in enumerate(model_dofs(model)):
        M[np.ix_(d, d)] += (Ng[i].T * (GAUSS_W * L[i])) @ Ng[i]
    return Ng, cho_factor(M)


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
        ``q``, whose kernel load vector equals ``scale * sum_j F_j N_k(s_j)`` (the L2
        projection onto the shell's Hermite space, see the module docstring). Forces on
        the rigid rod region ``s < s_c`` go to the rod and are dropped.
    """
    s_nodes = np.asarray(s_nodes, dtype=float)
    on = s_nodes >= model.s[0]
    s_nodes, F = s_nodes[on], scale * np.asarray(forces, dtype=float)[:, on]
    e, N, _ = model.interpolation(s_nodes)
    # consistent load vector per component on the Hermite dofs (value, slope per node)
    dofs = model_dofs(model)
    n = 2 * (model.elements + 1)
    g = np.stack([np.bincount(dofs[e].ravel(), (F[c][:, None] * N).ravel(), n) for c in range(2)])
    # the C1 field with these moments: f = M^-1 g, M the Hermite mass matrix
    Ng, M = _gauss_basis(model)
    f = cho_solve(M, g.T).T
    Fx, Fr = (np.einsum("egk,ek->eg", Ng, f[c][dofs]).ravel() for c in range(2))
    sg = model.gauss_s.ravel()
    nrm, tan, J = model.frame(q, sg)
    phi = model.position(q, sg)[1]
    tn = (Fx * nrm[0] + Fr * nrm[1]) / (phi * J)
    tt = (Fx * tan[0] + Fr * tan[1]) / (phi * J)
    shape = model.gauss_s.shape
    return Traction(tn.reshape(shape), tt.reshape(shape))
