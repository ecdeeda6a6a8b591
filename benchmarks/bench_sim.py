"""Simulator benchmark: medians of one sim step (LiDAR + camera render + robot update) and of its parts.

    python benchmarks/bench_sim.py [--steps 40] [--threads 2] [--world FILE [--model-path DIRS]] [--json]

The robot drives the paper's start (paper_hsg) forward and turning, so the views change from step to step.
Times are medians over the steps, in ms: wall clock, and the process's CPU time (all its threads), which on a
shared machine says what the step costs when the wall clock also counts other people's work. The mesh build
is timed once.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from core.config import Config, with_changes
from core.sim.simulator import Simulator, scene_for
from core.sim.world import load_world


def main() -> int:
    """Time the simulator's step and print medians (ms)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=40, help="steps to time (default 40)")
    parser.add_argument("--threads", type=int, default=2, help="ray-casting threads (default 2)")
    parser.add_argument("--world", help="world file, ours or a Gazebo SDF world (default: the grass-mud world)")
    parser.add_argument("--model-path", action="append", default=[], help="model folders of a Gazebo world")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    config = with_changes(Config(), {"sim.raycast_threads": args.threads})
    world = load_world(args.world, model_path=tuple(args.model_path))
    t0 = time.perf_counter()
    scene = scene_for(world, config)
    build_ms = (time.perf_counter() - t0) * 1e3
    sim = Simulator(world, config, scene=scene)
    sim.reset(0)
    parts: dict[str, list[float]] = {"step": [], "lidar": [], "camera": [], "robot": []}
    cpu: list[float] = []
    for i in range(args.steps):
        command = (0.8, 0.3 if (i // 10) % 2 else -0.3)
        t0 = time.perf_counter()
        sim.advance(command)
        t1 = time.perf_counter()
        pose = sim.pose
        sim.lidar.scan(sim.scene, pose @ sim.T_base_lidar, sim.rng)
        t2 = time.perf_counter()
        sim.camera.render(sim.scene, sim.world, pose @ sim.T_base_camera, sim.class_ids, sim.rng)
        t3 = time.perf_counter()
        c3 = time.process_time()
        sim.step(command)
        t4 = time.perf_counter()
        cpu.append((time.process_time() - c3) * 1e3)
        parts["robot"].append((t1 - t0) * 1e3)
        parts["lidar"].append((t2 - t1) * 1e3)
        parts["camera"].append((t3 - t2) * 1e3)
        parts["step"].append((t4 - t3) * 1e3)
    medians = {name: statistics.median(values) for name, values in parts.items()}
    result = {"world": world.path, "threads": args.threads, "steps": args.steps, "triangles": scene.triangles,
              "mesh_build_ms": build_ms, "median_ms": medians, "step_cpu_median_ms": statistics.median(cpu)}
    if args.json:
        print(json.dumps(result))
    else:
        print(f"mesh: {scene.triangles} terrain triangles, built in {build_ms:.0f} ms")
        print(f"one sim step (robot + LiDAR 16 x {sim.lidar.shape[1]} + camera {sim.camera.size[1]} x "
              f"{sim.camera.size[0]} + Frame), {args.threads} thread(s), median of {args.steps}: "
              f"{medians['step']:.1f} ms wall, {result['step_cpu_median_ms']:.1f} ms CPU (all threads)")
        print("  parts: " + ", ".join(f"{k} {v:.1f} ms" for k, v in medians.items() if k != "step"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
