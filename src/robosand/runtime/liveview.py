"""The live view: a Foxglove WebSocket server publishing the run's topics.

:class:`LiveView` starts foxglove-sdk's WebSocket server (protocol
``foxglove.websocket.v1``) in its own context and advertises one channel per
topic of :mod:`.topics`, with the same JSON Schemas as the run log, so Foxglove
shows a live run and a recorded one with the same layout
(``robosand/data/foxglove_layout.json``). Publishing is cheap: a message is
encoded only when a client is subscribed to its topic, and the server sends it
from its own thread.

Examples
--------
>>> view = LiveView(port=0)          # doctest: +SKIP
>>> view.log_force(t, f_ref, f, d)   # doctest: +SKIP
>>> view.publish("/sander/rpm", t, {"rpm": 5900.0})  # doctest: +SKIP
>>> view.close()                     # doctest: +SKIP
"""

from __future__ import annotations

from importlib import resources

from ..errors import InputError
from . import topics as T
from .topics import TopicSink

__all__ = ["LiveView", "layout_path", "exposure_warning"]

BACKLOG = 256  # messages queued per client; when full the oldest is dropped (the loop never waits)


def exposure_warning(host: str) -> str | None:
    """A warning when ``host`` is not a loopback address: who can then see the live view."""
    import ipaddress
    import socket

    h = host.strip().strip("[]")
    if h.lower() == "localhost":
        return None
    try:
        ip = ipaddress.ip_address(h)
    except ValueError:
        try:
            ip = ipaddress.ip_address(socket.gethostbyname(h))
        except (OSError, ValueError):
            return (f"live view: --viz-host {host} is not a loopback address: anyone who can reach it on this "
                    "network can watch the run (no authentication)")
    if ip.is_loopback:
        return None
    where = "every network interface of this machine" if ip.is_unspecified else f"the network at {host}"
    return (f"live view: --viz-host {host} serves the run on {where}: anyone who can reach it can watch the "
            "run (no authentication); use 127.0.0.1 unless that is meant")


def layout_path():
    """The Foxglove layout shipped with robosand (import it in Foxglove: Layouts > Import)."""
    return resources.files("robosand") / "data" / "foxglove_layout.json"


class LiveView(TopicSink):
    """A Foxglove WebSocket server for the loop's topics (loopback by default).

    Parameters
    ----------
    host, port : str, int
        Where to listen; ``port=0`` picks a free port (see :attr:`port`).
    name : str
        The server's name shown by Foxglove.

    The typed ``log_*`` methods are those of the run log
    (:class:`~robosand.runtime.topics.TopicSink`); :meth:`publish` sends any dict.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, name: str = "robosand"):
        import foxglove

        self._fg = foxglove
        self._ctx = foxglove.Context()
        try:
            # the server sends from its own thread; each client's queue holds BACKLOG messages and drops
            # the oldest when full, so a slow or stalled client never blocks the loop
            self._server = foxglove.start_server(name=name, host=host, port=int(port), context=self._ctx,
                                                 message_backlog_size=BACKLOG)
        except Exception as exc:  # address in use, bad host
            raise InputError(f"live view: cannot listen on {host}:{port} ({exc})") from None
        self.host = host
        self._channels: dict = {}
        self.closed = False
        for topic in T.TOPICS:  # advertise every topic at once, so a layout finds them all
            self._channel(topic)

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def _channel(self, topic: str):
        name, data = T.topic_schema(topic)
        ch = self._fg.Channel(topic, schema=self._fg.Schema(name=name, encoding="jsonschema", data=data),
                              message_encoding="json", context=self._ctx)
        self._channels[topic] = ch
        return ch

    def _wants(self, topic: str) -> bool:
        ch = self._channels.get(topic)
        if ch is None:
            ch = self._channel(topic)
        return (not self.closed) and ch.has_sinks()

    def _emit(self, topic: str, t_ns: int, payload: bytes) -> None:
        self._channels[topic].log(payload, log_time=t_ns)

    def publish(self, topic: str, t: float, msg: dict) -> None:
        """Publish a dict on ``topic`` at loop time ``t`` (s) (the same as :meth:`log`)."""
        self.log(topic, t, msg)

    def close(self) -> None:
        """Stop the server. Safe to call twice."""
        if self.closed:
            return
        self.closed = True
        for ch in self._channels.values():
            ch.close()
        self._server.stop()

    def __enter__(self) -> "LiveView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
