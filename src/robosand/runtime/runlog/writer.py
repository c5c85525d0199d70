"""The run log writer: MCAP in small chunks (see the package docstring)."""

from __future__ import annotations

import time
from pathlib import Path

from ...errors import InputError, require_positive
from .. import topics as T
from ..topics import TopicSink


PROFILE = "robosand"


class TruncatedLogWarning(UserWarning):
    """A run log ended early (killed run) or has a corrupt record; it was read up to there."""


class RunLogger(TopicSink):
    """Write a run log (MCAP, JSON messages with JSON Schemas), incrementally.

    Parameters
    ----------
    path : str or Path
        The ``.mcap`` file to write (its folder must exist).
    chunk_seconds : float
        Wall time between chunk flushes: the most a ``kill -9`` can lose.
    chunk_bytes : int
        A chunk is also flushed when it grows past this size.
    compression : {"zstd", "lz4", "none"}
        Chunk compression.
    metadata : dict of str, optional
        Written as the MCAP metadata record ``robosand`` (e.g. the config used).

    Notes
    -----
    Every ``log_*`` call costs a few microseconds (the message's JSON text and
    an append to the open chunk); every ``chunk_seconds`` one call also
    compresses and writes the chunk. Times are the loop's clock in seconds,
    stored as integer nanoseconds (log time = publish time). Not thread-safe:
    call it from the loop's thread (or guard it with a lock).
    """

    def __init__(self, path: str | Path, *, chunk_seconds: float = 0.5, chunk_bytes: int = 1 << 20,
                 compression: str = "zstd", metadata: dict[str, str] | None = None):
        from mcap.writer import CompressionType, Writer

        from ...io import check_output_file

        require_positive("chunk_seconds", chunk_seconds)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}
        if compression not in comp:
            raise InputError(f"compression: expected one of zstd, lz4, none, got {compression!r}")
        self.path = check_output_file(path, "run log")
        self.chunk_seconds = float(chunk_seconds)
        try:
            self._fh = open(self.path, "wb")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot write the run log ({exc.strerror})") from None
        self._w = Writer(self._fh, chunk_size=int(chunk_bytes), compression=comp[compression])
        from ... import __version__ as ver

        self._w.start(profile=PROFILE, library=f"robosand {ver}")
        if metadata:
            self._w.add_metadata("robosand", {str(k): str(v) for k, v in metadata.items()})
        self._channels: dict[str, int] = {}
        self._seq: dict[int, int] = {}
        self._next_flush = time.monotonic() + self.chunk_seconds
        self.messages = 0
        self.closed = False
        self._fh.flush()

    def _channel(self, topic: str) -> int:
        name, data = T.topic_schema(topic)
        sid = self._w.register_schema(name=name, encoding="jsonschema", data=data)
        cid = self._w.register_channel(topic=topic, message_encoding="json", schema_id=sid)
        self._channels[topic] = cid
        self._seq[cid] = 0
        return cid

    def _emit(self, topic: str, t_ns: int, payload: bytes) -> None:
        if self.closed:
            raise RuntimeError(f"{self.path}: the run log is closed")
        cid = self._channels.get(topic)
        if cid is None:
            cid = self._channel(topic)
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        self._w.add_message(cid, t_ns, payload, t_ns, seq)
        self.messages += 1
        now = time.monotonic()
        if now >= self._next_flush:
            self.flush()
            self._next_flush = now + self.chunk_seconds

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (it survives a kill of this process)."""
        if not self.closed:
            self._w.flush()

    def close(self) -> None:
        """Finish the log (summary, indexes, footer). Safe to call twice."""
        if self.closed:
            return
        self.closed = True
        try:
            self._w.finish()
        finally:
            self._fh.close()

    def __enter__(self) -> "RunLogger":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------- reading
