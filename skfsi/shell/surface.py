"""The shell's mid-surface in 3-D: what ``--vtu`` writes for ParaView.

A :class:`ShellSurface` holds the reference and the deformed mid-surface on one grid of
material points (meridian x azimuth), in the flow's axes: ``z`` along the tube's axis as
the flow's ``x`` (the pole at 0, the undeformed rim upstream at ``R (cos theta - 1)``),
``x, y`` across it. :func:`revolved` builds it for an axisymmetric state;
:meth:`skfsi.shell.ovalised.FourierShell.shell_surface` for an ovalised one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["NPHI", "ShellSurface", "revolved"]

#: Points around the axis (the first and the last coincide: a closed ring of quads).
NPHI = 49


@dataclass(frozen=True)
class ShellSurface:
    """Reference and deformed mid-surface points, each of shape ``(meridian, NPHI, 3)``.

    Units: those of the arrays (R for the models, m once :meth:`scaled` by R).
    """

    reference: np.ndarray
    deformed: np.ndarray

    def scaled(self, factor: float) -> ShellSurface:
        """The same surface with lengths times ``factor`` (e.g. R, to metres)."""
        return ShellSurface(self.reference * factor, self.deformed * factor)

    def write_vtu(self, path: str) -> None:
        """Write it as a quad mesh on the reference points with the point field
        ``displacement`` (ParaView: *Warp By Vector* shows the deformed shell), meshio VTU."""
        import meshio  # the writer only: a command without --vtu does not load it

        ns, nphi, _ = self.reference.shape
        idx = np.arange(ns * nphi).reshape(ns, nphi)
        quads = np.column_stack(
            [idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(),
             idx[:-1, 1:].ravel()]
        )  # fmt: skip
        points = self.reference.reshape(-1, 3)
        disp = (self.deformed - self.reference).reshape(-1, 3)
        meshio.write(
            path, meshio.Mesh(points, [("quad", quads)], point_data={"displacement": disp})
        )


def _ring(x: np.ndarray, r: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Points ``(len(x), len(phi), 3)`` of the meridian ``(x, r)`` turned about the axis."""
    return np.stack(
        [np.outer(r, np.cos(phi)), np.outer(r, np.sin(phi)), np.repeat(x[:, None], phi.size, 1)],
        axis=-1,
    )


def revolved(model, q: np.ndarray, nphi: int = NPHI, per_element: int = 8) -> ShellSurface:
    """The axisymmetric state ``q`` of ``model`` (a :class:`~skfsi.shell.CapModel`) turned
    about the axis, in units of R: the same material points in the reference and the state."""
    phi = np.linspace(0.0, 2.0 * np.pi, nphi)
    x0, r0 = model.shape(np.zeros_like(q), per_element)
    x, r = model.shape(q, per_element)
    return ShellSurface(_ring(x0, r0, phi), _ring(x, r, phi))
