r"""The force field the map-aware law follows, planned over a coverage forecast (:mod:`.forecast`).

A per-tick law that only sees the pad's footprint must assume that whatever a
cell still needs is delivered on this visit (or at this tick's force on every
later one). On a raster that is wrong twice over: each point is crossed by some
``2R / lane`` lanes per coverage, at forces chosen elsewhere. The cure is to plan
over where the pad will still go, *not when*: a **coverage forecast** ``tau_tot``,
the time the pad centre is expected to spend over each cell of the part in the
whole job (s per cell), from the operator's plan (area, lane spacing, speed,
coverages; or the stroke's amplitude, speed, periods), never from the path itself.
The law subtracts the time already spent there (measured, tick by tick) to get
the remaining coverage ``tau_rem = max(tau_tot - tau_past, 0)``.

The removal the rest of the job will add is then, at a force *field* ``g`` (N, a
function of where the pad centre is),

    Phi g = rho * (K * (tau_rem g)),

``K`` the pad's footprint (:func:`~robosand.removal.pad_kernel`), ``rho`` the
removal per newton-second (Eqs. 3.1, 3.9). The field solves the bounded least
squares

    min_g || Phi g - r ||^2 over the reachable cells,  0 <= g <= f_max,

with ``r = T - D`` the remaining now: the yardstick's problem
(:mod:`~robosand.depthmap.optimum`), but causal (no order of visits, only the
forecast) and re-solved as the measured removal comes in. It is solved by
projected gradient with Nesterov momentum on a coarse grid (cells R/4):
to convergence before the job (planning), then one iteration every tick,
warm-started, so the field follows the measured map within a fixed cost.

A force loop that slews (the twin's rises about 65 N/s and falls 22-40 N/s) can
follow a field along the pad's motion only as steeply as its rates allow, and
what it can follow depends on the direction: moving along +x it may climb onto a
bump steeply and must tail off slowly beyond it; along -x the other way round.
A :class:`Forecast` splits the time by the direction of motion (a raster's +x, -x,
+y, -y lanes) and the field has one layer ``g_l`` per direction, all adding to the
one removal, ``Phi g = rho K * sum_l M(tau_rem,l) g_l``; each layer's slew penalty
acts along its own direction only. With the time on the raster's lanes (``along_lanes``), each layer's
field is interpolated along its lanes only: the pad centre never reads it between them. A raster's moves between
coverages, off every lane, have layers of their own (their time on their line, :func:`~.forecast.raster_forecast`
with ``moves``), interpolated both ways and slew-penalised along both axes: the plan then plans what the pad reads
on a move and its prediction counts what the move sands.

On a curved part ``K`` is the pad's contact footprint on the part's shape (the relative pressure
of :func:`~robosand.removal.contact_footprint`, normalized as the flat disk's), taken where the
target is (its depth-weighted centre). In partial contact the footprint narrows as the force falls,
so ``Phi`` is not linear in ``g``. It is linearized around the planned force itself: footprints at
force nodes ``f_max 2^-j`` (j = 0..5), each cell's force split linearly between the two nodes
around it (hat weights, as :func:`~robosand.removal.removal_map` splits a sample), the weights taken
at the current field at every gradient step (a Gauss-Newton step: their derivative is left out).
With ``plan_force`` given, one footprint at that force instead. Each footprint is the cell mean of the
pressure (:func:`cell_footprint`), the plan cell matched to the contact patch, and the guard reads the
footprint at the plan's time-weighted mean force with each cell's tolerance divided by the pressure
there, like its room. On a curved part the plan is followed as planned (no per-tick re-solve) and a
motion the forecast has no layer for (the raster's move between coverages) sands nothing: measured
better than re-solving against the estimate (docs/target.md, "Curved parts").
"""

from .field import ForceField
from .nodes import cell_footprint

__all__ = ["ForceField", "cell_footprint"]
