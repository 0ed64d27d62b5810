"""Validity ranges and size limits: the one place where skfsi says what it accepts.

Two kinds of bound live here. *Validity ranges* are physics: outside them a model is
not trustworthy, and skfsi warns (:class:`~skfsi.checks.SkfsiWarning`) or refuses
with a ``ValueError`` that names the parameter. *Size limits* are resources: a
problem estimated to exceed them is refused before it is built, so that bad input
never turns into a hang or a memory blow-up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .checks import MAGNITUDE_MAX, MAGNITUDE_MIN, in_range

__all__ = [
    "ModelRange",
    "FLOW_DELTA",
    "SERIES_DELTA",
    "VALVE_XI",
    "H_OVER_R_MIN",
    "H_OVER_R_MAX",
    "THIN_SHELL_LIMIT",
    "STOKES_RE_LIMIT",
    "BISTABILITY_THRESHOLD",
    "bistability_threshold",
    "MAGNITUDE_MIN",
    "MAGNITUDE_MAX",
    "DELTA_FE_MAX",
    "GAP_MIN",
    "DELTA_SERIES_MAX",
    "SERIES_TOLERANCE",
    "DELTA_SERIES_WARN",
    "PREFACTOR_MAX",
    "XI_VALVE_MIN",
    "XI_VALVE_MAX",
    "XI_DELTA_RTOL",
    "L_VALVE_MIN",
    "L_VALVE_MAX",
    "VALVE_L",
    "VALVE_GAP_MAX",
    "H_RIM_MIN",
    "H_RIM_MAX",
    "H_RIM_CONVERGED",
    "FLOW_DOFS_MAX",
    "SHELL_ELEMENTS_MAX",
    "HARMONIC_MODES",
    "HARMONIC_MODES_MAX",
    "graded_count",
    "flow_mesh_size",
    "check_flow_size",
    "DESIGN_THETA_DEG",
    "DESIGN_THETA_RANGE_DEG",
    "DESIGN_XI",
    "DESIGN_DELTA_RANGE",
    "DESIGN_H_OVER_R_MIN",
    "DESIGN_RTOL",
    "DESIGN_ACCEPT",
    "DESIGN_EVALUATIONS_MAX",
    "DESIGN_OVERLAP",
    "ACCELERATIONS",
    "ACCELERATION",
    "COUPLING_TOL",
    "COUPLING_TOL_MAX",
    "OMEGA_RANGE",
    "FLOW_SIZE_RANGE",
]

#: Smallest h/R accepted: thinner shells are membranes, and their bending stiffness
#: (~h^3) leaves the range where double precision resolves it next to stretching (~h);
#: the shell's default mesh would also need thousands of elements.
H_OVER_R_MIN = 1e-5
#: Largest h/R accepted by any model: beyond it a "shell" is a thick plate.
H_OVER_R_MAX = 0.2
#: h/R above which first-order (Kirchhoff-Love) thin-shell theory is strained: a warning.
THIN_SHELL_LIMIT = 0.05
#: Reynolds number 2 rho Umax Rc / mu up to which the paper's SI (Fig. S2b) finds
#: inertia negligible for a disk in a tube (confirmed by ``validation/figS2b.py``).
STOKES_RE_LIMIT = 2.0
#: theta / sqrt(h/R) below which a free-rim cap does not stay inverted at zero load,
#: measured with skfsi's shell model (``validation/shell_benchmarks.py``, independent of
#: h/R): 3.31 for nu = 0.5 and 3.01 for nu = 0.3. The paper quotes 3.1.
BISTABILITY_THRESHOLD = 3.31

# --- magnitudes ---------------------------------------------------------------------

# Every dimensional input's bounds, MAGNITUDE_MIN and MAGNITUDE_MAX, are the checks' own
# (skfsi.checks.magnitude applies them, on the ground floor); imported above, named here too.

# --- confinement delta = R sin(theta) / Rc, per model --------------------------------

#: Largest confinement of the flow models (``skfsi drag``, ``skfsi valve``, whose cap rim
#: sits at delta = xi) and of the converged FE Gamma table ``theory.GAMMA_FE``: the flow
#: meshes stop here (the gap 1 - delta is then 1/20 of the tube radius). Above it
#: ``theory.predict`` reports ``gamma_fe`` and ``F_fe`` as None (null in JSON) and warns.
DELTA_FE_MAX = 0.95
#: Narrowest gap that the graded flow mesher accepts between a deformed obstacle and the
#: tube wall (in Rc: a fifth of DELTA_FE_MAX's gap), or between two parts of the
#: obstacle that its meridian brings close (a rim curling back onto the cap; in units of
#: the obstacle's largest radius). A coupled
#: shell may go beyond DELTA_FE_MAX as it deforms (the theta = 90 deg, delta = 0.95
#: hemisphere's inverting rim bulges out to r = 0.96); at 1 % of Rc the flow is a
#: lubrication problem and contact (not modelled) is near, so the mesher refuses.
GAP_MIN = 0.01
#: Relative shortfall of eq. 2's drag series against the converged FE Gamma above which
#: ``theory.predict`` warns.
SERIES_TOLERANCE = 0.05
#: The delta at which the series falls SERIES_TOLERANCE below the FE table (from
#: ``theory.GAMMA_FE``; ``tests/test_theory.py`` recomputes it): -2.7 % at 0.6, -5.9 % at
#: 0.7, -28 % at 0.95.
DELTA_SERIES_WARN = 0.679
#: Largest confinement accepted by the closed form at all. Beyond the FE table the series
#: is unverified and already 28 % low at 0.95; as delta -> 1 its (1 - delta)^-2 diverges
#: (4e31 at delta = 1 - 1e-16) and the gap of 1 % of Rc is a lubrication problem the
#: series does not describe: a Q_cr from it would be a silent wrong number.
DELTA_SERIES_MAX = 0.99

#: Largest snapping prefactor c in dp_s = c theta dp_b accepted: the measured table
#: (bistable shells, ``skfsi/data/snap_prefactor.csv``) spans 0.159-0.533 and the paper's
#: Fig. 2c 0.09-0.25; c = 10 is already twenty times the largest measured value.
PREFACTOR_MAX = 10.0

# --- the coaxial valve (``skfsi valve``) ----------------------------------------------

#: Smallest xi = Ri / Rc of the FE valve. The jump S L over a 10 Rc tube is then 1.3e-4
#: of the pressure drop (7e-6 at xi = 0.05), and the FE per-length jump (two tube
#: lengths, L = 10 and 20, default mesh) misses eq. 4 by 4 % at xi = 0.1, 15 % at 0.05
#: and 83 % at 0.02 (1.5 % at 0.15, 0.1 % at 0.3): below 0.1 the mesh does not resolve
#: S. Measured with ``skfsi.flow.valve`` at a 53 deg cap, commit a5fb39b. (A single
#: tube's S_bar also holds the part that does not grow with L: at L = 10 it is -6 % of
#: S_bar at xi = 0.5, -16 % at 0.4, -65 % at 0.3; ``skfsi valve`` warns above 10 %.)
XI_VALVE_MIN = 0.1
#: Largest xi of the FE valve: the cap's rim sits on the inner tube, so delta = xi.
XI_VALVE_MAX = DELTA_FE_MAX
#: Relative excess of xi over delta taken as xi = delta (the rim on the lip): the
#: round-off of a scene given in printed numbers (``--Rc-mm 15.762543`` for delta = 0.76
#: is 2.5e-9 short; the designer's report prints the shell to 7 digits, 5e-7). Far
#: below the flow mesher's narrowest gap, GAP_MIN = 1e-2 Rc.
XI_DELTA_RTOL = 1e-6
#: Shortest inner tube / Rc of the coupled valve: the shortest validated
#: (``validation/valve_threshold.py``'s L sweep, 2.5-40 Rc; a tube of 1e-9 mm once hung
#: the loop's mesher).
L_VALVE_MIN = 2.5
#: Longest inner tube / Rc. The entrance part of S_bar falls like 1/L: at xi = 0.95
#: (``skfsi valve --xi 0.95 --L 10`` and ``30``: S_bar 24528.9 and 24582.6, 48k and 82k
#: dofs, 3.4 and 4.5 s, 0.54 and 0.82 GB) it extrapolates to 0.03 % of S at L = 100.
L_VALVE_MAX = 100.0
#: The inner tube's length / Rc where none is given (``--L-mm``, the designer's valve):
#: the paper gives only "half of the outer channel".
VALVE_L = 10.0
#: Largest axial distance from the undeformed rim to the inner tube's lip (``--gap-mm``),
#: in Rc. A Stokes disturbance of Poiseuille flow decays exponentially along a tube, on
#: the scale of its radius: a lip this far downstream meets Poiseuille flow again, and a
#: longer gap only adds mesh (``validation/valve_threshold.py`` shows the threshold
#: reaching the open tube's as the gap grows).
VALVE_GAP_MAX = 30.0

# --- the flow mesh (``--h-rim``) --------------------------------------------------------

#: Range of the element size at the rim / Rc accepted by the flow commands. Below 1e-5
#: the thin rows next to the rim row stall the convergence and the error grows; above
#: 0.08 the rim is coarser than the mesh's largest element (``MeshSpec.h_max``).
H_RIM_MIN = 1e-5
H_RIM_MAX = 0.08
#: The h_rim range in which the default mesher converges: the delta = 0.6 disk's Gamma is
#: within 0.1 % of the converged ``theory.GAMMA_FE`` (5.403039). Measured (structured
#: mesher, commit a5fb39b): +0.52 % at 1e-5, +0.22 % at 3e-5, +0.083 % at 1e-4, +0.034 %
#: at 2e-4, -0.019 % at 5e-4 (default), -0.067 % at 1e-3, -0.16 % at 2e-3, -0.98 % at
#: 1e-2, -7.4 % at 0.08. Outside it the commands warn.
H_RIM_CONVERGED = (1e-4, 1e-3)

# --- the valve designer (``skfsi design``, :mod:`skfsi.design`) ---------------------------

#: Default opening half-angle of a designed shell, deg. Deeper caps are more bistable
#: (theta / sqrt(h/R) grows with theta) and reset at a larger reverse flow, but the
#: viscous shear, which level 2 leaves out, grows with depth: level 2 is within 3-6 % of
#: level 3 at 25 deg, 6-15 % at 35 deg, 12-31 % at 45 deg (``validation/fig4.py``).
#: 35 deg keeps the level-2 design within ~15 % of level 3 and, for the paper's
#: silicone shells (h/R ~ 0.01), a bistability ~1.7 times the threshold.
DESIGN_THETA_DEG = 35.0
#: Opening angles the designer searches when theta is the free parameter, deg: the
#: level-rule grid of ``validation/fig4.py`` (25-75 deg, measured deviations per level).
#: Above it, at 90 deg, the coupled thresholds exist (the rim curls back towards the axis
#: as the shell inverts, which the graded mesher takes) but level 2 is 2.2-4x level 3.
DESIGN_THETA_RANGE_DEG = (25.0, 75.0)
#: Default inner-tube ratio Ri/Rc of the valve: the paper's first coaxial set-up (Fig. 5).
DESIGN_XI = 0.76
#: Confinements delta = R sin(theta) / Rc the designer accepts: the flow models' range
#: (``DELTA_FE_MAX``) from above; below 0.1 the shell barely obstructs the channel (the
#: flow's load is ~Gamma(0) = 1 times the unbounded disk's, the valve seals a tube of
#: less than a tenth of the channel). The designer's delta is at least xi (the rim over
#: the inner tube), by default xi + DESIGN_OVERLAP and wider until the valve seals.
DESIGN_DELTA_RANGE = (0.1, DELTA_FE_MAX)
#: Thinnest shell the designer proposes, h/R: the measured snap-prefactor table stops
#: at 0.002 (``skfsi/data/snap_prefactor.csv``) and the default shell mesh then has
#: ~5 theta / sqrt(h/R) = 70-140 elements.
DESIGN_H_OVER_R_MIN = 0.002
#: Relative tolerance the level-2 correction aims at, and the largest deviation of the
#: confirmed Q_cr from the target accepted (the issue's 5 %); above it the design fails
#: with a named error rather than returning a shell that does not meet the target.
DESIGN_RTOL = 0.005
DESIGN_ACCEPT = 0.05
#: Most confirming (level 2/3) threshold evaluations of the correction (~1-2 s each).
DESIGN_EVALUATIONS_MAX = 6
#: The rim's overlap with the lip, delta - xi (Rc), the designer tries first where delta
#: is its to choose, and its step: a rim on the lip's radius (delta = xi) is held by no
#: frictionless lip (the snapped cap slips into the inner tube, ``docs/guide/valve.md``),
#: so the designer runs the valve's loop on its design and widens the overlap by this
#: step until the loop seals (``skfsi.design``).
DESIGN_OVERLAP = 0.04

# --- problem sizes --------------------------------------------------------------------

#: Largest Taylor-Hood system (velocity + pressure dofs) a flow command builds. Measured on
#: 2 cores / 24 GB (SuperLU): 5.6e4 dofs 0.4 GB, 2.1e5 dofs 1.3 GB and ~7 s per solve,
#: 5.5e5 dofs 4 GB and ~34 s per solve. 2.5e5 keeps one command under ~2 GB and ~20 s.
FLOW_DOFS_MAX = 250_000
#: Most shell elements ``skfsi shell`` builds (given by ``--elements`` or by the default
#: mesh, which grows like theta / sqrt(h/R): 2484 at theta = 90 deg, h/R = 1e-5).
#: Measured (theta 60 deg, R/h 50, 2 cores): 100 elements 1.4 s, 200 2.8 s, 400 3.9 s
#: and 0.2 GB, 800 64 s and 0.4 GB; 2000 take 6 min and 1.7 GB.
SHELL_ELEMENTS_MAX = 400
#: Largest circumferential wave number the harmonic bifurcation check scans (``--modes``;
#: :func:`skfsi.shell.harmonic.along_path` goes on past ``--modes`` while the eigenvalue at
#: the fold still falls, up to here). Each wave number costs one banded factorisation per
#: path point; at n = 100 the waves around a rim of radius 0.5 R are 0.03 R long, the size
#: of the default meridian elements of an h/R = 0.01 cap, which no longer resolve them.
HARMONIC_MODES_MAX = 100
#: Wave numbers scanned when no number is given (``--modes`` alone, and the designer's
#: check), on from there while the eigenvalue at the fold still falls.
HARMONIC_MODES = 8


def bistability_threshold(nu: float) -> float:
    """Measured bistability threshold of theta / sqrt(h/R) (linear in nu through 0.3 and 0.5)."""
    return 3.01 + (BISTABILITY_THRESHOLD - 3.01) * (nu - 0.3) / 0.2


def graded_count(length: float, h0: float, growth: float, h_max: float) -> float:
    """Elements covering ``length`` with sizes h0 growth^k capped at h_max (closed form).

    No loop and no array: it is safe for any finite input, e.g. a tube 1e300 long.
    """
    if length <= h0:
        return 1.0
    k = max(0.0, math.log(h_max / h0) / math.log(growth))  # steps until the cap
    covered = h0 * (growth**k - 1.0) / (growth - 1.0)
    if length <= covered:
        return math.log1p(length * (growth - 1.0) / h0) / math.log(growth)
    return k + (length - covered) / h_max


def flow_mesh_size(
    rim_radius: float,
    curve_length: float,
    spec: object,
    inner_length: float | None = None,
    inner_offset: float = 0.0,
) -> tuple[float, float]:
    """Estimated (triangles, Taylor-Hood dofs) of a flow mesh, before it is built.

    Lengths in Rc: ``rim_radius`` is the obstacle's rim radius (delta, or xi for the
    valve), ``curve_length`` its meridian's length, ``inner_length`` the inner tube's
    length (the valve) or None and ``inner_offset`` the distance from the obstacle's
    upstream end to the inner tube's start; ``spec`` a :class:`skfsi.mesh.MeshSpec`. It counts the
    rows of the obstacle's grid column and the columns of the graded rows like the
    structured mesher does (``tests/test_cli.py`` checks it against built meshes): the
    triangles are ~2 rows x columns, the P2-P1 dofs ~9 per vertex.
    """
    h, g, hmax = spec.h_rim, spec.growth, spec.h_max
    gap = max(1.0 - rim_radius, 1e-300)
    rows = graded_count(curve_length, h, g, hmax) + graded_count(gap, min(h, gap / 4), g, hmax)
    far = max(spec.L_in, spec.L_out)
    n_x = graded_count(far, h, g, far)  # each block's rows grow from h_rim at the column
    cols = n_x
    if inner_length is None:
        cols += n_x
    else:
        along = 4.0 * gap  # the mesher's MAX_ALONG_TUBE (1 - Ri)
        cols += 2.0 * graded_count(inner_length / 2.0, h, g, along)  # the tube ends on the outlet
        if inner_offset > 0.0:  # graded from both ends between the obstacle and the tube
            cols += 2.0 * graded_count(inner_offset / 2.0, h, g, inner_offset / 2.0)
    vertices = (rows + 1.0) * (cols + 2.0)
    return 2.0 * rows * cols, 9.0 * vertices


def check_flow_size(what: str, dofs: float) -> None:
    """Refuse a flow problem estimated above :data:`FLOW_DOFS_MAX`; ``what`` names its inputs."""
    if not dofs <= FLOW_DOFS_MAX:
        raise ValueError(
            f"{what}: the flow mesh would have ~{dofs:.2g} dofs, above the limit "
            f"FLOW_DOFS_MAX = {FLOW_DOFS_MAX:.3g} (~2 GB and ~20 s on 2 cores; "
            "skfsi.limits): choose a shorter tube or a coarser --h-rim"
        )


@dataclass(frozen=True)
class ModelRange:
    """A model's range of validity in one input, declared once: the error it raises
    names the model whose range binds (the closed form's delta goes to 0.99, the flow
    models' to 0.95)."""

    model: str
    name: str
    lo: float
    hi: float
    lo_open: bool
    hi_open: bool
    why: str

    def check(self, value: object, *, lo_open: bool | None = None, hi: float | None = None,
              hi_text: str | None = None, why: str | None = None) -> float:  # fmt: skip
        """``value`` in the range, or a ``ValueError`` naming it, the model and why;
        ``lo_open``, ``hi`` (a tighter upper bound, ``hi_text`` as it is said) and
        ``why`` where a caller's use narrows it."""
        return in_range(
            self.name,
            value,
            self.lo,
            self.hi if hi is None else hi,
            lo_open=self.lo_open if lo_open is None else lo_open,
            hi_open=self.hi_open,
            hi_text=hi_text,
            why=f"the range of {self.model}: {self.why if why is None else why}",
        )


#: The flow models' confinement (levels 1-3, ``skfsi drag``, ``skfsi valve``).
FLOW_DELTA = ModelRange(
    "the flow models (levels 1-3)",
    "delta",
    0.0,
    DELTA_FE_MAX,
    True,
    False,
    "the flow meshes stop at a gap 1 - delta of 1/20 of the tube radius "
    "(skfsi.limits.DELTA_FE_MAX)",
)
#: The closed form's confinement (level 0: eq. 2's series).
SERIES_DELTA = ModelRange(
    "the closed form (level 0)",
    "delta",
    0.0,
    DELTA_SERIES_MAX,
    False,
    False,
    "the confinement R sin(theta) / Rc is beyond eq. 2's drag series, which is 28 % low "
    "already at 0.95 and diverges as delta -> 1 (skfsi.limits.DELTA_SERIES_MAX)",
)
#: The valve's inner tube (its flow models and designer).
VALVE_XI = ModelRange(
    "the valve models",
    "xi",
    XI_VALVE_MIN,
    XI_VALVE_MAX,
    False,
    False,
    "below 0.1 the mesh does not resolve the jump S (less than 1e-4 of the pressure "
    "drop), above 0.95 the cap's rim (delta = xi) leaves the flow meshes' range "
    "(skfsi.limits.XI_VALVE_MIN/MAX)",
)


def flow_delta(delta: float) -> float:
    """``delta`` in the flow models' range (0, :data:`DELTA_FE_MAX`], or a named error."""
    return FLOW_DELTA.check(delta)


#: The coupling's fixed-point accelerations (:mod:`skfsi.coupling.acceleration`), here
#: so that the command line and the sweep can offer them without importing the solvers.
ACCELERATIONS = ("constant", "aitken", "iqn-ils")
#: The default acceleration.
ACCELERATION = "iqn-ils"
#: The coupling's default tolerance (the relative change of the interface traction per
#: pass) and the largest accepted: ``validation/coupling_convergence.py`` finds the
#: threshold within 3e-5 of its tol = 1e-6 value at 1e-4.
COUPLING_TOL = 1e-4
COUPLING_TOL_MAX = 0.1
#: Relaxation factors accepted (``--omega``, ``CouplingOptions.omega``), open: a relaxed
#: pass ``x + omega r`` contracts an eigencomponent of the pass's Jacobian with eigenvalue
#: ``m < 1`` for ``0 < omega < 2 / (1 - m)``, which is below 2 for every ``m < 0``.
OMEGA_RANGE = (0.0, 2.0)
#: Size factors of the graded flow mesh accepted by the coupled commands (``--flow-size``,
#: :class:`skfsi.mesh.GradedSpec`'s ``size``): the dofs grow like ``size^-2`` from ~9e3 at 1,
#: so 0.2 is ~2.3e5 dofs, at ``FLOW_DOFS_MAX``; above 2 the rim is no longer graded.
FLOW_SIZE_RANGE = (0.2, 2.0)
