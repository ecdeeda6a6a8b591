"""Support for the live-robot tests: the fake robot of scripts/fake_robot.py (a real Foxglove SDK server in the
test process) on a free port of the range the team gave these tests, and result comparisons."""

from __future__ import annotations

import importlib.util
import socket
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROS2_BAG = ROOT / "samples" / "sample_ros2"
ROS1_BAG = ROOT / "samples" / "sample_ros1.bag"
PORTS = range(18765, 18800)          # the fake robot's ports (h25)

pytest.importorskip("foxglove", reason="foxglove-sdk (a dev dependency) is not installed")


def _load_fake_robot():
    spec = importlib.util.spec_from_file_location("fake_robot", ROOT / "scripts" / "fake_robot.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["fake_robot"] = module
    spec.loader.exec_module(module)       # type: ignore[union-attr]
    return module


fake_robot = _load_fake_robot()
FakeRobot = fake_robot.FakeRobot


def free_port(ports: range = PORTS) -> int:
    """A port of `ports` nothing listens on now."""
    for port in ports:
        with socket.socket() as sock:
            try:
                sock.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    raise RuntimeError(f"no free port in {ports.start}..{ports.stop - 1}")


def robot(bag: Path = ROS2_BAG, **options) -> FakeRobot:
    """A started fake robot on a free port."""
    return FakeRobot(bag, port=free_port(), **options).start()


def same_result(a, b) -> None:
    """Assert two FrameResults are the same: V_th, every G- and VG-LNP with its costs, the selection and the
    command, exactly."""
    assert a.v_th == b.v_th
    for name in ("g_lnps", "vg_lnps"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            for field in ("azimuth", "elevation", "rho", "xyz_world", "navigable", "c_g", "cost"):
                assert np.array_equal(getattr(x, field), getattr(y, field), equal_nan=True), (name, field)
    assert (a.selected is None) == (b.selected is None)
    if a.selected is not None:
        for field in ("kind", "index", "azimuth", "elevation", "rho", "cost", "reason"):
            assert getattr(a.selected, field) == getattr(b.selected, field), field
        assert np.array_equal(a.selected.xyz_world, b.selected.xyz_world)
    assert a.command == b.command


def same_frame(a, b) -> None:
    """Assert two Frames hold the same data: arrays exactly, transforms to 1e-12, stamps to 1 ns."""
    for name in ("lidar_points", "rgb", "depth", "labels", "camera_points", "intrinsics", "goal"):
        x, y = getattr(a, name), getattr(b, name)
        assert (x is None) == (y is None), name
        if x is not None:
            assert np.array_equal(x, y, equal_nan=True), name
    for name in ("pose", "T_base_lidar", "T_base_camera"):
        assert np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12), name
    assert abs(a.stamp - b.stamp) < 1e-9
