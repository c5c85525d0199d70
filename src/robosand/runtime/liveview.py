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
MAX_CLIENTS = 4  # viewers at once; one more is refused (HTTP 503) before it reaches the server


class _Front:
    """The listening socket in front of the Foxglove server: at most ``max_clients`` connections,
    each relayed byte for byte to the server on a private loopback port by two threads (the
    server's own sends stay on its thread; the loop never waits on either). One more is answered
    ``503 Service Unavailable`` and closed: foxglove-sdk has no hook to refuse a client itself."""

    def __init__(self, host: str, port: int, backend_port: int, max_clients: int):
        import socket
        import threading

        self.max_clients = int(max_clients)
        self.backend = ("127.0.0.1", int(backend_port))
        self.sock = socket.create_server((host, int(port)), reuse_port=False)
        self.port = int(self.sock.getsockname()[1])
        self.active = 0
        self.refused = 0
        self._lock = threading.Lock()
        self._open: set = set()
        self._closed = False
        self._thread = threading.Thread(target=self._accept, name="liveview-front", daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        import socket
        import threading

        while not self._closed:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            with self._lock:
                full = self.active >= self.max_clients
                if not full:
                    self.active += 1
            if full:
                self.refused += 1
                try:
                    conn.sendall(b"HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n")
                finally:
                    conn.close()
                continue
            try:
                up = socket.create_connection(self.backend, timeout=2.0)
                up.settimeout(None)
            except OSError:
                conn.close()
                self._release()
                continue
            with self._lock:
                self._open.update((conn, up))
            done = threading.Event()
            for a, b in ((conn, up), (up, conn)):
                threading.Thread(target=self._pipe, args=(a, b, done), daemon=True).start()

    def _pipe(self, src, dst, done) -> None:
        import socket

        try:
            while True:
                data = src.recv(65536)
                if not data:
                    break
                dst.sendall(data)
            # the end of one direction is passed on as such (a half close): the other may still
            # carry the closing handshake's answer
            dst.shutdown(socket.SHUT_WR)
            broken = False
        except OSError:  # a reset or a send that failed: end both directions now
            broken = True
        if not done.is_set():  # the first direction to end waits for the other
            done.set()
            if not broken:
                return
            for c in (src, dst):
                try:
                    c.shutdown(socket.SHUT_RDWR)  # wakes the other direction's recv
                except OSError:
                    pass
            return
        for c in (src, dst):
            try:
                c.close()
            except OSError:
                pass
            with self._lock:
                self._open.discard(c)
        self._release()

    def _release(self) -> None:
        with self._lock:
            self.active -= 1

    def close(self) -> None:
        self._closed = True
        try:
            self.sock.close()
        except OSError:
            pass
        with self._lock:
            conns = list(self._open)
        for c in conns:
            try:
                c.close()
            except OSError:
                pass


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

    def __init__(self, host: str = "127.0.0.1", port: int = 8765, *, name: str = "robosand",
                 max_clients: int = MAX_CLIENTS):
        import foxglove

        if int(max_clients) < 1:
            raise InputError(f"--viz-max-clients: at least 1, got {max_clients!r}")
        self._fg = foxglove
        self._ctx = foxglove.Context()
        try:
            # the server sends from its own thread; each client's queue holds BACKLOG messages and drops
            # the oldest when full, so a slow or stalled client never blocks the loop. It listens on a
            # private loopback port behind the front, which caps the clients
            self._server = foxglove.start_server(name=name, host="127.0.0.1", port=0, context=self._ctx,
                                                 message_backlog_size=BACKLOG)
        except Exception as exc:
            raise InputError(f"live view: cannot start the server ({exc})") from None
        try:
            self._front = _Front(host, port, self._server.port, max_clients)
        except OSError as exc:  # address in use, bad host
            self._server.stop()
            raise InputError(f"live view: cannot listen on {host}:{port} ({exc.strerror or exc})") from None
        self.host = host
        self.max_clients = int(max_clients)
        self._channels: dict = {}
        self.closed = False
        for topic in T.TOPICS:  # advertise every topic at once, so a layout finds them all
            self._channel(topic)

    @property
    def port(self) -> int:
        """The port the live view listens on."""
        return self._front.port

    @property
    def clients(self) -> int:
        """Viewers connected now."""
        return self._front.active

    @property
    def refused(self) -> int:
        """Viewers turned away because ``max_clients`` were connected."""
        return self._front.refused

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
        self._front.close()
        self._server.stop()

    def __enter__(self) -> "LiveView":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
