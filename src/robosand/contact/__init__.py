"""Contact between a compliant (Winkler) pad and a curved part (thesis 8.1).

* :mod:`robosand.contact.pad`: the pressure ``p = k max(0, d - gap)`` over the pad's disk and the
  approach ``d`` that balances the force (closed forms on flat and paraboloid parts, a vectorized
  exact solution on any sampled gap, a free wrist's tilt, mr_sim's torque-gradient pressure);
* :mod:`robosand.contact.surface`: the part's shape under the pad (:class:`Curvature`,
  :class:`HeightField`);
* :mod:`robosand.contact.mrr`: the depth per pass on the path's centreline and the force for a
  constant depth per pass on a curved part (:class:`ContactMrrLaw`);
* :mod:`robosand.contact.stroke`: the force planned along a known stroke (:class:`StrokeForcePlan`).
"""

from .pad import (flat_approach, paraboloid_approach, paraboloid_force, pressure, solve_approach,
                  tilted_contact, torque_pressure)
from .surface import Curvature, HeightField, parse_curvature

__all__ = ["flat_approach", "paraboloid_approach", "paraboloid_force", "pressure", "solve_approach",
           "tilted_contact", "torque_pressure", "Curvature", "HeightField", "parse_curvature"]
