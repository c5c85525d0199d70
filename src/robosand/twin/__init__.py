"""The digital twin: panels, series-elastic plant, sander, F/T sensor, LIDAR, operator.

Each part is a small stateful class (or a pure data generator) seeded by a
``numpy.random.Generator``. The twin's truth lives in the configuration's ``[twin.*]``
tables (``cfg.twin``: plant, sander, material, normalization, trials), read only by this
package; the values the thesis does not give are illustrative and documented in
:mod:`robosand.config`. The stack learns a cell only from the data these generators give
(``robosand commission``); :func:`robosand.twin.truth.truth_table` sets the truth beside what
it learned, for the commissioning report.
"""
