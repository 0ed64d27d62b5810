r"""Weak forms of axisymmetric (Navier-)Stokes flow, r-weighted, for scikit-fem.

Coordinates: ``x[0]`` is the axial ``x``, ``x[1]`` the radial ``r``. The factor ``2 pi``
of the azimuthal integral is left out of every form. For all test fields ``(v, q)``
vanishing where ``u`` is prescribed,

.. math::

    \int \left[\nabla u : \nabla v + \frac{u_r v_r}{r^2}\right] r \,dA
    - \int p \left[\nabla\cdot v + \frac{v_r}{r}\right] r \,dA = 0, \qquad
    \int q \left[\nabla\cdot u + \frac{u_r}{r}\right] r \,dA = 0,

the vector Laplacian in cylindrical coordinates with its hoop term. For a
divergence-free field it is the Stokes operator, and its natural boundary condition
``du/dn - p n = 0`` is the outlet condition: it holds exactly for Poiseuille outflow,
unlike the zero total traction of the symmetric-gradient form. On no-slip walls
``(grad u)^T n = 0``, so tractions computed from either form agree.

These are the readable forms; :mod:`skfsi.flow.taylor_hood` assembles the same matrices
from reference tensors (``tests/test_flow.py`` compares them to round-off, degrees 2-4).
"""

from __future__ import annotations

from skfem import BilinearForm
from skfem.helpers import ddot, div, grad

__all__ = ["viscous", "divergence", "convection", "pressure_mass"]


@BilinearForm
def viscous(u, v, w):
    """``(grad u : grad v) r + u_r v_r / r``."""
    r = w.x[1]
    return ddot(grad(u), grad(v)) * r + u[1] * v[1] / r


@BilinearForm
def divergence(u, q, w):
    """``q (div u + u_r / r) r``."""
    r = w.x[1]
    return q * (div(u) * r + u[1])


@BilinearForm
def convection(u, v, w):
    """``((b . grad) u) . v r``, ``b`` the previous iterate (no swirl: no extra hoop term)."""
    r = w.x[1]
    b = w["b"]
    G = grad(u)
    return ((b[0] * G[0, 0] + b[1] * G[0, 1]) * v[0] + (b[0] * G[1, 0] + b[1] * G[1, 1]) * v[1]) * r


@BilinearForm
def pressure_mass(p, q, w):
    """``p q r``: spectrally equivalent to the pressure Schur complement."""
    return p * q * w.x[1]
