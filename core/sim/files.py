"""Which files a world may make the loader read: the files it names (a YAML world's Gazebo file, an SDF world's
heightmap, meshes and included models, a stand-ins file) pass a rule first.

    load_world(path)                           # a world given on the command line: any file it names
    load_world(path, files=rule)               # a world from the network: rule(path) admits or refuses each one

A rule takes the absolute path a world names and returns the path to open, or raises FileRefused, deciding on
the path's text alone (before the file system is asked whether anything is there), so that the answer is the
same whether a refused file exists or not. The workbench's rule is the data folder's (app/source_paths.py).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..errors import ConfigError

FileRule = Callable[[Path], Path]


class FileRefused(ConfigError):
    """A file a world names that its rule does not admit; the message says why (not whether it exists)."""


def any_file(path: Path) -> Path:
    """The rule of a world given by the user: every file it names may be read."""
    return path


def admitted(files: FileRule, path: str | Path, what: str) -> Path:
    """`path` (made absolute) through the rule; ConfigError '{what} {path}: {why}' when it is refused."""
    try:
        return files(Path(path).expanduser().absolute())
    except FileRefused as exc:
        raise FileRefused(f"{what} {path}: {exc}") from None
