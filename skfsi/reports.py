"""The results of ``skfsi shell``, ``valve``, ``snap``, ``drag`` and ``loop`` in the user's
units: library results with what the command adds.

Each is a frozen dataclass whose fields are the command's outputs, declared with
:func:`skfsi.result.quantity`: its JSON keys (:meth:`skfsi.result.Result.as_dict`), its
report's rows and its ``--help`` epilog (:func:`skfsi.result.outputs`) come from them, in field
order. A field that is a library result's output as it stands borrows that output's
unit and meaning (:func:`skfsi.result.like`), so that they are said in one place.

Imported by the command line when one of these commands runs or its help is printed:
it imports the shell, the flow solvers and the coupling. ``skfsi drag``'s report is in
:mod:`skfsi.drag_report` (re-exported here), which imports the flow only: the drag's new
process then leaves out the coupling, scipy.integrate and scipy.optimize (0.2-0.3 s).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .coupling.valve import LoopResult
from .drag_report import DragReport
from .flow.scenarios import ValveResult
from .result import Result, outputs, quantity
from .result import like as _like
from .scales import MM
from .scene import Scene
from .shell import ShellSnap
from .theory import valve_S_bar

__all__ = [
    "ShellReport",
    "ShellModes",
    "ValveReport",
    "SnapScene",
    "LevelChoice",
    "DragReport",
    "LoopReport",
]


@dataclass(frozen=True)
class ShellReport(Result):
    """``skfsi shell``: the cap under uniform live pressure, its inputs and the snap in
    the lab units of ``--R-mm`` and ``--E-MPa`` (the solve is dimensionless)."""

    theta_deg: float = quantity("deg", "opening half-angle")
    R_over_h: float = quantity("", "radius over thickness")
    nu: float = quantity("", "Poisson ratio")
    sc_deg: float = quantity("deg", "colatitude of the rod-clamped pole region")
    rim: str = quantity(
        "", "free: pole-held cap, pressure on the concave side; clamped: classical cap"
    )
    elements: int = _like(ShellSnap, "elements")
    dp_s_over_E: float = _like(ShellSnap, "dp_s_over_E")
    dp_s_over_dp_b: float = _like(ShellSnap, "dp_s_over_dp_b")
    prefactor: float = _like(ShellSnap, "prefactor")
    w_s_over_R: float = _like(ShellSnap, "w_s_over_R")
    bistable: bool | None = _like(ShellSnap, "bistable")
    w_snapped_over_R: float | None = _like(ShellSnap, "w_snapped_over_R")
    R_mm: float = quantity("mm", "shell radius (--R-mm)")
    h_mm: float = quantity("mm", "shell thickness R / (R/h)")
    E_MPa: float = quantity("MPa", "Young's modulus (--E-MPa)")
    dp_s_Pa: float = quantity("Pa", "snapping pressure for this E")
    w_s_mm: float = quantity("mm", "displacement at the snap for this R")
    w_snapped_mm: float | None = quantity("mm", "displacement of the snapped state for this R")
    seconds: float = quantity("s", "time of the computation")


    @classmethod
    def of(
        cls, snap: ShellSnap, lab: dict[str, float | None], R_over_h: float, h_mm: float, rim: str
    ) -> ShellReport:
        """The report of ``snap`` for the checked lab inputs ``lab`` (by column)."""
        R_mm, w_snapped = lab["R-mm"], snap.w_snapped_over_R
        return cls(
            theta_deg=lab["theta-deg"],
            R_over_h=R_over_h,
            nu=lab["nu"],
            sc_deg=lab["sc-deg"],
            rim=rim,
            elements=snap.snapping.model.elements,
            dp_s_over_E=snap.dp_s_over_E,
            dp_s_over_dp_b=snap.snapping.lam_s,
            prefactor=snap.prefactor,
            w_s_over_R=snap.w_s_over_R,
            bistable=snap.bistable,
            w_snapped_over_R=w_snapped,
            R_mm=R_mm,
            h_mm=h_mm,
            E_MPa=lab["E-MPa"],
            dp_s_Pa=snap.dp_s,
            w_s_mm=snap.w_s_over_R * R_mm,
            w_snapped_mm=None if w_snapped is None else w_snapped * R_mm,
            seconds=snap.seconds,
        )


_MODES = "with --modes: "


@dataclass(frozen=True)
class ShellModes(Result):
    """``skfsi shell --modes``: the harmonic check along the path and Koiter's estimate."""

    axisymmetric_holds: bool = quantity(
        "", _MODES + "no wave number n >= 1 becomes unstable before the snap"
    )
    asymmetric_n: int | None = quantity(
        "", _MODES + "the wave number that becomes unstable first (null: none)"
    )
    asymmetric_dp_over_dp_s: float | None = quantity(
        "", _MODES + "its bifurcation pressure over the axisymmetric snapping pressure"
    )
    asymmetric_dp_Pa: float | None = quantity("Pa", _MODES + "the bifurcation pressure for this E")
    asymmetric_w_over_R: float | None = quantity(
        "", _MODES + "rim (free) or apex displacement there / R"
    )
    koiter_b: float | None = quantity(
        "",
        _MODES + "Koiter's post-buckling coefficient of that bifurcation, lam/lam_c = 1 + "
        "b xi^2 with xi the mode's largest normal deflection over h (< 0: unstable)",
    )
    koiter_alpha: float | None = quantity(
        "", _MODES + "its imperfection factor (1 for membrane prebuckling)"
    )
    imperfection_over_h: float | None = quantity(
        "", _MODES + "the imperfection amplitude of the estimate, / h"
    )
    imperfect_dp_over_dp_s: float | None = quantity(
        "",
        "with --modes, b < 0: Koiter's 2/3-power estimate of the snap of a shell with that "
        "imperfection in the mode's shape, over the axisymmetric snapping pressure",
    )
    modes_scanned: int = quantity("", _MODES + "the highest wave number checked")
    scan_stopped: str = quantity("", _MODES + "where and why the scan over n stopped")
    eigenvalues_at_fold: dict = quantity(
        "E h/R^2",
        _MODES + "each n's smallest eigenvalue of its tangent at the snap (n = 0: zero, the fold)",
    )
    harmonic_seconds: float = quantity("s", _MODES + "time of the check")
    snap_n: int | None = quantity(
        "",
        _MODES + "the wave number of the snap along the path the shell takes (0: the "
        "axisymmetric fold; n: the ovalised branch's limit point or a secondary bifurcation "
        "on it; null: the branch reached neither)",
    )
    snap_dp_over_dp_s: float | None = quantity(
        "",
        _MODES + "the pressure of that snap over the axisymmetric snapping pressure (1 where "
        "axisymmetry holds)",
    )
    snap_dp_Pa: float | None = quantity("Pa", _MODES + "the snap's pressure for this E")
    snap_end: str | None = quantity("", _MODES + "how the ovalised branch ended")
    snap_xi: float | None = quantity(
        "", _MODES + "the mode's largest normal deflection at the snap / h"
    )
    snap_w_over_R: float | None = quantity(
        "", _MODES + "rim (free) or apex displacement at the snap / R"
    )
    snap_harmonics: int | None = quantity(
        "", _MODES + "the wave numbers 0, n, ..., (K-1) n kept: K"
    )
    snap_seconds: float | None = quantity("s", _MODES + "time of following the ovalised branch")


@dataclass(frozen=True)
class ValveReport(Result):
    """``skfsi valve``: a :class:`~skfsi.flow.ValveResult` with its cap's opening in
    degrees and the comparison with eq. 4 (the flow solver does not grade itself)."""

    xi: float = _like(ValveResult, "xi")
    theta_deg: float = quantity("deg", "opening of the rigid cap")
    L: float = _like(ValveResult, "L")
    S_bar: float = _like(ValveResult, "S_bar")
    S_bar_theory: float = quantity("", "eq. 4 (corrected): the fully developed jump per length")
    entrance: float = quantity(
        "mu Umax/Rc", "(S_bar - S_bar_theory) L: the part that does not grow with L"
    )
    dp_before: float = _like(ValveResult, "dp_before")
    dp_after: float = _like(ValveResult, "dp_after")
    dofs: int = _like(ValveResult, "dofs")
    seconds: float = _like(ValveResult, "seconds")


    @classmethod
    def of(cls, res: ValveResult, theta_deg: float, S_bar_theory: float) -> ValveReport:
        return cls(
            xi=res.xi,
            theta_deg=theta_deg,
            L=res.L,
            S_bar=res.S_bar,
            S_bar_theory=S_bar_theory,
            entrance=(res.S_bar - S_bar_theory) * res.L,
            dp_before=res.dp_before,
            dp_after=res.dp_after,
            dofs=res.dofs,
            seconds=res.seconds,
        )


@dataclass(frozen=True)
class SnapScene(Result):
    """``skfsi snap``: the scene whose thresholds it reports, and its own flow rate."""

    delta: float = quantity("", "confinement R sin(theta) / Rc")
    h_over_R: float = quantity("", "slenderness h/R")
    theta_deg: float = quantity("deg", "opening half-angle")
    Q_ml_min: float = quantity(
        "mL/min", "flow rate of the scene (--Q-ml-min), compared with each threshold"
    )
    cauchy: float = quantity("", "Cauchy number of the scene at that flow rate")


    @classmethod
    def of(cls, scene: Scene, theta_deg: float) -> SnapScene:
        """``scene``'s, with its opening as given (``theta_deg``, not converted back)."""
        return cls(
            delta=scene.delta,
            h_over_R=scene.h_over_R,
            theta_deg=theta_deg,
            Q_ml_min=scene.scales.Q_ml_min(scene.flow.Umax),
            cauchy=scene.cauchy,
        )


@dataclass(frozen=True)
class LevelChoice(Result):
    """``skfsi snap --within``: the accuracy asked for and what the chosen level gives."""

    within: float = quantity("", "the accuracy asked for (with --within)")
    deviation_bound: float = quantity(
        "", "the chosen level's largest deviation from level 3 over the grid"
    )



@dataclass(frozen=True)
class LoopReport(Result):
    """``skfsi loop``: the scene's valve and a :class:`~skfsi.coupling.valve.LoopResult`
    in the report's order, with the hysteresis and the comparison with eq. 4 (the solver
    does not grade itself)."""

    delta: float = quantity("", "confinement R sin(theta) / Rc")
    xi: float = quantity("", "inner tube radius ratio Ri / Rc (--xi)")
    gap_mm: float = quantity("mm", "axial distance from the undeformed rim to the lip (--gap-mm)")
    L_mm: float = quantity("mm", "inner tube length, lip to outlet (--L-mm)")
    level: int = _like(LoopResult, "level")
    contact: str = _like(LoopResult, "contact")
    lip_mm: float = _like(LoopResult, "lip_mm")
    snap_Q_ml_min: float = _like(LoopResult, "snap_Q_ml_min")
    rim_reaches_lip: bool = _like(LoopResult, "rim_reaches_lip")
    lift_Q_ml_min: float | None = _like(LoopResult, "lift_Q_ml_min")
    reset_Q_ml_min: float | None = _like(LoopResult, "reset_Q_ml_min")
    hysteresis_ml_min: float | None = quantity(
        "mL/min", "snap_Q_ml_min - reset_Q_ml_min", optional=True
    )
    S_Pa_per_m: float = _like(LoopResult, "S_Pa_per_m")
    S_bar: float = _like(LoopResult, "S_bar")
    S_bar_theory: float = quantity(
        "", "eq. 4 (Poiseuille in both channels) at xi, for comparison"
    )
    seal_force_snap_N: float | None = _like(LoopResult, "seal_force_snap_N")
    seal_mode: str | None = _like(LoopResult, "seal_mode")
    w_snap_over_R: float = _like(LoopResult, "w_snap_over_R")
    w_reset_over_R: float | None = _like(LoopResult, "w_reset_over_R")
    flow_solves: int = _like(LoopResult, "flow_solves")
    seconds: float = _like(LoopResult, "seconds")
    Q_ml_min: np.ndarray = _like(LoopResult, "Q_ml_min")
    branch: tuple[str, ...] = _like(LoopResult, "branch")
    w_over_R: np.ndarray = _like(LoopResult, "w_over_R")
    dp_inner_Pa: np.ndarray = _like(LoopResult, "dp_inner_Pa")
    dp_total_Pa: np.ndarray = _like(LoopResult, "dp_total_Pa")
    seal_force_N: np.ndarray = _like(LoopResult, "seal_force_N")
    leak_ml_min: np.ndarray | None = _like(LoopResult, "leak_ml_min")
    notes: tuple[str, ...] = _like(LoopResult, "notes")

    @classmethod
    def of(cls, res: LoopResult, scene: Scene, notes: tuple[str, ...]) -> LoopReport:
        """The report of ``res``, the loop of ``scene``; ``notes`` its notes as the
        command says them (in flow rates)."""
        own = {f.name for f in fields(cls)} - {o.key for o in outputs(LoopResult)}
        reset = res.reset_Q_ml_min
        return cls(
            delta=scene.delta,
            xi=scene.xi,
            gap_mm=scene.gap / MM,
            L_mm=scene.inner_tube.length / MM,
            hysteresis_ml_min=None if reset is None else res.snap_Q_ml_min - reset,
            S_bar_theory=valve_S_bar(scene.xi),
            **{f.name: getattr(res, f.name) for f in fields(cls) if f.name not in own | {"notes"}},
            notes=tuple(notes),
        )

