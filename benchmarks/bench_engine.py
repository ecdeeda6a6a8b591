"""Engine benchmark: per-stage medians over repeated runs and the G-SGP accuracy readout (also `vgnav bench`).

    python benchmarks/bench_engine.py [--repeats 20] [--threads 2] [--device cpu] [--dtype float32] [--json]
"""

from __future__ import annotations

import argparse
import sys

from app.commands.bench_cmd import add_arguments, run


def main(argv: list[str] | None = None) -> int:
    """Parse the benchmark's options (those of `vgnav bench`) and run it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
