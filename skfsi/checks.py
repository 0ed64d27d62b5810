"""Validation of user input.

Every public entry point of skfsi checks its physical inputs with these helpers,
so that bad input fails early with one message that names the parameter, its
value and the allowed range, instead of surfacing later as a NaN or as a
traceback from deep inside numpy.
"""

from __future__ import annotations

import math
from numbers import Real

__all__ = ["real", "positive", "in_range", "SkfsiWarning", "ConvergenceError"]


class SkfsiWarning(UserWarning):
    """A scene is outside the range where skfsi's models are known to hold."""


def _fmt(value: float) -> str:
    return f"{value:.6g}"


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
    below = x <= lo if lo_open else x < lo
    above = x >= hi if hi_open else x > hi
    if below or above:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        lt = lo_text if lo_text is not None else _fmt(lo)
        ht = hi_text if hi_text is not None else _fmt(hi)
        msg = f"{name} = {_fmt(x)}{unit} is outside the allowed range {lb}{lt}, {ht}{rb}{unit}"
        raise ValueError(msg + (f": {why}" if why else ""))
    return x


class ConvergenceError(ArithmeticError):
    """A solver did not converge.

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
        msg = f"{where}: {why} (load {load:.6g}"
        msg += f"; residual history {tail})" if tail else ")"
        super().__init__(msg)
