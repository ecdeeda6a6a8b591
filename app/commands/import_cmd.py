"""`vgnav import`: turn a robot parameter file (ROS 1, ROS 2, dynamic_reconfigure dump) into our config YAML."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from app.commands.export_cmd import FORMATS, add_config_options, chosen_config, write_output


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `import` command."""
    parser = subparsers.add_parser(
        "import", help="turn a robot parameter file into our config YAML",
        description="Read a robot parameter file onto a base config and write our config YAML (stdout unless -o). "
                    "The base, for what the file does not set: --config CONFIG, else the workbench's saved config in "
                    "the state directory, else the reference defaults; stderr says which. The whole file is "
                    "validated first: unknown keys, wrong types and out-of-range values are errors and nothing is "
                    "applied.")
    parser.add_argument("file", metavar="FILE", help="vg_nav.yaml-style file, ROS 2 parameters file, "
                                                     "dynparam dump, or our config YAML")
    parser.add_argument("--format", choices=FORMATS, default=None, help="the file's format (default: detected)")
    add_config_options(parser, "base config for the parameters the file does not set")
    parser.add_argument("--node", metavar="NAME", default=None,
                        help="ROS 2 file: the node whose ros__parameters to read (default: its only node)")
    parser.add_argument("-o", "--output", metavar="CONFIG", help="write CONFIG atomically instead of stdout")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Import; a summary of what the file set and did not set goes to stderr."""
    from core.export import export_config, import_file

    base, base_name = chosen_config(args)
    imported = import_file(args.file, fmt=args.format, base=base, node=args.node)
    robot = imported.format != "config"
    missing = [f"{key} ({path})" for key, path in imported.missing.items()] if robot else []
    kept = f"{len(imported.unset_paths) - len(missing)} parameters a {imported.format} file has no key for"
    comment = [f"Imported from {args.file} ({imported.format}) onto {base_name} by vgnav import."]
    if robot:
        comment += [f"Not set by the file, kept from the base: {kept}, and {len(missing)} of its keys:",
                    *(f"  {name}" for name in missing)]
    _refuse_a_served_autosave(args.output)
    write_output(args.output, export_config(imported.config, "config", comment=comment).text)
    print(f"vgnav import: {args.file} ({imported.format}): set {len(imported.set_paths)} parameters; "
          f"{len(imported.unset_paths)} kept from {base_name}", file=sys.stderr)
    if missing:
        print(f"vgnav import: its keys not in the file: {', '.join(missing)}", file=sys.stderr)
    if imported.ignored_keys:
        print(f"vgnav import: known but unused by the workbench: {', '.join(imported.ignored_keys)}", file=sys.stderr)
    return 0


def _refuse_a_served_autosave(output: str | None) -> None:
    """A running server rewrites its autosaved config on its next change: writing the import there would be lost."""
    from app.state_dir import CONFIG_FILE, served_by
    from core.errors import VGNavError

    if output is None or Path(output).name != CONFIG_FILE:
        return
    holder = served_by(Path(output).parent)
    if holder is not None:
        raise VGNavError(f"{output}: the autosaved config of a running vgnav server{holder}, which its next change "
                         "overwrites: stop it first, or send the file to its POST /api/import")
