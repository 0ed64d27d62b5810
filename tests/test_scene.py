"""Scene inputs: unit conversions, derived groups and every validation rule."""

import math
import os
import warnings

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skfsi import Channel, Flow, Fluid, InnerTube, Scene, Shell, SkfsiWarning, fig1c_scene


def test_fig1c_conversions():
    sc = fig1c_scene()
    # Umax = 2 Q / (pi Rc^2) with Q = 100 mL/min, Rc = 12.5 mm.
    assert sc.flow.Umax == pytest.approx(2 * 100e-6 / 60 / (math.pi * 0.0125**2), rel=1e-12)
    assert sc.flow.Umax == pytest.approx(6.79e-3, rel=1e-3)
    assert sc.reynolds == pytest.approx(0.165, rel=5e-3)
    assert sc.cauchy == pytest.approx(0.086, rel=5e-3)
    assert sc.delta == pytest.approx(0.6, rel=1e-12)
    assert sc.Q == pytest.approx(100e-6 / 60, rel=1e-12)
    # Bbar = 2 E h^3 / sqrt(3 (1 - nu^2)) with nu = 0.5 -> sqrt(2.25) = 1.5.
    assert sc.shell.bending_stiffness == pytest.approx(2 * 1.1e6 * 0.23e-3**3 / 1.5, rel=1e-12)
    assert sc.shell.bistability == pytest.approx((math.pi / 6) / math.sqrt(0.23 / 15), rel=1e-12)


def test_lab_constructors_match_si():
    a = Shell.from_lab(R_mm=20, h_mm=0.4, theta_deg=45, E_MPa=0.61, nu=0.45, sc_deg=1)
    b = Shell(R=0.02, h=0.4e-3, theta=math.pi / 4, E=0.61e6, nu=0.45, s_c=math.radians(1))
    for f in ("R", "h", "theta", "E", "nu", "s_c"):
        assert getattr(a, f) == pytest.approx(getattr(b, f), rel=1e-12)
    ch = Channel.from_lab(10)
    assert Flow.from_lab(60, ch).Umax == pytest.approx(Flow.from_Q(1e-6, ch).Umax, rel=1e-12)
    assert InnerTube.from_xi(0.76, ch, 0.1).Ri == pytest.approx(7.6e-3, rel=1e-12)


def _scene(**kw):
    p = dict(
        R=0.015,
        h=0.23e-3,
        theta=math.pi / 6,
        E=1.1e6,
        nu=0.5,
        s_c=0.0,
        Rc=0.0125,
        mu=1.0,
        rho=970.0,
        Umax=6.79e-3,
        Ri=None,
        L=0.1,
    )
    p.update(kw)
    ch = Channel(p["Rc"])
    inner = None if p["Ri"] is None else InnerTube(p["Ri"], p["L"])
    return Scene(
        Shell(p["R"], p["h"], p["theta"], p["E"], p["nu"], p["s_c"]),
        ch,
        Fluid(p["mu"], p["rho"]),
        Flow(p["Umax"]),
        inner,
    )


BAD = [
    ("R", 0.0),
    ("R", -1.0),
    ("R", math.inf),
    ("R", math.nan),
    ("h", 0.0),
    ("h", -1e-3),
    ("h", 0.02),
    ("h", 1e-9),  # h >= R, h/R < 1e-6
    ("theta", 0.0),
    ("theta", math.pi),
    ("theta", -0.1),
    ("theta", 4.0),
    ("E", 0.0),
    ("E", -1.0),
    ("E", math.nan),
    ("nu", -1.0),
    ("nu", 0.5000001),
    ("nu", 0.7),
    ("s_c", -0.01),
    ("s_c", math.pi / 6),  # s_c >= theta
    ("Rc", 0.0),
    ("Rc", -0.01),
    ("Rc", 0.007),  # delta > 1
    ("mu", 0.0),
    ("mu", -1.0),
    ("rho", 0.0),
    ("rho", math.inf),
    ("Umax", 0.0),
    ("Umax", -1e-3),
    ("Ri", 0.0125),
    ("Ri", 0.02),
    ("Ri", -1e-3),
    ("L", 0.0),
]
NAMES = {"h": ("h",), "Rc": ("Rc", "delta"), "Ri": ("Ri", "xi"), "L": ("length",)}


@pytest.mark.parametrize(("name", "value"), BAD)
def test_bad_input_names_parameter(name, value):
    kw = {name: value}
    if name == "L":
        kw["Ri"] = 0.005
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkfsiWarning)
        with pytest.raises(ValueError) as exc:
            _scene(**kw)
    msg = str(exc.value)
    assert any(msg.startswith(n + " ") for n in NAMES.get(name, (name,))) or "h/R" in msg, msg
    assert "range" in msg or "finite" in msg


@pytest.mark.parametrize(
    ("factory", "name"),
    [
        (lambda: Shell.from_lab(15, 0.23, 0.0, 1.1), "theta"),
        (lambda: Shell.from_lab(15, 0.23, 30, 1.1, sc_deg=30), "s_c"),
        (lambda: Flow.from_lab(-5, Channel(0.01)), "Q"),
        (lambda: InnerTube.from_xi(1.0, Channel(0.01), 0.1), "xi"),
        (lambda: InnerTube.from_xi(0.0, Channel(0.01), 0.1), "xi"),
        (lambda: Channel.from_lab(0), "Rc"),
        (lambda: Shell(R="big", h=1e-3, theta=1.0, E=1e6), "R"),
    ],
)
def test_lab_constructors_reject(factory, name):
    with pytest.raises(ValueError, match=rf"^{name} "):
        factory()


@pytest.mark.parametrize(
    ("kw", "text"),
    [
        (dict(h=1.0e-3), "h/R"),  # h/R = 0.067 > 0.05
        (dict(Umax=0.1), "Re"),  # Re = 2.4 > 2
        (dict(h=0.45e-3, theta=0.35), "theta/sqrt(h/R)"),  # 0.35/0.173 = 2.0 < 3.1
    ],
)
def test_warnings(kw, text):
    with pytest.warns(SkfsiWarning, match=text.replace("(", r"\(").replace(")", r"\)")):
        _scene(**kw)


def test_default_scene_is_quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig1c_scene()


finite = st.floats(allow_nan=True, allow_infinity=True)
scene_params = st.fixed_dictionaries(
    {
        "R": st.one_of(finite, st.just(0.015)),
        "h": st.one_of(finite, st.just(0.23e-3)),
        "theta": st.one_of(finite, st.just(0.5)),
        "E": st.one_of(finite, st.just(1e6)),
        "nu": st.one_of(finite, st.just(0.5)),
        "s_c": st.one_of(finite, st.just(0.0)),
        "Rc": st.one_of(finite, st.just(0.0125)),
        "mu": st.one_of(finite, st.just(1.0)),
        "rho": st.one_of(finite, st.just(970.0)),
        "Umax": st.one_of(finite, st.just(1e-3)),
        "Ri": st.one_of(st.none(), finite),
        "L": st.one_of(finite, st.just(0.1)),
    }
)
PARAMS = (
    "R",
    "h",
    "h/R",
    "theta",
    "E",
    "nu",
    "s_c",
    "Rc",
    "mu",
    "rho",
    "Umax",
    "Ri",
    "length",
    "gap",
    "delta",
    "xi",
    "cauchy",
    "Re",
)


@settings(max_examples=int(os.environ.get("SKFSI_HYPOTHESIS_EXAMPLES", "300")), deadline=None)
@given(scene_params)
def test_random_scenes_fail_cleanly(p):
    """Random scenes either build or raise ValueError naming a parameter; nothing else."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SkfsiWarning)
        try:
            sc = _scene(**p)
        except ValueError as exc:
            assert str(exc).split(" ")[0] in PARAMS, str(exc)
            return
    # A scene that builds satisfies every rule.
    assert 0 < sc.shell.h < sc.shell.R and 0 < sc.shell.theta < math.pi
    assert -1 < sc.shell.nu <= 0.5 and 0 <= sc.shell.s_c < sc.shell.theta
    assert 0 < sc.delta < 1 and sc.fluid.mu > 0 and sc.flow.Umax > 0
    assert sc.xi is None or 0 < sc.xi < 1
    assert math.isfinite(sc.cauchy) and math.isfinite(sc.reynolds)


def test_bistability_warning_uses_the_measured_threshold():
    from skfsi.scene import bistability_threshold

    assert bistability_threshold(0.5) == pytest.approx(3.31)
    assert bistability_threshold(0.3) == pytest.approx(3.01)
    h_over_R = 0.01
    with pytest.warns(SkfsiWarning, match="not bistable"):
        _scene(R=0.015, h=0.015 * h_over_R, theta=3.2 * math.sqrt(h_over_R))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SkfsiWarning)
        _scene(R=0.015, h=0.015 * h_over_R, theta=3.2 * math.sqrt(h_over_R), nu=0.3)


def test_measured_threshold_matches_the_shell_model():
    """The constant is what the shell model gives (bisection to 1e-3)."""
    from skfsi.shell import CapModel, is_bistable

    hr = 0.01
    assert is_bistable(CapModel(theta=3.33 * math.sqrt(hr), h_over_R=hr, elements=48))[0]
    assert not is_bistable(CapModel(theta=3.29 * math.sqrt(hr), h_over_R=hr, elements=48))[0]


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (
            lambda: Channel.from_lab(1e300),
            "Rc = 1e+300 mm is outside the allowed range [1e-30, 1e+30] mm",
        ),
        (lambda: Channel(Rc=1e-31), "Rc = 1e-31 m is outside the allowed range [1e-30, 1e+30] m"),
        (lambda: Shell.from_lab(1e300, 0.23, 30, 1.1), "R = 1e+300 mm is outside"),
        (lambda: Shell.from_lab(15, 0.23, 30, 1e300), "E = 1e+300 MPa is outside"),
        (lambda: Fluid(mu=1e300), "mu = 1e+300 Pa s is outside"),
        (lambda: Flow.from_lab(1e300, Channel.from_lab(10)), "Q = 1e+300 mL/min is outside"),
    ],
)
def test_magnitudes_are_refused_before_the_arithmetic(factory, message):
    """Extreme values are refused by name, in the caller's unit, not by an OverflowError."""
    with pytest.raises(ValueError) as info:
        factory()
    assert str(info.value).startswith(message)


def test_closed_bounds_accept_round_off_and_messages_tell_values_apart():
    from skfsi.checks import in_range
    from skfsi.limits import H_OVER_R_MIN

    # h/R computed from R/h = 1e5 misses 1e-5 by round-off only: accepted, returned as 1e-5
    assert in_range("h/R", (15 / 1e5) / 15 * (1 - 1e-15), H_OVER_R_MIN, 0.2, lo_open=False) == (
        H_OVER_R_MIN
    )
    # a value truly outside never prints like the bound it misses
    with pytest.raises(
        ValueError, match=r"^h/R = 9\.9999999e-06 is outside the allowed range \[1e-05"
    ):
        in_range("h/R", 0.99999999e-5, H_OVER_R_MIN, 0.2, lo_open=False, hi_open=False)


def test_inner_tube_lip_default_and_range():
    """The default lip closes the tube with the mirrored cap; a lip inside the shell, a
    tube wider than the cap and a gap too close are refused by name (issue 14)."""
    s = fig1c_scene()
    sh, ch = s.shell, s.channel
    depth = sh.R * (1 - math.cos(sh.theta))

    def scene(xi, gap=None):
        return Scene(sh, ch, s.fluid, s.flow, InnerTube.from_xi(xi, ch, 0.125, gap))

    assert scene(0.6).gap == pytest.approx(2 * depth, rel=1e-12)  # xi = delta: the rim's mirror
    assert scene(0.6).lip_x == pytest.approx(depth, rel=1e-12)
    # xi < delta: where the mirrored cap has radius Ri
    s_i = math.asin(0.5 * ch.Rc / sh.R)
    assert scene(0.5).lip_x == pytest.approx(sh.R * (1 - math.cos(s_i)), rel=1e-12)
    assert scene(0.6, gap=0.04).lip_x == pytest.approx(0.04 - depth, rel=1e-12)
    # one range for xi in every command (issue 22): the valve models' and at most delta
    with pytest.raises(
        ValueError, match=r"^xi = 0.7 is outside the allowed range \[0.1, min\(0.95, delta = 0.6\)"
    ):
        scene(0.7)
    with pytest.raises(ValueError, match=r"^gap = 1e-05 m is outside the allowed range"):
        scene(0.6, gap=1e-5)
    # xi < delta: the face at r = Ri lies downstream of the rim; the lip must clear it
    face = sh.R * (math.cos(s_i) - math.cos(sh.theta))
    with pytest.raises(ValueError, match="downstream of the cap's face"):
        scene(0.5, gap=face)
    assert scene(0.5, gap=face + 0.02 * ch.Rc).gap == pytest.approx(face + 0.02 * ch.Rc)
