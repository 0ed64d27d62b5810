"""Validation of user input.

Every public entry point of skfsi checks its physical inputs with these helpers,
so that bad input fails early with one message that names the parameter, its
value and the allowed range, instead of surfacing later as a NaN or as a
traceback from deep inside numpy.
"""

from __future__ import annotations

import math
from numbers import Real

__all__ = [
    "MAGNITUDE_MIN",
    "MAGNITUDE_MAX",
    "magnitude",
    "real",
    "positive",
    "in_range",
    "integer",
    "SkfsiWarning",
    "SkfsiError",
    "ConvergenceError",
]


#: Every dimensional input (a length, modulus, viscosity, density, speed, flow rate) must
#: lie in [MAGNITUDE_MIN, MAGNITUDE_MAX] in the unit it is given in. The scene's groups
#: are products of at most five such factors (E h^3, mu Umax R^2 / Bbar, ...), so within
#: these bounds none of them can overflow or underflow double precision (1e+-308):
#: an input such as ``--Rc-mm 1e300`` is refused by name instead of failing in ``Rc**2``.
MAGNITUDE_MIN = 1e-30
MAGNITUDE_MAX = 1e30


class SkfsiWarning(UserWarning):
    """A scene is outside the range where skfsi's models are known to hold."""


#: Relative slack of a closed bound: a value that misses it by round-off only (e.g. h/R
#: computed as (R / (R/h)) / R) is accepted.
CLOSED_RTOL = 1e-12


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _fmt_apart(value: float, bound: float) -> str:
    """``value`` with enough digits not to print like ``bound`` when it differs from it."""
    if value == bound:
        return _fmt(value)
    for digits in (6, 10, 17):
        text = f"{value:.{digits}g}"
        if text != f"{bound:.{digits}g}":
            return text
    return repr(value)


def real(name: str, value: object, unit: str = "") -> float:
    """Return ``value`` as a finite float or raise ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, Real | int | float):
        try:
            # numpy scalars and 0-d arrays are fine; strings, None, lists are not.
            import numpy as np

            arr = np.asarray(value)
            if arr.ndim != 0 or arr.dtype.kind not in "iuf":
                raise TypeError
            value = arr.item()
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a real number, got {value!r}") from None
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{name} must be finite, got {name} = {x}{unit}")
    return x


def positive(name: str, value: object, unit: str = "") -> float:
    """Return ``value`` as a float in (0, inf) or raise ``ValueError`` naming ``name``."""
    x = real(name, value, unit)
    if x <= 0.0:
        raise ValueError(f"{name} = {_fmt(x)}{unit} is outside the allowed range (0, inf){unit}")
    return x


def in_range(
    name: str,
    value: object,
    lo: float,
    hi: float,
    *,
    lo_open: bool = True,
    hi_open: bool = True,
    unit: str = "",
    lo_text: str | None = None,
    hi_text: str | None = None,
    why: str = "",
) -> float:
    """Return ``value`` as a float in the interval (lo, hi) or raise ``ValueError``.

    ``lo_open``/``hi_open`` choose open or closed ends; ``lo_text``/``hi_text``
    print a bound symbolically (e.g. ``"pi"``); ``why`` is appended to the message.
    """
    x = real(name, value, unit)
    below = x <= lo if lo_open else x < lo - CLOSED_RTOL * abs(lo)
    above = x >= hi if hi_open else x > hi + CLOSED_RTOL * abs(hi)
    if below or above:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        lt = lo_text if lo_text is not None else _fmt(lo)
        ht = hi_text if hi_text is not None else _fmt(hi)
        bound = lo if below else hi
        shown = _fmt_apart(x, bound) if math.isfinite(bound) else _fmt(x)
        msg = f"{name} = {shown}{unit} is outside the allowed range {lb}{lt}, {ht}{rb}{unit}"
        raise ValueError(msg + (f": {why}" if why else ""))
    # a closed end met up to round-off returns the bound itself
    if not lo_open and x < lo:
        return float(lo)
    if not hi_open and x > hi:
        return float(hi)
    return x


def magnitude(name: str, value: object, unit: str) -> float:
    """A dimensional input: positive, and within :data:`MAGNITUDE_MIN`/``MAX``.

    Checked in the unit the caller gave (mm for ``from_lab``), before any arithmetic, so
    that an extreme value is refused by name rather than overflowing in ``Rc**2``.
    """
    x = positive(name, value, unit)
    return in_range(
        name,
        x,
        MAGNITUDE_MIN,
        MAGNITUDE_MAX,
        lo_open=False,
        hi_open=False,
        unit=unit,
        why="beyond the magnitudes whose products double precision holds (skfsi.limits)",
    )


def integer(name: str, value: object, lo: int, hi: int, why: str = "") -> int:
    """Return ``value`` as an int in [lo, hi] or raise ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            import numpy as np

            if not isinstance(value, np.integer):
                raise TypeError
            value = int(value)
        except TypeError:
            raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if not lo <= value <= hi:
        msg = f"{name} = {value} is outside the allowed range [{lo}, {hi}]"
        raise ValueError(msg + (f": {why}" if why else ""))
    return int(value)


class SkfsiError(Exception):
    """Base of skfsi's own errors (not of bad input: that is ``ValueError``)."""


class ConvergenceError(SkfsiError, RuntimeError):
    """A solver did not converge.

    A ``RuntimeError``, not an ``ArithmeticError``: code that catches it (the command
    line prints it as one line) must not also swallow a genuine ``ZeroDivisionError``.

    Attributes
    ----------
    where : str
        The solver and the step, e.g. ``"load control, step 14"``.
    load : float
        The load parameter at which it failed.
    history : list of float
        Residual norms of the last iterations.
    """

    def __init__(
        self, where: str, why: str, load: float = float("nan"), history: list[float] | None = None
    ) -> None:
        self.where = where
        self.load = load
        self.history = list(history or [])
        tail = ", ".join(f"{r:.2e}" for r in self.history[-6:])
        # the load only where the solver has one (a root search of another coordinate has
        # not), and once: an error carried in ``why`` (a failure inside this one) may have
        # said it
        inner = f"(load {load:.6g}" in why
        said = [f"load {load:.6g}"] if math.isfinite(load) and not inner else []
        said += [f"residual history {tail}"] if tail else []
        msg = f"{where}: {why}" + (f" ({'; '.join(said)})" if said else "")
        super().__init__(msg)
        self.why = why

    def __reduce__(self):
        # rebuilt from its message and attributes, not by calling __init__ again: the
        # default calls cls(*args), the message alone, which no subclass's __init__ takes
        # (a worker process's failure then broke the pool); subclasses add their own
        # arguments (LipContact: gap, w), so none is re-derived from the base's signature
        return _rebuilt, (type(self), self.args, dict(self.__dict__))


def _rebuilt(cls: type, args: tuple, state: dict) -> ConvergenceError:
    """A pickled :class:`ConvergenceError` (any subclass) with its message and attributes."""
    err = cls.__new__(cls, *args)
    err.args = args
    err.__dict__.update(state)
    return err
