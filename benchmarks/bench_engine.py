"""Engine benchmark: per-stage medians over repeated runs and the G-SGP accuracy readout (also `vgnav bench`).

    python benchmarks/bench_engine.py [--repeats 20] [--threads 2] [--device cpu] [--dtype float32] [--json]
"""

from __future__ import annotations

import sys

from app.benchmark import main

if __name__ == "__main__":
    sys.exit(main())
