"""`vgnav export`: write our config as a robot parameter file (ROS 1, ROS 2, dynamic_reconfigure) or config YAML."""

from __future__ import annotations

import argparse
import sys

# Kept literal so that `vgnav --help` imports no engine code; tests check them against core.export.
FORMATS = ("ros1", "ros2", "reconfigure", "config")
DEFAULT_NODE = "vg_nav"
FORMAT_HELP = ("ros1: the reference node's flat parameter file (vg_nav.yaml keys); ros2: NODE: ros__parameters: "
               "with the same keys; reconfigure: the RGB segmenter's dynamic_reconfigure thresholds; config: our "
               "full config YAML")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `export` command."""
    parser = subparsers.add_parser(
        "export", help="write the config as a robot parameter file",
        description="Write a config as a robot parameter file (stdout unless -o). Parameters the target has no "
                    "key for are listed in the file's header comment.")
    parser.add_argument("--config", metavar="CONFIG", help="our config YAML to export (default: reference defaults)")
    parser.add_argument("--format", required=True, choices=FORMATS, help=FORMAT_HELP)
    parser.add_argument("--node", default=DEFAULT_NODE, metavar="NAME",
                        help=f"ROS 2 node name for --format ros2 (default: {DEFAULT_NODE})")
    parser.add_argument("-o", "--output", metavar="FILE", help="write FILE atomically instead of stdout")
    parser.set_defaults(func=run)


def write_output(path: str | None, text: str) -> None:
    """Write `text` to `path` atomically (old or new content, never torn), or to stdout when `path` is None."""
    from core.config import atomic_write_text
    from core.errors import VGNavError

    if path is None:
        sys.stdout.write(text)
        sys.stdout.flush()
        return
    try:
        atomic_write_text(path, text)
    except OSError as exc:
        raise VGNavError(f"{path}: cannot write ({exc.strerror or exc})") from None


def run(args: argparse.Namespace) -> int:
    """Export; notes on lossy conversions and the summary go to stderr."""
    from core.config import Config, load_config
    from core.export import export_config

    config = load_config(args.config) if args.config else Config()
    exported = export_config(config, args.format, node=args.node)
    for note in exported.notes:
        print(f"vgnav export: warning: {note}", file=sys.stderr)
    write_output(args.output, exported.text)
    if args.output:
        print(f"vgnav export: wrote {args.output} ({args.format}: {len(exported.keys)} parameters; "
              f"{len(exported.not_carried)} without a key, listed in its header)", file=sys.stderr)
    return 0
