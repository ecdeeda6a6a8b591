"""`vgnav` command line: a thin dispatcher; each command lives in `app/commands/<name>.py`.

Every command module defines `register(subparsers)`, which adds its parser (with help on every option) and
sets `func` to a function taking the parsed arguments and returning an exit status. Heavy imports happen
inside those functions, so `vgnav --help` is fast. User errors (`core.errors.VGNavError`) print one line on
stderr and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from core.errors import VGNavError

COMMANDS = ("serve", "run", "frames", "export", "import", "push", "sim", "tune", "bench")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered command."""
    parser = argparse.ArgumentParser(prog="vgnav", description="VG-Nav Workbench: tune VG-SGP navigation.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"app.commands.{name}_cmd")
        module.register(subparsers)
    return parser


_NEGATIVE_LIST = re.compile(r"^-\d[\d.eE+-]*[,:][\d.,:eE+-]*$")


def joined_values(argv: list[str]) -> list[str]:
    """`--opt -8,0,0` as `--opt=-8,0,0`: argparse reads a token with a leading minus as an option unless it is a
    plain negative number, so coordinate lists (--start, --goal) and frame ranges (--frames -3:) need the '='."""
    out: list[str] = []
    for token in argv:
        if out and _NEGATIVE_LIST.match(token) and out[-1].startswith("--") and "=" not in out[-1]:
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `vgnav` console script."""
    parser = build_parser()
    args = parser.parse_args(joined_values(sys.argv[1:] if argv is None else list(argv)))
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except VGNavError as exc:
        print(f"vgnav {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"vgnav {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
