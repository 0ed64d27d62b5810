"""Validity ranges and size limits: the one place where skfsi says what it accepts.

Two kinds of bound live here. *Validity ranges* are physics: outside them a model is
not trustworthy, and skfsi warns (:class:`~skfsi.checks.SkfsiWarning`) or refuses
with a ``ValueError`` that names the parameter. *Size limits* are resources: a
problem estimated to exceed them is refused before it is built, so that bad input
never turns into a hang or a memory blow-up.
"""

from __future__ import annotations

__all__ = [
    "H_OVER_R_MIN",
    "H_OVER_R_MAX",
    "THIN_SHELL_LIMIT",
    "STOKES_RE_LIMIT",
    "BISTABILITY_THRESHOLD",
    "bistability_threshold",
    "DELTA_FE_MAX",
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
#: inertia negligible for a disk in a tube (confirmed by ``validation/flow_inertia.py``).
STOKES_RE_LIMIT = 2.0
#: theta / sqrt(h/R) below which a free-rim cap does not stay inverted at zero load,
#: measured with skfsi's shell model (``validation/shell_benchmarks.py``, independent of
#: h/R): 3.31 for nu = 0.5 and 3.01 for nu = 0.3. The paper quotes 3.1.
BISTABILITY_THRESHOLD = 3.31
#: Largest confinement of the flow models: the converged FE Gamma table and the flow
#: meshes stop here (the gap 1 - delta is then 1/20 of the tube radius).
DELTA_FE_MAX = 0.95


def bistability_threshold(nu: float) -> float:
    """Measured bistability threshold of theta / sqrt(h/R) (linear in nu through 0.3 and 0.5)."""
    return 3.01 + (BISTABILITY_THRESHOLD - 3.01) * (nu - 0.3) / 0.2
