"""Live robot: message in -> result shown, median and p95 at 10 Hz, and resident memory while streaming.

    python benchmarks/bench_live.py                   # 60 s of the fake robot at 10 Hz: latency
    python benchmarks/bench_live.py --seconds 600     # 10 minutes: latency and RSS every 30 s (flat within 50 MB?)

In one process: the fake robot (scripts/fake_robot.py, a Foxglove SDK server) streams samples/sample_ros2 at
10 Hz; the workbench (session, viser scene and panels, no browser) follows it through its live link. The
latency of a frame is the time from its LiDAR message's arrival at the client (perf_counter) to the moment the
workbench has handed the frame's result to viser's websocket (the session listener after the workbench's own);
frames the engine had no time for are dropped, never queued, and counted. RSS is read with psutil after a
30 s warm-up and then every 30 s.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

WARMUP_S = 30.0
RSS_EVERY_S = 30.0


def main() -> int:
    """Stream, measure, print the figures and one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="streaming time measured after warm-up (s)")
    parser.add_argument("--rate", type=float, default=10.0, help="frames per second the robot sends")
    parser.add_argument("--port", type=int, default=18790, help="the fake robot's port")
    args = parser.parse_args()

    import app  # noqa: F401  (OpenMP's passive wait, as `vgnav` sets it)  # isort: skip
    import numpy as np
    import psutil
    import torch
    from live_support import FakeRobot

    from app.live import live_link
    from app.session import Session
    from app.workbench import start_workbench
    from core.io import open_source

    torch.set_flush_denormal(True)
    robot = FakeRobot(ROOT / "samples" / "sample_ros2", port=args.port, rate_hz=args.rate).start()
    state = Path(tempfile.mkdtemp(prefix="bench-live-"))
    session = Session(open_source("sample", progress=False), source_name="sample", state_dir=state / "state")
    handle = start_workbench(session, port=18580, data_dir=state / "data")
    link = live_link(session)
    arrivals: dict[int, float] = {}
    latencies: list[float] = []
    lock = threading.Lock()
    meter = link.on_selected

    def selected(generation: int, arrived: float) -> None:
        with lock:
            arrivals[generation] = arrived
        if meter is not None:
            meter(generation, arrived)

    def drawn(update) -> None:
        now = time.perf_counter()
        with lock:
            arrived = arrivals.pop(update.generation, None)
            for old in [g for g in arrivals if g < update.generation]:
                del arrivals[old]
            if arrived is not None and measuring.is_set():
                latencies.append((now - arrived) * 1e3)

    measuring = threading.Event()
    link.on_selected = selected
    session.subscribe(drawn)             # after the workbench's own listener: called once the result is drawn
    process = psutil.Process()
    rss: list[tuple[float, float]] = []
    try:
        link.connect(robot.url)
        time.sleep(WARMUP_S)
        start_shown, start_dropped = link.status()["shown"], link.status()["dropped"]
        measuring.set()
        started = time.monotonic()
        next_rss = started
        while (elapsed := time.monotonic() - started) < args.seconds:
            if time.monotonic() >= next_rss:
                rss.append((elapsed, process.memory_info().rss / 2**20))
                next_rss += RSS_EVERY_S
            time.sleep(0.5)
        rss.append((time.monotonic() - started, process.memory_info().rss / 2**20))
        measuring.clear()
        status = link.status()
    finally:
        link.close()
        handle.stop()
        session.close()
        robot.stop()
    shown, dropped = status["shown"] - start_shown, status["dropped"] - start_dropped
    values = np.array(latencies)
    summary = {
        "seconds": args.seconds, "rate_hz": args.rate, "frames_shown": shown, "frames_dropped": dropped,
        "sync_dropped": status["sync_dropped"], "decode_errors": status["decode_errors"],
        "latency_ms": {"median": round(statistics.median(latencies), 1),
                       "p95": round(float(np.percentile(values, 95)), 1), "max": round(float(values.max()), 1),
                       "samples": len(latencies)},
        "rss_mb": {"first": round(rss[0][1], 1), "last": round(rss[-1][1], 1),
                   "min": round(min(r for _, r in rss), 1), "max": round(max(r for _, r in rss), 1),
                   "spread": round(max(r for _, r in rss) - min(r for _, r in rss), 1),
                   "samples": [(round(t), round(r, 1)) for t, r in rss]},
    }
    print(f"live: {shown} frames shown in {args.seconds:g} s at {args.rate:g} Hz sent, {dropped} dropped (engine "
          f"busy), latency message in -> result shown: median {summary['latency_ms']['median']} ms, "
          f"p95 {summary['latency_ms']['p95']} ms ({len(latencies)} frames)")
    print(f"RSS: {summary['rss_mb']['first']} MB after warm-up -> {summary['rss_mb']['last']} MB at the end "
          f"(min {summary['rss_mb']['min']}, max {summary['rss_mb']['max']}, spread {summary['rss_mb']['spread']} MB)")
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
