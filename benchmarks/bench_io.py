"""Benchmark core.io: PointCloud2 decoding, the sample bags, and random access into a bag of a few hundred MB.

    python benchmarks/bench_io.py [--big-mb 300] [--repeats 30]

1. Decode 100k points (packed x y z, and a 32-byte Velodyne-like point with intensity/ring/time); median over
   repeats. Target: <= 10 ms.
2. Open + index + read 100 frames (cycling) of samples/sample_ros1.bag and samples/sample_ros2; medians.
3. Write a small (1/10) and a big (`--big-mb`) bag of the same frames (100k-point scans plus a 320 x 240
   RGB-D camera) in a temporary folder, then in a fresh process per bag open it, index it and read frame i,
   reporting the peak Python allocation (tracemalloc) and the peak RSS of that process; times are taken without
   tracemalloc, after a warm-up open. Memory must not grow
   with the bag's size. The temporary bags are deleted afterwards.
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import statistics
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core.frame import Frame  # noqa: E402
from core.io import open_source, write_ros1_bag, write_ros2_bag  # noqa: E402
from core.io.pointcloud2 import Field, encode_cloud, read_xyz  # noqa: E402


def median_ms(run, repeats: int) -> float:
    """Median wall time of `run()` in ms."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append((time.perf_counter() - start) * 1e3)
    return statistics.median(times)


def bench_decode(repeats: int) -> None:
    """100k points, two layouts."""
    points = np.random.default_rng(0).normal(0, 10, (100_000, 3)).astype(np.float32)
    packed = encode_cloud(points)
    velodyne = encode_cloud(points, point_step=32)  # room for intensity @12, ring @16, time @20
    velodyne = velodyne.__class__(**{**velodyne.__dict__, "fields": (*velodyne.fields, Field("intensity", 12, 7),
                                                                     Field("ring", 16, 4), Field("time", 20, 7))})
    for name, cloud in (("packed xyz (12 B/point)", packed), ("velodyne-like (32 B/point)", velodyne)):
        print(f"decode 100k points, {name:<28} median {median_ms(lambda c=cloud: read_xyz(c), repeats):6.2f} ms "
              f"(target <= 10 ms)")


def bench_samples(repeats: int) -> None:
    """Open + index, then 100 frame reads, of each sample bag."""
    for name in ("sample_ros1.bag", "sample_ros2"):
        path = ROOT / "samples" / name
        opens = []
        for _ in range(max(3, repeats // 10)):
            start = time.perf_counter()
            source = open_source(path, progress=False)
            opens.append((time.perf_counter() - start) * 1e3)
            source.close()
        with open_source(path, progress=False) as source:
            reads = []
            start_all = time.perf_counter()
            for i in range(100):
                start = time.perf_counter()
                source[i % len(source)]
                reads.append((time.perf_counter() - start) * 1e3)
            total = (time.perf_counter() - start_all) * 1e3
        print(f"{name:<16} open+index median {statistics.median(opens):7.1f} ms; read 100 frames {total:7.0f} ms "
              f"(median {statistics.median(reads):5.1f} ms/frame, {len(source)} frames of 28,800 points + "
              f"320 x 240 RGB-D)")


def _frames(count: int) -> Iterator[Frame]:
    """`count` frames, made one at a time (the writer streams them)."""
    rng = np.random.default_rng(1)
    points = rng.normal(0, 10, (100_000, 3)).astype(np.float32)
    camera = {"rgb": rng.integers(0, 256, (240, 320, 3), dtype=np.uint8),
              "depth": rng.uniform(0.3, 9.0, (240, 320)).astype(np.float32),
              "intrinsics": np.array([[230.0, 0, 160], [0, 230, 120], [0, 0, 1]])}
    for i in range(count):
        yield Frame(lidar_points=points, stamp=10.0 + 0.1 * i, **camera)


def _peak_rss_mb() -> float:
    """This process's peak resident memory (VmHWM; ru_maxrss would carry the parent's peak over fork)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _measure(path: str, index: int, queue: multiprocessing.Queue) -> None:
    """In a fresh process: open, index, read frame `index`; report times (after a warm-up) and peaks."""
    open_source(path, progress=False).close()  # imports and rosbags' type generation, not measured
    tracemalloc.start()
    start = time.perf_counter()
    with open_source(path, progress=False) as source:
        opened = time.perf_counter()
        frame = source[index]
        read = time.perf_counter()
        count = len(source)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    start = time.perf_counter()
    with open_source(path, progress=False) as source:
        opened = time.perf_counter()
        source[index]
        read = time.perf_counter()
    rss_mb = _peak_rss_mb()
    queue.put((count, (opened - start) * 1e3, (read - opened) * 1e3, peak / 1e6, rss_mb, frame.lidar_points.shape[0]))


def bench_big_bag(big_mb: float) -> None:
    """Peak memory of open + index + read frame i: a small bag vs one ten times bigger."""
    frame_mb = 100_000 * 12 / 1e6 + 240 * 320 * 7 / 1e6
    context = multiprocessing.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="bench_io_") as tmp:
        for fmt in ("ros1", "sqlite3", "mcap"):
            for label, size_mb in (("small", big_mb / 10), ("big", big_mb)):
                count = max(2, round(size_mb / frame_mb))
                path = Path(tmp) / (f"{label}.bag" if fmt == "ros1" else f"{label}_{fmt}")
                start = time.perf_counter()
                if fmt == "ros1":
                    write_ros1_bag(_frames(count), path)
                else:
                    write_ros2_bag(_frames(count), path, storage=fmt)
                written = time.perf_counter() - start
                disk = path.stat().st_size if path.is_file() else sum(p.stat().st_size for p in path.iterdir())
                queue = context.Queue()
                child = context.Process(target=_measure, args=(str(path), count // 2, queue))
                child.start()
                frames, open_ms, read_ms, peak_mb, rss_mb, points = queue.get()
                child.join()
                print(f"{fmt:<7} {label:<5} bag {disk / 1e6:6.0f} MB ({frames} frames, written in {written:4.1f} s): "
                      f"open+index {open_ms:7.0f} ms, read frame {count // 2} ({points} points) {read_ms:6.1f} ms, "
                      f"peak traced {peak_mb:6.1f} MB, peak RSS {rss_mb:6.0f} MB")
                if path.is_file():
                    path.unlink()
                else:
                    for part in path.iterdir():
                        part.unlink()
                    path.rmdir()


def main() -> int:
    """Run the three benchmarks and print medians."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--big-mb", type=float, default=300.0, help="size of the big generated bag (MB)")
    parser.add_argument("--repeats", type=int, default=30, help="repeats for medians")
    args = parser.parse_args()
    bench_decode(args.repeats)
    bench_samples(args.repeats)
    bench_big_bag(args.big_mb)
    return 0


if __name__ == "__main__":
    sys.exit(main())
