"""The n = 1 tilt and the pole model (validation/harmonic_tilt.py; issue 21, 1: the pole).

A point-held pole resists the tilt only by clamping the rotation at a point, an H^1 field
in 2-D: its stiffness vanishes as 1 / log(1 / element). The rod of finite radius holds it
with a mesh-independent stiffness. The flow's response to the tilt (``A_1``) is
destabilising (the drag acts upstream of the pole that holds the cup).
"""

import math
import warnings

import numpy as np
import pytest

import skfsi.shell.model as sm
from skfsi.coupling import transfer
from skfsi.shell import CapModel, harmonic_modes
from skfsi.shell.harmonic import forms, mode_eigenvalue

THETA, H_OVER_R = math.radians(45.0), 1.0 / 50.0
ROD = 1.0 / 30.0  # the paper's 1 mm rod on a 15 mm shell, rad


def _rest_mu1(monkeypatch, s_c: float, elements: int) -> float:
    """mu_1 of the unloaded cap (E h / R^2), the point pole's first element the mesh's own."""
    monkeypatch.setattr(sm, "POLE_ELEMENT", 0.0)
    harmonic_modes._mass.cache_clear()  # keyed by the model's fields, not its floor
    transfer._gauss_basis.cache_clear()
    model = CapModel(THETA, H_OVER_R, 0.5, s_c=s_c, elements=elements)
    return mode_eigenvalue(forms(model, np.zeros(model.ndof), 0.0), 1)


def test_point_pole_tilt_stiffness_vanishes_as_one_over_log(monkeypatch):
    """1 / mu_1 of the point-held pole rises by the same step per halving of the elements
    (measured 369, 367, 367: harmonic_tilt.csv), so mu_1 -> 0 as 1 / log(1 / element); the
    rod's mu_1 converges (1.762e-3, 1.756e-3 on 32, 64 elements) and is 4x the point
    pole's there (4.09e-4)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 16 elements under-resolve: a warning, wanted here
        inv = [1.0 / _rest_mu1(monkeypatch, 0.0, n) for n in (16, 32, 64, 128)]
        rod = [_rest_mu1(monkeypatch, ROD, n) for n in (32, 64)]
    steps = np.diff(inv)
    assert np.all(steps > 300.0)  # a finite floor would make them fall to zero
    assert np.ptp(steps) < 0.03 * steps.mean()  # the same step: a logarithm
    assert abs(rod[1] / rod[0] - 1.0) < 5e-3
    assert rod[1] > 3.0 * (1.0 / inv[2])


def test_the_flow_destabilises_the_tilt_at_the_fold():
    """At the coupled fold of the 45 deg, R/h 50 cap (delta 0.7, level 2; 16 elements, the
    flow mesh at size 2) the flow's response on the held tangent's softest n = 1 mode is
    negative (-1.02e-3 E h / R^2, flow mesh size 1: -1.03e-3) and larger than K_1's
    (+4.68e-4): mu_1 with the response is negative; the rod's K_1 (1.44e-3) does not
    outweigh its -1.35e-3 by much (mu_1 with the response -4.7e-4)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parents[1] / "validation"))
    import harmonic_tilt as ht

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = {}
        for pole, sc in ht.POLES.items():
            s, model, res, _ = ht.coupled(sc, 16, 2.0)
            out[pole] = ht.flow_parts(model, res.state, s.scales.R_over_Rc)
    p, r = out["point"], out["rod"]
    assert p["rayleigh_K"] == pytest.approx(4.68e-4, rel=2e-2)
    assert p["rayleigh_flow"] == pytest.approx(-1.02e-3, rel=3e-2)
    assert p["mu1_held"] > 0.0 > p["mu1_flow"]
    assert r["rayleigh_K"] == pytest.approx(1.44e-3, rel=2e-2)
    assert r["rayleigh_flow"] == pytest.approx(-1.35e-3, rel=3e-2)
    assert r["mu1_held"] > 0.0 > r["mu1_flow"]
