"""A march over a parameter with event location.

Many of skfsi's searches step a parameter and watch for something to happen: a flow-rate
ramp until the shell snaps, a scan of states along a path until an eigenvalue changes
sign, the designer's grid until the threshold passes the target. :func:`march` does the
stepping once: ``at(x, previous)`` computes the state at ``x`` (from the previous one),
each event function ``g(state)`` is watched for a sign change between consecutive
states, and the march stops at the first event (or at the ones named). An
:class:`Event` carries its bracket, which :func:`locate` refines by
:func:`~skfsi.numerics.roots.bracketed_root` with the same ``at``.

An extremum of a quantity is the sign change of its slope: give the slope as the event.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from .roots import Root, Sample, Tolerance, bracketed_root

__all__ = ["Event", "March", "locate", "march"]


@dataclass(frozen=True)
class Event:
    """A sign change of event ``name`` between ``states[index]`` and ``states[index + 1]``.

    ``a`` and ``b`` are the bracket: the parameter, the event function's value and the
    state at either end.
    """

    name: str
    index: int
    a: Sample
    b: Sample


@dataclass
class March:
    """The states of a march, ``(x, state)`` in order, and the events found."""

    x: list[float] = field(default_factory=list)
    states: list[Any] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)

    def first(self, name: str | None = None) -> Event | None:
        """The first event (of that name), or None."""
        for e in self.events:
            if name is None or e.name == name:
                return e
        return None


def march(
    at: Callable[[float, Any], Any],
    xs: Iterable[float],
    events: Mapping[str, Callable[[Any], float]],
    *,
    stop: Iterable[str] | None = None,
    start: Any = None,
) -> March:
    """Step ``x`` through ``xs``, computing ``state = at(x, previous_state)``.

    Parameters
    ----------
    at
        The state at ``x`` from the previous state (``start`` for the first); it may
        raise to end the march (the exception propagates, the states so far lost:
        catch it inside ``at`` and return a state an event recognises if the march
        should stop there instead).
    xs
        The parameter values, in the order to visit them.
    events
        ``{name: g}``: an event is a sign change of ``g(state)`` between consecutive
        states (a zero at a state counts on the step that reaches it).
    stop
        The events that end the march when found (default: all of them).

    Returns
    -------
    March
        The states visited and the events found, each with its bracket.
    """
    stop = set(events) if stop is None else set(stop)
    out = March()
    prev_g: dict[str, float] = {}
    state = start
    for i, x in enumerate(xs):
        state = at(float(x), state)
        out.x.append(float(x))
        out.states.append(state)
        ended = False
        for name, g in events.items():
            v = float(g(state))
            if name in prev_g and prev_g[name] != 0.0 and prev_g[name] * v <= 0.0:
                a = Sample(out.x[i - 1], prev_g[name], out.states[i - 1])
                out.events.append(Event(name, i - 1, a, Sample(float(x), v, state)))
                ended = ended or name in stop
            prev_g[name] = v
        if ended:
            break
    return out


def locate(
    event: Event,
    at: Callable[[float, Any], Any],
    g: Callable[[Any], float],
    tol: Tolerance,
    **kw,
) -> Root:
    """Refine ``event`` to a root of ``g(at(x, near_state))`` within its bracket.

    Keyword arguments go to :func:`~skfsi.numerics.roots.bracketed_root` (``first``,
    ``errors``, ``on_error``, ``where``).
    """

    def evaluate(x: float, near: Sample):
        state = at(x, near.data)
        return g(state), state

    return bracketed_root(evaluate, event.a, event.b, tol, **kw)
