r"""Unilateral contact of the shell with a rigid ring: the valve's lip.

The snapped cap of the valve rests on the inner tube's lip, a circle that is a point
:math:`P = (x_l, r_l)` in the meridian plane (lengths in ``R``, the pole at ``x = 0``,
as the shell's own coordinates). Contact is frictionless and unilateral:

* the **gap** is the signed distance of the lip from the deformed mid-surface along
  its normal, at the **closest point** :math:`s^*` of the meridian,

  .. math::

      s^* = \arg\min_s |X(s) - P|, \qquad (X(s^*) - P) \cdot X'(s^*) = 0, \qquad
      g = (X(s^*) - P) \cdot n(s^*),

  ``n`` the shell's normal towards the centre of the undeformed sphere (upstream at the
  pole): the lip lies on the ``-n`` side, ``g > 0`` while they are apart. :math:`s^*`
  is a function of the shell's state: the contact point slides along the face as the
  shell deforms (it is recomputed at every evaluation);
* the lip's **force** on the shell is a ring force ``f n(s*)`` per radian, ``f >= 0``,
  in units of ``dp_b R^2`` (the flow's forces per radian at unit ``lam`` are in the same
  units after :func:`skfsi.coupling.traction_from_forces`); the shell's residual gains
  ``- c_p f dg/dq`` (``c_p`` the model's load scale, as for every load);
* **complementarity** ``g >= 0, f >= 0, f g = 0``: a Lagrange multiplier with an
  active set (:func:`contact_equilibrium`): with the contact active, ``g(q) = 0`` is a
  constraint and ``f`` its multiplier; inactive, ``f = 0``. After each converged solve
  the set is checked (an active contact pulling, ``f < 0``, is released; an inactive
  one penetrating, ``g < 0``, is engaged) and the solve repeated; a set that would
  return to one already tried is cycling, which a single contact does only at the
  switch itself, and is reported as an error.

The face and a lip with a wall. The shell has a thickness ``h``: it touches the lip with
its **face**, the mid-surface offset by ``h/2`` along the normal on the lip's side
(``offset`` = h/2 / R; 0 is the mid-surface contact, the limit h -> 0). The lip is the
end of a tube wall of thickness ``t`` centred on ``r = Ri`` (the flow's zero-thickness
tube is its mid-plane), its edge a **full round** of radius ``rho = t/2`` whose centre
:math:`C` is :attr:`Lip.point` (the upstream-most point, the flow's lip, lies ``rho``
upstream of it; ``rho = 0`` is a sharp lip). Offset curves share their normals, so the
closest point of the face to the round edge is the mid-surface's closest point to
:math:`C`, and contact is ``g = offset + rho`` (:attr:`ContactCap.reach`): the gap above
with its derivatives, shifted. Once the closest point reaches the rim, the contact is
the rim's **corner** on the lip's side, :math:`c = X(\theta) - h/2\, n(\theta)`
(:func:`rim_corner`): held at a sharp lip's point (:class:`RimPinCap`, the force in the
corner's normal cone) or on the round edge, ``|c - C| = rho`` with the force along
``(c - C)/rho`` (:class:`RimRoundCap`: the corner slides round the edge).

Linearisation. At the closest point the variation of ``s*`` drops out of the gap's
first variation, :math:`\delta g = n \cdot N(s^*)\, \delta q`. Its second variation
(the consistent tangent of the contact force, which keeps Newton quadratic while the
point slides) is, with ``a = X'``, ``t = a / |a|``, ``kappa = n . X''``,
``D = |a|^2 + g kappa``, ``T = t . N(s*)`` and ``N' = n . N'(s*)`` (rows of the
element's dofs),

.. math::

    \Delta\delta g = \frac{\kappa}{D} T T^\top - \frac{|a|}{D}(N' T^\top + T N'^\top)
        - \frac{g}{D} N' N'^\top .

The constrained system is the shell's banded tangent bordered by one row and column
(the multiplier), solved by block elimination with two banded solves
(:meth:`ContactCap.solve`): the continuation's :func:`~skfsi.numerics.continuation.newton`
and the coupling's load-controlled shell passes take it as they take the bare shell,
since they touch the tangent only through the problem's own ``solve``.

The parts, one module each, their names re-exported here: the lip and the closest point
(:mod:`~skfsi.shell.lip`), the face's contact and its active set
(:mod:`~skfsi.shell.face_contact`), the rim's corner (:mod:`~skfsi.shell.rim_contact`).
"""

from __future__ import annotations

from .face_contact import ContactCap, ContactState, contact_equilibrium
from .lip import ContactPoint, Lip, RimReached, closest_point
from .rim_contact import RimPinCap, RimRoundCap, rim_corner

__all__ = [
    "Lip",
    "ContactPoint",
    "ContactCap",
    "RimPinCap",
    "RimRoundCap",
    "RimReached",
    "rim_corner",
    "ContactState",
    "closest_point",
    "contact_equilibrium",
]
