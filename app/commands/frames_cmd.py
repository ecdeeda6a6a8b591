"""`vgnav frames PATH`: what a bag, folder or file holds — topics, types, counts, rates, sync, extrinsics."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from app.commands.topic_args import add_topic_args


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `frames` command."""
    parser = subparsers.add_parser(
        "frames", help="show what a bag, frame folder or file holds",
        description="Open a source as the workbench would (ROS 1 .bag, ROS 2 bag folder, .mcap, a folder of "
                    "numbered frames, one file, or 'sample') and report its topics, types, counts, rates, the "
                    "synchronization result and where the extrinsics come from; then decode one frame. Topics not "
                    "named are chosen by message type.")
    parser.add_argument("path", nargs="?", default="sample", metavar="PATH",
                        help="bag, folder or file (default: the shipped sample sequence)")
    add_topic_args(parser)
    parser.add_argument("--config", metavar="CONFIG",
                        help="our config YAML: fallback extrinsics, label class names, sync slop (sensors section)")
    parser.add_argument("--frame", type=int, default=0, metavar="N", help="frame to decode as a check (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.set_defaults(func=run)


def _frame_summary(frame: Any) -> dict[str, Any]:
    import numpy as np

    finite = int(np.isfinite(frame.lidar_points).all(axis=1).sum())
    size = frame.image_size
    return {"index": frame.index, "stamp_s": frame.stamp, "lidar_points": int(frame.lidar_points.shape[0]),
            "finite_points": finite, "lidar_shape": frame.meta.get("lidar_shape"),
            "camera": None if size is None else f"{size[1]} x {size[0]}",
            "has": [n for n in ("rgb", "depth", "labels", "camera_points", "intrinsics", "goal")
                    if getattr(frame, n) is not None],
            "position_m": [round(float(v), 4) for v in frame.pose[:3, 3]],
            "class_names": list(frame.class_names)}


def _print_text(report: dict[str, Any]) -> None:
    out = sys.stdout.write
    out(f"{report['path']}: {report.get('format', report['kind'])}, {report['frames']} frame(s)")
    out(f", {report['duration_s']:.3f} s\n" if "duration_s" in report else "\n")
    sync = report.get("sync")
    if sync:
        dropped = ", ".join(f"{n} {reason}" for reason, n in sync["dropped"].items() if n) or "none dropped"
        unmatched = ", ".join(f"{topic}: {n}" for topic, n in sync["unmatched"].items() if n) or "none"
        out(f"sync: {sync['frames']} of {sync['lidar_messages']} LiDAR messages matched within {sync['slop_s']} s "
            f"({dropped}); unused camera messages: {unmatched}\n")
    out("streams:\n")
    for role, stream in report["streams"].items():
        parts = [str(stream.get(key)) for key in ("topic", "type", "file") if stream.get(key)]
        for key, label in (("usable", "usable"), ("messages", "msgs"), ("files", "files")):
            if key in stream:
                parts.append(f"{stream[key]} {label}")
        for key in ("rate_hz", "size", "encoding", "fields", "chosen"):
            if stream.get(key) is not None:
                parts.append(f"{stream[key]} Hz" if key == "rate_hz" else str(stream[key]))
        out(f"  {role:<13} {'  '.join(parts)}\n")
    if report.get("topics"):
        out("topics in the bag:\n")
        for topic, info in report["topics"].items():
            rate = f"{info['rate_hz']} Hz" if info["rate_hz"] is not None else "-"
            out(f"  {topic:<40} {info['type']:<34} {info['count']:>7}  {rate:>10}  {info['role'] or ''}\n")
    extrinsics = report.get("extrinsics")
    if extrinsics:
        out(f"extrinsics (base frame {extrinsics['base_frame']}): " + "; ".join(
            f"{name} {e['frame_id'] or '?'} from {e['source']}" for name, e in extrinsics.items()
            if isinstance(e, dict)) + "\n")
    for note in report.get("missing", []):
        out(f"missing: {note}\n")
    for warning in report.get("warnings", []):
        out(f"warning: {warning}\n")
    frame = report.get("frame")
    if frame:
        out(f"frame {frame['index']}: {frame['lidar_points']} points ({frame['finite_points']} finite), camera "
            f"{frame['camera'] or 'none'}, has {', '.join(frame['has']) or 'LiDAR only'}, position "
            f"{frame['position_m']} m\n")


def run(args: argparse.Namespace) -> int:
    """Open the source, describe it, decode one frame; --json prints the report as one object."""
    from core.config import Config, load_config
    from core.io import open_source

    config = load_config(args.config) if args.config else Config()
    with open_source(args.path, lidar_topic=args.lidar_topic, camera_topic=args.camera_topic,
                     pose_topic=args.pose_topic, color_topic=args.color_topic, info_topic=args.info_topic,
                     label_topic=args.label_topic, config=config) as source:
        report = source.describe()
        if len(source):
            report["frame"] = _frame_summary(source[args.frame])
    if args.json:
        print(json.dumps(report, default=str))
    else:
        _print_text(report)
    return 0
