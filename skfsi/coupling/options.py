"""The coupling's options: :class:`CouplingOptions`, and from the numerical settings
(:mod:`skfsi.settings`).

One function makes a :class:`~skfsi.coupling.CouplingOptions` of the settings'
``acceleration``, ``omega``, ``tol`` and ``flow_size``: the command line's flags
(:func:`skfsi.cli.flags.coupling_options`) and a sweep's worker rebuilding a case
(:mod:`skfsi.sweep.worker`) both call it, so that a setting cannot reach one and not the
other (``skfsi loop`` once dropped ``--omega`` and ``--flow-size``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..checks import in_range
from ..limits import ACCELERATION, COUPLING_TOL, COUPLING_TOL_MAX, OMEGA_RANGE
from ..mesh import GradedSpec, MeshSpec
from ..settings import setting
from .acceleration import SCHEMES

__all__ = ["CouplingOptions", "SEARCHES", "options_from_settings"]

#: How :func:`coupled_threshold` searches the maximum (:attr:`CouplingOptions.search`).
SEARCHES = ("surrogate", "march")


@dataclass(frozen=True)
class CouplingOptions:
    """Numerical settings of the coupled solve (dimensionless).

    Attributes
    ----------
    shear : bool
        Include the viscous shear in the traction (level 3) or only the pressure (level 2).
    acceleration : {"iqn-ils", "aitken", "constant"}
        Relaxation of the fixed point; ``"constant"`` with ``omega = 1`` is plain
        staggering.
    omega : float
        Initial (or, for ``"constant"``, fixed) relaxation factor.
    tol : float
        Convergence of the fixed point: the change of the interface traction in one pass,
        relative to the traction, in the L2 norm on the reference surface. The threshold's
        relative error from the coupling is about this size (``validation/coupling_*``).
    max_iter : int
        Passes allowed per fixed point before :class:`CouplingError`.
    mesh : GradedSpec, MeshSpec or None
        Flow mesh: the graded Delaunay mesh (default ``GradedSpec()``: Gamma to ~1e-4,
        moved by a stiffened harmonic extension, remeshed below its angle bounds) or the
        structured block mesh (``MeshSpec``).
    lam_rtol : float
        The threshold's refinement stops when the parabola through the bracket predicts
        a gain of ``lam`` below this, relative.
    search : {"surrogate", "march"}
        How :func:`coupled_threshold` finds the maximum of ``lam(w)``. ``"surrogate"``
        (default): each coupled state is placed at the maximum of the shell under the
        traction interpolated in ``w`` through the states so far (shell solves only;
        the Fig. 1c threshold in 5 flow solves instead of 9), the march taking over
        where that fails; a valve (an inner tube) and a shell nearly filling the tube
        (delta >= :data:`SURROGATE_DELTA_MAX`) march. ``"march"``: steps in ``w``
        until the maximum is bracketed, then parabolas.
    """

    shear: bool = True
    acceleration: str = ACCELERATION
    omega: float | None = None
    tol: float = COUPLING_TOL
    max_iter: int = 40
    mesh: GradedSpec | MeshSpec | None = None
    lam_rtol: float = 1e-5
    search: str = "surrogate"

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"search = {self.search!r} is not one of {SEARCHES}")
        if self.acceleration not in SCHEMES:
            raise ValueError(f"acceleration = {self.acceleration!r} is not one of {SCHEMES}")
        if not (0.0 < self.tol < COUPLING_TOL_MAX):
            raise ValueError(
                f"tol = {self.tol} is outside the allowed range (0, {COUPLING_TOL_MAX})"
            )
        if isinstance(self.max_iter, bool) or not (1 <= int(self.max_iter) <= 1000):
            raise ValueError(f"max_iter = {self.max_iter} is outside the allowed range [1, 1000]")
        if self.omega is not None:
            in_range("omega", self.omega, *OMEGA_RANGE, why="skfsi.limits.OMEGA_RANGE")
        if not (0.0 < self.lam_rtol < 0.1):
            raise ValueError(f"lam_rtol = {self.lam_rtol} is outside the allowed range (0, 0.1)")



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
