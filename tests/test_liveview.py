"""The live view, checked by a real Foxglove WebSocket client on loopback."""

from __future__ import annotations

import asyncio
import json
import struct

import pytest

from robosand.runtime import topics as T
from robosand.runtime.liveview import LiveView, layout_path

websockets = pytest.importorskip("websockets")

# The Foxglove WebSocket protocol; foxglove-sdk >= 0.2x names it "foxglove.sdk.v1" (same v1 messages).
SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


async def _client(view: LiveView, n_wanted: int) -> tuple[dict, dict, list[tuple[int, dict]]]:
    """Connect, read serverInfo + advertise, subscribe to /sander/force, collect messages."""
    from websockets.asyncio.client import connect

    async with connect(view.url, subprotocols=SUBPROTOCOLS, open_timeout=5) as ws:
        assert ws.subprotocol in SUBPROTOCOLS
        info, channels = None, {}
        while info is None or T.FORCE not in channels:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 5))
            if msg["op"] == "serverInfo":
                info = msg
            elif msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channels[T.FORCE]["id"]}]}))
        got = []
        t = 0.0
        while len(got) < n_wanted:
            # publish from the loop's side until the subscription is live, then read frames
            view.log_force(t, 20.0 + t, 19.0 + t, 1e-3)
            view.log_rpm(t, 5900.0)  # not subscribed: must not arrive
            t += 0.01
            try:
                frame = await asyncio.wait_for(ws.recv(), 0.05)
            except asyncio.TimeoutError:
                continue
            if isinstance(frame, bytes):
                assert frame[0] == 0x01  # opcode: message data
                sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                assert sub_id == 7
                got.append((log_time, json.loads(frame[13:])))
            if t > 20:
                break
        return info, channels, got


def test_client_receives_force_messages():
    with LiveView(port=0) as view:
        assert view.port > 0
        info, channels, got = asyncio.run(asyncio.wait_for(_client(view, 5), 30))
    assert info["name"] == "robosand"
    # every topic is advertised with the log's JSON Schema
    assert set(T.TOPICS) <= set(channels)
    ch = channels[T.FORCE]
    assert ch["encoding"] == "json" and ch["schemaEncoding"] == "jsonschema"
    assert ch["schemaName"] == "robosand.SanderForce"
    assert json.loads(ch["schema"])["required"] == ["reference_n", "measured_n", "push_depth_m"]
    assert channels[T.DEPTH]["schemaName"] == "foxglove.Grid"
    assert len(got) >= 5
    for log_time, msg in got:
        t = log_time * 1e-9
        assert msg["reference_n"] == pytest.approx(20.0 + t, abs=1e-6)
        assert msg["measured_n"] == pytest.approx(19.0 + t, abs=1e-6)
        assert set(msg) == {"reference_n", "measured_n", "push_depth_m"}


def test_no_subscriber_is_cheap_and_close_twice():
    view = LiveView(port=0)
    assert not view._wants(T.FORCE)  # no client: nothing is encoded
    view.publish("/anything/new", 0.0, {"a": 1})
    view.close()
    view.close()


def test_port_in_use_is_a_clear_error():
    from robosand.errors import InputError

    with LiveView(port=0) as a:
        with pytest.raises(InputError, match="cannot listen"):
            LiveView(port=a.port)


def test_layout_refers_to_the_topics():
    layout = json.loads(layout_path().read_text())
    text = json.dumps(layout)
    for topic in (T.FORCE, T.RPM, T.DEPTH, T.SCAN, T.POSE, T.SAFETY):
        assert topic in text, topic
    assert "reference_n" in text and "measured_n" in text


def test_teleop_viz_serves_the_loops_force_messages():
    """`robosand teleop --viz`: a real Foxglove client on loopback receives the running loop's /sander/force."""
    import os
    import socket
    import subprocess
    import sys
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen([sys.executable, "-m", "robosand.cli", "teleop", "--viz", "--viz-port", str(port),
                             "--duration", "12", "--json"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=dict(os.environ))

    async def listen():
        from websockets.asyncio.client import connect

        deadline = time.time() + 30
        while True:
            try:
                ws = await connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS, open_timeout=2)
                break
            except OSError:
                if time.time() > deadline:
                    raise
                await asyncio.sleep(0.2)
        async with ws:
            channels = {}
            while T.FORCE not in channels:
                msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
                if msg["op"] == "advertise":
                    channels.update({c["topic"]: c for c in msg["channels"]})
            await ws.send(json.dumps({"op": "subscribe",
                                      "subscriptions": [{"id": 3, "channelId": channels[T.FORCE]["id"]}]}))
            got = []
            while len(got) < 20:
                frame = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(frame, bytes) and frame[0] == 1:
                    sub_id, _ = struct.unpack_from("<IQ", frame, 1)
                    assert sub_id == 3
                    got.append(json.loads(frame[13:]))
            return got

    try:
        got = asyncio.run(listen())
    finally:
        proc.kill()
        proc.wait(timeout=10)
    assert all({"reference_n", "measured_n"} <= set(m) for m in got)


@pytest.mark.parametrize("host, exposed", [("127.0.0.1", False), ("localhost", False), ("::1", False),
                                           ("127.0.0.2", False), ("0.0.0.0", True), ("::", True),
                                           ("192.168.1.20", True), ("10.0.0.1", True)])
def test_non_loopback_viz_host_is_warned(host, exposed):
    from robosand.runtime.liveview import exposure_warning

    w = exposure_warning(host)
    assert (w is not None) == exposed
    if exposed:
        assert host in w and "anyone" in w
    if host in ("0.0.0.0", "::"):
        assert "every network interface" in w


def test_viewers_beyond_the_cap_are_refused_and_a_freed_place_is_taken():
    """max_clients viewers at once: one more gets HTTP 503 at its handshake (never reaches the
    server); when one leaves, the next is served; the loop's side keeps publishing meanwhile."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    async def hello(ws):
        msg = json.loads(await asyncio.wait_for(ws.recv(), 5))
        return msg["op"]

    async def scenario(view):
        a = await connect(view.url, subprotocols=SUBPROTOCOLS, open_timeout=5)
        b = await connect(view.url, subprotocols=SUBPROTOCOLS, open_timeout=5)
        assert await hello(a) == "serverInfo" and await hello(b) == "serverInfo"
        assert view.clients == 2
        with pytest.raises(InvalidStatus) as ei:
            await connect(view.url, subprotocols=SUBPROTOCOLS, open_timeout=5)
        assert ei.value.response.status_code == 503 and view.refused == 1
        for k in range(100):
            view.log_force(k * 0.01, 20.0, 19.5, 1e-3)
        await a.close()
        for _ in range(100):  # the front frees the place when the viewer's connection ends
            if view.clients == 1:
                break
            await asyncio.sleep(0.02)
        assert view.clients == 1
        c = await connect(view.url, subprotocols=SUBPROTOCOLS, open_timeout=5)
        assert await hello(c) == "serverInfo" and view.clients == 2
        await b.close()
        await c.close()

    with LiveView(port=0, max_clients=2) as view:
        asyncio.run(asyncio.wait_for(scenario(view), 30))
    with pytest.raises(Exception, match="--viz-max-clients"):
        LiveView(port=0, max_clients=0)
