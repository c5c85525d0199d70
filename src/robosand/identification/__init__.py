"""System identification (thesis chapter 5 and 6.3).

* :mod:`.arx` -- ARX models of the arm from a frequency sweep, the bilinear transform to
  continuous time, simulation and fit (5.1, Figs. 5.1-5.2);
* :mod:`.rpm` -- the orbit speed against force (5.2, Figs. 5.3-5.4);
* :mod:`.normalization` -- angle offsets against force (6.3, Fig. 6.9);
* :mod:`.readers` -- the CSV and JSON files these read, checked row by row.
"""

from .arx import ArxModel, d2c_tustin, fit_percent, select_order, simulate_continuous

__all__ = ["ArxModel", "d2c_tustin", "fit_percent", "select_order", "simulate_continuous"]
