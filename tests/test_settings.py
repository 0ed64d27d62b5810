"""The numerical settings table (skfsi.settings): one declaration per setting, from which
the flags of every command, a sweep's keys and the worker's coupling options come."""

from __future__ import annotations

import pytest

from skfsi import limits
from skfsi.cli import build_parser
from skfsi.coupling.options import options_from_settings
from skfsi.settings import SETTINGS, setting
from skfsi.sweep.grid import settings_for_level


def _helps(flag: str) -> dict[str, str]:
    """``{command: help}`` of ``flag`` in every command that takes it."""
    parser = build_parser()
    (sub,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    out = {}
    for name, p in sub.choices.items():
        for a in p._actions:
            if flag in a.option_strings:
                out[name] = a.help
    return out


@pytest.mark.parametrize("name", ["elements", "acceleration", "omega", "tol", "flow_size"])
def test_a_setting_s_flag_reads_the_same_in_every_command(name):
    """Once `shell --elements` and `sweep --elements` said different things (the range in
    one only); every command now takes the table's text."""
    s = setting(name)
    helps = _helps(s.flag)
    assert len(helps) >= 2, helps
    assert set(helps.values()) == {s.help().replace("%", "%%")}, helps
    if not s.choices:
        assert s.range_text in s.help()


def test_the_sweep_keys_settings_as_before():
    """The keys of existing sweep records stay valid: the same settings per level."""
    given = {"elements": None, "acceleration": "iqn-ils", "tol": 1e-4}
    assert settings_for_level(0, given) == {}
    assert settings_for_level(1, given) == {"elements": None}
    assert settings_for_level(3, given) == given
    both = {**given, "elements": 40, "omega": 0.5, "flow_size": 1}
    assert settings_for_level(2, both) == {**both, "flow_size": 1.0}
    assert type(settings_for_level(2, both)["flow_size"]) is float


def test_the_worker_and_the_command_line_build_the_same_options():
    opts = options_from_settings({"tol": 1e-5, "flow_size": 0.7, "omega": 0.4})
    assert (opts.acceleration, opts.tol, opts.omega) == (limits.ACCELERATION, 1e-5, 0.4)
    assert opts.mesh.size == 0.7
    assert options_from_settings({}).mesh is None
    args = build_parser().parse_args(["loop", "--xi", "0.6", "--tol", "1e-5", "--omega", "0.4",
                                      "--flow-size", "0.7"])  # fmt: skip
    from skfsi.cli.flags import coupling_options

    assert coupling_options(args) == opts


@pytest.mark.parametrize(
    "name, value, text",
    [
        ("flow_size", 3.0, "flow_size = 3 is outside the allowed range [0.2, 2]"),
        ("tol", 0.5, "tol = 0.5 is outside the allowed range (0, 0.1)"),
        ("elements", 2, "elements = 2 is outside the allowed range [4, 400]"),
        ("acceleration", "newton", "acceleration = 'newton' is not one of"),
    ],
)
def test_a_bad_setting_is_refused_by_name_with_its_range(name, value, text):
    with pytest.raises(ValueError) as e:
        options_from_settings({name: value}) if name != "elements" else setting(name).check(value)
    assert str(e.value).startswith(text)


def test_every_setting_has_a_default_or_says_it():
    for s in SETTINGS.values():
        assert s.default is not None or s.default_doc, s.name
        assert s.flag == "--" + s.name.replace("_", "-")


@pytest.mark.parametrize(
    "argv, model",
    [
        (["drag", "--delta", "0.97"], "the flow models (levels 1-3)"),
        (["snap", "--level", "1", "--delta", "0.97"], "the flow models (levels 1-3)"),
        (["theory", "--delta", "0.995"], "the closed form (level 0)"),
        (["valve", "--xi", "0.05"], "the valve models"),
    ],
)
def test_a_range_error_names_the_model_whose_range_binds(capsys, argv, model):
    from skfsi.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"the range of {model}:" in err, err
