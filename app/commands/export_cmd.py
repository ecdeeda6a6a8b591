"""`vgnav export`: write our config as a robot parameter file (ROS 1, ROS 2, dynamic_reconfigure) or config YAML."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from core.config import Config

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
        description="Write a config as a robot parameter file (stdout unless -o): --config FILE, else the "
                    "workbench's saved config in the state directory, else the reference defaults; stderr says "
                    "which. Parameters the target has no key for are listed in the file's header comment; stderr "
                    "warns when the config is not the node's procedure (the robot runs the node's) and names the "
                    "other values without a key that differ from the node's.")
    add_config_options(parser, "our config YAML to export")
    parser.add_argument("--format", required=True, choices=FORMATS, help=FORMAT_HELP)
    parser.add_argument("--node", default=DEFAULT_NODE, metavar="NAME",
                        help=f"ROS 2 node name for --format ros2 (default: {DEFAULT_NODE})")
    parser.add_argument("-o", "--output", metavar="FILE", help="write FILE atomically instead of stdout")
    parser.set_defaults(func=run)


def add_config_options(parser: argparse.ArgumentParser, what: str) -> None:
    """Add --config, --defaults, --preset and --state-dir: which config a command acts on (see `chosen_config`)."""
    from app.commands.preset_opt import add_preset_option
    from app.commands.serve_cmd import STATE_DIR_HELP

    group = parser.add_mutually_exclusive_group()
    group.add_argument("--config", metavar="CONFIG",
                       help=f"{what} (default: the workbench's saved config in the state directory, when it has one)")
    group.add_argument("--defaults", action="store_true", help="use the reference defaults, not the saved config")
    add_preset_option(parser)
    parser.add_argument("--state-dir", metavar="STATE_DIR", help=STATE_DIR_HELP)


def chosen_config(args: argparse.Namespace) -> tuple[Config, str]:
    """(config, what it is) for --config / --defaults / the saved config in --state-dir / the reference defaults,
    with --preset's procedure over it (`app.commands.preset_opt`)."""
    from app.commands.preset_opt import with_preset

    config, name = _base_config(args)
    if getattr(args, "preset", None):
        return with_preset(config, args), f"{name} with preset {args.preset}"
    return config, name


def _base_config(args: argparse.Namespace) -> tuple[Config, str]:
    """(config, what it is) for --config / --defaults / the saved config in --state-dir / the reference defaults.

    An invalid value in the saved config takes its default and is named on stderr, as `vgnav serve` does; an
    explicit --state-dir without a saved config is an error, so that a mistyped folder never exports defaults."""
    from app.state_dir import CONFIG_FILE, default_state_dir
    from core.config import Config, load_config, salvage_config
    from core.errors import ConfigError

    if args.config:
        return load_config(args.config), args.config
    if args.defaults:
        return Config(), "the reference defaults (--defaults)"
    state_dir = Path(args.state_dir) if args.state_dir else default_state_dir()
    saved = state_dir / CONFIG_FILE
    if not saved.exists():
        if args.state_dir:
            raise ConfigError(f"{saved}: no saved config in this state directory (pass --defaults for the "
                              "reference values)")
        return Config(), f"the reference defaults (no saved config in {state_dir})"
    config, problems = salvage_config(saved)
    for problem in problems:
        print(f"vgnav {args.command}: warning: {problem}", file=sys.stderr)
    return config, f"the workbench's saved config {saved}"


def announce(args: argparse.Namespace, name: str) -> None:
    """Say on stderr which config (`chosen_config`'s name of it) the command runs with."""
    shown = f"the config file {name}" if args.config else name
    print(f"vgnav {args.command}: using {shown}", file=sys.stderr, flush=True)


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
    from app.commands.preset_opt import procedure_note
    from core.export import export_config, uncarried_changes

    config, name = chosen_config(args)
    exported = export_config(config, args.format, node=args.node)
    for note in exported.notes:
        print(f"vgnav export: warning: {note}", file=sys.stderr)
    if args.format != "config":
        for note in (procedure_note(config), uncarried_changes(config, exported)):
            if note:
                print(f"vgnav export: warning: {note}", file=sys.stderr)
    write_output(args.output, exported.text)
    print(f"vgnav export: exported {name}", file=sys.stderr)
    if args.output:
        print(f"vgnav export: wrote {args.output} ({args.format}: {len(exported.keys)} parameters; "
              f"{len(exported.not_carried)} without a key, listed in its header)", file=sys.stderr)
    return 0
