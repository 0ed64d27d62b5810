"""The model levels as objects (skfsi.hierarchy) and the coupled levels' set-up from a scene."""

from dataclasses import replace

import pytest

from skfsi import InnerTube, fig1c_scene
from skfsi.coupling import LEVEL_NAMES, LEVELS, CouplingOptions
from skfsi.coupling.levels import _THRESHOLD, coupled_setup
from skfsi.flow.domain import COUPLED_SIZE
from skfsi.hierarchy import MODEL_LEVELS, delta_check, model_level
from skfsi.limits import DELTA_FE_MAX, DELTA_SERIES_MAX
from skfsi.mesh import GradedSpec


def test_each_level_says_what_it_models():
    assert LEVELS == (0, 1, 2, 3) == tuple(_THRESHOLD)
    assert [model_level(n).number for n in LEVELS] == list(LEVELS)
    assert {lv.number: lv.name for lv in MODEL_LEVELS} == LEVEL_NAMES
    # a shell path from level 1, the coupled flow from level 2, the shear at level 3 only
    assert [lv.shell_path for lv in MODEL_LEVELS] == [False, True, True, True]
    assert [lv.coupled for lv in MODEL_LEVELS] == [False, False, True, True]
    assert [lv.shear for lv in MODEL_LEVELS] == [False, False, False, True]
    for bad in (True, 4, -1, 2.5):
        with pytest.raises(ValueError, match=r"^level = .* is not one of \(0, 1, 2, 3\)$"):
            model_level(bad)


def test_the_narrowest_range_of_the_levels_asked_for_binds():
    between = 0.5 * (DELTA_FE_MAX + DELTA_SERIES_MAX)  # the closed form's, not the flow's
    assert delta_check([0])(between) == between
    for levels in ([1], [0, 2], [0, 1, 2, 3]):
        with pytest.raises(ValueError, match=r"the range of the flow models \(levels 1-3\)"):
            delta_check(levels)(between)
    with pytest.raises(ValueError, match=r"the range of the closed form \(level 0\)"):
        delta_check([0])(0.995)
    with pytest.raises(ValueError, match="delta = 0 "):  # a scene's shell has a rim
        delta_check([0])(0.0)


def test_the_coupled_set_up_takes_the_shear_of_its_level_and_the_mesh_into_the_domain():
    scene = fig1c_scene()
    asked = CouplingOptions(shear=False, tol=1e-5, mesh=GradedSpec(size=1.5))
    for n, shear in ((2, False), (3, True)):
        opts, domain = coupled_setup(scene, n, asked)
        assert (opts.shear, opts.tol, opts.mesh) == (shear, 1e-5, None)
        assert domain.spec == GradedSpec(size=1.5) and domain.inner is None
    opts, domain = coupled_setup(scene, model_level(3))  # the defaults
    assert opts == CouplingOptions(shear=True) and domain.spec == GradedSpec(size=COUPLED_SIZE)
    tube = InnerTube.from_xi(0.6, scene.channel, 4.0 * scene.channel.Rc)
    valve = replace(scene, inner_tube=tube)
    assert coupled_setup(valve, 2)[1].inner.Ri == pytest.approx(0.6)
    for n in (0, 1):
        with pytest.raises(ValueError, match=r"^level = \d is not one of \(2, 3\)"):
            coupled_setup(scene, n)
