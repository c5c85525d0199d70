"""Sanding toward a target depth map (beyond the thesis).

* :mod:`.maps`: the target ``T = max(scan - nominal, 0)`` with a robust nominal fit;
* :mod:`.forceloop`: the :class:`ForceLoop` protocol and its stand-ins;
* :mod:`.law`: the map-aware per-tick force law (a ``control.laws.ForceLaw``): the removal estimate and
  a choice, :mod:`.plan`'s field or :mod:`.footprint`'s footprint; :mod:`.guard`: its over-sand guard;
* :mod:`.forecast`: coverage forecasts from the operator's plan (by direction of motion);
* :mod:`.plan`: the planned force field the law follows;
* :mod:`.optimum`: the bounded least-squares yardstick for a known path, and the same under a loop's slew limits;
* :mod:`.paths`, :mod:`.scenarios`: the stroke, bump and scan scenarios; :mod:`.runs`: the modes
  over them in the tick loop.
"""

from .forceloop import FirstOrderForceLoop, ForceLoop, IdealForceLoop, ClosedForceLoop
from .law import MapAwareLaw
from .maps import RobustPolySurface, TargetMap, target_from_heights, uniform_target
from .forecast import Forecast, raster_forecast, stroke_forecast, stroke_speed
from .plan import ForceField

__all__ = ["ForceLoop", "IdealForceLoop", "FirstOrderForceLoop", "ClosedForceLoop", "MapAwareLaw", "TargetMap",
           "RobustPolySurface", "target_from_heights", "uniform_target", "ForceField", "raster_forecast",
           "stroke_forecast", "Forecast", "stroke_speed"]
