"""The flags several commands share: the scene's from :data:`skfsi.schema.COLUMNS` and the
numerical settings' from :data:`skfsi.settings.SETTINGS` (the one place each is
declared: the coupling's, ``--elements``, ``--modes``, ``--rtol``, the flow mesh's
``--h-rim``), the cap's opening and the valve's seat.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass

from .. import limits, schema
from ..checks import in_range
from ..hierarchy import delta_check
from ..scene import Scene, resolve_lab
from ..settings import setting
from .output import _warn


def setting_argument(p, name: str, note: str = "", **kw) -> None:
    """The flag of the numerical setting ``name`` (:data:`skfsi.settings.SETTINGS`): its
    type, default, choices and help from the table, ``note`` appended to the meaning;
    ``kw`` go to ``add_argument`` (``nargs``, ``const``)."""
    s = setting(name)
    args = dict(type=s.kind, default=s.default, metavar=name, help=s.help(note).replace("%", "%%"))
    if s.choices:
        args.update(choices=s.choices, metavar=None)
    p.add_argument(s.flag, **{**args, **kw})


def coupling_arguments(p) -> None:
    """The two-way coupling's flags (levels 2 and 3): ``--acceleration``, ``--omega``,
    ``--tol`` and the flow mesh's ``--flow-size``."""
    for name in ("acceleration", "omega", "tol", "flow_size"):
        setting_argument(p, name)


def coupling_options(args: argparse.Namespace):
    """The :class:`~skfsi.coupling.CouplingOptions` of :func:`coupling_arguments`' flags
    (:func:`skfsi.coupling.options.options_from_settings`, as a sweep's worker)."""
    from ..coupling.options import options_from_settings

    names = ("acceleration", "omega", "tol", "flow_size")
    return options_from_settings({k: getattr(args, k) for k in names})


def modes_argument(p, what: str) -> None:
    """``--modes N``: the harmonic bifurcation check (:mod:`skfsi.shell.harmonic`)."""
    s = setting("modes")
    setting_argument(
        p,
        "modes",
        nargs="?",
        const=s.default,
        default=None,
        help=f"also check {what} for harmonic bifurcation: wave numbers n = 1 to N (and on "
        f"while the eigenvalue at the fold still falls), in {s.range_text} "
        f"(skfsi.limits.HARMONIC_MODES_MAX); --modes alone: N = {s.default}; default: no "
        "check",
    )


def _modes(args: argparse.Namespace) -> int | None:
    """``--modes`` checked (None: not given)."""
    return setting("modes").check(args.modes)


_SCENES = object()  # scene_help's default: the scene's own


def _default_text(c: schema.Field | schema.Derived, default: float | str | None) -> str:
    if isinstance(default, str):
        return default
    if default is None:
        return c.default_text if c.default is None and c.default_text else "none"
    return f"{default:g}"


def scene_help(
    c: schema.Field | schema.Derived,
    default: float | str | None | object = _SCENES,
    note: str = "",
    rng: str | None = None,
    alone: str | None = None,
) -> str:
    """The help of a scene flag: what it is, its lab unit, range and default.

    A command whose default differs from the scene's gives it as ``default`` (a number,
    or a text such as ``"none: the flat disk"``); the help then says both, ``(60 here;
    the scene's 30)``. ``note`` adds what the command makes of the flag; ``rng`` states
    the command's own range where it is narrower than the scene's; ``alone``: the
    alternative flag (``Rc-mm`` of ``delta``) that the command does not take.
    """
    unit = f", {c.lab_unit}" if c.lab_unit else ""
    doc = c.doc if alone is None else c.doc.replace(f" (instead of --{alone})", "")
    if rng is None:
        rng = c.scene_range
        if not rng and not c.is_magnitude:
            lo = c.lo if isinstance(c.lo, str) else f"{c.lo / c.factor:g}"
            hi = c.hi if isinstance(c.hi, str) else f"{c.hi / c.factor:g}"
            rng = f"{'(' if c.lo_open else '['}{lo}, {hi}{')' if c.hi_open else ']'}"
    rng = f", in {rng}" if rng else ""
    needs = f"; needs --{schema.field(c.needs).flag}" if c.needs else ""
    note = f"; {note}" if note else ""
    scene = _default_text(c, c.default)
    if default is _SCENES:
        return f"{doc}{unit}{rng}{needs}{note} ({scene})"
    if isinstance(c, schema.Derived) and c.default is None and c.name != "xi":
        # the scene's value of a quantity given instead of a field: from its defaults
        fields = schema.FIELDS
        defaults = {f.name: None if f.default is None else f.to_si(f.default) for f in fields}
        scene = f"{c.to_lab(c.value(defaults)):.4g}"
    here = _default_text(c, default)
    if here == scene:
        return f"{doc}{unit}{rng}{needs}{note} ({here})"
    return f"{doc}{unit}{rng}{needs}{note} (here {here}; the scene's {scene})"


@dataclass(frozen=True)
class SceneFlags:
    """The scene flags a command takes (:func:`add_scene_arguments`), kept on its parser.

    Attributes
    ----------
    flags : tuple of str
        The columns of :data:`skfsi.schema.COLUMNS` it declares, without dashes.
    defaults : tuple of (str, float or None)
        The command's own defaults where they differ from the scene's (``shell``'s
        ``theta-deg`` 60); applied unless the flag or an alternative to it
        (:func:`skfsi.schema.alternatives`: ``R-over-h`` for ``h-mm``) is given.
    refused : tuple of (str, str)
        Scene columns the command does not take, and why (said when one is given).
    """

    flags: tuple[str, ...] = ()
    defaults: tuple[tuple[str, float | None], ...] = ()
    refused: tuple[tuple[str, str], ...] = ()


def add_scene_arguments(
    p: argparse.ArgumentParser,
    flags: Sequence[str] | None = None,
    *,
    defaults: dict[str, float | str | None] | None = None,
    notes: dict[str, str] | None = None,
    ranges: dict[str, str] | None = None,
    refused: dict[str, str] | None = None,
    title: str = "scene (defaults: the paper's Fig. 1c experiment)",
) -> None:
    """The scene flags, in lab units, from :data:`skfsi.schema.COLUMNS`: the one place
    where a command declares them (``--R-mm``, ``--theta-deg``, ``--delta``, ...).

    ``flags``: the columns the command takes (default all, less ``refused``), in the
    schema's order. ``defaults``: the command's own default of a column where it differs
    from the scene's (a number, or None with a text in ``notes``: "none: the flat
    disk"); the help says both. ``notes``: what the command makes of a flag, appended to
    the schema's meaning; ``ranges``: its own allowed range where narrower than the
    scene's (checked by the command). Called more than once on a parser, the groups add
    up. The parsed value of a flag not given is None, so that a derived input
    (``--delta``) can tell whether the field it solves (``--Rc-mm``) was given too;
    :func:`scene_lab` applies the defaults.
    """
    defaults, notes, ranges, refused = defaults or {}, notes or {}, ranges or {}, refused or {}
    wanted = [c.flag for c in schema.COLUMNS] if flags is None else list(flags)
    wanted = [f for f in wanted if f not in refused]
    unknown = set(wanted) | set(defaults) | set(notes) | set(ranges) | set(refused)
    unknown -= {c.flag for c in schema.COLUMNS}
    assert not unknown, unknown  # a programming error: the schema has no such column
    g = p.add_argument_group(title)
    declared = set(wanted) | set((p.get_default("scene_") or SceneFlags()).flags)
    for c in schema.COLUMNS:
        if c.flag not in wanted:
            continue
        other = [a for a in schema.alternatives(c.flag)[1:] if a not in declared]
        kw = dict(note=notes.get(c.flag, ""), rng=ranges.get(c.flag), alone=next(iter(other), None))
        if c.flag in defaults:
            text = scene_help(c, defaults[c.flag], **kw)
        else:
            text = scene_help(c, **kw)
        g.add_argument(f"--{c.flag}", type=float, default=None, metavar=c.symbol, help=text)
    old = p.get_default("scene_") or SceneFlags()
    own = tuple((k, v) for k, v in defaults.items() if not isinstance(v, str))
    p.set_defaults(
        scene_=SceneFlags(
            old.flags + tuple(c.flag for c in schema.COLUMNS if c.flag in wanted),
            old.defaults + own,
            old.refused + tuple(refused.items()),
        )
    )


def _dest(flag: str) -> str:
    return flag.replace("-", "_")


def scene_values(args: argparse.Namespace) -> dict[str, float | None]:
    """The command's scene columns as given, its own defaults filled in where neither the
    column nor an alternative to it is given (None: not given)."""
    spec: SceneFlags = args.scene_
    values = {f: getattr(args, _dest(f)) for f in spec.flags}
    for flag, default in spec.defaults:
        if default is not None and all(values.get(a) is None for a in schema.alternatives(flag)):
            values[flag] = default
    return values


def scene_lab(args: argparse.Namespace) -> tuple[dict[str, float | None], set[str]]:
    """``(lab, given)`` of the command's scene flags (:func:`skfsi.schema.lab_inputs`):
    every column's checked lab value, the command's defaults, then the scene's."""
    return schema.lab_inputs(scene_values(args))


def scene_inputs(
    args: argparse.Namespace, levels: Sequence[int] = (1,)
) -> tuple[dict[str, float | None], Scene]:
    """``(lab, scene)`` of the scene flags (:func:`skfsi.scene.resolve_lab`), its
    confinement checked against the range of the model ``levels`` it is for: the flow
    models' (0, 0.95] for levels 1-3, the closed form's (0, 0.99] for level 0 alone."""
    return resolve_lab(scene_values(args), delta_check(levels))


def scene_from_arguments(args: argparse.Namespace, levels: Sequence[int] = (1,)) -> Scene:
    """The scene of the flags of :func:`add_scene_arguments` (:func:`scene_inputs`)."""
    return scene_inputs(args, levels)[1]


def _h_rim_argument(p: argparse.ArgumentParser) -> None:
    lo, hi = limits.H_RIM_CONVERGED
    setting_argument(p, "h_rim", f"; Gamma converges to 0.1 % for [{lo:g}, {hi:g}]")


def _mesh_spec(args: argparse.Namespace):
    """The flow mesh of ``--h-rim`` (default: skfsi.mesh.MeshSpec())."""
    from ..mesh import MeshSpec

    if args.h_rim is None:
        return MeshSpec()
    h = setting("h_rim").check(args.h_rim)
    lo, hi = limits.H_RIM_CONVERGED
    if not lo <= h <= hi:
        _warn(
            f"h_rim = {h:.3g} is outside [{lo:g}, {hi:g}], where the mesher converges: "
            "Gamma is off by more than 0.1 % (delta = 0.6 disk: +0.5 % at 1e-5, -1 % at "
            "1e-2, -7 % at 0.08; skfsi.limits.H_RIM_CONVERGED)"
        )
    return MeshSpec(h_rim=h)


def _cap_theta(theta_deg: float | None) -> float | None:
    """The cap opening flag, checked in degrees, in radians (None: the disk)."""
    if theta_deg is None:
        return None
    deg = in_range(
        "theta",
        theta_deg,
        0.0,
        90.0,
        hi_open=False,
        unit=" deg",
        why="the flow mesh needs r to grow along the meridian",
    )
    return math.radians(deg)


#: The cap opening of ``skfsi drag`` and ``skfsi valve``: the flow mesh needs r to grow
#: along the meridian.
_CAP_RANGE = "(0, 90]"


def seat_arguments(p) -> None:
    """The valve's seat: the contact model and the lip's wall (``loop``, ``design``)."""
    p.add_argument(
        "--contact",
        choices=("face", "mid-surface"),
        default="face",
        help="the shell's contact with the lip: 'face' (the default: the mid-surface "
        "offset by h/2 towards the lip) or 'mid-surface'",
    )
    p.add_argument(
        "--lip-mm",
        type=float,
        default=0.0,
        metavar="lip",
        help="the lip's wall thickness, mm, centred on Ri, its edge a full round of radius "
        "lip/2 (contact only: the flow's tube stays zero-thickness); in [0, Ri) (0: sharp)",
    )
