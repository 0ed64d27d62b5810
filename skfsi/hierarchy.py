"""The model hierarchy's levels: what each models, where it is valid, which one suffices.

========  ================================================================  ============
level     model                                                             cost
========  ================================================================  ============
0         closed form ``F(theta, delta, h/R)`` (:mod:`skfsi.theory`)         microseconds
1         the shell under a uniform live pressure, the rigid flat disk's    milliseconds
          converged FE mean pressure drop at the same delta
2         two-way coupling, the Stokes pressure on the deforming shape      seconds
3         level 2 plus the viscous shear (the traction's tangential part)   seconds
========  ================================================================  ============

Each level is a :class:`ModelLevel` of :data:`MODEL_LEVELS`: its name, what it follows
(a shell path, a coupled flow, the shear) and its confinement range. The thresholds
themselves are computed by :func:`skfsi.coupling.predict_threshold`, whose set-up per
level reads these; the command line and the sweeps read them without importing the
solvers. :func:`cheapest_level` picks the cheapest level within a tolerance of level 3
from the deviations measured over the Fig. 4 grid.
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import resources

from .limits import FLOW_DELTA, SERIES_DELTA, ModelRange
from .scene import Scene

__all__ = [
    "ModelLevel",
    "MODEL_LEVELS",
    "LEVELS",
    "LEVEL_NAMES",
    "model_level",
    "delta_check",
    "cheapest_level",
]


@dataclass(frozen=True)
class ModelLevel:
    """One level of the model hierarchy.

    Attributes
    ----------
    number : int
        The level, 0-3 (``--level``).
    name : str
        What it models, as ``Threshold.model`` says.
    shell_path : bool
        It follows the shell's load path (levels 1-3): a shape at the threshold, a path to
        check for harmonic bifurcation (``modes``).
    coupled : bool
        The Stokes flow on the deforming shape, coupled both ways (levels 2, 3): a flow
        mesh, the traction on the shell, an inner tube (the valve) modelled.
    shear : bool
        The traction's viscous shear included (level 3; ``CouplingOptions.shear``).
    delta_range : ModelRange
        Its confinement range (the closed form's series to 0.99, the flow models' to
        0.95): :meth:`check_delta`.
    """

    number: int
    name: str
    shell_path: bool
    coupled: bool
    shear: bool
    delta_range: ModelRange

    def check_delta(self, delta: float) -> float:
        """``delta`` of a scene (whose shell has a rim: > 0) in this level's range, or a
        ``ValueError`` naming the model whose range binds."""
        return self.delta_range.check(delta, lo_open=True)


#: The four levels, in order of cost.
MODEL_LEVELS = (
    ModelLevel(0, "closed form F(theta, delta, h/R)", False, False, False, SERIES_DELTA),
    ModelLevel(1, "shell, uniform FE disk pressure", True, False, False, FLOW_DELTA),
    ModelLevel(2, "two-way coupling, pressure", True, True, False, FLOW_DELTA),
    ModelLevel(3, "two-way coupling, pressure + shear", True, True, True, FLOW_DELTA),
)
LEVELS = tuple(lv.number for lv in MODEL_LEVELS)
LEVEL_NAMES = {lv.number: lv.name for lv in MODEL_LEVELS}


def model_level(level: int) -> ModelLevel:
    """The :class:`ModelLevel` of ``level`` (0-3), or a ``ValueError`` naming it."""
    if isinstance(level, bool) or level not in LEVELS:
        raise ValueError(f"level = {level!r} is not one of {LEVELS}")
    return MODEL_LEVELS[LEVELS.index(level)]


def delta_check(levels: Iterable[int]) -> Callable[[float], float]:
    """The confinement check of a scene for all of ``levels``: the narrowest of their
    ranges (the flow models' (0, 0.95] as soon as one level is 1-3, the closed form's
    (0, 0.99] for level 0 alone)."""
    ranges = [model_level(lv) for lv in levels]
    return min(ranges, key=lambda lv: lv.delta_range.hi, default=MODEL_LEVELS[0]).check_delta


@functools.cache
def _rule() -> list[dict]:
    text = (resources.files("skfsi") / "data" / "level_rule.csv").read_text()
    rows = csv.DictReader(line for line in text.splitlines() if not line.startswith("#"))
    return [
        {k: (v if k == "delta" else float(v) if v else math.nan) for k, v in r.items()}
        for r in rows
    ]


def cheapest_level(scene: Scene, within: float) -> tuple[int, float]:
    """The cheapest level whose threshold is within ``within`` (relative) of level 3's.

    From the deviations measured over the Fig. 4 grid (``validation/fig4.py``,
    ``skfsi/data/level_rule.csv``): for the scene's opening angle the largest deviation of
    each level on the two neighbouring angles of the grid (conservative), for
    ``delta <= 0.7`` or ``delta > 0.9``; between 0.7 and 0.9 the larger of the two.
    Returns ``(level, bound)``, the bound being that level's largest measured deviation
    (0 for level 3 itself). Scenes outside the grid's angles (25-75 deg with a coupled
    reference) get level 3.
    """
    within = float(within)
    if not within > 0.0:
        raise ValueError(f"within = {within:g} is outside the allowed range (0, inf)")
    theta = math.degrees(scene.shell.theta)
    rows = _rule()
    angles = sorted({r["theta_deg"] for r in rows})
    if not angles[0] <= theta <= angles[-1]:
        return 3, 0.0
    near = [a for a in angles if a <= theta][-1:] + [a for a in angles if a >= theta][:1]
    classes = (
        ["<= 0.7"]
        if scene.delta <= 0.7
        else ["0.95"]
        if scene.delta > 0.9
        else [
            "<= 0.7",
            "0.95",
        ]
    )
    for level in (0, 1, 2):
        devs = [
            max(abs(r[f"level{level}_min"]), abs(r[f"level{level}_max"]))
            for r in rows
            if r["theta_deg"] in near and r["delta"] in classes
        ]
        if devs and all(math.isfinite(d) for d in devs) and max(devs) <= within:
            return level, max(devs)
    return 3, 0.0
