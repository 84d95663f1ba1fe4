"""``fwctl sim --live``: a WebSocket client speaking Foxglove's protocol receives the flight's
topics while it flies. Like the Foxglove app it offers both subprotocol names: the SDK's server
(foxglove-sdk 0.30) accepts ``foxglove.sdk.v1``, the successor of ``foxglove.websocket.v1``
with the same framing.

The client subscribes to each channel as soon as it is advertised, while the flight is still
creating its channels. The SDK's server can refuse such a subscription ("Unknown channel ID: N",
a status message of level error) when it arrives before the server has finished registering the
channel it just advertised; a client must then subscribe again. (Ignoring that status was why one
channel, often /fwctl/state, seemed never to send a frame.)"""

import asyncio
import json
import re
import socket
import subprocess
import sys

import websockets

PROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


UNKNOWN_CHANNEL = re.compile(r"Unknown channel ID:? *(\d+)")
STATUS_ERROR = 2


async def _watch(port: int, proc: subprocess.Popen) -> tuple[dict[int, str], dict[str, int], int]:
    """Connect (retrying while the sim starts), subscribe to every advertised channel (again when
    the server refuses a subscription to a channel it has just advertised) and count the binary
    message-data frames per topic until the sim ends. Returns the channels, the counts and the
    number of subscriptions the server refused."""
    for _ in range(600):
        try:
            ws = await websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=PROTOCOLS)
            break
        except OSError:
            if proc.poll() is not None:
                raise AssertionError("fwctl sim ended before the live view accepted a connection")
            await asyncio.sleep(0.05)
    else:
        raise AssertionError("no live view")
    assert ws.subprotocol in PROTOCOLS
    channels: dict[int, str] = {}  # advertised now
    topics_of: dict[int, str] = {}  # every channel ever advertised (frames may trail an unadvertise)
    counts: dict[str, int] = {}
    subscriptions: dict[int, int] = {}  # subscription id (the client's) -> channel id (the server's)
    refused = 0
    next_id = iter(range(1, 1 << 31))

    async def subscribe(channel_ids) -> None:
        new = []
        for channel_id in channel_ids:
            sub_id = next(next_id)
            subscriptions[sub_id] = channel_id
            new.append({"id": sub_id, "channelId": channel_id})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))

    async with ws:
        while True:
            try:
                frame = await asyncio.wait_for(ws.recv(), timeout=1.0)
            except asyncio.TimeoutError:
                if proc.poll() is not None:
                    break
                continue
            except websockets.ConnectionClosed:
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                op = msg.get("op")
                if op == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["id"]] = topics_of[ch["id"]] = ch["topic"]
                    await subscribe([ch["id"] for ch in msg["channels"]])
                elif op == "unadvertise":
                    for channel_id in msg["channelIds"]:
                        channels.pop(channel_id, None)
                elif op == "status" and msg.get("level") == STATUS_ERROR:
                    unknown = UNKNOWN_CHANNEL.search(msg.get("message", ""))
                    if unknown and int(unknown.group(1)) in channels:  # refused, still advertised
                        channel_id = int(unknown.group(1))
                        refused += 1
                        for sub_id in [s for s, c in subscriptions.items() if c == channel_id]:
                            del subscriptions[sub_id]
                        await subscribe([channel_id])
            elif frame[0] == 0x01:  # message data: opcode, uint32 subscription id, uint64 time, payload
                sub_id = int.from_bytes(frame[1:5], "little")
                topic = topics_of[subscriptions[sub_id]]
                json.loads(frame[13:])
                counts[topic] = counts.get(topic, 0) + 1
    return topics_of, counts, refused


def test_sim_live_streams_the_flight_topics(tmp_path, fwctl_env):
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "fwctl.cli.main", "sim", "--duration", "4", "--live",
                             "--live-port", str(port), "-o", str(tmp_path / "f.mcap")],
                            env=fwctl_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        channels, counts, _ = asyncio.run(_watch(port, proc))
        out, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err.decode()
    assert f"ws://localhost:{port}" in err.decode()
    topics = set(channels.values())
    for topic in ("/fwctl/state", "/fwctl/input", "/aircraft/pose", "/aircraft/fix", "/nmpc/horizon"):
        assert topic in topics, topic
    for topic in ("/fwctl/state", "/fwctl/input", "/fwctl/command", "/fwctl/reference", "/aircraft/pose",
                  "/aircraft/fix"):
        assert counts.get(topic, 0) > 10, (topic, sorted(counts.items()))
