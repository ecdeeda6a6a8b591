"""A stand-in robot: streams a shipped bag over the Foxglove WebSocket protocol, with the node's parameters.

    python scripts/fake_robot.py                                 # samples/sample_ros2 at 10 Hz on ws://127.0.0.1:8765
    python scripts/fake_robot.py --bag samples/sample_ros1.bag   # the ROS 1 bag: ros1 channels, ROS 1 names
    vgnav serve --connect ws://127.0.0.1:8765                    # the workbench on it

A Foxglove SDK server (foxglove-sdk, a test dependency) advertises every topic of the bag with the bag's own
message definitions (ros2msg + cdr, or ros1msg + ros1) and publishes the bag's serialized messages unchanged,
one frame of the bag per tick (the messages sharing a bag time), looping; /tf_static again whenever a client
subscribes to it (the bridge's latched topics). Its parameters capability holds the reference node's
parameters with the reference defaults (as `vgnav export` writes them): ROS 2 names `/NODE.KEY`, ROS 1 names
`/KEY`; `--read-only KEY` makes the node refuse a parameter (it keeps its value), as a node that declares it
read-only does.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import foxglove  # noqa: E402
from foxglove import Channel, Context, Schema  # noqa: E402
from foxglove.websocket import Capability, ServerListener  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from core.config import Config  # noqa: E402
from core.export.remote import parameter_names  # noqa: E402
from core.export.ros1 import node_params  # noqa: E402

DEFAULT_BAG = ROOT / "samples" / "sample_ros2"


def _same_kind(old: Any, new: Any) -> bool:
    """A node keeps a parameter's type: bool stays bool, numbers stay numbers, strings stay strings."""
    if isinstance(old, bool) or isinstance(new, bool):
        return isinstance(old, bool) and isinstance(new, bool)
    if isinstance(old, (int, float)):
        return isinstance(new, (int, float)) and (isinstance(old, float) or isinstance(new, int))
    return type(old) is type(new)


class _Node(ServerListener):
    """The node's parameters behind the server's parameters capability."""

    def __init__(self, robot: FakeRobot) -> None:
        self.robot = robot

    def on_subscribe(self, client: Any, channel: Any) -> None:
        if channel.topic == "/tf_static":
            self.robot.resend_static.set()

    def on_get_parameters(self, client: Any, param_names: list[str], request_id: str | None = None) -> list[Any]:
        with self.robot.lock:
            values = self.robot.parameters
            names = param_names or list(values)
            return [foxglove.Parameter(n, value=values[n]) for n in names if n in values]

    def on_set_parameters(self, client: Any, parameters: list[Any], request_id: str | None = None) -> list[Any]:
        robot = self.robot
        with robot.lock:
            for parameter in parameters:
                name, value = parameter.name, parameter.get_value()
                old = robot.parameters.get(name)
                key = name.replace(".", "/").rsplit("/", 1)[-1]
                if name in robot.parameters and key not in robot.read_only and _same_kind(old, value):
                    robot.parameters[name] = float(value) if isinstance(old, float) else value
                    robot.sets.append((name, value))
                else:
                    robot.refused.append((name, value))
            return [foxglove.Parameter(p.name, value=robot.parameters[p.name])
                    for p in parameters if p.name in robot.parameters]


class FakeRobot:
    """A Foxglove SDK server streaming a bag in a thread: start(), stop(), inject(topic, payload)."""

    def __init__(self, bag: str | Path = DEFAULT_BAG, *, host: str = "127.0.0.1", port: int = 8765,
                 rate_hz: float = 10.0, node: str = "vg_nav", read_only: tuple[str, ...] = ()) -> None:
        self.bag, self.host, self.port, self.rate_hz = Path(bag), host, port, rate_hz
        self.read_only = set(read_only)
        self.lock = threading.Lock()
        self.resend_static = threading.Event()
        self.sets: list[tuple[str, Any]] = []
        self.refused: list[tuple[str, Any]] = []
        self.ticks = 0
        self._load()
        values, _ = node_params(Config())
        names = parameter_names(ros=1 if self.ros1 else 2, node=None if self.ros1 else node)
        self.parameters: dict[str, Any] = {names[key]: value for key, value in values.items()}
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def _load(self) -> None:
        with AnyReader([self.bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            self.ros1 = not reader.is2
            self.connections = {c.topic: c for c in reader.connections}
            by_time: dict[int, list[tuple[str, bytes]]] = defaultdict(list)
            for connection, log_ns, raw in reader.messages():
                by_time[log_ns].append((connection.topic, bytes(raw)))
        self.frames = [by_time[t] for t in sorted(by_time)]
        self.static = [m for frame in self.frames for m in frame if m[0] == "/tf_static"]

    def start(self) -> FakeRobot:
        """Start serving (returns once the server listens)."""
        self._context = Context()
        self._channels: dict[str, Channel] = {}
        for topic, connection in self.connections.items():
            name = connection.msgtype.replace("/msg/", "/") if self.ros1 else connection.msgtype
            schema = Schema(name=name, encoding="ros1msg" if self.ros1 else "ros2msg",
                            data=connection.msgdef.data.encode())
            self._channels[topic] = Channel(topic, schema=schema, message_encoding="ros1" if self.ros1 else "cdr",
                                            context=self._context)
        self._server = foxglove.start_server(name="vgnav fake robot", host=self.host, port=self.port,
                                             capabilities=[Capability.Parameters], server_listener=_Node(self),
                                             context=self._context)
        self.port = self._server.port
        self._stop.clear()
        self._thread = threading.Thread(target=self._stream, name="fake-robot", daemon=True)
        self._thread.start()
        return self

    @property
    def url(self) -> str:
        """ws://HOST:PORT of the server."""
        return f"ws://{self.host}:{self.port}"

    def _publish(self, topic: str, raw: bytes) -> None:
        self._channels[topic].log(raw, log_time=time.time_ns())

    def _stream(self) -> None:
        period = 1.0 / self.rate_hz
        next_tick = time.monotonic()
        index = 0
        while not self._stop.is_set():
            if self.resend_static.is_set():
                self.resend_static.clear()
                for topic, raw in self.static:
                    self._publish(topic, raw)
            for topic, raw in self.frames[index % len(self.frames)]:
                self._publish(topic, raw)
            index += 1
            self.ticks += 1
            next_tick += period
            self._stop.wait(max(next_tick - time.monotonic(), 0.0))

    def inject(self, topic: str, payload: bytes) -> None:
        """Publish raw bytes on a topic (a malformed message)."""
        self._publish(topic, payload)

    def stop(self) -> None:
        """Stop streaming and close the server (every client is disconnected)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
        if self._server is not None:
            self._server.stop()
            self._server = None

    def __enter__(self) -> FakeRobot:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def main() -> int:
    """Serve until interrupted."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bag", default=str(DEFAULT_BAG), help="bag to stream (default: samples/sample_ros2)")
    parser.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=8765, help="port (default 8765, foxglove_bridge's)")
    parser.add_argument("--rate", type=float, default=10.0, help="frames of the bag per second (default 10)")
    parser.add_argument("--node", default="vg_nav", help="ROS 2 node name of the parameters (default vg_nav)")
    parser.add_argument("--read-only", action="append", default=[], metavar="KEY",
                        help="a parameter key the node refuses to change (repeatable)")
    args = parser.parse_args()
    robot = FakeRobot(args.bag, host=args.host, port=args.port, rate_hz=args.rate, node=args.node,
                      read_only=tuple(args.read_only)).start()
    kind = "ROS 1" if robot.ros1 else "ROS 2"
    print(f"fake robot: {robot.url} streams {args.bag} ({kind}, {len(robot.frames)} frames, {len(robot.connections)} "
          f"topics) at {args.rate:g} Hz; parameters: {len(robot.parameters)} ({next(iter(robot.parameters))}, ...)",
          flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        robot.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
