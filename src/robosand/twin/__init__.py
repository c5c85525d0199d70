"""The digital twin: panels, series-elastic plant, sander, F/T sensor, LIDAR, operator.

Each part is a small stateful class (or a pure data generator) seeded by a
``numpy.random.Generator``. The values the thesis does not give are
illustrative and documented in :mod:`robosand.config`.
"""
