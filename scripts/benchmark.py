"""Throughput of the DRCC hot path against a plain vectorised numpy implementation run in the same process.

    python scripts/benchmark.py [--quick] [--compile] [--threads 1] [--device cpu] [--out docs/performance.md] [--paper-only]

Writes docs/performance.md (not with --quick or --paper-only); the benchmark itself is
``benchmarks/benchmark.py``, its numpy baseline ``tests/reference.py``.
"""

import sys
from pathlib import Path

sys.path.insert(
    0, str(Path(__file__).resolve().parents[1])
)  # benchmarks/ lives in the checkout, beside the package

from benchmarks.benchmark import main  # noqa: E402

if __name__ == "__main__":
    main()
