"""Throughput of the DRCC hot path against a plain vectorised numpy implementation run in the same process.

    python scripts/benchmark.py [--quick] [--compile] [--threads 1] [--device cpu] [--out docs/performance.md] [--paper-only]

Writes docs/performance.md (not with --quick or --paper-only); the benchmark itself is
``drcc_torch.studies.benchmark``, its numpy baseline ``tests/reference.py``.
"""

from drcc_torch.studies.benchmark import main

if __name__ == "__main__":
    main()
