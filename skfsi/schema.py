r"""The scene's schema: one table of its inputs, from which the rest is derived.

A scene has thirteen SI fields (:data:`FIELDS`): the shell's ``R``, ``h``, ``theta``,
``E``, ``nu``, ``s_c``, the channel's ``Rc``, the fluid's ``mu``, ``rho``, the flow's
``Umax`` and the optional inner tube's ``Ri``, ``length``, ``gap``. Each :class:`Field`
says its symbol, SI unit, lab unit and factor, allowed range and meaning. A few more
quantities (:data:`DERIVED`) are functions of the fields that a user may give instead
of one of them: the confinement ``delta = R sin(theta) / Rc`` (which then solves
``Rc``), the slenderness ``R/h`` (solves ``h``), the flow rate ``Q`` (solves ``Umax``),
the inner tube's ``xi = Ri / Rc`` (solves ``Ri``).

From this table come

* the checks of the scene's dataclasses (:func:`check`, in SI) and of lab-unit input
  (the same function with ``lab=True``: the message is in the user's units);
* the scene flags of ``skfsi theory`` / ``skfsi snap`` (:data:`COLUMNS`: ``--R-mm``,
  ``--delta``, ...; ``cli.add_scene_arguments``) and the columns of a sweep's grid
  (the same names without the dashes);
* the JSON keys of a scene: :meth:`skfsi.Scene.to_si` (the fields' names, the
  ``scene`` of a sweep record, hashed into its key) and the lab inputs (the columns'
  names, the ``inputs`` of a sweep record).

Results use the same idea (:mod:`skfsi.result`): a result dataclass declares its
outputs, key, unit and meaning, on its fields, and its ``as_dict``, a command's
``--help`` epilog and its text report are generated from them.

Adding a scene field is one :class:`Field` here and its attribute in its dataclass in
:mod:`skfsi.scene` (two files), then its use in the models; the flag and its help, the
grid column, the checks in SI and lab units, :meth:`~skfsi.Scene.to_si` /
:meth:`~skfsi.Scene.from_si`, a sweep record's ``scene`` and ``inputs`` and its table's
columns follow. A field with a default of None (``optional``) enters a case's key only
when it is set, so the sweeps' existing records keep their keys; any other new field
changes every key (every case is computed anew, as for a new version).

Units: ``factor`` converts lab to SI, ``SI = lab * factor`` (``mm``: 1e-3; ``deg``:
pi/180, the same float product as ``math.radians``). A range is given in SI; in lab
units it is divided by the factor (``theta`` in (0, pi) rad is (0, 180) deg).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .checks import in_range, magnitude, real
from .limits import (
    GAP_MIN,
    H_OVER_R_MAX,
    H_OVER_R_MIN,
    L_VALVE_MAX,
    L_VALVE_MIN,
    VALVE_GAP_MAX,
    VALVE_XI,
)
from .scales import ML_PER_MIN, MM, MPA, poiseuille_Q, poiseuille_umax

__all__ = [
    "Field",
    "Derived",
    "FIELDS",
    "DERIVED",
    "COLUMNS",
    "SI_NAMES",
    "PARTS",
    "DEG",
    "field",
    "column",
    "column_name",
    "check",
    "lab_inputs",
    "alternatives",
    "si_from_lab",
    "lab_from_si",
    "lab_unit",
]

#: One degree, rad (``x * DEG`` is ``math.radians(x)`` to the last bit).
DEG = math.pi / 180.0

#: The parts of a scene, in the order of :data:`FIELDS` (the scene's dataclasses).
PARTS = ("shell", "channel", "fluid", "flow", "inner_tube")


@dataclass(frozen=True)
class Field:
    """One SI input of a scene: an attribute of one of the scene's dataclasses.

    Attributes
    ----------
    name : str
        The attribute, the key of :meth:`~skfsi.Scene.to_si` and of a sweep record's
        ``scene``.
    part : str
        The dataclass holding it, one of :data:`PARTS`.
    symbol : str
        Its name in lab-unit error messages and the flag's metavar (the paper's symbol;
        SI messages name the attribute, which differs only for ``length``, ``L``).
    unit : str
        SI unit ("" for a dimensionless field).
    doc : str
        What it is, in a few words (the flag's help).
    lab_unit, factor : str, float
        The lab unit and ``SI = lab * factor``.
    flag : str or None
        The command-line flag without its dashes, which is also the grid column and the
        key in a sweep record's ``inputs``; None if it is given through a
        :class:`Derived` quantity (``Umax`` through ``Q``, ``Ri`` through ``xi``).
    default : float or None
        Default in lab units (the paper's Fig. 1c experiment); None: unset.
    lo, hi : float or str
        Allowed range in SI (``lo = 0, hi = inf`` open: a magnitude, also bounded by
        :data:`skfsi.limits.MAGNITUDE_MIN`/``MAX``); a string names another field whose
        value is the bound (``s_c < theta``).
    lo_open, hi_open : bool
    hi_text : str or None
        The upper bound as printed in SI (``"pi"``).
    optional : bool
        Whether None is a value of the dataclass's attribute (the inner tube's ``gap``:
        its default). A scene without an inner tube has None for all three of its fields.
    scene_range : str
        The allowed range in lab units, as help and errors print it, where it depends on
        other fields (the inner tube's length is in [2.5, 100] Rc); "" if it does not.
        Such a lab input is checked by the scene (:func:`skfsi.scene.resolve_lab`) with
        the other fields known, only for being a finite number here: an error then
        states one range whatever the value (``--L-mm 0`` and ``--L-mm 1e9`` alike).
    """

    name: str
    part: str
    symbol: str
    unit: str
    doc: str
    lab_unit: str
    factor: float = 1.0
    flag: str | None = None
    default: float | None = None
    lo: float | str = 0.0
    hi: float | str = math.inf
    lo_open: bool = True
    hi_open: bool = True
    hi_text: str | None = None
    why: str = ""
    optional: bool = False
    needs: str = ""
    default_text: str | None = None
    scene_range: str = ""

    @property
    def is_magnitude(self) -> bool:
        return self.lo == 0.0 and self.hi == math.inf and self.lo_open

    def to_si(self, lab: float) -> float:
        return lab * self.factor

    def to_lab(self, si: float) -> float:
        return si / self.factor


@dataclass(frozen=True)
class Derived:
    """A function of the fields that a user may give instead of the field it solves.

    Attributes
    ----------
    name, symbol, unit, doc, lab_unit, factor, flag, default, lo, hi, lo_open, hi_open, why
        As :class:`Field` (``name`` is the key in results, e.g. ``delta``).
    solves : str
        The field it determines (``delta`` solves ``Rc``).
    value : callable
        ``value(si) -> float or None``: the quantity from the SI fields.
    solve : callable
        ``solve(x, si) -> float``: the SI value of ``solves`` for the quantity ``x`` (SI)
        and the other fields.
    """

    name: str
    symbol: str
    unit: str
    doc: str
    lab_unit: str
    factor: float
    flag: str
    solves: str
    value: Callable[[Mapping[str, float | None]], float | None]
    solve: Callable[[float, Mapping[str, float | None]], float]
    default: float | None = None
    lo: float | str = 0.0
    hi: float | str = math.inf
    lo_open: bool = True
    hi_open: bool = True
    hi_text: str | None = None
    why: str = ""
    optional: bool = True
    needs: str = ""
    default_text: str | None = None
    scene_range: str = ""

    is_magnitude = Field.is_magnitude
    to_si = Field.to_si
    to_lab = Field.to_lab


_MAGNITUDES = "beyond the magnitudes whose products double precision holds (skfsi.limits)"

#: The scene's SI fields, in the order of a sweep record's ``scene`` (and of its key).
FIELDS: tuple[Field, ...] = (
    Field("R", "shell", "R", "m", "shell radius", "mm", MM, "R-mm", 15.0),
    Field("h", "shell", "h", "m", "shell thickness", "mm", MM, "h-mm", 0.23),
    Field(
        "theta", "shell", "theta", "rad", "opening half-angle", "deg", DEG, "theta-deg", 30.0,
        hi=math.pi, hi_text="pi",
    ),
    Field("E", "shell", "E", "Pa", "Young's modulus", "MPa", MPA, "E-MPa", 1.1),
    Field("nu", "shell", "nu", "", "Poisson ratio", "", 1.0, "nu", 0.5, lo=-1.0, hi=0.5,
          hi_open=False),
    Field(
        "s_c", "shell", "s_c", "rad", "colatitude of the rod-clamped pole region", "deg", DEG,
        "sc-deg", 0.0, hi="theta", lo_open=False,
    ),
    Field("Rc", "channel", "Rc", "m", "tube radius", "mm", MM, "Rc-mm", 12.5),
    Field("mu", "fluid", "mu", "Pa s", "viscosity", "Pa s", 1.0, "mu", 1.0),
    Field("rho", "fluid", "rho", "kg/m^3", "density", "kg/m^3", 1.0, "rho", 970.0),
    Field("Umax", "flow", "Umax", "m/s", "centreline speed of the Poiseuille inflow", "m/s"),
    Field("Ri", "inner_tube", "Ri", "m", "inner tube radius", "mm", MM),
    Field(
        "length", "inner_tube", "L", "m", "inner tube length, from its lip to the outlet",
        "mm", MM, "L-mm", needs="xi", default_text="10 Rc",
        scene_range=f"[{L_VALVE_MIN:g}, {L_VALVE_MAX:g}] Rc",
    ),
    Field(
        "gap", "inner_tube", "gap", "m",
        "axial distance from the undeformed rim to the inner tube's lip", "mm", MM, "gap-mm",
        optional=True, needs="xi", default_text="the inverted cap just closes the tube",
        scene_range=f"(face + {GAP_MIN:g} Rc, {VALVE_GAP_MAX:g} Rc], face: the cap's axial "
        "depth between r = Ri and its rim",
    ),
)  # fmt: skip


def _delta(si):
    return si["R"] * math.sin(si["theta"]) / si["Rc"]


def _xi(si):
    return None if si.get("Ri") is None else si["Ri"] / si["Rc"]


#: Quantities given instead of a field, in the order they are solved (``delta`` fixes
#: ``Rc`` before ``Q`` and ``xi`` use it).
DERIVED: tuple[Derived, ...] = (
    Derived(
        "R_over_h", "R/h", "", "radius over thickness (instead of --h-mm)", "", 1.0,
        "R-over-h", "h",
        value=lambda si: si["R"] / si["h"],
        solve=lambda x, si: si["R"] / x,
        lo=1.0 / H_OVER_R_MAX, hi=1.0 / H_OVER_R_MIN, lo_open=False, hi_open=False,
        why=f"h/R must be in [{H_OVER_R_MIN:g}, {H_OVER_R_MAX:g}]: thinner is a membrane, "
        "thicker is not a thin shell",
    ),
    Derived(
        "delta", "delta", "", "confinement R sin(theta) / Rc (instead of --Rc-mm)", "", 1.0,
        "delta", "Rc",
        value=_delta,
        solve=lambda x, si: si["R"] * math.sin(si["theta"]) / x,
        hi=1.0, why="the shell's rim radius R sin(theta) must be smaller than Rc",
        scene_range="(0, 1), and the models' own: (0, 0.95] for the flow (levels 1-3), "
        "(0, 0.99] for the closed form",
    ),
    Derived(
        "Q", "Q", "m^3/s", "flow rate", "mL/min", ML_PER_MIN, "Q-ml-min", "Umax",
        value=lambda si: poiseuille_Q(si["Umax"], si["Rc"]),
        solve=lambda x, si: poiseuille_umax(x, si["Rc"]),
        default=100.0, optional=False,
    ),
    Derived(
        "xi", "xi", "", "coaxial inner tube radius ratio Ri/Rc (at most delta)", "", 1.0,
        "xi", "Ri",
        value=_xi,
        solve=lambda x, si: x * si["Rc"],  # InnerTube.from_xi's
        lo=VALVE_XI.lo, hi=VALVE_XI.hi, lo_open=VALVE_XI.lo_open, hi_open=VALVE_XI.hi_open,
        why=f"the range of {VALVE_XI.model}: {VALVE_XI.why}",
        scene_range=f"[{VALVE_XI.lo:g}, min({VALVE_XI.hi:g}, delta)]",
        default_text="none: no inner tube",
    ),
)  # fmt: skip

_FLAG_ORDER = (
    "R-mm", "h-mm", "R-over-h", "theta-deg", "Rc-mm", "delta", "E-MPa", "nu", "sc-deg",
    "mu", "rho", "Q-ml-min", "xi", "L-mm", "gap-mm",
)  # fmt: skip

#: The SI field names, in record order.
SI_NAMES: tuple[str, ...] = tuple(f.name for f in FIELDS)

_BY_NAME: dict[str, Field | Derived] = {f.name: f for f in FIELDS + DERIVED}
_BY_FLAG: dict[str, Field | Derived] = {f.flag: f for f in FIELDS + DERIVED if f.flag}

#: The lab-unit inputs in flag order: the scene flags (``--R-mm``) and the grid columns.
COLUMNS: tuple[Field | Derived, ...] = tuple(_BY_FLAG[f] for f in _FLAG_ORDER)
assert set(_BY_FLAG) == set(_FLAG_ORDER)


def field(name: str) -> Field | Derived:
    """The :class:`Field` or :class:`Derived` of SI name ``name`` (``"Rc"``, ``"delta"``)."""
    return _BY_NAME[name]


def column(flag: str) -> Field | Derived:
    """The input of the grid column / flag ``flag`` (``"Rc-mm"``)."""
    return _BY_FLAG[flag]


def column_name(name: str, where: str = "the input") -> str:
    """``name`` as a column: ``--theta-deg``, ``theta_deg`` and ``THETA-DEG`` are
    ``theta-deg``; an unknown name is a ``ValueError`` listing the columns."""
    col = str(name).strip()
    if col.startswith("--"):
        col = col[2:]
    if col in _BY_FLAG:
        return col
    alias = col.replace("_", "-").lower()
    for k in _FLAG_ORDER:
        if k.lower() == alias:
            return k
    raise ValueError(
        f"{col}: unknown column in {where}; the columns are the scene flags of "
        f"'skfsi theory' without the dashes: {', '.join(_FLAG_ORDER)}"
    )


def _number(v: object) -> str:
    return f"{v:.6g}" if isinstance(v, int | float) else repr(v)


def lab_unit(f: Field | Derived) -> str:
    """`` mm``: the lab unit with its leading space, as messages print it ("" if none)."""
    return f" {f.lab_unit}" if f.lab_unit else ""


def _unit(f: Field | Derived, lab: bool) -> str:
    u = f.lab_unit if lab else f.unit
    return f" {u}" if u else ""


def check(
    f: Field | Derived | str,
    value: object,
    *,
    lab: bool = False,
    others: Mapping[str, float | None] | None = None,
) -> float:
    """``value`` of ``f`` checked against its range; a ``ValueError`` names it.

    ``lab``: ``value`` is in lab units and so is the message (``R = -1 mm is outside the
    allowed range (0, inf) mm``). ``others`` holds the values (same units) of the fields
    that bound this one (``theta`` for ``s_c``).
    """
    f = _BY_NAME[f] if isinstance(f, str) else f
    unit = _unit(f, lab)
    # in SI the message names the dataclass's keyword (length), in lab units the flag's
    # symbol (L, the metavar of --L-mm)
    label = f.name if isinstance(f, Field) and not lab else f.symbol
    if f.is_magnitude:
        return magnitude(label, value, unit)
    scale = f.factor if lab else 1.0
    lo, hi, lo_text, hi_text = f.lo, f.hi, None, None if lab else f.hi_text
    if isinstance(lo, str):
        lo_text, lo = f"{lo} = {others[lo]:.6g}", others[lo]
    else:
        lo = lo / scale
    if isinstance(hi, str):
        hi_text, hi = f"{hi} = {others[hi]:.6g}", others[hi]
    else:
        hi = hi / scale
    return in_range(
        label,
        value,
        lo,
        hi,
        lo_open=f.lo_open,
        hi_open=f.hi_open,
        unit=unit,
        lo_text=lo_text,
        hi_text=hi_text,
        why=f.why,
    )


def lab_inputs(values: Mapping[str, object]) -> tuple[dict, set[str]]:
    """Every column's lab value: ``values`` (by column or alias), defaults elsewhere.

    Each given value is checked in its lab unit. A derived quantity and the field it
    solves cannot both be given. Returns ``(lab, given)``: the values in :data:`COLUMNS`
    order (None where unset) and the set of columns given (not None).
    """
    given: dict[str, object] = {}
    for name, v in values.items():
        col = column_name(name)
        if v is None:
            continue
        if col in given:
            raise ValueError(f"{col}: given twice")
        given[col] = v
    for d in DERIVED:
        fs = _BY_NAME[d.solves]
        if d.flag in given and fs.flag in given:
            raise ValueError(
                f"{d.symbol} = {_number(given[d.flag])} and {fs.symbol} = "
                f"{_number(given[fs.flag])}{lab_unit(fs)} "
                f"are both given ({d.flag}, {fs.flag}): {d.symbol} solves {fs.symbol}; give "
                "one of them"
            )
    lab = {c.flag: (given[c.flag] if c.flag in given else c.default) for c in COLUMNS}
    for c in COLUMNS:
        if c.flag in given and c.scene_range:  # its range: the scene's, with the others
            lab[c.flag] = real(c.symbol, given[c.flag], lab_unit(c))
        elif c.flag in given:
            bound = next((b for b in (c.lo, c.hi) if isinstance(b, str)), None)
            others = None if bound is None else {bound: lab[_BY_NAME[bound].flag]}
            lab[c.flag] = check(c, given[c.flag], lab=True, others=others)
    return lab, set(given)


def alternatives(flag: str) -> tuple[str, ...]:
    """The columns that set the same field as ``flag``: ``Rc-mm`` and ``delta`` (a
    :class:`Derived` and the field it solves), ``flag`` itself first."""
    c = _BY_FLAG[flag]
    name = c.solves if isinstance(c, Derived) else c.name
    same = [
        f.flag
        for f in FIELDS + DERIVED
        if f.flag and (f.name == name or (isinstance(f, Derived) and f.solves == name))
    ]
    return (flag, *(f for f in same if f != flag))


def si_from_lab(lab: Mapping[str, float | None]) -> dict[str, float | None]:
    """The SI fields of checked lab inputs (:func:`lab_inputs`), derived ones solved.

    The inner tube's ``length`` and ``gap`` are passed on as given (None: unset); the
    rules that tie them to ``xi`` live with the scene (:meth:`skfsi.Scene.from_lab`).
    """
    si: dict[str, float | None] = {}
    for f in FIELDS:
        v = lab.get(f.flag) if f.flag else None
        si[f.name] = None if v is None else f.to_si(v)
    for d in DERIVED:
        v = lab.get(d.flag)
        if v is not None:
            si[d.solves] = d.solve(d.to_si(v), si)
    return si


def lab_from_si(si: Mapping[str, float | None]) -> dict[str, float | None]:
    """Every column's lab value computed from SI fields (derived quantities included)."""
    out: dict[str, float | None] = {}
    for c in COLUMNS:
        if isinstance(c, Derived):
            v = c.value(si)
        else:
            v = si.get(c.name)
        out[c.flag] = None if v is None else c.to_lab(v)
    return out
