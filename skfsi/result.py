"""The result base: a result's outputs declared once, on its fields, with unit and meaning.

A result dataclass derives from :class:`Result` and declares each output with
:func:`quantity` on a field, or with :func:`output` on a property (a quantity derived
from the fields). From these declarations come

* :meth:`Result.as_dict` (:func:`as_dict`): ``{key: value}``, the JSON of the library,
  of ``--json`` and of a sweep's record;
* the ``--help`` epilog of a command and its text report (:func:`outputs`: the
  :class:`Output` records, key, unit and meaning, in the order declared).

A command's result is often a library's with a few more outputs: it holds the
library's result as a :func:`part` (:class:`skfsi.reports.TheoryReport`), or borrows
its outputs' declarations one by one where the order differs.

An output's key is its attribute's name unless the declaration gives another
(``key="koiter_n"`` for :attr:`Koiter.n <skfsi.shell.harmonic.Koiter>`): a result
kept in the vocabulary of its module can report under the command's.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

__all__ = ["Output", "Result", "quantity", "part", "output", "outputs", "like", "as_dict"]


class Output(NamedTuple):
    """One output quantity of a result: its JSON key, unit ("" if dimensionless) and
    meaning. The ``--help`` epilog of a command and its text report are printed from
    these; a result dataclass declares them on its fields (:func:`quantity`)."""

    key: str
    unit: str = ""
    doc: str = ""


def quantity(
    unit: str = "",
    doc: str = "",
    *,
    key: str | None = None,
    optional: bool = False,
    **kw: Any,
) -> Any:
    """A result dataclass's field that is an output (in :func:`as_dict` and the report).

    ``unit`` and ``doc`` as :class:`Output`, ``key`` its JSON key (default: the
    field's name); ``optional``: the output is left out of :func:`as_dict` (and so of
    the report) where it is None, an output that only some inputs give (``xi`` without
    an inner tube). Other keywords go to :func:`dataclasses.field` (``default``,
    ``default_factory``, ``init``, ``repr``). Fields without it (arrays of the
    internals, models, paths) are the result's but not its output.
    """
    metadata = {
        **kw.pop("metadata", {}),
        "output": (unit, doc),
        "key": key,
        "optional": optional,
    }
    return dataclasses.field(metadata=metadata, **kw)


def part(result: type | Callable[[], type], **kw: Any) -> Any:
    """A result dataclass's field holding another result (of class ``result``) whose
    outputs are this one's, in its place: a command's result built around a library's.

    ``result`` may be a function returning the class, so that a module declaring the
    part need not import the library until the outputs are asked for (the CLI's start).
    """
    return dataclasses.field(metadata={**kw.pop("metadata", {}), "part": result}, **kw)


class _OutputProperty(property):
    """A property that is an output (:func:`output`): it carries its unit, meaning, key."""

    unit: str
    meaning: str
    key: str | None


def output(
    unit: str = "", doc: str = "", *, key: str | None = None
) -> Callable[[Callable[[Any], Any]], property]:
    """Decorator: a property of a result that is one of its outputs, after the fields.

    ``unit``, ``doc`` and ``key`` as :func:`quantity`; the property's own docstring
    stays its documentation in the API.
    """

    def wrap(fget: Callable[[Any], Any]) -> property:
        p = _OutputProperty(fget, doc=fget.__doc__)
        p.unit, p.meaning, p.key = unit, doc, key
        return p

    return wrap


def _declared(cls: type) -> Iterator[tuple[str, tuple[str, ...], str, str, bool]]:
    """``(key, attributes, unit, meaning, optional)`` of each output of ``cls``: its
    fields in field order (a :func:`part`'s outputs in its place, ``attributes`` the path
    to them), then its output properties in the order of definition (bases first)."""
    for f in dataclasses.fields(cls):
        if "part" in f.metadata:
            inner = f.metadata["part"]
            inner = inner if isinstance(inner, type) else inner()
            for key, path, unit, doc, opt in _declared(inner):
                yield key, (f.name, *path), unit, doc, opt
        elif "output" in f.metadata:
            yield (f.metadata["key"] or f.name, (f.name,), *f.metadata["output"],
                   f.metadata["optional"])  # fmt: skip
    seen: set[str] = set()
    for klass in reversed(cls.__mro__):
        for name, v in vars(klass).items():
            if isinstance(v, _OutputProperty) and name not in seen:
                seen.add(name)
                yield v.key or name, (name,), v.unit, v.meaning, False


def outputs(cls: type) -> tuple[Output, ...]:
    """The outputs of result dataclass ``cls``, in the order declared (:func:`_declared`)."""
    return tuple(Output(key, unit, doc) for key, _, unit, doc, _ in _declared(cls))


def like(result: type, key: str, **kw: Any) -> Any:
    """A field that is ``result``'s output ``key``: its unit and meaning."""
    (o,) = [o for o in outputs(result) if o.key == key]
    return quantity(o.unit, o.doc, **kw)


def _plain(v: Any) -> Any:
    if isinstance(v, tuple | list):
        return [x.as_dict() if hasattr(x, "as_dict") else _plain(x) for x in v]
    if hasattr(v, "tolist") and not isinstance(v, str):  # numpy arrays and scalars
        return v.tolist()
    return v


def as_dict(result: Any) -> dict[str, Any]:
    """The outputs of a result dataclass instance, ``{key: value}``: tuples and arrays
    become lists (a nested result its own ``as_dict()``), numpy scalars Python's; other
    values as they are (the command line makes non-finite floats null). An optional
    output (:func:`quantity`) that is None is left out."""
    out = {}
    for key, path, _, _, optional in _declared(type(result)):
        v = result
        for attr in path:
            v = getattr(v, attr)
        if v is not None or not optional:
            out[key] = _plain(v)
    return out


class Result:
    """The base of the library's results: :meth:`as_dict` from the declared outputs."""

    __slots__ = ()

    as_dict = as_dict
