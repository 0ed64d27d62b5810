"""``skfsi drag``'s result in the user's units: :class:`DragReport`.

Apart from :mod:`skfsi.reports` (which re-exports it) because it needs the flow only:
importing the other reports imports the shell, the coupling and with it scipy.integrate
and scipy.optimize, which the drag's new process does not use.
"""

from __future__ import annotations

from dataclasses import dataclass

from .flow import DragEstimate, FlowSolution, drag_parts
from .result import Result, like, quantity
from .theory import gamma

__all__ = ["DragReport"]


@dataclass(frozen=True)
class DragReport(Result):
    """``skfsi drag``: the drag of a disk or cap on a graded mesh refined to ``rtol``
    (:class:`~skfsi.flow.DragEstimate`) or on one structured mesh, with eq. 2's series
    and the traction's drag for comparison (dimensionless)."""

    delta: float = quantity("", "confinement R_p / Rc")
    theta_deg: float | None = quantity("deg", "opening of the cap (null: the flat disk)")
    mesh: str = quantity("", "graded (Delaunay, refined to rtol) or structured (with --h-rim)")
    h_rim: float | None = quantity(
        "Rc", "element size at the rim of the structured mesh (with --h-rim)"
    )
    rtol: float | None = quantity("", "the target relative error of Gamma (graded meshes)")
    gamma: float = quantity(
        "",
        "measured confinement factor drag / (16 mu Umax R_p): on the graded meshes the "
        "adjoint-corrected one (the next element degree's drag)",
    )
    gamma_error_estimate: float | None = quantity(
        "", "estimated relative error of gamma (null: structured)"
    )
    gamma_uncorrected: float = quantity("", "the mesh's own Gamma, before the adjoint correction")
    gamma_uncorrected_error_estimate: float | None = quantity(
        "", "estimated relative error of gamma_uncorrected (null: structured)"
    )
    gamma_corrected: float | None = quantity(
        "", "gamma, the adjoint-corrected drag (null: structured)"
    )
    gamma_pressure: float = quantity(
        "", "the part of gamma_uncorrected from the pressure (projected)"
    )
    gamma_shear: float = quantity("", "the part of gamma_uncorrected from the viscous traction")
    gamma_series: float = quantity("", "eq. 2's series for the disk, for comparison")
    gamma_traction: float = quantity("", "Gamma from integrating the traction over the obstacle")
    dp: float = like(FlowSolution, "dp")
    dp_inlet_outlet: float = quantity(
        "mu Umax/Rc", "mean inlet pressure minus mean outlet pressure"
    )
    dofs: int = quantity("", "velocity and pressure unknowns (of the finest mesh)")
    mesh_min_angle_deg: float = quantity("deg", "smallest angle of the mesh's triangles")
    seconds: float = quantity("s", "time of meshing and solving (all meshes)")
    seconds_stages: dict = quantity("s", "time per stage")

    @classmethod
    def of(
        cls,
        sol: FlowSolution,
        est: DragEstimate | None,
        delta: float,
        theta_deg: float | None,
        h_rim: float | None,
        rtol: float,
        seconds: float,
    ) -> DragReport:
        """The report of the solve ``sol`` (graded: with its estimate ``est``; structured,
        ``est`` None, on the mesh of rim size ``h_rim``) taking ``seconds`` in all."""
        pressure, shear = drag_parts(sol)
        scale = 16 * sol.R_p
        return cls(
            delta=delta,
            theta_deg=theta_deg,
            mesh="graded" if est is not None else "structured",
            h_rim=h_rim,
            rtol=rtol if est is not None else None,
            gamma=sol.gamma if est is None else est.gamma,
            gamma_error_estimate=None if est is None else est.gamma_error_estimate,
            gamma_uncorrected=sol.gamma,
            gamma_uncorrected_error_estimate=(
                None if est is None else est.gamma_uncorrected_error_estimate
            ),
            gamma_corrected=None if est is None else est.gamma_corrected,
            gamma_pressure=pressure / scale,
            gamma_shear=shear / scale,
            gamma_series=gamma(delta),
            gamma_traction=sol.drag_traction / scale,
            dp=sol.dp,
            dp_inlet_outlet=sol.pressure_drop(),
            dofs=sol.dofs,
            mesh_min_angle_deg=sol.tube.quality()["min_angle_deg"],
            seconds=seconds,
            seconds_stages=sol.seconds,
        )
