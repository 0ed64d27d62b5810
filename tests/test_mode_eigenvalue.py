"""The harmonic eigenvalue where the tangent is singular to rounding (a fold, a crossing).

At the fold of a load-controlled path the n = 0 tangent is singular; shift-invert Arnoldi
at zero then resolves only the eigenvalue at zero and reports the others with O(1) errors
whose sign the BLAS kernel's rounding sets (``skfsi shell --theta-deg 30 --R-over-h 65.22
--modes`` reported mu_0 = -0.904 E h / R^2 at its fold on this machine's OpenBLAS kernel,
+1.7e-11 on another). These pencils are made singular on purpose at one of their
eigenvalues, against the dense QZ eigenvalues of the same matrices.
"""

import math

import numpy as np
import pytest
import scipy.linalg as sl

from skfsi.shell import harmonic as hm
from skfsi.shell.model import CapModel
from skfsi.shell.snapping import snap


@pytest.fixture(scope="module")
def fold():
    """The fold of ``skfsi shell --theta-deg 30 --R-over-h 65.22`` (nu 0.5, 32 elements)."""
    m = CapModel(math.radians(30.0), 1 / 65.22, 0.5, elements=32)
    res = snap(m)
    return m, hm.forms(m, res.limit.q, res.lam_s)


def _dense_spectrum(K, M):
    w = sl.eigvals(hm.dense(K), hm.dense(M))
    w = w[np.isfinite(w)]
    assert np.all(np.abs(w.imag) <= 1e-8 * np.abs(w))  # real here: compare real parts
    return np.sort(w.real)


def test_mode_zero_at_the_fold_is_zero(fold):
    """mu_0 at the fold vanishes against the next eigenvalue (the --modes key)."""
    m, f = fold
    K, M, _ = hm.mode_matrices(f, 0)
    w = _dense_spectrum(K, M)
    assert abs(w[0]) < 1e-8 * w[1]  # the fold: the dense solve agrees it is singular
    mu = hm.smallest_eigenvalue(K, M)
    assert abs(mu) < 1e-8 * w[1]
    assert hm.mode_eigenvalue(f, 0) == pytest.approx(mu * hm.eigenvalue_unit(m), abs=1e-12)


@pytest.mark.parametrize("n", [0, 1, 2, 3])
@pytest.mark.parametrize("j", [1, 2])
def test_smallest_eigenvalue_beside_a_zero_one(fold, n, j):
    """K_n - mu_j M_n (singular at its j-th eigenvalue): the smallest of the three nearest
    zero, mu_(j-1) - mu_j < 0, is found to ARPACK's accuracy (it was O(1) off, of either
    sign, before the shift off zero)."""
    _, f = fold
    K, M, _ = hm.mode_matrices(f, n)
    w = _dense_spectrum(K, M)
    Ks = K - w[j] * M  # constrained dofs: M is zero there, K keeps its identity
    shifted = w - w[j]
    nearest = shifted[np.argsort(np.abs(shifted))[:3]]
    expected = nearest.min()
    assert expected < 0.0
    mu = hm.smallest_eigenvalue(Ks, M)
    assert mu == pytest.approx(expected, rel=1e-6)
    mu_v, x = hm.smallest_eigenvalue(Ks, M, vector=True)
    assert mu_v == pytest.approx(expected, rel=1e-6)
    r = hm.dense(Ks) @ x - mu_v * hm.dense(M) @ x
    assert np.linalg.norm(r) <= 1e-6 * np.linalg.norm(hm.dense(Ks) @ x)
