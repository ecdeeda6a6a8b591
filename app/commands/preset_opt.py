"""`--preset NAME`, shared by the commands that take --config (serve, run, sim, tune, export, import).

A preset names the method's procedure (`core/presets.py`). It is applied on top of the config the command would
use without it (--config FILE, the saved config, or the reference defaults): every procedure option takes the
preset's value, every other value stays, and --set changes (sim, tune) come after it. `--preset reference`
therefore returns a tuned config to the node's procedure and keeps its tuned values.
"""

from __future__ import annotations

import argparse
import shutil
import textwrap
from typing import TYPE_CHECKING

from core.presets import PRESETS, preset_names

if TYPE_CHECKING:
    from core.config import Config

PRESET_HELP = ("the method's procedure by name (the presets are listed below), set over the config used otherwise "
               "(--config, the saved config or the defaults): its procedure options take the preset's values, its "
               "tuned values stay")


def preset_epilog() -> str:
    """'presets (--preset NAME):' and one line per preset: its name and its help."""
    width = max(len(name) for name in PRESETS) + 2
    return "presets (--preset NAME):\n" + "\n".join(f"  {p.name:<{width}}{p.help}" for p in PRESETS.values())


def add_preset_option(parser: argparse.ArgumentParser) -> None:
    """Add --preset NAME, and the presets one line each after the command's help (its description wrapped here, as
    the epilog must keep its lines)."""
    parser.add_argument("--preset", choices=preset_names(), metavar="NAME", help=PRESET_HELP)
    columns = max(40, min(shutil.get_terminal_size().columns - 2, 118))
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.description = textwrap.fill(parser.description or "", columns)
    parser.epilog = preset_epilog()


def with_preset(config: Config, args: argparse.Namespace) -> Config:
    """`config` with --preset's procedure applied, or unchanged without --preset."""
    from core.presets import apply_preset

    return apply_preset(config, args.preset) if getattr(args, "preset", None) else config


def procedure_note(config: Config) -> str | None:
    """One line naming the procedure options where `config` is not the node's (the reference preset), or None."""
    from core.presets import DEFAULT_PRESET, matching_preset, procedure_diff

    diff = procedure_diff(config)
    if not diff:
        return None
    named = matching_preset(config)
    which = f"it is preset {named}" if named else "it follows no preset"
    changed = ", ".join(f"{path} = {now!r} (node: {node!r})" for path, (node, now) in diff.items())
    return f"the config is not the node's procedure ({which}): {changed}; --preset {DEFAULT_PRESET} sets them back"
