"""Moving the obstacle of a :class:`~skfsi.mesh.GradedMesh` with a fixed topology.

The obstacle's nodes go to the new curve at the arclength fractions they had on the
mesh's reference shape (the one it was made for); the rosettes' rings at the rim turn and
scale with their arms (:func:`_move_rings`: their tiny triangles keep their shapes);
every other node follows a linear-elastic extension of that displacement (``lambda = 0``,
the stiffness ``area^(-STIFFENING)``: small elements are stiff and move almost rigidly,
large ones far away absorb the deformation; elasticity turns elements with a rotating
face where a harmonic extension per component shears them). The extension is
solved on the reference shape, so its factors serve every move of that mesh: a move is
one back-substitution. Each component has its own boundary conditions, so that the nodes
slide along the straight sides instead of sticking to them:

* ``x``: fixed at the inlet and the outlet, free (natural) on the axis and the wall;
* ``r``: fixed on the axis and the wall, free at the inlet and the outlet;
* both: prescribed on the obstacle's faces and the rosettes, fixed on the inner tube.

After the move the quality is checked: an inverted triangle, or angles beyond
:data:`MOVE_MIN_ANGLE_DEG` / :data:`MOVE_MAX_ANGLE_DEG`, and a fresh mesh is built
around the new curve instead (``remeshed = True``, new topology).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from ..geometry import Curve
from .quality import angles, orientation

__all__ = ["moved_nodes", "MOVE_MIN_ANGLE_DEG", "MOVE_MAX_ANGLE_DEG"]

#: The extension's stiffness is ``area^(-STIFFENING)`` (the 60 deg cap at delta 0.6
#: flattened in steps to 0.05 of its depth: smallest angle 13.5, 15.1, 5.5 deg for 1, 1.5,
#: 2; tests/test_mesh.py).
STIFFENING = 1.5
#: The stiffenings tried in turn before a move gives up for a fresh mesh: where the rim
#: nears the valve's lip the small elements between the two rosettes must share the
#: squeeze, which the softer 1.0 lets them do (the Fig. 1c valve's threshold, xi = 0.6:
#: the states at w/R 0.105 and 0.085 moved to 14.46 and 14.30 deg with 1.5, refused, to
#: 15.0 and 22.1 deg with 1.0; its remeshes 3 -> 1). Each is factorised once per
#: reference mesh, when first needed.
STIFFENINGS = (STIFFENING, 1.0)
#: A moved mesh with a smaller angle (deg) is replaced by a fresh one.
MOVE_MIN_ANGLE_DEG = 15.0
#: A moved mesh with a larger angle (deg) is replaced by a fresh one.
MOVE_MAX_ANGLE_DEG = 140.0
#: A fresh mesh already beyond those bounds may be moved while it loses no more than this
#: (deg) of its own worst angles (the same shape moved by 2e-4 R kept 10.03 deg).
MOVE_SLACK_DEG = 1.0


class Extension:
    """The stiffened elastic extension on a reference mesh, factorised once.

    ``held`` nodes have prescribed displacements (both components), ``fix_x`` nodes a
    zero axial one, ``fix_r`` a zero radial one.
    """

    def __init__(
        self, p: np.ndarray, t: np.ndarray, held, fix_x, fix_r, stiffening: float = STIFFENING
    ) -> None:
        nv = p.shape[1]
        a, b, c = (p[:, t[k]] for k in range(3))
        det = (b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]
        # P1 gradients: g_k = perp(opposite edge) / det
        g = (
            np.stack(
                [
                    np.vstack([(b - c)[1], (c - b)[0]]),
                    np.vstack([(c - a)[1], (a - c)[0]]),
                    np.vstack([(a - b)[1], (b - a)[0]]),
                ]
            )
            / det
        )  # (3, 2, ne)
        # 2 e(u):e(v) k A with k = A^-STIFFENING: grad u : grad v + grad u : grad v^T, per
        # pair (g g A k ~ A^(1 - STIFFENING) / h^2)
        gg = np.einsum("iae,jae->ije", g, g)
        Ke = np.zeros((3, 2, 3, 2, t.shape[1]))
        for a_ in range(2):
            for b_ in range(2):
                Ke[:, a_, :, b_] = np.einsum("ie,je->ije", g[:, b_], g[:, a_])
                if a_ == b_:
                    Ke[:, a_, :, b_] += gg
        dof = 2 * t[:, None, :] + np.arange(2)[None, :, None]  # (3, 2, ne)
        rows = np.broadcast_to(dof[:, :, None, None, :], Ke.shape).ravel()
        cols = np.broadcast_to(dof[None, None, :, :, :], Ke.shape).ravel()
        Ke *= np.abs(0.5 * det) ** (1.0 - stiffening)
        K = sp.csr_matrix((Ke.ravel(), (rows, cols)), shape=(2 * nv, 2 * nv))
        held = np.asarray(held, dtype=np.int64)
        self.D = np.concatenate(
            [
                2 * held,
                2 * held + 1,
                2 * np.asarray(fix_x, dtype=np.int64),
                2 * np.asarray(fix_r, dtype=np.int64) + 1,
            ]
        )
        self.n_held = held.size
        self.held = held
        free = np.ones(2 * nv, dtype=bool)
        free[self.D] = False
        self.free = np.flatnonzero(free)
        self.KfD = K[self.free][:, self.D].tocsr()
        self.lu = splu(K[self.free][:, self.free].tocsc(), permc_spec="MMD_AT_PLUS_A")
        self.nv = nv

    def __call__(self, disp: np.ndarray) -> np.ndarray:
        """The displacement (2, nv) for the held nodes' displacement ``disp`` (2, n_held)."""
        uD = np.concatenate([disp[0], disp[1], np.zeros(self.D.size - 2 * self.n_held)])
        u = np.zeros(2 * self.nv)
        u[self.D] = uD
        u[self.free] = self.lu.solve(-(self.KfD @ uD))
        return u.reshape(-1, 2).T


class _RingMap:
    """A rosette's ring nodes in the reference positions, for :func:`_move_rings`.

    What depends on the reference only (each free ring node's sector between two arms,
    its place in angle there, its distance from the tip), found once per reference mesh
    and rosette, so that a move is a few array operations over all its rings at once
    (a loop over the rings cost ~3.5 ms a move on the valve's mesh).
    """

    def __init__(self, old: np.ndarray, rings) -> None:
        self.tip = int(rings.tip)
        tip_old = old[:, self.tip]
        # crossings (n_rings, n_arms): arm a's node on ring k
        self.cross = np.array([[arm[k] for arm in rings.arms] for k in range(len(rings.rings))])
        c_old = old[:, self.cross] - tip_old[:, None, None]
        a_old = np.arctan2(c_old[1], c_old[0])
        self.order = np.argsort(a_old, axis=1)
        a_old = np.take_along_axis(a_old, self.order, axis=1)
        self.r_old = np.hypot(*c_old)
        self.single = self.cross.shape[1] == 1
        width_old = (np.roll(a_old, -1, axis=1) - a_old) % (2 * np.pi)
        nodes, ring_of = [], []
        for k, ring in enumerate(rings.rings):
            free = ring[~np.isin(ring, self.cross[k])]
            nodes.append(free)
            ring_of.append(np.full(free.size, k))
        self.nodes = np.concatenate(nodes).astype(np.int64)
        self.ring_of = np.concatenate(ring_of)
        self.all_nodes = np.concatenate([*rings.rings, [self.tip]])
        d = old[:, self.nodes] - tip_old[:, None]
        self.rho = np.hypot(*d)
        phi = np.arctan2(d[1], d[0])
        # each node's sector: from the last arm at or before it, counter-clockwise
        rel = (phi[:, None] - a_old[self.ring_of]) % (2 * np.pi)
        self.sector = np.argmin(rel, axis=1)
        rel = rel[np.arange(self.nodes.size), self.sector]
        if self.single:
            self.frac = rel / (2 * np.pi)
        else:
            self.frac = rel / width_old[self.ring_of, self.sector]

    def move(self, new: np.ndarray) -> np.ndarray:
        """Place the ring nodes in ``new`` (its tip and arms already moved)."""
        tip_new = new[:, self.tip]
        c_new = new[:, self.cross] - tip_new[:, None, None]
        # each ring's radius scales as its arms' crossings moved along them
        scale = np.mean(np.hypot(*c_new) / self.r_old, axis=1)
        a_new = np.take_along_axis(np.arctan2(c_new[1], c_new[0]), self.order, axis=1)
        if self.single:
            width_new = np.full(a_new.shape, 2 * np.pi)
        else:
            width_new = (np.roll(a_new, -1, axis=1) - a_new) % (2 * np.pi)
        k, j = self.ring_of, self.sector
        psi = a_new[k, j] + self.frac * width_new[k, j]
        rad = scale[k] * self.rho
        new[0, self.nodes] = tip_new[0] + rad * np.cos(psi)
        new[1, self.nodes] = tip_new[1] + rad * np.sin(psi)
        return self.all_nodes


def _move_rings(new: np.ndarray, old: np.ndarray, rings) -> np.ndarray:
    """Move a rosette's ring nodes in ``new`` (2, n) with its tip and arms (already there).

    Each ring is scaled as its arms' crossings moved along the arms, and its nodes
    between two arms keep their places in angle between them (one arm: the ring turns
    with it): a similarity near the tip, where the arm is straight. Returns the nodes
    moved. (One-off: :class:`_RingMap` keeps the reference's part for repeated moves.)
    """
    return _RingMap(old, rings).move(new)


def moved_nodes(
    tube, curve: Curve, min_angle_deg: float | None = None, max_angle_deg: float | None = None
) -> np.ndarray | None:
    """The node positions of ``tube`` with its obstacle moved to ``curve``, same topology;
    None where a fresh mesh is needed (the quality drops, or a seal opens or closes).

    :meth:`skfsi.mesh.GradedMesh.move_obstacle` checks ``curve`` and remeshes on None.

    Parameters
    ----------
    tube : GradedMesh
    curve : Curve
        The new meridian, inside the tube (checked by the caller).
    min_angle_deg, max_angle_deg : float, optional
        The bounds outside which a fresh mesh is made (default :data:`MOVE_MIN_ANGLE_DEG`
        and :data:`MOVE_MAX_ANGLE_DEG`). A fixed-point iteration that must see one
        discretisation while it converges (the coupling's passes at one rim displacement)
        relaxes them: an inverted triangle always remeshes.

    Returns
    -------
    (2, n) array or None
        Positions on ``tube.mesh.t``.
    """
    bound = MOVE_MIN_ANGLE_DEG if min_angle_deg is None else min_angle_deg
    upper = MOVE_MAX_ANGLE_DEG if max_angle_deg is None else max_angle_deg
    junction = None
    if tube.inner is not None:
        # a cap whose rim (or face) closes the inner tube shares the tube's first node:
        # opening or closing the seal changes the topology
        inner = tube.inner
        old = (inner.seals(tube.curve), inner.junction(tube.curve) is not None)
        if (inner.seals(curve), inner.junction(curve) is not None) != old:
            return None
        if old[1]:
            junction = (inner.junction(tube.curve), inner.junction(curve))
    m = tube.mesh
    nodes, frac = tube.obstacle_nodes, tube.obstacle_frac
    ext = _extension(tube)
    ref = ext.p0
    if junction is None:
        target = curve.at(frac * curve.length).T
    else:
        # the lip's vertex stays on the lip: each side of it maps by its own fractions
        # (of the reference shape, which the fractions are of)
        c0 = ext.curve
        ell_old = frac * c0.length
        j_old = float(c0.arclengths[inner.junction(c0)])
        j_new = float(curve.arclengths[junction[1]])
        ell = np.where(
            ell_old <= j_old,
            ell_old / j_old * j_new,
            j_new + (ell_old - j_old) / (c0.length - j_old) * (curve.length - j_new),
        )
        target = curve.at(ell).T
    moved = ref.copy()
    moved[:, nodes] = target
    for r in ext.ring_maps(tube.rings):  # the rosettes turn and scale with their arms
        r.move(moved)
    # a move keeps the fresh mesh's own angles if they lie beyond the bounds (the sealed
    # valve's junction meshes come out at 12-153 deg: with the bounds alone, every move
    # of them was refused, a fresh junction mesh ~1 s)
    lo = bound if ext.angles[0] >= bound else ext.angles[0] - MOVE_SLACK_DEG
    hi = upper if ext.angles[1] <= upper else ext.angles[1] + MOVE_SLACK_DEG
    held = ext.ext.held
    for k in range(len(STIFFENINGS)):
        p = ref + ext.extension(k)(moved[:, held] - ref[:, held])
        flipped = np.sign(orientation(p, m.t)) != np.sign(orientation(ref, m.t))
        ang = np.degrees(angles(p, m.t))
        if not (flipped.any() or ang.min() < lo or ang.max() > hi):
            return p
    return None


class _Motion:
    """A mesh's reference positions, curve and angles (deg, min and max), and its
    extensions' factors (one per :data:`STIFFENINGS`, made when first needed)."""

    def __init__(self, p0: np.ndarray, t: np.ndarray, curve: Curve, ext: Extension, nodes):
        self.p0 = p0
        self.t = t
        self.curve = curve
        self.ext = ext
        self._nodes = nodes
        self._more: dict[int, Extension] = {0: ext}
        self._rings: list[_RingMap] | None = None
        ang = np.degrees(angles(p0, t))
        self.angles = (float(ang.min()), float(ang.max()))

    def ring_maps(self, rings) -> list[_RingMap]:
        """The rosettes' :class:`_RingMap` on the reference positions (made once)."""
        if self._rings is None:
            self._rings = [_RingMap(self.p0, r) for r in rings]
        return self._rings

    def extension(self, k: int) -> Extension:
        if k not in self._more:
            self._more[k] = Extension(self.p0, self.t, *self._nodes, STIFFENINGS[k])
        return self._more[k]


def _extension(tube) -> _Motion:
    """The motion data of ``tube``'s reference shape (made on the first move)."""
    if getattr(tube, "motion_cache", None) is None:
        m = tube.mesh
        b = m.boundaries

        def nodes_of(*names):
            ids = [m.facets[:, b[n]].ravel() for n in names if n in b]
            return np.unique(np.concatenate(ids)) if ids else np.zeros(0, dtype=np.int64)

        rings = [np.concatenate([*r.rings, [r.tip]]) for r in tube.rings]
        held = np.unique(np.concatenate([tube.obstacle_nodes, *rings]).astype(np.int64))
        tube_nodes = nodes_of("inner_tube")
        fix_x = np.setdiff1d(np.union1d(nodes_of("inlet", "outlet"), tube_nodes), held)
        fix_r = np.setdiff1d(np.union1d(nodes_of("axis", "wall"), tube_nodes), held)
        p0 = m.p.copy()
        ext = Extension(p0, m.t, held, fix_x, fix_r)
        tube.motion_cache = _Motion(p0, m.t, tube.curve, ext, (held, fix_x, fix_r))
    return tube.motion_cache
