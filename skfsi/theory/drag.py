r"""The disk's drag in Poiseuille flow: eq. 2's confinement factor ``Gamma(delta)`` (Van
Dyke's series with Wakiya's correction, :func:`gamma`), the converged finite-element
``Gamma`` (:func:`gamma_fe`), the drag and mean pressure drop they give, and level 1's
pressure scale (:func:`level1_umax_per_lam`). Re-exported by :mod:`skfsi.theory`.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..checks import in_range, positive
from ..limits import DELTA_FE_MAX, SERIES_DELTA
from ..scene import Scene

__all__ = [
    "VAN_DYKE_D",
    "gamma",
    "GAMMA_FE",
    "gamma_fe",
    "drag_w",
    "dp_w",
    "dp_disk",
    "level1_umax_per_lam",
    "series_delta",
]


#: Van Dyke's coefficients d_0 .. d_5 of the drag series of a broadside disk in a
#: tube, as printed in the paper's SI ("Van Dyke coefficients").
VAN_DYKE_D: tuple[float, ...] = (1.0, -2.137e-1, 6.183e-1, -2.357e-2, 1.989e-1, -1.000e-1)


def gamma(delta: float | np.ndarray, n_terms: int = len(VAN_DYKE_D)) -> float | np.ndarray:
    r"""Confinement factor of the disk-in-Poiseuille-flow drag.

    .. math::

        \Gamma(\delta) = \left(1 - \tfrac{2}{3}\delta^2\right)
        \frac{1}{(1-\delta)^2} \sum_{n=0}^{N-1} d_n \delta^n

    The factor ``1 - 2 delta^2 / 3`` is Wakiya's Faxen-type correction for a disk
    in Poiseuille rather than uniform flow; ``(1 - delta)^-2`` and the ``d_n``
    are Van Dyke's series for a disk translating in a tube. ``Gamma(0) = 1``
    recovers the unbounded broadside disk, ``D = 16 mu U a``. The truncated
    series is an asymptotic approximation whose error grows as ``delta -> 1``
    (the lubrication limit it does not capture); ``skfsi drag`` measures it.

    Parameters
    ----------
    delta : float or array
        Confinement ratio ``R_p / Rc``, in [0, 1).
    n_terms : int
        Number of Van Dyke coefficients used, 1..6.
    """
    if not 1 <= int(n_terms) <= len(VAN_DYKE_D):
        raise ValueError(f"n_terms = {n_terms} is outside the allowed range [1, 6]")
    d = np.asarray(delta, dtype=float)
    if d.ndim == 0:
        in_range("delta", float(d), 0.0, 1.0, lo_open=False)
    elif not np.all(np.isfinite(d) & (d >= 0.0) & (d < 1.0)):
        bad = d[~(np.isfinite(d) & (d >= 0.0) & (d < 1.0))][0]
        raise ValueError(f"delta = {bad:.6g} is outside the allowed range [0, 1)")
    series = np.polynomial.polynomial.polyval(d, VAN_DYKE_D[: int(n_terms)])
    g = (1.0 - 2.0 * d**2 / 3.0) * series / (1.0 - d) ** 2
    return float(g) if g.ndim == 0 else g


#: Gamma of the zero-thickness disk in Poiseuille flow from converged finite elements
#: (``validation/flow_convergence.py --table``: graded Delaunay meshes converging
#: monotonically at order ~5 in the size factor, relative error bars 2e-6, 7e-6 at
#: 0.95). The earlier table from rim-refined structured meshes sat 1e-5 to 9e-5 high,
#: beyond its stated error bars. At delta = 0 it is 1 (the unbounded disk).
GAMMA_FE: tuple[tuple[float, float], ...] = (
    (0.0, 1.0),
    (0.1, 1.207714),
    (0.2, 1.493747),
    (0.3, 1.905018),
    (0.4, 2.529669),
    (0.5, 3.550683),
    (0.6, 5.403039),
    (0.7, 9.347904),
    (0.8, 20.46273),
    (0.9, 79.66009),
    (0.95, 314.4486),
)


def gamma_fe(delta: float) -> float:
    """Gamma(delta) from the converged FE table, interpolated.

    The ratio to the series is smooth in delta; it is interpolated by a cubic spline
    (error < 1e-3 inside the table, checked against direct FE runs in the tests). Use it
    where eq. 2's series is off: it is low by 1 % at delta = 0.5, 2.7 % at 0.6, 12 % at
    0.8 and 28 % at 0.95. Defined for delta in [0, 0.95].
    """
    delta = in_range(
        "delta",
        delta,
        0.0,
        DELTA_FE_MAX,
        lo_open=False,
        hi_open=False,
        why="outside the converged FE table",
    )
    knots, coef = _gamma_fe_ratio()
    i = min(int(np.searchsorted(knots, delta, side="right")) - 1, knots.size - 2)
    t = delta - knots[i]
    a, b, c, d = coef[i]
    return float(gamma(delta) * math.exp(a + t * (b + t * (c + t * d))))


@functools.cache
def _gamma_fe_ratio() -> tuple[np.ndarray, np.ndarray]:
    """Not-a-knot cubic spline of log(Gamma_FE / Gamma_series) through the table.

    The same spline as ``scipy.interpolate.CubicSpline`` (checked in the tests), built
    with numpy alone: importing scipy.interpolate would cost ``skfsi theory`` 0.4 s.
    Returns the knots and, per interval, the coefficients of ``a + b t + c t^2 + d t^3``.
    """
    x, g = np.array(GAMMA_FE).T
    y = np.log(g / gamma(x))
    n = x.size - 1
    hx = np.diff(x)
    A = np.zeros((4 * n, 4 * n))
    rhs = np.zeros(4 * n)
    row = 0
    for i in range(n):  # interpolation at both ends of each interval
        A[row, 4 * i] = 1.0
        rhs[row] = y[i]
        A[row + 1, 4 * i : 4 * i + 4] = [1.0, hx[i], hx[i] ** 2, hx[i] ** 3]
        rhs[row + 1] = y[i + 1]
        row += 2
    for i in range(n - 1):  # C1 and C2 at the interior knots
        A[row, 4 * i + 1 : 4 * i + 4] = [1.0, 2 * hx[i], 3 * hx[i] ** 2]
        A[row, 4 * i + 5] = -1.0
        A[row + 1, 4 * i + 2 : 4 * i + 4] = [2.0, 6 * hx[i]]
        A[row + 1, 4 * i + 6] = -2.0
        row += 2
    for i in (0, n - 2):  # not-a-knot: C3 at the second and the last-but-one knot
        A[row, 4 * i + 3] = 1.0
        A[row, 4 * i + 7] = -1.0
        row += 1
    return x, np.linalg.solve(A, rhs).reshape(n, 4)


def drag_w(mu: float, Umax: float, R_p: float, delta: float) -> float:
    """Drag on a zero-thickness disk of radius ``R_p`` (m) in Poiseuille flow, N.

    ``D_W = 16 mu Umax R_p Gamma(delta)`` (paper, SI "Van Dyke coefficients").
    """
    return 16.0 * positive("mu", mu) * positive("Umax", Umax) * positive("R_p", R_p) * gamma(delta)


def dp_w(mu: float, Umax: float, R_p: float, delta: float) -> float:
    """Mean pressure drop across the disk, ``D_W / (pi R_p^2)``, Pa (paper eq. 2).

    ``dp_W = 16 mu Umax Gamma(delta) / (pi R_p)``.
    """
    return dp_disk(mu, Umax, R_p, gamma(delta))


def dp_disk(mu: float, Umax: float, R_p: float, gamma_value: float) -> float:
    """Mean pressure drop across a disk of drag coefficient ``Gamma``, Pa.

    ``16 mu Umax Gamma / (pi R_p)``: eq. 2 with any Gamma, the series' (:func:`dp_w`)
    or the converged finite-element one (:func:`gamma_fe`, level 1 of the coupling).
    """
    mu, Umax, R_p = positive("mu", mu), positive("Umax", Umax), positive("R_p", R_p)
    return 16.0 * mu * Umax * gamma_value / (math.pi * R_p)


def level1_umax_per_lam(scene: Scene) -> float:
    """Level 1's pressure scale: the centreline speed (m/s) per unit shell load ``lam``.

    The shell carries the disk's mean pressure drop with the converged FE Gamma,
    ``dp = 16 mu Umax Gamma_fe(delta) / (pi R_p)`` (:func:`dp_disk`), so ``lam = dp / dp_b``
    at ``Umax = lam dp_b / dp(Umax = 1)``: the one place the level-1 threshold, its
    reset and the designer's level 1 take it from.
    """
    sh = scene.shell
    return sh.dp_b / dp_disk(scene.fluid.mu, 1.0, sh.R_p, gamma_fe(scene.delta))


def series_delta(delta: float, lo_open: bool = False) -> float:
    """delta in [0, DELTA_SERIES_MAX], the range where eq. 2's series is used at all
    (``lo_open``: (0, DELTA_SERIES_MAX], a scene's, whose shell has a rim)."""
    return SERIES_DELTA.check(delta, lo_open=lo_open)
