"""API load: N clients polling GET /api/result and M clients changing the config (PATCH k_nav), for S seconds.

The server runs in its own process (the API over a Session on the shipped sample, VG-Nav), so its memory is
measured alone (RSS sampled every second) and the load generator does not share its interpreter. Reports
requests, errors, p50/p95/p99/max latency per kind, and the server's RSS at the start and end of the run.

    python benchmarks/bench_api_load.py                       # 20 pollers + 2 writers for 60 s
    python benchmarks/bench_api_load.py --seconds 10 --json
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import httpx

ROOT = Path(__file__).resolve().parents[1]
SERVER = """
import sys, tempfile, time, torch
torch.set_num_threads(1)
from app.rest.server import start_server
from app.session import Session
from core.io import open_source
session = Session(open_source("sample", progress=False), source_name="sample")
session.wait(timeout=300)
handle = start_server(session, port=0, scene=%(scene)s, data_dir=tempfile.mkdtemp())
print(handle.port, flush=True)
time.sleep(10 ** 6)
"""


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def _quantiles(samples: list[float]) -> dict[str, float]:
    if not samples:
        return {}
    ordered = sorted(samples)
    pick = lambda q: ordered[min(len(ordered) - 1, int(q * len(ordered)))]  # noqa: E731
    return {"p50_ms": statistics.median(ordered), "p95_ms": pick(0.95), "p99_ms": pick(0.99), "max_ms": ordered[-1]}


async def _client(base: str, kind: str, until: float, index: int, out: dict[str, Any]) -> None:
    values = (0.6, 0.7) if index % 2 else (0.65, 0.75)
    async with httpx.AsyncClient(base_url=base, timeout=30) as client:
        n = 0
        while time.monotonic() < until:
            start = time.perf_counter()
            try:
                if kind == "poll":
                    response = await client.get("/api/result")
                    ok = response.status_code == 200 and response.json()["result"] is not None
                else:
                    response = await client.patch("/api/config", json={"planner": {"k_nav": values[n % 2]}})
                    ok = response.status_code == 200
            except httpx.HTTPError as exc:
                ok, response = False, exc
            out[kind].append((time.perf_counter() - start) * 1e3)
            if not ok:
                out["errors"].append(f"{kind}: {response}")
            n += 1


async def _load(base: str, pollers: int, writers: int, seconds: float, pid: int) -> dict[str, Any]:
    out: dict[str, Any] = {"poll": [], "write": [], "errors": [], "rss_mb": []}
    until = time.monotonic() + seconds

    async def sample_memory() -> None:
        while time.monotonic() < until:
            out["rss_mb"].append(_rss_mb(pid))
            await asyncio.sleep(1.0)

    tasks = [_client(base, "poll", until, i, out) for i in range(pollers)]
    tasks += [_client(base, "write", until, i, out) for i in range(writers)]
    await asyncio.gather(sample_memory(), *tasks)
    return out


def run_load(*, pollers: int = 20, writers: int = 2, seconds: float = 60.0, scene: bool = False) -> dict[str, Any]:
    """Start a server process, load it, stop it; the figures as a dict."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    server = subprocess.Popen([sys.executable, "-c", SERVER % {"scene": scene}], stdout=subprocess.PIPE, text=True,
                              env=env, cwd=ROOT)
    try:
        port = int(server.stdout.readline())
        base = f"http://127.0.0.1:{port}"
        httpx.get(base + "/api/result", timeout=30)            # warm the result cache
        out = asyncio.run(_load(base, pollers, writers, seconds, server.pid))
    finally:
        server.kill()
        server.wait()
    rss = out["rss_mb"]
    third = max(1, len(rss) // 3)
    return {
        "clients": {"pollers": pollers, "writers": writers}, "seconds": seconds,
        "requests": {"poll": len(out["poll"]), "write": len(out["write"])},
        "rate_per_s": {"poll": len(out["poll"]) / seconds, "write": len(out["write"]) / seconds},
        "errors": len(out["errors"]), "first_errors": out["errors"][:5],
        "poll": _quantiles(out["poll"]), "write": _quantiles(out["write"]),
        "rss_mb": {"first_third_mean": statistics.fmean(rss[:third]), "last_third_mean": statistics.fmean(rss[-third:]),
                   "max": max(rss), "samples": len(rss)} if rss else {},
    }


def main() -> None:
    """Parse options, run, print."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pollers", type=int, default=20, help="clients polling GET /api/result")
    parser.add_argument("--writers", type=int, default=2, help="clients sending PATCH /api/config")
    parser.add_argument("--seconds", type=float, default=60.0, help="duration of the load")
    parser.add_argument("--scene", action="store_true", help="also run the viser scene in the server")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    report = run_load(pollers=args.pollers, writers=args.writers, seconds=args.seconds, scene=args.scene)
    if args.json:
        print(json.dumps(report))
        return
    print(f"{args.pollers} pollers + {args.writers} writers for {args.seconds:.0f} s: "
          f"{report['requests']['poll']} polls ({report['rate_per_s']['poll']:.0f}/s), "
          f"{report['requests']['write']} writes ({report['rate_per_s']['write']:.0f}/s), {report['errors']} errors")
    for kind in ("poll", "write"):
        q = report[kind]
        print(f"  {kind:5s} p50 {q['p50_ms']:.1f} ms  p95 {q['p95_ms']:.1f} ms  p99 {q['p99_ms']:.1f} ms  "
              f"max {q['max_ms']:.1f} ms")
    rss = report["rss_mb"]
    print(f"  server RSS: {rss['first_third_mean']:.1f} MB (first third) -> {rss['last_third_mean']:.1f} MB "
          f"(last third), max {rss['max']:.1f} MB over {rss['samples']} samples")
    for error in report["first_errors"]:
        print(f"  error: {error}")


if __name__ == "__main__":
    main()
