"""The cell profile: what the stack knows about one cell, as a folder of JSON files.

Each file is written by the command that measures it (its ``--save`` option) and checked
again whenever it is read:

==================== ===================================== =========================
file                 written by                            holds
==================== ===================================== =========================
calibration.json     ``calibrate --save`` (ch. 4)          k_p, sigma (m s^2/kg)
plant.json           ``identify plant --save`` (5.1)       G(s) and its ARX form
controller.json      ``design --save`` (6.1)               K_ff, K_P, K_I (SI), the plant's hash
rpm.json             ``identify rpm --save`` (5.2)         rpm = intercept + slope f
normalization.json   ``identify normalization --save``     angle offsets against force (6.3)
pad.json             ``identify pad --save`` (optional)    the pad's Winkler modulus (8.1)
profile.json         every ``--save`` into a folder        the files, the date, the version
==================== ===================================== =========================

:func:`load_profile` returns the stack's knowledge (:class:`CellKnowledge`); a missing or
malformed file is an :class:`~robosand.errors.InputError` naming the file and the key.
:func:`thesis_defaults` is the same knowledge from the thesis's published values.

* :mod:`.cell`: :class:`CellKnowledge` and the thesis's values (no files);
* :mod:`.files`: the documents each ``--save`` writes, their checks, :func:`save` and :func:`load_profile`.
"""

from .cell import CellKnowledge, nominal_plant, thesis_defaults
from .files import (CHECKS, calibration_document, check_save_target, controller_document, knowledge, load_profile,
                    normalization_document, pad_document, plant_document, plant_hash, rpm_document, save)

__all__ = ["CHECKS", "CellKnowledge", "calibration_document", "check_save_target", "controller_document", "knowledge",
           "load_profile", "nominal_plant", "normalization_document", "pad_document", "plant_document", "plant_hash",
           "rpm_document", "save", "thesis_defaults"]
