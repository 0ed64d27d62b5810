"""The snapping threshold of a scene at one level of the model hierarchy: one result type.

:class:`Threshold` is what :func:`~skfsi.coupling.predict_threshold` returns at every
level (:mod:`skfsi.hierarchy`); its declared outputs (:data:`THRESHOLD_OUTPUTS`) are
``skfsi snap --json``'s per-level keys and a sweep's records.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import scales
from ..checks import SkfsiWarning
from ..hierarchy import LEVEL_NAMES
from ..limits import STOKES_RE_LIMIT
from ..result import Result, outputs, quantity
from ..scene import Scene

__all__ = ["Threshold", "THRESHOLD_OUTPUTS"]


@dataclass(frozen=True, eq=False)
class Threshold(Result):
    """The snapping threshold of a scene at one level of the model hierarchy (SI).

    The one threshold type of skfsi: every level returns it, ``skfsi snap --json`` and a
    sweep's records hold its outputs (:meth:`as_dict`). Its outputs are the fields
    declared with :func:`skfsi.result.quantity` (key, unit, meaning: ``skfsi snap --help``
    lists them, :func:`skfsi.result.outputs` returns them); the other fields are the
    arrays and records behind them.

    Attributes
    ----------
    history : tuple of dict
        Levels 2, 3: per coupled path point ``w_over_R``, ``Umax``, ``passes``,
        ``residuals`` (relative interface residual of each pass), ``error_bound`` (where
        the contraction's a-posteriori bound ended the fixed point, its last residual
        above ``tol``: that bound on the traction's relative error; else None); along
        the real path then the coupled ovalised states with their wave number ``n``.
    path_w_over_R, path_Umax : arrays
        The path the threshold was found on (levels 1-3): rim displacement / R and the
        flow speed in equilibrium with it, m/s.
    shape : (2, n) array or None
        Meridian ``(x, r)`` at the threshold, m (pole at x = 0, flow towards +x).
    traction : (3, n) array or None
        Levels 2, 3: ``(s, t_n, t_t)`` at the threshold: colatitude (rad) and the normal
        and tangential traction on the shell at the Gauss points, Pa (``t_n < 0``
        pushes downstream).
    rim_reaches_lip : bool or None
        Levels 2, 3 of a valve (a scene with an inner tube): True if the shell reaches
        the inner tube's lip before the flow rate has a maximum along the path — the
        valve then closes without snapping, and ``Q_cr`` is the flow rate of the last
        state before the lip (within ``GAP_MIN`` of it); False if it snaps first. None
        without an inner tube, and for levels 0 and 1 (they do not see the tube).
    lip_gap : float or None
        Levels 2, 3 of a valve: the distance from the shell to the lip at ``Q_cr``, m.

    Notes
    -----
    A new result key is one field here with :func:`~skfsi.result.quantity` (a default
    of None keeps the levels that do not compute it unchanged) and its value in its
    level's set-up (:mod:`skfsi.coupling.levels`): ``as_dict``, the JSON of ``skfsi snap``,
    the ``--help`` epilog and the sweep's records and table follow.
    """

    level: int = quantity(
        "",
        "the model level: 0 closed form, 1 shell under the disk's FE "
        "pressure, 2 coupled pressure, 3 coupled pressure and shear",
    )
    model: str = quantity("", "the level's model", init=False)
    Umax_cr: float = quantity("m/s", "critical centreline speed")
    Q_cr: float = quantity("m^3/s", "critical flow rate")
    Q_cr_ml_min: float = quantity("mL/min", "critical flow rate")
    cauchy_cr: float = quantity("", "critical Cauchy number mu Umax_cr R^2 / Bbar")
    w_cr_over_R: float | None = quantity(
        "", "rim displacement at the threshold / R (null for the closed form)"
    )
    seconds: float = quantity("s", "wall time of this level's computation")
    iterations: int = quantity(
        "", "work done: Stokes solves (levels 2, 3), path points (level 1), 0 (level 0)"
    )
    drag_cr: float | None = quantity(
        "N",
        "levels 2, 3: the flow's axial force on the shell at the threshold (its mean "
        "pressure drop is drag_cr / (pi R_p^2))",
        default=None,
    )
    mesh_min_angle_deg: float | None = quantity(
        "deg",
        "levels 2, 3: the smallest angle of any flow mesh of the path (moved ones included)",
        default=None,
    )
    remeshes: int | None = quantity(
        "",
        "levels 2, 3: how often the flow mesh was rebuilt because a move failed",
        default=None,
    )
    axisymmetric_holds: bool | None = quantity(
        "",
        "with --modes (levels 1-3): no wave number n >= 1 becomes unstable before the "
        "threshold (levels 2, 3: with the flow's response to the mode's shape unless "
        "flow_response says false); null: not checked",
        default=None,
    )
    flow_response: bool | None = quantity(
        "",
        "with --modes, levels 2, 3: the flow's own response to the mode's shape is in the "
        "harmonic tangents (--flow-response; false, the default: each state's traction "
        "held as a follower load); null: level 0, 1 or not checked",
        default=None,
    )
    asymmetric_n: int | None = quantity(
        "", "with --modes: the wave number that becomes unstable first (null: none)", default=None
    )
    asymmetric_Q_cr_ml_min: float | None = quantity(
        "mL/min",
        "with --modes: the flow rate where it becomes unstable (null: none before the threshold)",
        default=None,
    )
    asymmetric_Q_over_Q_cr: float | None = quantity(
        "", "with --modes: asymmetric_Q_cr_ml_min / Q_cr_ml_min", default=None
    )
    modes_scanned: int | None = quantity(
        "", "with --modes: the highest wave number checked", default=None
    )
    scan_stopped: str | None = quantity(
        "", "with --modes: where and why the scan over n stopped", default=None
    )
    eigenvalues_at_threshold: dict | None = quantity(
        "E h/R^2",
        "with --modes: each n's smallest eigenvalue of its tangent at the threshold",
        default=None,
    )
    harmonic_seconds: float | None = quantity(
        "s", "with --modes: time of the harmonic check", default=None
    )
    axisymmetric_Q_cr_ml_min: float | None = quantity(
        "mL/min",
        "the axisymmetric fold's flow rate (Q_cr_ml_min of --axisymmetric; without it "
        "Q_cr_ml_min is the snap along the path the shell takes, see snap_n)",
        default=None,
    )
    snap_n: int | None = quantity(
        "",
        "levels 1-3: the wave number of the snap along the path the shell takes: 0 the "
        "axisymmetric fold, n >= 1 the ovalised branch's limit point (or a secondary "
        "bifurcation on it; levels 2, 3 coupled to the flow on its m = 0 part); null: not "
        "followed (level 0, --axisymmetric, or the branch failed: see snap_end)",
        default=None,
    )
    snap_end: str | None = quantity(
        "",
        "how the ovalised branch ended (with snap_n >= 1), or why none was followed",
        default=None,
    )
    snap_seconds: float | None = quantity(
        "s", "time of following the ovalised branch", default=None
    )
    snap_flow_shift: float | None = quantity(
        "",
        "levels 2, 3 along the ovalised branch: the flow rate the flow's response to the "
        "shape's m = n part adds at the snap's w, relative (included in Q_cr_ml_min, as "
        "the m = 0 part's coupling; at a secondary bifurcation its move in w is not in it)",
        default=None,
    )
    rim_reaches_lip: bool | None = quantity(
        "",
        "levels 2, 3 with an inner tube (--xi): the shell reaches the tube's lip before the "
        "limit point, the valve closes without snapping and Q_cr is where it closes; null "
        "without an inner tube and for levels 0, 1",
        default=None,
    )
    lip_gap: float | None = quantity(
        "m", "levels 2, 3 with an inner tube: the shell's distance to the lip at Q_cr", default=None
    )
    warnings: tuple[str, ...] = quantity(
        "",
        "everything skfsi warned about while computing it (the scene, the path)",
        default=(),
    )
    history: tuple[dict, ...] = ()
    path_w_over_R: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    path_Umax: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    shape: np.ndarray | None = field(default=None, repr=False)
    traction: np.ndarray | None = field(default=None, repr=False)
    #: with ``modes``: the :class:`~skfsi.shell.harmonic.HarmonicCheck` along the path
    harmonic: object | None = field(default=None, repr=False)
    #: levels 1-3: the shell's mid-surface in 3-D at the threshold, m
    #: (:class:`~skfsi.shell.surface.ShellSurface`; the ovalised state where level 1 follows
    #: the ovalised branch, else the axisymmetric state turned about the axis)
    surface: object | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", LEVEL_NAMES[self.level])

    @property
    def name(self) -> str:
        """The level's model (as :attr:`model`)."""
        return self.model


#: The outputs of a :class:`Threshold`: ``skfsi snap --json``'s per-level keys.
THRESHOLD_OUTPUTS = outputs(Threshold)


def _result(scene: Scene, level: int, Umax: float, t0: float, **kw) -> Threshold:
    S = scene.scales
    Umax = float(Umax)
    # the scene checks the Reynolds number of its own flow rate; the threshold's counts
    reynolds = scales.reynolds(scene.fluid.rho, Umax, scene.channel.Rc, scene.fluid.mu)
    if reynolds > STOKES_RE_LIMIT:
        warnings.warn(
            f"Re = {reynolds:.3g} at the level-{level} threshold exceeds {STOKES_RE_LIMIT:g}: "
            "inertia is not negligible there and the Stokes models lose accuracy",
            SkfsiWarning,
            stacklevel=3,
        )
    if kw.get("w_cr_over_R") is not None:
        kw["w_cr_over_R"] = float(kw["w_cr_over_R"])
    return Threshold(
        level=level,
        Umax_cr=Umax,
        Q_cr=S.Q(Umax),
        Q_cr_ml_min=S.Q_ml_min(Umax),
        cauchy_cr=S.cauchy(Umax),
        seconds=time.perf_counter() - t0,
        **kw,
    )
