"""Run logs: an MCAP writer off the loop's thread that survives a kill, and a reader that reads any log.

:class:`RunLogger` is the loop's side: each ``log_*`` call appends its numbers
to a list, and the loop's ``log_tick`` packs a tick's six messages into one row
of a preallocated buffer (one ``struct.pack_into``, no Python object per tick);
every 20 ms the list and the rows go, without blocking, down a pipe to a writer
process (:mod:`.service`). That process encodes the topics of :mod:`.topics`,
writes them with the ``mcap`` library's :class:`mcap.writer.Writer` in chunks
closed every ``chunk_seconds`` of wall time (or past ``chunk_bytes``), and
adds the summary (indexes, statistics) at the end. The file is
``RUN.partial.mcap`` until a clean :meth:`RunLogger.close` renames it over
``RUN.mcap``, so a run that fails never touches an existing log. A ``kill -9``
of the loop loses at most the last 20 ms (the writer then finishes the
partial file, indexed); a kill of both loses at most ``chunk_seconds`` (what
was written is a valid MCAP prefix, read by :func:`read_run` and rewritten
as an indexed MCAP by :func:`recover`, ``robosand log recover``).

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
from .recover import recover
from .writer import PROFILE, LogWriterError, RunLogger, TruncatedLogWarning, partial_path

__all__ = ["RunLogger", "read_run", "recover", "partial_path", "LogWriterError", "Run", "ForceSeries", "RpmSeries", "PoseSeries", "JointSeries", "InputSeries",
           "SafetySeries", "DepthFrame", "Scan", "TruncatedLogWarning", "PROFILE"]
