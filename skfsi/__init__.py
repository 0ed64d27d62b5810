"""skfsi: flow-induced snap-through of spherical shells at low Reynolds number.

A pure-Python package for the "umbrella flipping problem" of Ledda et al.: closed-form
theory (:mod:`skfsi.theory`), validated scene inputs (:mod:`skfsi.scene`) and the
``skfsi`` command line (:mod:`skfsi.cli`).
"""

__version__ = "0.1.0"

from .checks import SkfsiWarning  # noqa: E402
from .scene import Channel, Flow, Fluid, InnerTube, Scene, Shell, fig1c_scene  # noqa: E402

__all__ = [
    "Channel",
    "Flow",
    "Fluid",
    "InnerTube",
    "Scene",
    "Shell",
    "SkfsiWarning",
    "fig1c_scene",
    "__version__",
]
