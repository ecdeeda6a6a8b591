"""Live frames from a running robot over the Foxglove WebSocket protocol (foxglove_bridge, the Foxglove SDK).

    protocol.py   the protocol's messages as data (no socket); the subprotocols; ws:// and wss:// only
    client.py     the WebSocket client on its own thread: subscriptions, parameters, reconnection with backoff
    decode.py     message types built from the schemas the server advertises (rosbags), CDR and ROS 1
    assembler.py  the newest synchronized scan, by the bag loader's rules
    stream.py     client + decoders + topic choice + assembler + live statistics
    params.py     the node's parameters beside the config; sending what differs
    record.py     the subscribed channels to an MCAP file
"""

from .assembler import Assembled
from .client import Backoff, FoxgloveClient
from .protocol import SUBPROTOCOLS, ChannelInfo, check_url
from .stream import LiveStream

__all__ = ["SUBPROTOCOLS", "Assembled", "Backoff", "ChannelInfo", "FoxgloveClient", "LiveStream", "check_url"]
