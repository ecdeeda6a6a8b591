"""`vgnav run SOURCE`: the engine over a sequence of frames, no browser — per-frame selection, command, timings."""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from typing import Any

from .export_cmd import add_config_options, announce, chosen_config

MODES = ("G", "V", "VG")


def frame_range(text: str) -> slice:
    """Parse --frames: 'a:b' (Python slice, either end optional, negatives from the end) or one index 'n'."""
    usage = f"{text!r} is not a frame range: use a:b (e.g. 0:10, 5:, :-1) or one index"
    parts = text.split(":")
    if len(parts) > 2:
        raise argparse.ArgumentTypeError(usage)
    try:
        if len(parts) == 1:
            index = int(parts[0])
            return slice(index, index + 1 if index != -1 else None)
        start, stop = (int(p) if p.strip() else None for p in parts)
    except ValueError:                  # a bound that is not an integer
        raise argparse.ArgumentTypeError(usage) from None
    return slice(start, stop)


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `run` command."""
    parser = subparsers.add_parser(
        "run", help="run the engine over a bag, folder or file (no browser)",
        description="Compute the VG-SGP pipeline on every selected frame of a source and print each frame's "
                    "selected LNP, motion command and stage timings, then a summary. Progress goes to stderr; "
                    "with --json stdout holds one JSON object {\"frames\": [...], \"summary\": {...}}.")
    parser.add_argument("source", metavar="SOURCE",
                        help="ROS 1 .bag, ROS 2 bag folder, .mcap, a folder of numbered frames, one file, or 'sample'")
    parser.add_argument("--frames", type=frame_range, default=slice(None), metavar="A:B",
                        help="frames to run, as a Python slice of the source's frames (default: all)")
    parser.add_argument("--mode", choices=MODES, default=None,
                        help="navigation mode: G (geometry), V (visual), VG (joint); default: the config's")
    add_config_options(parser, "our config YAML")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(func=run)


def _summary(frames: list[dict[str, Any]], errors: list[dict[str, Any]], mode: str) -> dict[str, Any]:
    ok = [f for f in frames if "error" not in f]
    kinds: dict[str, int] = {}
    for f in ok:
        kind = f["selected"]["kind"] if f["selected"] else "none"
        kinds[kind] = kinds.get(kind, 0) + 1
    stages: dict[str, list[float]] = {}
    for f in ok:
        for stage, ms in f["timings"].items():
            stages.setdefault(stage, []).append(ms)
    totals = [f["total_ms"] for f in ok]

    def stats(values: list[float]) -> dict[str, float] | None:
        if not values:
            return None
        return {"median": statistics.median(values), "mean": statistics.fmean(values), "max": max(values)}

    return {"frames": len(frames), "ok": len(ok), "failed": len(errors), "mode": mode, "selections": kinds,
            "total_ms": stats(totals), "stage_median_ms": {s: statistics.median(v) for s, v in stages.items()},
            "v": stats([f["command"]["v"] for f in ok]), "w": stats([f["command"]["w"] for f in ok]),
            "warnings": sum(len(f["warnings"]) for f in ok)}


def _line(f: dict[str, Any]) -> str:
    if "error" in f:
        return f"frame {f['index']:5d}  error: {f['error']}"
    sel, cmd = f["selected"], f["command"]
    if sel is None or sel["kind"] in ("none", "reached"):
        choice = sel["reason"] if sel else "no selection"
    else:
        label = f"LNP #{sel['index']}" if sel["kind"] == "lnp" else "goal"
        cost = "-" if sel["cost"] is None else f"{sel['cost']:.3f}"
        choice = f"{label} a={sel['azimuth']:+.3f} rad rho={sel['rho']:.2f} m cost {cost}"
    return (f"frame {f['index']:5d}  t={f['stamp']:.3f} s  {f['mode_used']:>2}  {choice}  "
            f"v={cmd['v']:+.2f} m/s w={cmd['w']:+.2f} rad/s  {f['total_ms']:.1f} ms")


def _progress(done: int, total: int) -> None:
    if sys.stderr.isatty():
        print(f"\rvgnav run: {done}/{total} frames", end="" if done < total else "\n", file=sys.stderr,
              flush=True)
    elif done == total or done % max(1, total // 10) == 0:
        print(f"vgnav run: {done}/{total} frames", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    """Run the pipeline over the frames; exit 0 when every frame ran, 1 when some failed."""
    from app.results_json import frame_summary
    from core.config import with_changes
    from core.errors import SourceError, VGNavError
    from core.io import open_source
    from core.pipeline import Pipeline

    config, config_name = chosen_config(args)
    if args.mode:
        config = with_changes(config, {"planner.mode": args.mode})
    source = open_source(args.source, config=config)
    indices = list(range(len(source)))[args.frames]
    if not indices:
        raise SourceError(f"--frames selects no frame: the source has {len(source)} frame(s)", path=args.source)
    announce(args, config_name)
    pipeline = Pipeline(config)
    frames: list[dict[str, Any]] = []
    errors: list[dict[str, Any]] = []
    for done, index in enumerate(indices, start=1):
        try:
            item = frame_summary(pipeline.run(source[index]))
            item["index"] = index
        except VGNavError as exc:
            item = {"index": index, "error": str(exc)}
            errors.append(item)
            print(f"vgnav run: frame {index}: {exc}", file=sys.stderr)
        frames.append(item)
        if not args.json:
            print(_line(item), flush=True)
        _progress(done, len(indices))
    summary = _summary(frames, errors, config.planner.mode)
    if args.json:
        json.dump({"frames": frames, "summary": summary}, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        total = summary["total_ms"]
        timing = f"median {total['median']:.1f} ms, max {total['max']:.1f} ms a frame" if total else "no timings"
        kinds = ", ".join(f"{n} {k}" for k, n in summary["selections"].items()) or "none"
        print(f"summary: {summary['ok']}/{summary['frames']} frames in {summary['mode']}-Nav; selections: {kinds}; "
              f"{timing}; {summary['warnings']} warning(s)")
    return 1 if errors else 0
