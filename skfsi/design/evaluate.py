"""The design's candidate shells as scenes, and their thresholds at any level."""

from __future__ import annotations

import math
import warnings
from contextlib import contextmanager
from dataclasses import replace

from ..checks import SkfsiWarning
from ..coupling import predict_threshold
from ..coupling.coupled import keep_thresholds
from ..limits import VALVE_L
from ..scene import Channel, Flow, Fluid, InnerTube, Scene, Shell
from .geometry import _describe
from .spec import DesignSpec


def _scene(spec: DesignSpec, R: float, h: float, theta: float) -> Scene:
    channel = Channel(spec.Rc)
    return Scene(
        shell=Shell(R=R, h=h, theta=theta, E=spec.E, nu=spec.nu),
        channel=channel,
        fluid=Fluid(spec.mu, spec.rho),
        flow=Flow.from_Q(spec.Q, channel),
    )


def _valve_scene(spec: DesignSpec, R: float, h: float, theta: float) -> Scene | None:
    """The design's scene with the valve's inner tube (xi, the lip's default, VALVE_L),
    or None where the rim does not cover the tube (delta < xi)."""
    scene = _scene(spec, R, h, theta)
    if scene.delta < spec.xi * (1.0 - 1e-9):
        return None
    xi = min(spec.xi, scene.delta)  # delta = xi given, to round-off
    return replace(scene, inner_tube=InnerTube.from_xi(xi, scene.channel, VALVE_L * spec.Rc))


def _quiet(fn, *a, **kw):
    """``fn(*a, **kw)`` with skfsi's warnings recorded, not shown: ``(value, messages)``."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SkfsiWarning)
        value = fn(*a, **kw)
    return value, [str(w.message) for w in caught if issubclass(w.category, SkfsiWarning)]


#: The design's own thresholds at levels 0, 1 on the fold, by ``(spec's scene inputs, R,
#: h, theta, level)``: the search, the sensitivities and the other levels meet the same
#: shells (level 1's solution, its neighbours at SENSITIVITY_STEP). Only within one
#: design (:func:`_design_cache`), so that a design's cost is its own.
_CACHE: dict | None = None


@contextmanager
def _design_cache():
    """The scope of :data:`_CACHE`: one design (nested scopes share the outer one)."""
    global _CACHE
    if _CACHE is not None:
        yield
        return
    _CACHE = {}
    try:
        # the valve's coupled threshold at the design met again in its loop (seal._loop)
        with keep_thresholds():
            yield
    finally:
        _CACHE = None


def _q_level(
    spec: DesignSpec,
    R: float,
    h: float,
    theta: float,
    level: int,
    options=None,
    modes=None,
    valve: bool = False,
    real: bool = False,
):
    """The threshold of the shell ``(R, h, theta)`` at ``level``, in the open channel or
    (``valve``) with the valve's inner tube: the axisymmetric fold, or (``real``) the snap
    along the path the shell takes (``predict_threshold(..., axisymmetric=False)``, the
    path checked for wave numbers 1 to ``modes``, default ``HARMONIC_MODES``)."""

    def run():
        scene = _valve_scene(spec, R, h, theta) if valve else _scene(spec, R, h, theta)
        if scene is None:
            raise ValueError(
                f"in_valve: the shell's rim ({_describe(spec, 'R', R)}, theta = "
                f"{math.degrees(theta):.4g} deg: delta = {R * math.sin(theta) / spec.Rc:.4g}) "
                f"does not cover the inner tube (xi = {spec.xi:.4g})"
            )
        # the traction held in the harmonic check (flow_response=False): the flow's response
        # costs minutes per shell (validation/harmonic_flow.py), the design's probes many
        return predict_threshold(
            scene, level, options=options, modes=modes, axisymmetric=not real, flow_response=False
        )

    key = None
    if _CACHE is not None and level <= 1 and modes is None and not valve and not real:
        key = (spec.Rc, spec.E, spec.nu, spec.mu, spec.rho, spec.Q, R, h, theta, level)
        if key in _CACHE:
            return _CACHE[key]
    # the scene inside _quiet: the probes of the sensitivities warn about themselves
    # (a perturbed shell below the bistability threshold), not about the design
    th = _quiet(run)[0]
    if key is not None:
        _CACHE[key] = th
    return th
