"""`vgnav bench`: the engine benchmark (per-stage medians, accuracy readout)."""

from __future__ import annotations

import argparse
import json

from core.presets import DEFAULT_PRESET, PRESETS, preset_names


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `bench` command."""
    parser = subparsers.add_parser("bench", help="benchmark the engine: per-stage medians and G-SGP accuracy",
                                   description="Benchmark the engine on one 16-beam frame: medians over repeated "
                                               "runs of each stage, a cold VG-Nav and G-Nav frame, a cost-only "
                                               "update, and the G-SGP reconstruction error.")
    add_arguments(parser)
    parser.set_defaults(func=run)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The benchmark's options (shared by `vgnav bench` and benchmarks/bench_engine.py)."""
    parser.add_argument("--repeats", type=int, default=20, help="timed repetitions after 3 warm-up runs")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch CPU threads (default: the config's engine.threads; 0: the cores this process "
                             "may use)")
    parser.add_argument("--device", default="cpu", help="torch device: cpu or cuda")
    parser.add_argument("--dtype", default="float32", choices=("float32", "float64"), help="float type")
    parser.add_argument("--loaded", action="store_true",
                        help="measure again with one busy process beside the benchmark and print loaded / quiet "
                             "ratios (a user's machine is never idle)")
    parser.add_argument("--gpflow", metavar="PYTHON",
                        help="a Python with GPflow (bash scripts/install_gpflow.sh: .venv-gpflow/bin/python): time "
                             "GPflow's SGPR, the reference engine, on the same scan and report the speed-up")
    parser.add_argument("--preset", choices=preset_names(), metavar="NAME",
                        help=f"the procedure to measure (default: the defaults, {DEFAULT_PRESET}): "
                             + "; ".join(f"{p.name} = {p.help}" for p in PRESETS.values()))
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object {measure: median_ms, ..., conditions: {...}}")
    parser.add_argument("--presets", metavar="A,B",
                        help="instead: the VG-Nav frame time of each preset (comma-separated, the first is the "
                             "baseline), measured alternately in one run (A B, B A, ...), with the ratios")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print its report (a table, or one JSON object with --json)."""
    from app.benchmark import flat_report, format_report
    from app.benchmark import run as bench

    if args.presets:
        return _compare(args)

    report = bench(repeats=args.repeats, threads=args.threads, device=args.device, dtype=args.dtype,
                   loaded=args.loaded, gpflow=args.gpflow, preset=args.preset)
    print(json.dumps(flat_report(report)) if args.json else format_report(report))
    return 0


def _compare(args: argparse.Namespace) -> int:
    """--presets: the VG frame of each preset, alternating, and its ratio to the first."""
    import sys

    import torch

    from app.benchmark import compare_vg_frames, default_frame
    from core.config import with_changes
    from core.errors import VGNavError
    from core.presets import preset_config
    from core.threads import conditions, resolve_threads

    names = [name.strip() for name in args.presets.split(",") if name.strip()]
    try:
        configs = {name: with_changes(preset_config(name), {"engine.device": args.device, "engine.dtype": args.dtype})
                   for name in names}
    except VGNavError as exc:
        print(f"vgnav bench: {exc}", file=sys.stderr)
        return 2
    threads = resolve_threads(configs[names[0]].engine.threads if args.threads is None else args.threads)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        frame = default_frame()
        out = compare_vg_frames(frame, configs, repeats=args.repeats)
    finally:
        torch.set_num_threads(before)
    out["conditions"] = conditions()
    out["frame"] = frame.source or "synthetic"
    if args.json:
        print(json.dumps(out))
        return 0
    cond = out["conditions"]
    print(f"VG-Nav frame by preset ({threads} threads, frame {out['frame']}; load average {cond['load_average']}, "
          f"{args.repeats} repeats alternating)")
    for name in names:
        row = out[name]
        print(f"  {name:<16}{row['vg_frame']:>9.1f} ms  (p10-p90 {row['spread'][0]:.1f}-{row['spread'][1]:.1f})  "
              f"x{out['ratios'][name]:.2f}")
        print("    " + ", ".join(f"{stage} {ms:.1f}" for stage, ms in row["stages"].items()))
    return 0
