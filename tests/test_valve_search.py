"""The valve's coupled threshold with the open tube's two measures (issue 23, 5): the rest
traction on the coarser mesh (its coupled mesh then made at the first state's shape) and
the fixed points stopping on the contraction's a-posteriori bound."""

from __future__ import annotations

from dataclasses import replace

import pytest

import skfsi.coupling.coupled as coupled_module
import skfsi.coupling.surrogate as surrogate_module
from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import CouplingOptions, predict_threshold


@pytest.fixture(scope="module")
def valve():
    sc = fig1c_scene()
    return replace(sc, inner_tube=InnerTube.from_xi(0.6, sc.channel, 10 * sc.channel.Rc))


def test_the_valve_threshold_takes_the_open_tubes_measures_within_the_coupling_tol(
    valve, monkeypatch
):
    """Fig. 1c, xi = 0.6, level 3: with both measures the threshold is the march's and the
    one without them to the coupling's tol (1e-4 on the traction; measured 1e-6 and
    2e-6), in 9 flow solves (the coarse rest, 2 + 2 + 2 + 1: the last state ended by the
    contraction's bound) against 11, and no remesh (the coupled mesh is made at the first
    state's shape, not moved there from the rest's)."""
    new = predict_threshold(valve, 3)
    marched = predict_threshold(valve, 3, options=CouplingOptions(search="march"))
    monkeypatch.setattr(coupled_module, "VALVE_TRUST", False)
    monkeypatch.setattr(surrogate_module, "VALVE_COARSE_REST", False)
    old = predict_threshold(valve, 3)
    assert new.Q_cr_ml_min == pytest.approx(old.Q_cr_ml_min, rel=1e-4)
    assert new.Q_cr_ml_min == pytest.approx(marched.Q_cr_ml_min, rel=1e-4)
    assert new.iterations <= 9 < old.iterations
    assert new.remeshes == 0 < old.remeshes
    bounds = [h["error_bound"] for h in new.history if h["error_bound"] is not None]
    assert bounds and max(bounds) < 1e-5  # tol / CONTRACTION_SAFETY
    assert all(h["error_bound"] is None for h in old.history)
    assert not new.rim_reaches_lip


def test_a_predictor_mesh_outside_the_validated_angles_is_not_used(valve, monkeypatch):
    """The uncut valve's rest mesh at twice the size has angles of 6.3-132 deg (validated
    20-130): its warning would say nothing about the threshold, so the rest traction is
    taken on the valve's own mesh (one more solve), the threshold the cut one's within
    the cut's accuracy (valve_cut.csv: 5e-6) and the coupling's tol."""
    import math

    import skfsi.flow.domain as domain_module

    cut = predict_threshold(valve, 3)
    monkeypatch.setattr(domain_module, "VALVE_CUT", math.inf)
    uncut = predict_threshold(valve, 3)
    assert not any("angles" in w for w in uncut.warnings)
    assert uncut.iterations == cut.iterations + 1  # the coarse solve and the fine one
    assert uncut.Q_cr_ml_min == pytest.approx(cut.Q_cr_ml_min, rel=1e-4)
