"""The cases of a sweep: grid files (CSV, TOML), scenes in SI and the case keys.

A grid's columns are the scene's lab inputs, :data:`skfsi.schema.COLUMNS`, which are
also the scene flags of ``skfsi theory`` and ``skfsi snap`` without the leading dashes
(``R-mm``, ``h-mm``, ``R-over-h``, ``theta-deg``, ``Rc-mm``, ``delta``, ``E-MPa``,
``nu``, ``sc-deg``, ``mu``, ``rho``, ``Q-ml-min``, ``xi``, ``L-mm``, ``gap-mm``), in the
same lab units; a missing column or an empty cell takes the default (the paper's Fig. 1c
experiment). A derived column solves the field it stands for: ``delta`` solves ``Rc``
(``theta-deg,delta`` sweeps the angle at a fixed confinement), ``R-over-h`` solves
``h``. The scene is built by :meth:`skfsi.Scene.from_lab`, as the flags are, so a row
means exactly what the same flags mean to ``skfsi snap``.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import warnings
from dataclasses import dataclass, field
from typing import Any

from .. import __version__, schema
from ..scene import Scene, resolve_lab
from ..settings import SETTINGS

__all__ = [
    "Case",
    "PATH_SETTING",
    "SCENE_FIELDS",
    "case_key",
    "columns",
    "grid_row",
    "make_cases",
    "number",
    "read_grid",
    "scene_from_si",
    "scene_si",
    "settings_for_level",
]

#: The SI fields of a scene, in the order of the records: shell (R, h, theta, E, nu,
#: s_c; m, m, rad, Pa, -, rad), channel Rc (m), fluid mu (Pa s), rho (kg/m^3), flow
#: Umax (m/s), inner tube Ri, length and the rim-to-lip gap (m, or None without one):
#: :data:`skfsi.schema.SI_NAMES`.
SCENE_FIELDS = schema.SI_NAMES
#: Fields hashed into a case key only when set: the schema's optional fields (the gap),
#: so that scenes without them keep the keys they had before the field existed (their
#: records stay valid).
_KEY_IF_SET = tuple(f.name for f in schema.FIELDS if f.optional)


def columns() -> dict[str, Any]:
    """The grid columns and their defaults in lab units: ``{"theta-deg": 30.0, ...}``."""
    return {c.flag: c.default for c in schema.COLUMNS}


def scene_si(scene) -> dict[str, float | None]:
    """The SI fields :data:`SCENE_FIELDS` of a :class:`~skfsi.Scene`: ``scene.to_si()``."""
    return scene.to_si()


def scene_from_si(si: dict[str, float | None]):
    """Rebuild the :class:`~skfsi.Scene` of :func:`scene_si`: ``Scene.from_si(si)``."""
    return Scene.from_si(si)


#: The sweep's choice of path (levels 1-3): ``settings["axisymmetric"] = False`` asks for
#: the threshold along the path the shell takes (``predict_threshold(...,
#: axisymmetric=False)``: ``snap_n`` and ``axisymmetric_Q_cr_ml_min`` in the record). It
#: enters a key only when False, so the axisymmetric sweeps keep the keys they had.
PATH_SETTING = "axisymmetric"


def settings_for_level(level: int, settings: dict[str, Any]) -> dict[str, Any]:
    """The numerical settings a level depends on (and so its key).

    Those of :data:`skfsi.settings.SETTINGS` whose ``levels`` hold ``level``: level 0
    has none, level 1 the shell's ``elements`` (None: the default mesh), levels 2 and 3
    also the coupling's ``acceleration`` and ``tol``, and ``omega`` and ``flow_size``
    where they are set (:attr:`~skfsi.settings.Setting.keyed_if_set`). A setting a level
    does not use is left out, so that changing ``--tol`` does not recompute level 0.
    Levels 1-3 along the real path also hold :data:`PATH_SETTING` (False).
    """
    out = {
        s.name: s.key_value(settings.get(s.name))
        for s in SETTINGS.values()
        if s.keyed(level, settings.get(s.name))
    }
    if level >= 1 and settings.get(PATH_SETTING) is False:
        out[PATH_SETTING] = False
    return out


def _canonical(value: Any) -> Any:
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return float.hex(value)  # exact: 0.1 and 0.1 + 1e-17 differ, 1 and 1.0 do not
    if isinstance(value, dict):
        return {str(k): _canonical(v) for k, v in value.items()}
    raise TypeError(f"cannot hash {type(value).__name__} {value!r}")


def case_key(si: dict, level: int, settings: dict, version: str, task: str | None = None) -> str:
    """sha256 (first 16 hex digits) of a case's canonical inputs.

    Parameters
    ----------
    si : dict
        The scene's SI fields (:func:`scene_si`); floats enter exactly (``float.hex``).
    level : int
    settings : dict
        The level's numerical settings (:func:`settings_for_level`).
    version : str
        ``skfsi.__version__``: a new version computes anew.
    task : str, optional
        ``"module:function"`` computing the case instead of the level's threshold
        (:func:`skfsi.sweep.sweep`'s ``task``); None (the thresholds) leaves the key as
        it was before tasks existed.
    """
    si = {
        k: (None if si.get(k) is None else float(si[k]))
        for k in SCENE_FIELDS
        if not (k in _KEY_IF_SET and si.get(k) is None)
    }
    doc = {
        "scene": _canonical(si),
        "level": int(level),
        "settings": _canonical(dict(settings)),
        "version": str(version),
    }
    if task is not None:
        doc["task"] = str(task)
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Case:
    """One scene at one level: what a worker receives (as :meth:`payload`)."""

    key: str
    level: int
    inputs: dict[str, Any]  # lab units, every scene column (None where unset)
    si: dict[str, float | None]
    settings: dict[str, Any]
    version: str
    source: str = field(default="", compare=False)  # "grid.csv line 3", for messages
    task: str | None = None  # "module:function" instead of the threshold (sweep's task)

    def payload(self) -> dict[str, Any]:
        """Plain data (str, int, float, None): pickles anywhere, imports nothing."""
        out = {
            "key": self.key,
            "level": self.level,
            "inputs": dict(self.inputs),
            "si": dict(self.si),
            "settings": dict(self.settings),
            "version": self.version,
        }
        if self.task is not None:
            out["task"] = self.task
        return out


def number(column: str, text: Any, where: str) -> float | None:
    """A grid cell as a float (None: empty, ``none`` or ``null``); ``ValueError`` naming
    the column and ``where`` (``"grid.csv line 3"``) if it is not a finite number."""
    if text is None:
        return None
    if isinstance(text, bool):
        raise ValueError(f"{column} = {text!r} in {where} is not a number")
    if isinstance(text, int | float):
        return float(text)
    s = str(text).strip()
    if s == "" or s.lower() in ("none", "null"):
        return None
    try:
        x = float(s)
    except ValueError:
        raise ValueError(f"{column} = {s!r} in {where} is not a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{column} = {s!r} in {where} is not a finite number")
    return x


def grid_row(row: dict[str, Any], where: str) -> dict[str, float | None]:
    """A grid row ``{column or alias: cell}`` as ``{column: float or None}``, checked."""
    values: dict[str, float | None] = {}
    for name, text in row.items():
        col = schema.column_name(name, where)
        if col in values:
            raise ValueError(f"{col}: column given twice in {where}")
        values[col] = number(col, text, where)
    return values


def _not_text(path: str, exc: Exception) -> ValueError:
    return ValueError(f"grid = {path!r} is not a text file (a grid is UTF-8 CSV, or TOML): {exc}")


def _rows_csv(path: str) -> list[tuple[dict, str]]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:  # -sig: a spreadsheet's BOM
            numbered = [
                (i, ln)
                for i, ln in enumerate(f, start=1)
                if ln.strip() and not ln.lstrip().startswith("#")
            ]
        if not numbered:
            raise ValueError(f"grid = {path!r} is empty: no header row")
        split = [(i, next(csv.reader([ln]))) for i, ln in numbered]
    except (UnicodeDecodeError, csv.Error) as exc:  # csv.Error: a NUL byte
        raise _not_text(path, exc) from None
    name = os.path.basename(path)
    (first, header), *body = split
    seen: dict[str, int] = {}
    for k, col in enumerate(header, start=1):  # once, as the header's error, not every row's
        where = f"{name} header (line {first})"
        col = schema.column_name(col, where)
        if col in seen:
            raise ValueError(f"{col}: column given twice in {where}, columns {seen[col]} and {k}")
        seen[col] = k
    rows = []
    for i, cells in body:
        where = f"{name} line {i}"
        if len(cells) != len(header):
            raise ValueError(
                f"grid = {path!r}: {where} has {len(cells)} cells for {len(header)} columns "
                "(an empty cell, as in 'a,,b', takes the column's default)"
            )
        rows.append((dict(zip(header, cells, strict=True)), where))
    if not rows:
        raise ValueError(f"grid = {path!r} has a header but no scene rows")
    return rows


def _rows_toml(path: str) -> list[tuple[dict, str]]:
    try:
        import tomllib
    except ImportError:  # Python 3.10
        try:
            import tomli as tomllib
        except ImportError:
            raise ValueError(
                f"grid = {path!r}: reading TOML on Python 3.10 needs 'pip install tomli'"
            ) from None
    name = os.path.basename(path)
    with open(path, "rb") as f:
        try:
            doc = tomllib.load(f)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"grid = {path!r} is not valid TOML: {exc}") from None
        except UnicodeDecodeError as exc:
            raise _not_text(path, exc) from None
    unknown = set(doc) - {"defaults", "scene", "grid"}
    if unknown:
        raise ValueError(
            f"{sorted(unknown)[0]}: unknown table in {name}; a TOML grid has [defaults], "
            "[[scene]] and [grid]"
        )
    defaults = doc.get("defaults", {})
    rows = []
    for i, scene in enumerate(doc.get("scene", []), start=1):
        rows.append(({**defaults, **scene}, f"{name} [[scene]] {i}"))
    grid = doc.get("grid", {})
    if grid:
        names = list(grid)
        values = [v if isinstance(v, list) else [v] for v in grid.values()]
        for i, combo in enumerate(itertools.product(*values), start=1):
            rows.append(
                ({**defaults, **dict(zip(names, combo, strict=True))}, f"{name} [grid] {i}")
            )
    if not rows:
        raise ValueError(f"grid = {path!r} has no [[scene]] tables and no [grid]")
    return rows


def read_grid(path: str | os.PathLike) -> list[tuple[dict[str, float | None], str]]:
    """Read a grid file: one ``({column: value}, where)`` per scene, lab units.

    CSV: a header of scene columns, one scene per row; blank lines and lines starting
    with ``#`` are skipped; an empty cell is the column's default. TOML: ``[[scene]]``
    tables (one scene each), and/or a ``[grid]`` table of lists whose Cartesian product
    is swept; ``[defaults]`` applies to all. Columns are checked here (unknown names and
    non-numbers raise ``ValueError`` naming them); scenes are checked by
    :func:`make_cases`.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ValueError(f"grid = {path!r}: no such file")
    raw = _rows_toml(path) if path.lower().endswith(".toml") else _rows_csv(path)
    return [(grid_row(row, where), where) for row, where in raw]


def make_cases(
    rows: list[tuple[dict[str, float | None], str]],
    levels: list[int],
    settings: dict[str, Any],
    version: str | None = None,
    task: str | None = None,
) -> tuple[list[Case], int]:
    """The cases of ``rows`` x ``levels``, in order, without duplicates.

    ``task`` (``"module:function"``, or None for the thresholds) is part of every key.

    Returns the cases and the number of duplicates dropped (rows giving the same SI
    scene). A row whose scene is invalid raises the scene's ``ValueError`` (it names
    the parameter) with the row appended.
    """
    version = __version__ if version is None else version
    cases, seen, duplicates = [], set(), 0
    for values, where in rows:
        with warnings.catch_warnings():
            # validity warnings are the worker's to record, once per case
            warnings.simplefilter("ignore")
            try:
                inputs, scene = resolve_lab(values)
            except ValueError as exc:
                raise ValueError(f"{exc} ({where})") from None
        si = scene.to_si()
        for level in levels:
            s = settings_for_level(level, settings)
            key = case_key(si, level, s, version, task)
            if key in seen:
                duplicates += 1
                continue
            seen.add(key)
            cases.append(Case(key, level, inputs, si, s, version, where, task))
    return cases, duplicates
