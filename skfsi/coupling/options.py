"""The coupling's options from the numerical settings (:mod:`skfsi.settings`).

One function makes a :class:`~skfsi.coupling.CouplingOptions` of the settings'
``acceleration``, ``omega``, ``tol`` and ``flow_size``: the command line's flags
(:func:`skfsi.cli.flags.coupling_options`) and a sweep's worker rebuilding a case
(:mod:`skfsi.sweep.worker`) both call it, so that a setting cannot reach one and not the
other (``skfsi loop`` once dropped ``--omega`` and ``--flow-size``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..mesh import GradedSpec
from ..settings import setting
from .coupled import CouplingOptions

__all__ = ["options_from_settings"]


def options_from_settings(values: Mapping[str, Any]) -> CouplingOptions:
    """The :class:`~skfsi.coupling.CouplingOptions` of ``values`` (``{name: value}``; a
    setting absent or None takes its default), each checked by its :class:`~skfsi.settings.Setting`.

    ``flow_size`` None keeps the coupling's default mesh (``options.mesh`` None).
    """

    def get(name: str) -> Any:
        v = setting(name).check(values.get(name))
        return setting(name).default if v is None else v

    size = get("flow_size")
    return CouplingOptions(
        acceleration=get("acceleration"),
        omega=get("omega"),
        tol=float(get("tol")),
        mesh=None if size is None else GradedSpec(size=float(size)),
    )
