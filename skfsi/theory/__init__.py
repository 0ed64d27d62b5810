r"""Closed-form theory of flow-induced snapping (level 0 of the model hierarchy).

Everything here is a closed form in microseconds; each formula is re-derived
rather than copied, and where the paper's print disagrees with its own derivation
the docstring says so and the derivation is used.

Findings against the printed paper (each pinned by a test in ``tests/test_theory.py``):

* Eq. (1) prints ``dp_s ~ 0.16 theta Bbar (h/R)^2``, which is not a pressure
  (Bbar is a bending stiffness, N m). The intended law is
  ``dp_s = c theta dp_b`` with Zoelly's ``dp_b``, see :func:`dp_s`.
* Eq. (3) prints ``F = 0.1 pi theta sin(theta) R / (h Gamma)``. Setting
  ``dp_s = dp_W`` with ``c = 0.16`` gives ``F = (c / 16) pi theta sin(theta)
  R / (h Gamma) = 0.01 pi ...``: the printed constant is ten times too large. See
  :func:`critical_cauchy` for the derivation and the Fig. 1c evidence.
* Eq. (4) for ``S`` prints the two brackets in the wrong order, which makes the
  pressure-drop increase negative; see :func:`valve_S`.
* Main text and SI quote different Reynolds numbers for the same experiments
  (mean 0.2 vs 0.39, max 0.56 vs 1.12), a factor 2 (radius vs diameter).

The disk's drag (eq. 2's ``Gamma`` and the converged FE one) is
:mod:`skfsi.theory.drag`'s, re-exported here.
"""

from __future__ import annotations

import csv
import functools
import math
import warnings
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..checks import SkfsiWarning, in_range, positive
from ..limits import (
    DELTA_FE_MAX,
    PREFACTOR_MAX,
    SERIES_TOLERANCE,
    STOKES_RE_LIMIT,
)
from ..result import Result, quantity
from ..scales import ML_PER_MIN, poiseuille_umax, reynolds
from ..scene import Scene, fig1c_scene
from .drag import (
    GAMMA_FE,
    VAN_DYKE_D,
    dp_disk,
    dp_w,
    drag_w,
    gamma,
    gamma_fe,
    level1_umax_per_lam,  # noqa: F401  (re-exported: the coupling's level 1 reads it here)
    series_delta,
)

__all__ = [
    "VAN_DYKE_D",
    "SNAP_PREFACTOR",
    "PAPER_SNAP_PREFACTOR",
    "snap_prefactor",
    "PRINTED_F_CONSTANT",
    "gamma",
    "gamma_fe",
    "series_delta",
    "GAMMA_FE",
    "dp_w",
    "dp_disk",
    "drag_w",
    "dp_b",
    "dp_s",
    "critical_cauchy",
    "critical_umax",
    "critical_flow_rate",
    "valve_S",
    "valve_S_bar",
    "cauchy_uncertainty",
    "fig1c_cauchy",
    "TheoryResult",
    "predict",
]


#: Prefactor c of the snapping-pressure law dp_s = c theta dp_b, measured with skfsi's
#: shell model (``validation/prefactor_table.py``, ``skfsi/data/snap_prefactor.csv``): over
#: the 41 bistable shells of the table in the paper's experimental range (theta 25-90 deg,
#: h/R 0.01-0.03) the median is 0.198 (mean 0.229, range 0.159-0.533). The paper's
#: Fig. 2c gives 0.16 (range 0.09-0.25). c is not constant: it falls with h/R, so that
#: dp_s ~ (h/R)^n with n below Zoelly's 2 everywhere (n from the table's h/R = 0.01 and
#: 0.033 columns: 1.73-1.80 for theta 35-70 deg, 1.71 at 80, 1.65 at 85, 1.55 at 90 deg;
#: ~1.5 only near 90 deg), and it rises steeply with theta above 70 deg (0.23 at 70,
#: 0.53 at 90 deg for h/R = 0.01). ``tests/test_theory.py`` recomputes these numbers
#: from the table. :func:`snap_prefactor` interpolates the measured table instead.
SNAP_PREFACTOR = 0.20

#: The paper's average prefactor (Fig. 2c).
PAPER_SNAP_PREFACTOR = 0.16

#: The constant printed in the paper's closed form F = 0.1 pi theta sin(theta) R/(h Gamma).
PRINTED_F_CONSTANT = 0.1


def dp_b(E: float, h: float, R: float, nu: float = 0.5) -> float:
    """Zoelly's buckling pressure of a complete sphere, Pa.

    ``dp_b = 2 E (h/R)^2 / sqrt(3 (1 - nu^2))``, equal to ``Bbar / (h R^2)``.
    """
    E = positive("E", E)
    h = positive("h", h)
    R = positive("R", R)
    nu = in_range("nu", nu, -1.0, 0.5, hi_open=False)
    return 2.0 * E * (h / R) ** 2 / math.sqrt(3.0 * (1.0 - nu**2))


def dp_s(
    theta: float, E: float, h: float, R: float, nu: float = 0.5, prefactor: float = SNAP_PREFACTOR
) -> float:
    """Snapping pressure of a pole-held cap with a free rim, Pa.

    ``dp_s = c theta dp_b`` (paper eq. 1, corrected: the print writes Bbar in
    place of dp_b, which is dimensionally wrong). ``c`` is ``prefactor``.
    """
    theta = in_range("theta", theta, 0.0, math.pi, unit=" rad", hi_text="pi")
    return _prefactor_value(prefactor) * theta * dp_b(E, h, R, nu)


def _prefactor_value(prefactor: object) -> float:
    """A number in (0, PREFACTOR_MAX] (``skfsi.limits``), or ``ValueError`` naming it."""
    return in_range(
        "prefactor",
        prefactor,
        0.0,
        PREFACTOR_MAX,
        hi_open=False,
        why="the measured table spans 0.159-0.533 (skfsi.limits.PREFACTOR_MAX)",
    )


@functools.cache
def _prefactor_table() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    text = (resources.files("skfsi") / "data" / "snap_prefactor.csv").read_text()
    rows = list(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    data = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    th = np.unique(data["theta_deg"])
    hr = np.unique(data["h_over_R"])
    shape = (th.size, hr.size)
    c = data["prefactor"].reshape(shape)
    ok = (data["bistable"] == 1).reshape(shape) & np.isfinite(c)
    return th, np.log(hr), c, ok


def snap_prefactor(theta: float, h_over_R: float) -> float:
    """Measured prefactor ``c = dp_s / (theta dp_b)`` for nu = 0.5 (bilinear interpolation).

    From the table written by ``validation/prefactor_table.py`` (theta 20-90 deg,
    h/R 0.002-0.05, the 1D shell model with dp_s to ~1e-5; the interpolation error
    is below 1 % inside the table). Only bistable shells have a table value: a cap
    that does not stay inverted has no snap-through to speak of.
    """
    th_deg = math.degrees(in_range("theta", theta, 0.0, math.pi, unit=" rad", hi_text="pi"))
    ths, lhr, c, ok = _prefactor_table()
    in_range(
        "theta",
        th_deg,
        ths[0],
        ths[-1],
        lo_open=False,
        hi_open=False,
        unit=" deg",
        why="outside the measured table",
    )
    in_range(
        "h/R",
        h_over_R,
        math.exp(lhr[0]),
        math.exp(lhr[-1]),
        lo_open=False,
        hi_open=False,
        why="outside the measured table",
    )
    x = math.log(h_over_R)
    i = min(int(np.searchsorted(ths, th_deg, side="right")) - 1, ths.size - 2)
    j = min(int(np.searchsorted(lhr, x, side="right")) - 1, lhr.size - 2)
    u = (th_deg - ths[i]) / (ths[i + 1] - ths[i])
    v = (x - lhr[j]) / (lhr[j + 1] - lhr[j])
    weights = np.outer([1.0 - u, u], [1.0 - v, v])
    used = weights > 1e-9  # a point on a cell edge does not need the far corners
    if not ok[i : i + 2, j : j + 2][used].all():
        raise ValueError(
            f"theta/sqrt(h/R) = {theta / math.sqrt(h_over_R):.3g} is too small: "
            "the cap is not bistable there and has no tabulated snap-through"
        )
    return float((weights[used] * c[i : i + 2, j : j + 2][used]).sum())


def critical_cauchy(
    theta: float, delta: float, h_over_R: float, prefactor: float = SNAP_PREFACTOR
) -> float:
    r"""Critical Cauchy number ``F(theta, delta, h/R)`` from ``dp_s = dp_W``.

    Derivation. With the pressure scale ``p* = Bbar / R^3``, Zoelly's pressure
    is ``dp_b = Bbar / (h R^2) = p* R/h``, so ``dp_s / p* = c theta R/h``. The
    fluid stress is ``mu Umax / R = C_Y p*``, so with ``R_p = R sin(theta)``,
    ``dp_W / p* = 16 C_Y Gamma(delta) / (pi sin(theta))``. Equating:

    .. math::

        F = \frac{c}{16}\, \pi\, \theta \sin\theta\, \Gamma(\delta)^{-1} \frac{R}{h}.

    With the paper's ``c = 0.16`` the constant is ``c/16 = 0.01``; the paper's
    eq. (3) prints ``0.1``, ten times larger. The paper's own Fig. 1c experiment
    decides between them: R = 15 mm, h = 0.23 mm, theta = 30 deg, Rc = 12.5 mm,
    E = 1.1 MPa, mu = 1 Pa s snapped at Q = 100 mL/min, i.e. at
    ``C_Y = 0.0856`` (``delta = 0.6``, ``Gamma = 5.26``). The derived constant gives
    ``F = 0.102`` (``C_Y / F = 0.84``, a threshold of 119 mL/min, within the
    +-25 % uncertainty of ``C_Y`` from h and E, eqs. S1-S2); the printed one gives
    ``F = 1.02``, a threshold of 1190 mL/min, twelve times the flow at which the
    shell was seen to snap. skfsi therefore uses the derived constant.

    skfsi's default ``c`` is its own measurement, :data:`SNAP_PREFACTOR` = 0.20 (constant
    ``c/16 = 0.0125``); for the Fig. 1c shell the measured table gives ``c = 0.186``
    (:func:`snap_prefactor`), ``F = 0.118``, ``C_Y / F = 0.72``: still within 1.3
    standard uncertainties of ``C_Y``.

    Parameters
    ----------
    theta : float
        Opening half-angle, rad.
    delta : float
        Confinement ratio, in [0, 1).
    h_over_R : float
        Slenderness, in (0, 1).
    prefactor : float
        ``c`` in ``dp_s = c theta dp_b``; :data:`PAPER_SNAP_PREFACTOR` reproduces the
        paper.
    """
    theta = in_range("theta", theta, 0.0, math.pi, unit=" rad", hi_text="pi")
    h_over_R = in_range("h/R", h_over_R, 0.0, 1.0)
    c = _prefactor_value(prefactor)
    series_delta(delta)
    dp_s_scaled = c * theta / h_over_R  # dp_s / p*
    dp_w_per_cauchy = 16.0 * gamma(delta) / (math.pi * math.sin(theta))  # dp_W / (C_Y p*)
    return dp_s_scaled / dp_w_per_cauchy


def critical_umax(scene: Scene, prefactor: float = SNAP_PREFACTOR) -> float:
    """Centreline speed at which the closed form predicts snapping, m/s."""
    F = critical_cauchy(scene.shell.theta, scene.delta, scene.h_over_R, prefactor)
    return F / scene.scales.cauchy_per_umax


def critical_flow_rate(scene: Scene, prefactor: float = SNAP_PREFACTOR) -> float:
    """Flow rate at which the closed form predicts snapping, m^3/s."""
    return scene.scales.Q(critical_umax(scene, prefactor))


def _annulus_bracket(xi: float) -> float:
    """``1 - xi^4 - (1 - xi^2)^2 / ln(1/xi)``: annular Poiseuille flux / (pi dp Rc^4 / 8 mu L).

    It vanishes like ``4 eps^3 / 3`` as ``eps = 1 - xi -> 0`` and the direct form
    cancels catastrophically there, so a series is used for ``eps < 1e-2``.
    """
    eps = 1.0 - xi
    if eps < 1e-2:
        return 4.0 * eps**3 / 3.0 * (1.0 - eps / 2.0 + eps**2 / 60.0 + eps**3 / 120.0)
    return 1.0 - xi**4 - (1.0 - xi**2) ** 2 / math.log(1.0 / xi)


def valve_S_bar(xi: float) -> float:
    r"""Dimensionless jump of pressure drop per length of the coaxial valve.

    ``S_bar = S / (mu Umax / Rc^2)``. Derivation (SI, "Pressure drop theory for
    coaxial tubes"): before snapping the inner tube and the annulus share one
    pressure gradient ``G_b`` and carry ``Q``; after snapping the annulus alone
    carries ``Q`` at ``G_a``. With ``A = 1 - xi^4 - (1 - xi^2)^2 / ln(1/xi)``
    (annulus) and ``B = xi^4 + A`` (tube + annulus),

    .. math::

        G_b = \frac{8 \mu Q}{\pi R_c^4} B^{-1},\quad
        G_a = \frac{8 \mu Q}{\pi R_c^4} A^{-1},\quad
        S = G_a - G_b = \frac{8 \mu Q}{\pi R_c^4}\left(A^{-1} - B^{-1}\right) > 0,

    and ``Q = pi Rc^2 Umax / 2`` gives ``S_bar = 4 (1/A - 1/B)``. The paper's
    eq. (4) prints ``B^-1 - A^-1``, i.e. ``-S``: closing the inner tube can only
    raise the resistance, so the print has the brackets swapped. Limits:
    ``S_bar ~ 4 xi^4 / (1 - 1/ln(1/xi))^2 -> 0`` as ``xi -> 0`` and
    ``S_bar ~ 3 / (1 - xi)^3`` (narrow-gap annulus) as ``xi -> 1``.
    """
    xi = in_range("xi", xi, 0.0, 1.0)
    A = _annulus_bracket(xi)
    B = xi**4 + A
    return 4.0 * (1.0 / A - 1.0 / B)


def valve_S(xi: float, mu: float, Q: float, Rc: float) -> float:
    """Jump of pressure drop per unit length of the coaxial valve, Pa/m (eq. 4, corrected)."""
    Rc = positive("Rc", Rc)
    Umax = poiseuille_umax(positive("Q", Q), Rc)
    return valve_S_bar(xi) * positive("mu", mu) * Umax / Rc**2


def cauchy_uncertainty(
    mu: float,
    Umax: float,
    R: float,
    E: float,
    h: float,
    nu: float = 0.5,
    *,
    d_mu: float = 0.0,
    d_Umax: float = 0.0,
    d_R: float = 0.0,
    d_E: float = 0.0,
    d_h: float = 0.0,
) -> tuple[float, float]:
    """Cauchy number and its propagated standard uncertainty (SI eqs. S1-S2).

    First-order propagation of independent errors: the sensitivities are
    ``dC/dmu = C/mu``, ``dC/dUmax = C/Umax``, ``dC/dR = 2C/R``, ``dC/dE = -C/E``,
    ``dC/dh = -3C/h``, as printed. The relative uncertainty is therefore
    dominated by ``3 d_h / h``. Returns ``(C_Y, delta C_Y)``.
    """
    mu, Umax, R, E, h = (
        positive(n, v) for n, v in (("mu", mu), ("Umax", Umax), ("R", R), ("E", E), ("h", h))
    )
    C = mu * Umax / (dp_b(E, h, R, nu) * h)  # mu Umax R^2 / Bbar with Bbar = dp_b h R^2
    terms = (C / mu * d_mu, C / Umax * d_Umax, 2.0 * C / R * d_R, -C / E * d_E, -3.0 * C / h * d_h)
    return C, math.sqrt(sum(t * t for t in terms))


def fig1c_cauchy() -> tuple[float, float]:
    """The Fig. 1c experiment's C_Y at 100 mL/min and its standard uncertainty (SI eqs. S1-S2).

    :func:`skfsi.scene.fig1c_scene` (R = 15 mm, h = 0.23 mm, theta = 30 deg, Rc = 12.5
    mm, E = 1.1 MPa) snapped when the flow was raised to 100 mL/min. Uncertainties as the
    SI gives them: mu 5 %, E 0.1 MPa, h 2 % (camera) + 8 % (pole to rim) added linearly,
    and Umax half a 10 mL/min step of the ramp. Returns ``(C_Y, delta C_Y)``.
    """
    scene = fig1c_scene()
    sh = scene.shell
    d_umax = 0.5 * 10.0 * ML_PER_MIN / scene.scales.Q_per_umax
    return cauchy_uncertainty(
        scene.fluid.mu, scene.flow.Umax, sh.R, sh.E, sh.h, sh.nu,
        d_mu=0.05 * scene.fluid.mu, d_Umax=d_umax, d_E=0.1e6, d_h=0.10 * sh.h,
    )  # fmt: skip


@dataclass(frozen=True)
class TheoryResult(Result):
    """Closed-form prediction for one scene (SI units; ``Q_cr_ml_min`` in mL/min).

    ``gamma_fe`` and ``F_fe`` replace eq. 2's series by the converged FE Gamma; they are
    None above ``skfsi.limits.DELTA_FE_MAX`` = 0.95, where the FE table stops (and
    :func:`predict` warns). ``F``, ``Q_cr`` and ``Umax_cr`` follow the paper's closed form.
    Each field is an output with its unit and meaning (:func:`skfsi.result.outputs`;
    ``skfsi theory --help`` lists them).
    """

    Umax: float = quantity("m/s", "centreline speed of the Poiseuille inflow, 2 Q / (pi Rc^2)")
    Q: float = quantity("m^3/s", "flow rate of the scene")
    Re: float = quantity("", "Reynolds number 2 rho Umax Rc / mu (the Stokes models hold below 2)")
    cauchy: float = quantity(
        "", "Cauchy number C_Y = mu Umax R^2 / Bbar: flow stress over shell stiffness"
    )
    delta: float = quantity("", "confinement R sin(theta) / Rc")
    h_over_R: float = quantity("", "slenderness h/R")
    bistability: float = quantity("", "theta / sqrt(h/R): the cap stays inverted above ~3.3")
    gamma: float = quantity("", "confinement factor Gamma of the disk's drag, eq. 2's series")
    gamma_fe: float | None = quantity(
        "", "Gamma from the converged FE table (null above delta = 0.95)"
    )
    dp_w: float = quantity("Pa", "mean pressure drop across the disk at this Q, eq. 2")
    dp_b: float = quantity("Pa", "Zoelly's buckling pressure 2 E (h/R)^2 / sqrt(3 (1 - nu^2))")
    dp_s: float = quantity("Pa", "snapping pressure c theta dp_b")
    prefactor: float = quantity("", "c in dp_s = c theta dp_b")
    F: float = quantity(
        "", "critical Cauchy number: the shell snaps where C_Y >= F (eq. 3, corrected)"
    )
    F_fe: float | None = quantity(
        "", "F with the FE Gamma instead of the series (null above delta = 0.95)"
    )
    Umax_cr: float = quantity("m/s", "critical centreline speed")
    Q_cr: float = quantity("m^3/s", "critical flow rate")
    Q_cr_ml_min: float = quantity(
        "mL/min", "critical flow rate: the closed form predicts snapping above it"
    )
    Re_cr: float = quantity(
        "", "Reynolds number at the critical flow rate (the Stokes models hold below 2)"
    )
    snaps: bool = quantity("", "whether C_Y >= F: the closed form predicts a snap at this Q")


def predict(scene: Scene, prefactor: float | str = SNAP_PREFACTOR) -> TheoryResult:
    """Closed-form snapping prediction for ``scene``.

    ``prefactor`` is ``c`` in ``dp_s = c theta dp_b``: a number in (0, 10], or ``"table"``
    for the measured :func:`snap_prefactor` of the scene's shell (as ``skfsi theory
    --prefactor table``). The confinement must be within ``skfsi.limits.DELTA_SERIES_MAX``
    (0.99); above ``DELTA_SERIES_WARN`` (0.68) the series is more than 5 % low and this
    warns, above ``DELTA_FE_MAX`` (0.95) ``gamma_fe`` and ``F_fe`` are None. A Reynolds
    number above ``STOKES_RE_LIMIT`` at the threshold (``Re_cr``) warns, as the scene's
    own does.
    """
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a skfsi.Scene, got {type(scene).__name__}")
    sh = scene.shell
    if isinstance(prefactor, str):
        if prefactor != "table":
            raise ValueError(f"prefactor = {prefactor!r} must be a number or 'table'")
        prefactor = snap_prefactor(sh.theta, sh.h_over_R)
    prefactor = _prefactor_value(prefactor)
    delta = series_delta(scene.delta)
    F = critical_cauchy(sh.theta, delta, sh.h_over_R, prefactor)
    g = gamma(delta)
    g_fe: float | None = None
    F_fe: float | None = None
    if delta <= DELTA_FE_MAX:
        g_fe = gamma_fe(delta)
        F_fe = F * g / g_fe
        if 1.0 - g / g_fe > SERIES_TOLERANCE:
            warnings.warn(
                f"delta = {delta:.3g}: eq. 2's series underestimates the disk's "
                f"drag by {100 * (1 - g / g_fe):.1f} % (converged FE); F_fe uses the FE "
                "value",
                SkfsiWarning,
                stacklevel=2,
            )
    else:
        warnings.warn(
            f"delta = {delta:.3g} is above the converged FE table (delta <= {DELTA_FE_MAX}): "
            "gamma_fe and F_fe are not available (null), and eq. 2's series, 28 % low "
            "already at 0.95, is unverified here",
            SkfsiWarning,
            stacklevel=2,
        )
    Umax_cr = critical_umax(scene, prefactor)
    Q_cr = scene.scales.Q(Umax_cr)
    # the scene checks the Reynolds number of its own flow rate; the threshold's counts
    Re_cr = reynolds(scene.fluid.rho, Umax_cr, scene.channel.Rc, scene.fluid.mu)
    if Re_cr > STOKES_RE_LIMIT:
        warnings.warn(
            f"Re = {Re_cr:.3g} at the closed form's threshold exceeds {STOKES_RE_LIMIT:g}: "
            "inertia is not negligible there and the Stokes models lose accuracy",
            SkfsiWarning,
            stacklevel=2,
        )
    return TheoryResult(
        Umax=scene.flow.Umax,
        Q=scene.Q,
        Re=scene.reynolds,
        cauchy=scene.cauchy,
        delta=delta,
        h_over_R=sh.h_over_R,
        bistability=sh.bistability,
        gamma=g,
        gamma_fe=g_fe,
        dp_w=dp_w(scene.fluid.mu, scene.flow.Umax, sh.R_p, delta),
        dp_b=dp_b(sh.E, sh.h, sh.R, sh.nu),
        dp_s=dp_s(sh.theta, sh.E, sh.h, sh.R, sh.nu, prefactor),
        prefactor=prefactor,
        F=F,
        F_fe=F_fe,
        Umax_cr=Umax_cr,
        Q_cr=Q_cr,
        Q_cr_ml_min=Q_cr / ML_PER_MIN,
        Re_cr=Re_cr,
        snaps=scene.cauchy >= F,
    )
