"""The live robot's pieces without a network: protocol frames built by hand, decoders from a bag's own message
definitions, the parameter names and diff against hand-written robot values, and the live sync rules on
hand-stamped messages (the bag loader's rules, core/io/sync.py)."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from core.config import Config, with_changes
from core.export.remote import Change, detect_ros, diff, outcomes, parameter_names, same, to_send
from core.io.foxglove import protocol
from core.io.foxglove.assembler import FrameAssembler
from core.io.foxglove.decode import DecodeError, decoder_for
from core.io.foxglove.protocol import ChannelInfo, ProtocolError

ROOT = Path(__file__).resolve().parents[1]


# ---- protocol --------------------------------------------------------------------------------------------

def test_message_data_frames_are_read_by_the_spec_layout() -> None:
    frame = bytes([1]) + struct.pack("<I", 7) + struct.pack("<Q", 123_456_789_012) + b"payload"
    subscription, stamp, payload = protocol.message_data(frame)
    assert (subscription, stamp, bytes(payload)) == (7, 123_456_789_012, b"payload")
    with pytest.raises(ProtocolError, match="shorter than its 13 byte header"):
        protocol.message_data(frame[:12])
    with pytest.raises(ProtocolError, match="opcode 4 is not message data"):
        protocol.message_data(bytes([4]) + frame[1:])


def test_text_frames_need_a_json_object_with_an_op() -> None:
    assert protocol.parse_text('{"op": "status", "level": 0}')["op"] == "status"
    for text, says in (("not json", "not JSON"), ("[1, 2]", "with an 'op'"), ('{"op": 3}', "with an 'op'")):
        with pytest.raises(ProtocolError, match=says):
            protocol.parse_text(text)


def test_advertised_channels_are_read_and_a_broken_entry_is_named() -> None:
    found, problems = protocol.channels({"op": "advertise", "channels": [
        {"id": 3, "topic": "/points", "encoding": "cdr", "schemaName": "sensor_msgs/msg/PointCloud2",
         "schema": "uint32 height", "schemaEncoding": "ros2msg"},
        {"id": "x", "topic": "/bad", "encoding": "cdr", "schemaName": "a/b"},
        {"topic": "/noid"}]})
    assert found == [ChannelInfo(3, "/points", "cdr", "sensor_msgs/msg/PointCloud2", "uint32 height", "ros2msg")]
    assert [p.split(":")[0] for p in problems] == ["advertised channel /bad", "advertised channel /noid"]


def test_set_parameters_marks_floats_float64_so_whole_floats_stay_doubles() -> None:
    sent = json.loads(protocol.set_parameters({"/n.a": 8.0, "/n.b": 400, "/n.c": True, "/n.d": "velodyne"}, "r1"))
    assert sent == {"op": "setParameters", "id": "r1", "parameters": [
        {"name": "/n.a", "value": 8.0, "type": "float64"}, {"name": "/n.b", "value": 400},
        {"name": "/n.c", "value": True}, {"name": "/n.d", "value": "velodyne"}]}
    with pytest.raises(ValueError, match="not a finite number"):
        protocol.set_parameters({"/n.a": float("nan")}, "r2")


# ---- decoding ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bag", ["sample_ros2", "sample_ros1.bag"])
def test_decoders_built_from_the_bags_own_definitions_read_what_rosbags_reads(bag) -> None:
    with AnyReader([ROOT / "samples" / bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
        seen = set()
        for connection, _, raw in reader.messages():
            if connection.topic in seen:
                continue
            seen.add(connection.topic)
            ros1 = not reader.is2
            name = connection.msgtype.replace("/msg/", "/") if ros1 else connection.msgtype
            decoder = decoder_for(ChannelInfo(1, connection.topic, "ros1" if ros1 else "cdr", name,
                                              connection.msgdef.data, "ros1msg" if ros1 else "ros2msg"))
            ours, theirs = decoder.decode(raw), reader.deserialize(raw, connection.msgtype)
            assert decoder.msgtype == connection.msgtype
            assert ours.header.stamp.sec == theirs.header.stamp.sec if hasattr(theirs, "header") else True
            if hasattr(theirs, "data"):
                assert np.array_equal(np.asarray(ours.data), np.asarray(theirs.data))
            with pytest.raises(DecodeError):
                decoder.decode(b"\x00\x01\x00\x00" + b"\xff" * 3)
        assert len(seen) == 8


def test_a_channel_of_an_unknown_encoding_or_without_schema_has_no_decoder() -> None:
    with pytest.raises(DecodeError, match="encoding 'protobuf' is not read"):
        decoder_for(ChannelInfo(1, "/x", "protobuf", "foo.Bar", "xx", "protobuf"))
    with pytest.raises(DecodeError, match="no message definition"):
        decoder_for(ChannelInfo(1, "/x", "cdr", "std_msgs/msg/String", "", "ros2msg"))
    with pytest.raises(DecodeError, match="does not go with"):
        decoder_for(ChannelInfo(1, "/x", "cdr", "std_msgs/msg/String", "string data", "ros1msg"))
    with pytest.raises(DecodeError, match="cannot be read"):
        decoder_for(ChannelInfo(1, "/x", "cdr", "std_msgs/msg/String", "string[ data", "ros2msg"))


# ---- parameters --------------------------------------------------------------------------------------------

def test_parameter_names_follow_foxglove_bridge_for_ros2_and_the_parameter_server_for_ros1() -> None:
    assert parameter_names(ros=2)["k_nav"] == "/vg_nav.k_nav"
    assert parameter_names(ros=2, node="/robot1/vg_nav")["KP"] == "/robot1/vg_nav.KP"
    assert parameter_names(ros=1)["k_nav"] == "/k_nav"
    assert parameter_names(ros=1, node="vg_nav")["gmtry_nav_mode"] == "/vg_nav/gmtry_nav_mode"
    assert detect_ros(["/k_nav", "/KP", "/rosdistro"]) == 1
    assert detect_ros(["/vg_nav.k_nav"]) == 2 and detect_ros([], fallback=1) == 1


def test_the_diff_sends_only_what_differs_and_the_read_back_says_accepted_or_refused() -> None:
    names = parameter_names(ros=2)
    config = with_changes(Config(), {"planner.k_nav": 0.77, "geometry.num_inducing": 300, "planner.mode": "G"})
    robot = {names["k_nav"]: 0.5, names["gp_nav_indpts_sz"]: 400, names["gmtry_nav_mode"]: False,
             names["oc_srfc_rds"]: 8, names["KP"]: 0.2}      # 8 (an int) equals our 8.0
    changes = {c.key: c for c in diff(config, robot, names)}
    assert changes["oc_srfc_rds"].outcome == "unchanged" and changes["KP"].outcome == "unchanged"
    assert changes["k_nav"] == Change("k_nav", "/vg_nav.k_nav", "planner.k_nav", 0.5, 0.77, "to send")
    assert changes["gmtry_nav_mode"].ours is True and changes["gmtry_nav_mode"].outcome == "to send"
    assert changes["var_km"].outcome == "missing"
    assert to_send(list(changes.values())) == {"/vg_nav.k_nav": 0.77, "/vg_nav.gp_nav_indpts_sz": 300,
                                                "/vg_nav.gmtry_nav_mode": True}
    done = {c.key: c for c in outcomes(list(changes.values()), {"/vg_nav.k_nav": 0.77,
                                                               "/vg_nav.gp_nav_indpts_sz": 400,
                                                               "/vg_nav.gmtry_nav_mode": True})}
    assert [done[k].outcome for k in ("k_nav", "gp_nav_indpts_sz", "gmtry_nav_mode", "KP", "var_km")] == \
        ["accepted", "refused", "accepted", "unchanged", "missing"]
    assert done["gp_nav_indpts_sz"].robot == 400
    assert not same(True, 1) and not same(1, True) and same(3, 3.0) and not same("8", 8)


# ---- sync --------------------------------------------------------------------------------------------------

def _stamped(t_s: float, **fields) -> SimpleNamespace:
    sec, nsec = divmod(round(t_s * 1e9), 10**9)
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nsec), frame_id="velodyne"),
                           **fields)


def _odometry(t_s: float, x: float) -> SimpleNamespace:
    pose = SimpleNamespace(position=SimpleNamespace(x=x, y=0.0, z=0.0),
                           orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))
    return _stamped(t_s, pose=SimpleNamespace(pose=pose), child_frame_id="base_link")


ROLES = {"lidar": ("/points", "sensor_msgs/msg/PointCloud2"), "color": ("/image", "sensor_msgs/msg/Image"),
         "pose": ("/odom", "nav_msgs/msg/Odometry")}


def _assembler(**options) -> FrameAssembler:
    return FrameAssembler(ROLES, config=Config(), ros1={}, **options)   # slop 0.1 s


def test_a_scan_takes_the_nearest_partner_within_the_slop_once_a_later_one_has_come() -> None:
    sync = _assembler(wait_s=10.0)
    assert sync.add("/points", _stamped(10.0, tag="scan"), 0.0) is None
    assert sync.add("/image", _stamped(9.97, tag="early"), 0.0) is None     # nearer ones may still come
    assert sync.add("/odom", _odometry(10.01, 1.5), 0.0) is None
    scan = sync.add("/image", _stamped(10.02, tag="late"), 0.0)             # stamped after: decided
    assert scan is not None and scan.stamp_ns == 10 * 10**9
    assert scan.messages["color"].message.tag == "late"                      # |dt| 0.02 beats 0.03
    assert scan.pose[0, 3] == 1.5 and scan.extrinsics_from == "config"


def test_a_scan_without_a_partner_within_the_slop_is_dropped_and_counted_after_the_wait() -> None:
    sync = _assembler(wait_s=0.5)
    sync.add("/points", _stamped(10.0), 0.0)
    sync.add("/odom", _odometry(10.0, 0.0), 0.0)
    assert sync.add("/image", _stamped(9.85), 0.1) is None                  # 0.15 s off: outside the slop
    assert sync.poll(0.2) is None                                            # still waiting
    assert sync.poll(0.6) is None and sync.dropped == {"no color within slop": 1}


def test_only_the_newest_decided_scan_is_handed_out_and_a_partner_serves_one_scan() -> None:
    sync = _assembler(wait_s=10.0)
    for t in (10.0, 10.1, 10.2):
        sync.add("/points", _stamped(t), 0.0)
    sync.add("/odom", _odometry(10.2, 0.0), 0.0)
    scan = sync.add("/image", _stamped(10.2), 0.0)
    assert scan is not None and scan.stamp_ns == round(10.2e9)
    assert sync.dropped["superseded while waiting"] == 2
    sync.add("/points", _stamped(10.25), 0.0)
    sync.add("/odom", _odometry(10.25, 0.0), 0.0)
    assert sync.add("/image", _stamped(10.26), 0.0) is not None             # a new image: its own partner
    sync.add("/points", _stamped(10.27), 0.0)
    sync.add("/odom", _odometry(10.28, 0.0), 0.0)
    assert sync.poll(11.0) is None and sync.dropped["no color within slop"] == 1   # 10.26 is used already


def test_a_lidar_stamp_that_goes_back_starts_the_buffers_afresh() -> None:
    sync = _assembler(wait_s=10.0)
    sync.add("/points", _stamped(20.0), 0.0)
    sync.add("/odom", _odometry(20.0, 0.0), 0.0)
    assert sync.add("/image", _stamped(20.0), 0.0) is not None
    sync.add("/points", _stamped(10.0), 0.0)                                 # a replayed bag starts again
    assert sync.dropped["time went back (stream restarted)"] == 1
    sync.add("/odom", _odometry(10.0, 2.0), 0.0)
    scan = sync.add("/image", _stamped(10.0), 0.0)
    assert scan is not None and scan.pose[0, 3] == 2.0
