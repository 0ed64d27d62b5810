"""The free parameter of a design: its shape map ``p -> (R, h, theta)``, its admissible
range, the constraints a candidate breaks and the phrases the errors are made of."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..limits import (
    DESIGN_DELTA_RANGE,
    DESIGN_H_OVER_R_MIN,
    DESIGN_THETA_DEG,
    DESIGN_THETA_RANGE_DEG,
    THIN_SHELL_LIMIT,
    bistability_threshold,
)
from ..scales import MM
from .spec import DesignSpec


@dataclass(frozen=True)
class _Free:
    """The free parameter: its name, ``shape(p) -> (R, h, theta)`` and range ``(lo, hi)``."""

    name: str
    shape: object
    lo: float
    hi: float


def _geometry(spec: DesignSpec) -> _Free:
    """The free parameter ``p``: its name, ``shape(p) -> (R, h, theta)`` and range."""
    Rc = spec.Rc
    delta = spec.xi if spec.delta is None else spec.delta
    th_lo, th_hi = (math.radians(a) for a in DESIGN_THETA_RANGE_DEG)
    d_lo, d_hi = DESIGN_DELTA_RANGE
    if spec.free == "h":
        if spec.R is not None and spec.theta is not None:
            R, theta = spec.R, spec.theta
        elif spec.R is not None:
            s = delta * Rc / spec.R
            if not s < 1.0:
                raise ValueError(
                    f"R = {spec.R / MM:.6g} mm is below the rim radius delta Rc = "
                    f"{delta * Rc / MM:.6g} mm: no cap of that radius reaches delta = "
                    f"{delta:.4g}; fix theta or a smaller delta"
                )
            R, theta = spec.R, math.asin(s)
            lo_deg, hi_deg = DESIGN_THETA_RANGE_DEG
            if not lo_deg <= math.degrees(theta) <= hi_deg:
                raise ValueError(
                    f"R = {spec.R / MM:.6g} mm gives theta = asin(delta Rc / R) = "
                    f"{math.degrees(theta):.4g} deg at delta = {delta:.4g}, outside the "
                    f"designer's range [{lo_deg:g}, {hi_deg:g}] deg: choose R in "
                    f"[{delta * Rc / math.sin(math.radians(hi_deg)) / MM:.4g}, "
                    f"{delta * Rc / math.sin(math.radians(lo_deg)) / MM:.4g}] mm or fix theta"
                )
        else:
            theta = math.radians(DESIGN_THETA_DEG) if spec.theta is None else spec.theta
            R = delta * Rc / math.sin(theta)
        h_hi = R * min(THIN_SHELL_LIMIT, (theta / bistability_threshold(spec.nu)) ** 2)
        return _Free("h", lambda p: (R, p, theta), DESIGN_H_OVER_R_MIN * R, h_hi)
    h = spec.h
    # the rim must cover the inner tube (delta >= xi, the seal) where R or theta decides it
    d_lo = max(d_lo, spec.xi)
    if spec.free == "theta":
        if spec.R is not None:
            R = spec.R
            hi = th_hi if R * math.sin(th_hi) <= d_hi * Rc else math.asin(min(1.0, d_hi * Rc / R))
            lo = th_lo if R * math.sin(th_lo) >= d_lo * Rc else math.asin(min(1.0, d_lo * Rc / R))
            return _Free("theta", lambda p: (R, h, p), lo, hi)
        return _Free("theta", lambda p: (delta * Rc / math.sin(p), h, p), th_lo, th_hi)
    theta = spec.theta
    return _Free(
        "R", lambda p: (p, h, theta), d_lo * Rc / math.sin(theta), d_hi * Rc / math.sin(theta)
    )


def _violations(spec: DesignSpec, R: float, h: float, theta: float) -> list[str]:
    """The constraints a candidate shell breaks, as phrases (empty: admissible)."""
    out = []
    hr = h / R
    delta = R * math.sin(theta) / spec.Rc
    thr = bistability_threshold(spec.nu)
    if hr > THIN_SHELL_LIMIT:
        out.append(f"thin: h/R = {hr:.4g} > {THIN_SHELL_LIMIT}")
    if not theta / math.sqrt(hr) > thr:
        out.append(f"bistable: theta/sqrt(h/R) = {theta / math.sqrt(hr):.4g} <= {thr:.3g}")
    if hr < DESIGN_H_OVER_R_MIN * (1.0 - 1e-9):
        out.append(f"h/R = {hr:.3g} < {DESIGN_H_OVER_R_MIN} (skfsi.limits.DESIGN_H_OVER_R_MIN)")
    lo, hi = DESIGN_DELTA_RANGE
    if not lo * (1.0 - 1e-9) <= delta <= hi * (1.0 + 1e-9):
        out.append(f"confinement: delta = {delta:.4g} outside [{lo}, {hi}]")
    if delta < spec.xi * (1.0 - 1e-9):
        out.append(f"the seal: delta = {delta:.4g} < xi = {spec.xi:.4g} (the rim inside the tube)")
    return out


def _describe(spec: DesignSpec, name: str, p: float) -> str:
    if name in ("h", "R"):
        return f"{name} = {p / MM:.4g} mm"
    return f"theta = {math.degrees(p):.4g} deg"


def _fixed(spec: DesignSpec) -> str:
    """The given shell parameters (or the target), for the start of an error message."""
    given = [n for n in ("R", "h", "theta") if getattr(spec, n) is not None]
    parts = [_describe(spec, n, getattr(spec, n)) for n in given]
    return ", ".join(parts) or f"Q = {spec.Q_ml_min:.6g} mL/min"


def _stiffer(spec: DesignSpec) -> str:
    """What to change for a stiffer admissible shell, by the parameter being solved."""
    if spec.free == "h":  # thicker is capped by bistability, h/R < (theta / threshold)^2
        return "; fix a larger theta (or a smaller delta and xi)"
    if spec.free == "theta":  # a deeper cap is softer: the shallow end is already there
        return "; fix a thicker h or a smaller R"
    return "; fix a thicker h or a larger theta"


def _binding(spec: DesignSpec, shape, p: float, lo: float, hi: float) -> str:
    """Which bound of the free parameter's range ``p`` sits at, as a phrase."""
    end = hi if abs(math.log(p / hi)) < abs(math.log(p / lo)) else lo
    R, h, theta = shape(end)
    thr = bistability_threshold(spec.nu)
    hr = h / R
    delta = R * math.sin(theta) / spec.Rc
    near = []
    if abs(hr / THIN_SHELL_LIMIT - 1) < 0.02:
        near.append(f"thinness h/R <= {THIN_SHELL_LIMIT}")
    if abs(theta / math.sqrt(hr) / thr - 1) < 0.02:
        near.append(f"bistability theta/sqrt(h/R) > {thr:.3g}")
    if abs(hr / DESIGN_H_OVER_R_MIN - 1) < 0.02:
        near.append(f"h/R >= {DESIGN_H_OVER_R_MIN}")
    if abs(delta / spec.xi - 1) < 0.02:
        near.append(f"the seal delta >= xi = {spec.xi:.4g} (the rim over the inner tube)")
    for d in DESIGN_DELTA_RANGE:
        if abs(delta / d - 1) < 0.02:
            near.append(f"the confinement range delta in {list(DESIGN_DELTA_RANGE)}")
    for a in DESIGN_THETA_RANGE_DEG if spec.theta is None else ():  # a given theta binds nothing
        if abs(math.degrees(theta) / a - 1) < 0.02:
            near.append(f"the angle range theta in {list(DESIGN_THETA_RANGE_DEG)} deg")
    return " and ".join(dict.fromkeys(near)) or "the grid's admissible range"
