"""The benchmarks of docs/performance.md and the measurements of docs/defaults_measured.md: run from a source
checkout (``python scripts/benchmark.py``, ``python scripts/measure_defaults.py``), not part of the package
(they time it against ``tests/reference.py``, which only a checkout has)."""
