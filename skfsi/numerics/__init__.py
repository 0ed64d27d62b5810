"""The numerics every solver of skfsi shares: roots, marches, continuation.

* :mod:`~skfsi.numerics.roots`: bracketed roots (Illinois, bisection) and secants with one
  stopping rule (:class:`~skfsi.numerics.roots.Tolerance`) and the callers' fallbacks as
  arguments; parabolic and Hermite extrema.
* :mod:`~skfsi.numerics.march`: a march over a parameter with event location.
* :mod:`~skfsi.numerics.continuation`: Newton, load and displacement control,
  pseudo-arclength and limit points of any problem ``r(q, lam) = 0`` whose tangent's
  storage is its own (:mod:`~skfsi.numerics.algebra`: dense, sparse, or the shell's band).

This package is the ground floor with :mod:`skfsi.checks`: it imports nothing else of
skfsi, so every layer above may use it.
"""

from .algebra import DENSE, SPARSE, Algebra, DenseAlgebra, SparseAlgebra
from .march import Event, March, locate, march
from .roots import (
    Root,
    Sample,
    Tolerance,
    bracketed_root,
    hermite_extremum,
    parabola_vertex,
    parabolic_maximum,
    secant,
)

__all__ = [
    "DENSE",
    "SPARSE",
    "Algebra",
    "DenseAlgebra",
    "Event",
    "March",
    "Root",
    "Sample",
    "SparseAlgebra",
    "Tolerance",
    "bracketed_root",
    "hermite_extremum",
    "locate",
    "march",
    "parabola_vertex",
    "parabolic_maximum",
    "secant",
]
