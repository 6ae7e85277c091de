"""The live view: a WebSocket client connects to the Foxglove bridge during a short drive,
finds the camera advertised in ROS 2 encoding with our bags' schema, and decodes the frames;
the server's time follows /clock (the Time capability)."""
import json
import socket
import threading
import time

import numpy as np
import websocket
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image

from adverse_ros.recording.bags import message_definition
from adverse_ros.contract import CONTROL, IMAGE, decode_image
from conftest import mission

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA = 0x01          # server -> client binary opcodes
TIME = 0x02
MATCH_S = 60.0               # bound on the bridge's matching (warm-up drives)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def connect(port: int, guard, timeout_s: float = 60.0):
    """Connect as Foxglove does, retrying while the bridge starts (bounded; a dead node fails)."""
    deadline = time.monotonic() + timeout_s
    while True:
        guard()
        try:
            return websocket.create_connection(f"ws://127.0.0.1:{port}", timeout=5,
                                               subprotocols=SUBPROTOCOLS)
        except (ConnectionError, OSError, websocket.WebSocketException):
            if time.monotonic() > deadline:
                raise
            time.sleep(0.3)


def advertised(ws, topics, timeout_s: float = 30.0) -> tuple[dict, dict]:
    """(topic -> channel description, the serverInfo message), once every one of ``topics``
    was advertised."""
    found, info, deadline = {}, {}, time.monotonic() + timeout_s
    while not set(topics) <= set(found):
        assert time.monotonic() < deadline, f"advertised only {sorted(found)}"
        msg = ws.recv()
        if isinstance(msg, str):
            op = json.loads(msg)
            if op.get("op") == "advertise":
                found.update({c["topic"]: c for c in op["channels"]})
            elif op.get("op") == "serverInfo":
                info = op
    return found, info


def collect(ws, into: dict, stop: threading.Event) -> None:
    """Binary message data frames: subscription id -> list of payloads."""
    ws.settimeout(1.0)
    while not stop.is_set():
        try:
            msg = ws.recv()
        except websocket.WebSocketTimeoutException:
            continue
        except websocket.WebSocketException:
            return
        if isinstance(msg, bytes) and msg[0] == MESSAGE_DATA:
            sub = int.from_bytes(msg[1:5], "little")
            into.setdefault(sub, []).append(msg[13:])      # after id (4) and log time (8)
        elif isinstance(msg, bytes) and msg[0] == TIME:
            into.setdefault("time", []).append(int.from_bytes(msg[1:9], "little"))


def test_bridge_serves_the_camera_in_ros2_encoding_during_a_drive(tmp_path):
    port = free_port()
    with mission("expert") as (graph, _, client):
        graph.start("foxglove_bridge_node", port=port)
        ws = connect(port, graph.check)
        try:
            channels, info = advertised(ws, [IMAGE, CONTROL])
            cam = channels[IMAGE]
            assert (cam["encoding"], cam["schemaName"], cam["schemaEncoding"]) == (
                "cdr", "sensor_msgs/msg/Image", "ros2msg")
            assert cam["schema"] == message_definition("sensor_msgs/msg/Image")
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": cam["id"]}, {"id": 2, "channelId": channels[CONTROL]["id"]}]}))
            got, stop = {}, threading.Event()
            reader = threading.Thread(target=collect, args=(ws, got, stop), daemon=True)
            reader.start()
            # Short drives until the bridge forwards both topics (bounded): frames published
            # before its readers match the graph's writers are lost by design, and matching a
            # newly started node took several seconds at times (Fast DDS re-announces a
            # participant every few seconds), in the full suite and in CI: a whole drive came
            # back with no frames, or no controls. The drive after that is the one checked.
            deadline = time.monotonic() + MATCH_S
            while not (got.get(1) and got.get(2)):
                assert time.monotonic() < deadline, f"bridge forwarded {sorted(got)} in {MATCH_S} s"
                client.run("straight", "town_a", "clear_noon", 0, max_frames=30)
            got.clear()
            summary = client.run("straight", "town_a", "clear_noon", 0)
            deadline = time.monotonic() + 20
            while len(got.get(1, [])) < summary["frames"] and time.monotonic() < deadline:
                time.sleep(0.2)
            stop.set()
            reader.join(timeout=5)
        finally:
            ws.close()
    frames = [deserialize_message(p, Image) for p in got.get(1, [])]
    # Best effort by design (a viewer never holds up the lockstep): on a loaded 2-core machine
    # a quarter of the frames has been seen to arrive; at rest nearly all do.
    assert len(frames) >= 10 and summary["frames"] > 20, (
        {k: len(v) for k, v in got.items()}, graph.domain, port, graph.log_dir)
    for f in frames:
        assert (f.width, f.height, f.encoding) == (200, 88, "rgb8")
        img = decode_image(f.encoding, f.height, f.width, f.data)
        assert img.shape == (88, 200, 3) and img.std() > 10          # a camera picture
    assert len(set(bytes(f.data) for f in frames)) > 0.8 * len(frames)   # frames move on
    assert len(got.get(2, [])) >= 10                          # and the controls came too
    # Time follows /clock: sim stamps (the drive's, not the wall clock's), never backwards.
    assert "time" in info["capabilities"]
    image_ns = [f.header.stamp.sec * 10**9 + f.header.stamp.nanosec for f in frames]
    times = got.get("time", [])
    assert len(times) >= 10 and times == sorted(times)
    assert min(image_ns) <= times[-1] <= max(image_ns) + summary["frames"] * 10**8
    np.save(tmp_path / "frames.npy", np.stack([decode_image(f.encoding, f.height, f.width,
                                                            f.data) for f in frames[::10]]))
