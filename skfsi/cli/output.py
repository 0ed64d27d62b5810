"""What a command prints: the text report, strict JSON values, the ``--help`` epilog,
warnings and solver messages in the user's units.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Sequence
from typing import Any

from .. import schema
from ..checks import ConvergenceError, SkfsiWarning
from ..result import Output
from ..scene import Scene

#: A command's result: a JSON-serialisable dict.
Result = dict[str, Any]


def _warn(message: str) -> None:
    warnings.warn(message, SkfsiWarning, stacklevel=2)


#: A flag of the user's message that the solvers spell in their own variables.
_LAM = re.compile(r"\blam = ([-+]?[0-9.]+(?:e[-+]?[0-9]+)?)")
_LOAD = re.compile(r"\(load ([-+]?[0-9.]+(?:e[-+]?[0-9]+)?|nan)(\)|; )")


def in_flow_rates(message: str, scene: Scene) -> str:
    """A coupled solver's message in the user's units: its load multiplier ``lam = x``
    and ``(load x)`` as a flow rate in mL/min (``Q = 42.0 mL/min``), said once."""
    S = scene.scales

    def q(text: str) -> str:
        return f"Q = {S.Q_ml_min(S.umax_from_lam(float(text))):.4g} mL/min"

    message = _LAM.sub(lambda m: q(m.group(1)), message)

    def load(m: re.Match) -> str:
        if m.group(1) == "nan":
            return "(" if m.group(2) == "; " else ""
        said = q(m.group(1))
        if said in message[: m.start()]:  # the flow rate is said already
            return "(" if m.group(2) == "; " else ""
        return f"(at {said}{m.group(2)}"

    out = _LOAD.sub(load, message)
    return re.sub(r" +", " ", out.replace(" )", ")")).strip()


def _said_in_flow_rates(exc: ConvergenceError, scene: Scene) -> ConvergenceError:
    """``exc`` with its message in flow rates (:func:`in_flow_rates`)."""
    exc.args = (in_flow_rates(str(exc), scene),)
    return exc


#: The outputs that name a file written, after a command's result.
PLOT = Output("plot", "", "the chart written (with --plot)")
#: The VTU file written, after a result.
VTU = Output("vtu", "", "the mesh and fields written (with --vtu)")


def epilog(outputs: Sequence[Output]) -> str | None:
    """The ``--help`` epilog listing ``outputs``: key, [unit], meaning, one per line."""
    if not outputs:
        return None
    width = max(len(o.key) for o in outputs)
    lines = ["output (JSON keys with --json; the same as a report without; [unit]):"]
    for o in outputs:
        lines.append(f"  {o.key:<{width}}  [{o.unit or '-'}] {o.doc}")
    lines.append(f"  {'warnings':<{width}}  [-] the warnings, also printed on stderr")
    return "\n".join(lines)


def _finite(value: Any, key: str, notes: list[str]) -> Any:
    """``value`` as plain JSON: numpy made Python, non-finite floats made None (noted)."""
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy scalars and arrays
        value = value.tolist()
    if isinstance(value, dict):
        return {k: _finite(v, f"{key}.{k}", notes) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v, f"{key}[{i}]", notes) for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        notes.append(f"{key} = {value} is not a finite number and is reported as null")
        return None
    return value


#: The report's keys that are scene inputs (a column of the schema as a key: ``R_mm``,
#: ``theta_deg``, ``delta``): printed to 7 digits, so that a design's shell fed back as
#: flags is the same scene (xi = delta within skfsi.limits.XI_DELTA_RTOL).
_INPUT_KEYS = frozenset(c.flag.replace("-", "_") for c in schema.COLUMNS)


def _format(value: Any, key: str = "") -> str:
    """``value`` as the report prints it: 4 digits, 7 for a scene input (``key``)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.7g}" if key in _INPUT_KEYS else f"{value:.4g}"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_format(v)}" for k, v in value.items())
    if isinstance(value, list | tuple):
        return ", ".join(_format(v) for v in value)
    return str(value)


def print_report(title: str, result: Result, outputs: Sequence[Output]) -> None:
    """The text report: one line per key of ``result``, with its unit and meaning."""
    print(f"skfsi {title}")
    known = {k: (u, m) for k, u, m in outputs}
    keys = [k for k, _, _ in outputs if k in result]
    keys += [k for k in result if k not in known and k != "warnings"]
    values = {k: _format(result[k], k) for k in keys}
    wk = max(len(k) for k in keys)
    wv = min(max(len(v) for v in values.values()), 14)
    wu = max((len(known[k][0]) for k in keys if k in known), default=0)
    for k in keys:
        unit, meaning = known.get(k, ("", ""))
        line = f"  {k:<{wk}}  {values[k]:>{wv}} {unit:<{wu}}  {meaning}"
        print(line.rstrip())


def print_table(columns: Sequence[Output], rows: Sequence[Sequence[Any]]) -> None:
    """A table after the report: one column per output of ``columns``, headed by its key
    and [unit], one line per row of values (numbers to 4 digits, trailing zeros kept,
    right-aligned; text left-aligned): the headers come from the outputs' declarations."""
    head = [f"{o.key} [{o.unit}]" if o.unit else o.key for o in columns]
    cells = [[f"{v:#.4g}" if isinstance(v, float) else _format(v) for v in row] for row in rows]
    text = [all(isinstance(row[i], str) for row in rows) for i in range(len(columns))]
    width = [max([len(h)] + [len(c[i]) for c in cells]) for i, h in enumerate(head)]

    def line(values: Sequence[str]) -> str:
        return "  " + "  ".join(
            f"{v:<{w}}" if t else f"{v:>{w}}" for v, w, t in zip(values, width, text, strict=True)
        ).rstrip()

    print(line(head))
    for c in cells:
        print(line(c))
