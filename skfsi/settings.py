"""The numerical settings: one table, from which the flags, the sweep's keys and checks come.

A :class:`Setting` is a numerical choice that is not part of the scene: the shell's
``elements``, the coupling's ``acceleration``, ``omega`` and ``tol``, the flow mesh's
``flow_size`` and ``h_rim``, the drag's ``rtol``, the harmonic check's ``modes``. Each
is declared once in :data:`SETTINGS`, with its default, unit, allowed range, meaning and
the model levels whose result depends on it; from it come

* its command-line flag and help (:func:`skfsi.cli.flags.setting_argument`; the same
  text in every command that takes it);
* its check, in the user's units, with the range and why (:meth:`Setting.check`);
* the settings a sweep's case depends on, and so its key
  (:func:`skfsi.sweep.grid.settings_for_level`, :meth:`Setting.keyed`), and the
  coupling options a sweep's worker rebuilds from them
  (:func:`skfsi.coupling.options_from_settings`).

Adding a setting is one :class:`Setting` here and its use in the model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .checks import in_range, integer
from .limits import (
    ACCELERATION,
    ACCELERATIONS,
    COUPLING_TOL,
    COUPLING_TOL_MAX,
    FLOW_SIZE_RANGE,
    H_RIM_MAX,
    H_RIM_MIN,
    HARMONIC_MODES,
    HARMONIC_MODES_MAX,
    OMEGA_RANGE,
    SHELL_ELEMENTS_MAX,
)

__all__ = ["Setting", "SETTINGS", "setting", "check_settings"]

#: The fewest shell elements (:data:`skfsi.shell.model.MIN_ELEMENTS`).
ELEMENTS_MIN = 4


@dataclass(frozen=True)
class Setting:
    """One numerical setting.

    Attributes
    ----------
    name : str
        Its Python name and sweep key (``flow_size``); the flag is ``--flow-size``.
    doc : str
        What it sets, as the help says it.
    default : object
        The value when not given (None: the model chooses, said by ``default_doc``).
    default_doc : str
        How the help says the default (empty: the value).
    kind : type
        ``float``, ``int`` or ``str``.
    lo, hi : float or None
        The allowed range (None: unbounded on that side; ``choices`` for a ``str``).
    lo_open, hi_open : bool
    choices : tuple of str
    why : str
        Why the range is what it is, said with the error.
    levels : tuple of int
        The model levels whose result depends on it (a sweep keys a case on these).
    keyed_if_set : bool
        In a case's key only when given (a setting added after records existed: their
        keys stay valid).
    """

    name: str
    doc: str
    default: Any = None
    default_doc: str = ""
    kind: type = float
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple[str, ...] = ()
    why: str = ""
    levels: tuple[int, ...] = ()
    keyed_if_set: bool = False

    @property
    def flag(self) -> str:
        return "--" + self.name.replace("_", "-")

    @property
    def range_text(self) -> str:
        """``[lo, hi]``, ``(0, 0.1)``, or the choices."""
        if self.choices:
            return "{" + ", ".join(self.choices) + "}"
        a = "(" if self.lo_open else "["
        b = ")" if self.hi_open else "]"
        return f"{a}{self.lo:g}, {self.hi:g}{b}"

    def help(self, note: str = "") -> str:
        """The flag's help: meaning, range, ``note``, default."""
        default = self.default_doc or f"{self.default:g}"
        rng = "" if self.choices else f", in {self.range_text}"
        return f"{self.doc}{rng}{note} (default {default})"

    def check(self, value: Any) -> Any:
        """``value`` checked against the range (None stays None: not given)."""
        if value is None:
            return None
        if self.choices:
            if value not in self.choices:
                raise ValueError(
                    f"{self.name} = {value!r} is not one of {', '.join(self.choices)}"
                )
            return value
        if self.kind is int:
            return integer(self.name, value, int(self.lo), int(self.hi), why=self.why)
        return in_range(
            self.name, value, self.lo, self.hi, lo_open=self.lo_open, hi_open=self.hi_open,
            why=self.why,
        )  # fmt: skip

    def keyed(self, level: int, value: Any) -> bool:
        """Whether a case of ``level`` depends on this setting (and so its key)."""
        return level in self.levels and not (self.keyed_if_set and value is None)

    def key_value(self, value: Any) -> Any:
        """``value`` as a case's key holds it: the default where None, floats as floats."""
        value = self.default if value is None else value
        return float(value) if self.kind is float and value is not None else value


#: The numerical settings, by name.
SETTINGS: dict[str, Setting] = {
    s.name: s
    for s in (
        Setting(
            "elements",
            "shell elements along the meridian",
            default_doc="5 per bending length sqrt(h R) and at least 32, which gives dp_s "
            "to ~1e-5: skfsi.shell.default_elements",
            kind=int,
            lo=ELEMENTS_MIN,
            hi=SHELL_ELEMENTS_MAX,
            why="the path's cost grows steeply with the elements "
            "(skfsi.limits.SHELL_ELEMENTS_MAX: 400 take ~4 s, 800 ~1 min)",
            levels=(1, 2, 3),
        ),
        Setting(
            "acceleration",
            "relaxation of the coupling's fixed point",
            default=ACCELERATION,
            default_doc=ACCELERATION,
            kind=str,
            choices=ACCELERATIONS,
            levels=(2, 3),
        ),
        Setting(
            "tol",
            "coupling tolerance: change of the interface traction per pass, relative",
            default=COUPLING_TOL,
            lo=0.0,
            hi=COUPLING_TOL_MAX,
            lo_open=True,
            hi_open=True,
            levels=(2, 3),
        ),
        Setting(
            "omega",
            "relaxation factor: constant's fixed factor, aitken's and iqn-ils's first",
            default_doc="1: a plain first pass; constant 1 is unrelaxed staggering",
            lo=OMEGA_RANGE[0],
            hi=OMEGA_RANGE[1],
            lo_open=True,
            hi_open=True,
            why="skfsi.limits.OMEGA_RANGE",
            levels=(2, 3),
            keyed_if_set=True,
        ),
        Setting(
            "flow_size",
            "size factor of the graded flow mesh: all elements scale with it, halve it to "
            "refine",
            default_doc="1: the drag to ~1e-4; dofs ~ size^-2",
            lo=FLOW_SIZE_RANGE[0],
            hi=FLOW_SIZE_RANGE[1],
            why="skfsi.limits.FLOW_SIZE_RANGE",
            levels=(2, 3),
            keyed_if_set=True,
        ),
        Setting(
            "h_rim",
            "element size at the rim / Rc of the structured flow mesh",
            default_doc="skfsi.mesh.MeshSpec: 5e-4",
            lo=H_RIM_MIN,
            hi=H_RIM_MAX,
            why="below, the thin rows at the rim stall the convergence; above, the rim is "
            "coarser than the mesh (skfsi.limits.H_RIM_MIN/MAX)",
        ),
        Setting(
            "rtol",
            "target relative error of Gamma on the graded meshes: the mesh is refined until "
            "the estimate is below it",
            default=1e-3,
            lo=1e-5,
            hi=0.1,
        ),
        Setting(
            "modes",
            "the highest wave number n of the harmonic check",
            default=HARMONIC_MODES,
            kind=int,
            lo=1,
            hi=HARMONIC_MODES_MAX,
            why="the harmonic check scans wave numbers 1 to modes and on while the "
            "eigenvalue at the fold falls; skfsi.limits.HARMONIC_MODES_MAX: beyond it the "
            "default meridian mesh no longer resolves the waves",
        ),
    )
}


def setting(name: str) -> Setting:
    """The setting ``name`` of :data:`SETTINGS` (a ``KeyError`` names the known ones)."""
    try:
        return SETTINGS[name]
    except KeyError:
        raise KeyError(f"no setting {name!r}; the settings are {', '.join(SETTINGS)}") from None


def check_settings(values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` (``{name: value}``, None: not given) each checked by its setting."""
    return {k: setting(k).check(v) for k, v in values.items()}
