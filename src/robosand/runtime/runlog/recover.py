"""Rewrite a killed, truncated or damaged run log as a complete, indexed MCAP."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ...errors import InputError
from .reader import _records
from .writer import partial_path

_MAGIC = b"\x89MCAP0\r\n"


def _resolve(path: Path, out: Path | None) -> tuple[Path, Path]:
    """(the log to read, the file to write) for ``robosand log recover PATH [--out OUT]``."""
    src = path
    if not src.exists() and partial_path(src).exists():
        src = partial_path(src)  # RUN.mcap was never written: its run's log is RUN.partial.mcap
    if not src.is_file():
        raise InputError(f"{path}: no such run log (nor {partial_path(path).name} beside it)")
    if out is None:
        stem = src.name.removesuffix(".partial" + src.suffix) if src.stem.endswith(".partial") else None
        out = src.with_name(stem + src.suffix) if stem else src
        if out != src and out.exists():
            raise InputError(f"{src}: the log it would become, {out}, exists; give --out FILE")
    if out.is_dir():
        raise InputError(f"--out: {out} is a folder, expected a file name")
    if not out.parent.exists():
        raise InputError(f"--out: folder {out.parent} does not exist")
    return src, out


def recover(path: str | Path, out: str | Path | None = None) -> dict:
    """Read ``path`` record by record up to its first bad byte and write everything before it as a new MCAP.

    ``path`` may be ``RUN.mcap`` whose run was killed (its log then is
    ``RUN.partial.mcap``, see :class:`~robosand.runtime.runlog.RunLogger`).
    ``out`` defaults to ``RUN.mcap`` for a partial log (refused if that exists)
    and to ``path`` itself otherwise. The new file is written to a temporary
    name and renamed over ``out``; a partial source whose ``out`` was defaulted
    is removed after that.
    Returns what was kept: messages, channels, the last log time and why the
    source ended.
    """
    from mcap.records import Attachment, Channel, DataEnd, Footer, Header, Message, Metadata, Schema
    from mcap.writer import CompressionType, Writer

    src, dst = _resolve(Path(path), None if out is None else Path(out))
    drop_source = out is None and src != dst
    try:
        fh = open(src, "rb")
    except OSError as exc:
        raise InputError(f"{src}: cannot read the run log ({exc.strerror})") from None
    with fh:
        if fh.read(8) != _MAGIC:
            raise InputError(f"{src}: not an MCAP run log (bad magic)")
        fh.seek(0)
        size = os.fstat(fh.fileno()).st_size
        fd, tmp = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".tmp", dir=dst.parent)
        try:
            with os.fdopen(fd, "wb") as oh:
                w = None
                schemas: dict[int, int] = {}
                channels: dict[int, int] = {}
                pending: list = []  # records before the header (none in a valid file)
                n_msg, t_last, problem, complete = 0, None, None, False
                for rec, prob in _records(fh, size):
                    if rec is None:
                        problem = prob
                        break
                    if isinstance(rec, Header):
                        w = Writer(oh, compression=CompressionType.ZSTD)
                        w.start(profile=rec.profile, library=rec.library)
                    elif w is None:
                        pending.append(rec)
                    elif isinstance(rec, Schema):
                        if rec.id not in schemas:
                            schemas[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                    elif isinstance(rec, Channel):
                        if rec.id not in channels:
                            channels[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                                  schemas.get(rec.schema_id, 0), dict(rec.metadata))
                    elif isinstance(rec, Message):
                        cid = channels.get(rec.channel_id)
                        if cid is not None:
                            w.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                            n_msg += 1
                            t_last = rec.log_time if t_last is None else max(t_last, rec.log_time)
                    elif isinstance(rec, Metadata):
                        w.add_metadata(rec.name, dict(rec.metadata))
                    elif isinstance(rec, Attachment):
                        w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type, rec.data)
                    elif isinstance(rec, (DataEnd, Footer)):
                        complete = True
                        break
                if w is None:
                    raise InputError(f"{src}: no MCAP header record; nothing to recover")
                if not complete and problem is None:
                    problem = "the log has no end record (the run was killed)"
                w.finish()
            os.replace(tmp, dst)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    if drop_source:  # RUN.partial.mcap became RUN.mcap: all it held that could be read is there
        src.unlink()
    return {"source": str(src), "out": str(dst), "messages": n_msg, "channels": len(channels),
            "last_log_time_s": None if t_last is None else t_last / 1e9, "complete": complete,
            "problem": problem}
