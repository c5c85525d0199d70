"""Run logs: an MCAP writer that survives a kill, and a reader that reads any log.

:class:`RunLogger` writes the topics of :mod:`.topics` with the ``mcap``
library's :class:`mcap.writer.Writer`. Messages go into a chunk in memory and
the chunk is closed, compressed and written to the file every
``chunk_seconds`` of wall time (or when it passes ``chunk_bytes``), so a
``kill -9`` (or a crash) loses at most the last ``chunk_seconds`` of data: what
was written is a valid MCAP prefix. A clean :meth:`RunLogger.close` adds the
summary (indexes, statistics).

:func:`read_run` reads a log (finished, killed, truncated or corrupt) record by
record with CRC checks and stops at the first bad or missing byte, keeping every
complete chunk before it and warning (``Run.truncated``).

Examples
--------
>>> import tempfile, os
>>> p = os.path.join(tempfile.mkdtemp(), "run.mcap")
>>> with RunLogger(p) as log:
...     log.log_force(0.0, 20.0, 19.5, 1e-3)
...     log.log_force(0.01, 20.0, 19.9, 1e-3)
>>> run = read_run(p)
>>> run.force.measured_n.tolist(), run.truncated
([19.5, 19.9], False)
"""

from .reader import (DepthFrame, ForceSeries, InputSeries, JointSeries, PoseSeries, RpmSeries, Run, SafetySeries,
                     Scan, read_run)
from .writer import PROFILE, RunLogger, TruncatedLogWarning

__all__ = ["RunLogger", "read_run", "Run", "ForceSeries", "RpmSeries", "PoseSeries", "JointSeries", "InputSeries",
           "SafetySeries", "DepthFrame", "Scan", "TruncatedLogWarning", "PROFILE"]
