"""Measure how the paper experiment depends on what the paper leaves open, and write docs/defaults_measured.md.

    python scripts/measure_defaults.py [--states 16] [--out docs/defaults_measured.md]

(benchmarks/defaults.py: initial weights, learning rate, step size and horizon, DESIGN §7.9.)
"""

import sys
from pathlib import Path

sys.path.insert(
    0, str(Path(__file__).resolve().parents[1])
)  # benchmarks/ lives in the checkout, beside the package

from benchmarks.defaults import main  # noqa: E402

if __name__ == "__main__":
    main()
