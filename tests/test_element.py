"""The shell element's flat kernel against its parts, and the signatures it compiles for.

:func:`~skfsi.shell.element.assemble` is one kernel with the strains and the energy
density written into it (a short first compile, issue 23): here it is checked against the
public kernels it repeats, :func:`~skfsi.shell.element.hermite` and
:func:`~skfsi.shell.element.energy_density` (with :func:`~skfsi.shell.element.strains`),
summed over the Gauss points in numpy, and its load vector against the load integrals
written out. The tangents are checked against finite differences in ``test_shell.py``.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from skfsi.shell import CapModel
from skfsi.shell import model as model_module
from skfsi.shell.banded import dense
from skfsi.shell.element import (
    FOLLOWER,
    GAUSS_W,
    GAUSS_X,
    NV,
    TRACTION,
    VOLUME,
    assemble,
    energy_density,
    hermite,
)
from skfsi.shell.loads import PRESSURE, Traction, VolumePressure

NO = np.zeros((0, 0))


def _reference(s_nodes, u, nu, beta, kind, tn, tt):
    """Energy, force, load vector and dense stiffness, Gauss point by Gauss point."""
    ndof = 4 * len(s_nodes)
    E, f, g, K = 0.0, np.zeros(ndof), np.zeros(ndof), np.zeros((ndof, ndof))
    G, Hs = np.empty((4, NV)), np.empty((4, NV, NV))
    gW, HW = np.empty(NV), np.empty((NV, NV))
    for e in range(len(s_nodes) - 1):
        L = s_nodes[e + 1] - s_nodes[e]
        dofs = 4 * e + np.arange(8)
        ux, ur = dofs[[0, 1, 4, 5]], dofs[[2, 3, 6, 7]]  # u_x and u_r dofs of the bases
        for gp, (xi, wg) in enumerate(zip(GAUSS_X, GAUSS_W, strict=True)):
            s = s_nodes[e] + xi * L
            w = wg * L
            N, D, D2 = hermite(xi, L)
            psi, dpsi = math.cos(s) - 1 + N @ u[ux], -math.sin(s) + D @ u[ux]
            d2psi = -math.cos(s) + D2 @ u[ux]
            phi, dphi = math.sin(s) + N @ u[ur], math.cos(s) + D @ u[ur]
            d2phi = -math.sin(s) + D2 @ u[ur]
            v = np.array([phi, dpsi, dphi, d2psi, d2phi])
            B = np.zeros((NV, ndof))  # v = v0 + B u
            B[0, ur], B[1, ux], B[2, ur], B[3, ux], B[4, ur] = N, D, D, D2, D2
            ws = math.sin(s) * w
            E += energy_density(math.sin(s) ** 2, v, nu, beta, G, Hs, gW, HW) * ws
            f += B.T @ gW * ws
            K += B.T @ HW @ B * ws
            if kind == VOLUME:  # the gradient of V = 1/3 int phi (psi phi' - psi' phi) ds
                g[ux] += (phi * dphi * N - phi * phi * D) * w / 3
                g[ur] += ((psi * dphi - 2 * dpsi * phi) * N + phi * psi * D) * w / 3
            else:  # int phi [tn (-phi' dpsi + psi' dphi) + tt (psi' dpsi + phi' dphi)] ds
                a, b = (-1.0, 0.0) if kind == FOLLOWER else (tn[e, gp], tt[e, gp])
                g[ux] += phi * (-a * dphi + b * dpsi) * N * w
                g[ur] += phi * (a * dpsi + b * dphi) * N * w
    return E, f, g, K


@pytest.mark.parametrize("kind", [FOLLOWER, TRACTION, VOLUME])
def test_assemble_is_the_gauss_sum_of_the_energy_density_and_the_load(kind):
    s = np.array([0.0, 0.1, 0.25, 0.45, 0.7, 1.0])
    rng = np.random.default_rng(7)
    u = 0.05 * rng.standard_normal(4 * len(s))
    tn, tt = (rng.standard_normal((len(s) - 1, 4)) for _ in range(2))
    if kind != TRACTION:
        tn = tt = NO
    E, f, g, K, _ = assemble(s, u, 0.3, 1e-3, kind, True, tn, tt)
    E0, f0, g0, K0 = _reference(s, u, 0.3, 1e-3, kind, tn, tt)
    # round-off: the same expressions summed in another order (measured <= 3e-16)
    assert E == pytest.approx(E0, rel=1e-13)
    for x, x0 in ((f, f0), (g, g0), (dense(K), K0)):
        assert np.abs(x - x0).max() < 1e-13 * np.abs(x0).max()


def test_the_model_calls_the_kernel_with_one_signature(monkeypatch):
    """Each argument type the model passes is one compile of ``assemble`` on a cold cache
    (numba compiles C and A layouts, readonly arrays, int32 and int64 separately): every
    load, a readonly or non-contiguous traction included, gives the same types."""
    m = CapModel(theta=math.radians(30), h_over_R=0.02, elements=12)
    seen = set()

    def spy(*args):
        seen.add(tuple(numba.typeof(a) for a in args))
        return assemble(*args)

    monkeypatch.setattr(model_module, "assemble", spy)
    tn = -np.ones((m.elements, 4))
    tn.setflags(write=False)
    tt = np.zeros((4, m.elements)).T  # Fortran order
    q = np.zeros(m.ndof)
    for load in (PRESSURE, VolumePressure(), Traction(tn, tt), Traction(tn[:, ::1], tn * 0.0)):
        m.evaluate(q, 0.1, load=load)
        m.evaluate(q, 0.1, tangent=False, load=load)
    assert len(seen) == 1, seen
