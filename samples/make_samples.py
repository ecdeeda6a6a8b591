"""Generate the shipped sample data: one short sequence as .npz frames, a ROS 1 bag and a ROS 2 bag.

    python samples/make_samples.py            # rewrites samples/sequence, sample_ros1.bag, sample_ros2/

What it writes (deterministic on one machine: the same bytes on every run; the engine steers the simulated
robot, on one thread, so another machine's float rounding may change the drive slightly):
  samples/sequence/frame_000000.npz ...   our frame format (core.io.npz), what `open_source("sample")` opens
  samples/sample_ros1.bag                 the same frames as a ROS 1 bag (lz4 chunks)
  samples/sample_ros2/                    the same frames as a ROS 2 bag (mcap, zstd chunks)
Topics are core.io.writer.DEFAULT_TOPICS (the reference simulation's names); colour is stored as png and depth
as 16UC1 millimetres, both lossless for these frames (depth is quantized to 1 mm and "no return" is 0 in every
format), so all three hold exactly the same frames. The camera cloud is not stored: it follows from depth and
the intrinsics (`Frame.camera_cloud()`). Label class names in the bags come from the config
(`sensors.class_names`; ids 0 and 1 are grass and mud there too). Everything in samples/ must stay <= 10 MB.

The frames come from `source_frames()`, the one function to swap: one VG-Nav trial (reference defaults) of the
scenario that poses the paper's question (core.sim.world.STUDY_WORLD / STUDY_SCENARIO: samples/worlds/
mud_detour.yaml, mud_behind), one frame every 0.4 s from the first planning frame whose camera sees mud on at
least MUD_IN_VIEW of its pixels: the robot has turned from the hill towards the goal, and the mud patch on the
straight path lies ahead, grass round it, the hill behind (with the default k_nav the robot then drives into it).
"""

from __future__ import annotations

import dataclasses
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
sys.path.insert(0, str(ROOT.parent))

from core.frame import Frame  # noqa: E402
from core.io import NpzSequence, open_source, save_sequence, write_ros1_bag, write_ros2_bag  # noqa: E402

COUNT = 8              # frames
PERIOD_S = 0.4         # every 2nd planning frame of the 5 Hz loop
START_S = 100.0
LEAD_S = 6.0           # simulated seconds the trial may take to bring mud into view
MUD_IN_VIEW = 0.2      # the first sample frame has at least this share of its pixels labelled mud
BUDGET_BYTES = 10_000_000
OUTPUTS = ("sequence", "sample_ros1.bag", "sample_ros2")


def mud_share(frame: Frame) -> float:
    """The share of the camera's pixels labelled mud (0 without a camera)."""
    if frame.labels is None or "mud" not in frame.class_names:
        return 0.0
    return float(np.mean(frame.labels == frame.class_names.index("mud")))


def source_frames(count: int = COUNT) -> list[Frame]:
    """The raw frames of the sample drive: a VG-Nav trial of the study scenario, every PERIOD_S of simulated time,
    from the first frame with mud in view."""
    from core.config import Config, with_changes
    from core.sim import STUDY_SCENARIO, STUDY_WORLD, load_world, recorded_trial, trial_specs

    world = load_world(STUDY_WORLD)
    spec = trial_specs(world, mode="VG", scenario=STUDY_SCENARIO, trials=1, seed=0)[0]
    config = with_changes(Config(), {"engine.threads": 1, "sim.raycast_threads": 1,
                                     "sim.time_limit_s": LEAD_S + count * PERIOD_S})
    every = round(PERIOD_S * config.sim.plan_rate_hz)
    _, frames = recorded_trial(spec, world, config, every=every)
    first = next((i for i, frame in enumerate(frames) if mud_share(frame) >= MUD_IN_VIEW), None)
    if first is None or len(frames) < first + count:
        raise RuntimeError(f"the trial gave {len(frames)} sample frames, mud in view from {first}: {count} wanted")
    return frames[first:first + count]


def prepare(frame: Frame, index: int) -> Frame:
    """A frame as shipped: stamped, depth (0 = no return) and LiDAR points in whole mm, no stored camera cloud.

    Whole millimetres (the simulated LiDAR's range noise is 1 cm) let the frames compress to about two thirds.
    """
    points = (np.rint(frame.lidar_points.astype(np.float64) * 1000.0) / 1000.0).astype(np.float32)
    depth = frame.depth
    if depth is not None:
        mm = np.rint(np.where(np.isfinite(depth) & (depth > 0), depth, 0.0) * 1000.0)
        depth = (mm / 1000.0).astype(np.float32)
    meta = {"lidar_shape": list(frame.meta["lidar_shape"])} if "lidar_shape" in frame.meta else {}
    return dataclasses.replace(frame, stamp=START_S + PERIOD_S * index, lidar_points=points, depth=depth,
                               camera_points=None, index=index, source="samples/make_samples.py", meta=meta)


def check_same(frames: list[Frame], path: Path) -> None:
    """Fail unless the source at `path` yields `frames`: arrays exactly, transforms to 1e-12, stamps to 1 ns."""
    with open_source(path, progress=False) as source:
        assert len(source) == len(frames), (path, len(source))
        for want, got in zip(frames, source, strict=True):
            for name in ("lidar_points", "rgb", "depth", "labels", "intrinsics", "goal"):
                a, b = getattr(want, name), getattr(got, name)
                assert np.array_equal(a, b, equal_nan=True), (path, got.index, name)
            for name in ("pose", "T_base_lidar", "T_base_camera"):  # through quaternions: float64 round-off
                assert np.allclose(getattr(want, name), getattr(got, name), rtol=0, atol=1e-12), (path, name)
            assert abs(want.stamp - got.stamp) < 1e-9, (path, got.index)


def folder_bytes(path: Path) -> int:
    """Total size of the files under `path` (or of the file)."""
    return path.stat().st_size if path.is_file() else sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def main() -> int:
    """Regenerate the samples, check every format reads back the same frames, and check the size budget."""
    for name in OUTPUTS:
        target = ROOT / name
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
    frames = [prepare(frame, i) for i, frame in enumerate(source_frames())]
    save_sequence(frames, ROOT / "sequence")
    options = {"color_format": "png", "depth_encoding": "16UC1", "compress": True}
    write_ros1_bag(frames, ROOT / "sample_ros1.bag", **options)
    write_ros2_bag(frames, ROOT / "sample_ros2", storage="mcap", **options)
    for name in OUTPUTS:
        check_same(frames, ROOT / name)
    assert len(NpzSequence(ROOT / "sequence")) == len(frames)
    sizes = {name: folder_bytes(ROOT / name) for name in OUTPUTS}
    total = folder_bytes(ROOT)
    for name, size in sizes.items():
        print(f"{name:<18} {size / 1e6:6.2f} MB")
    print(f"samples/ in all   {total / 1e6:6.2f} MB (budget {BUDGET_BYTES / 1e6:.0f} MB)")
    if total > BUDGET_BYTES:
        print("samples/ is over its size budget", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
