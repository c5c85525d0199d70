"""Calibration of the MRR model: k_p and sigma from sanding trials (thesis ch. 4).

* :mod:`robosand.calibration.io`: reading and validating a trials folder
  (``manifest.csv`` + one ``<trial>.csv`` per trial), fast.
* :mod:`robosand.calibration.estimator`: the pipeline of thesis 4.3 (rpm cleaning,
  path speed, Eq. 3.8, Eq. 4.8, Eq. 4.7) and :class:`KpCalibration`.

>>> from robosand.calibration import KpCalibration, load_trials    # doctest: +SKIP
>>> cal = KpCalibration().fit(load_trials("trials"))               # doctest: +SKIP
"""

from .estimator import (GROUP_KINDS, GroupFit, KpCalibration, TrialResult, ValidationResult, clean_rpm,
                        fit_through_origin, linear_speed, work_over_mu)
from .io import (DEFAULT_DENSITY, Trial, TrialSet, UnlistedTrialWarning, load_trials, read_numeric_csv)

__all__ = ["KpCalibration", "load_trials", "Trial", "TrialSet", "TrialResult", "GroupFit", "ValidationResult",
           "UnlistedTrialWarning", "clean_rpm", "linear_speed", "work_over_mu", "fit_through_origin",
           "read_numeric_csv", "GROUP_KINDS", "DEFAULT_DENSITY"]
