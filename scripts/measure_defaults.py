"""Measure how the paper experiment depends on what the paper leaves open, and write docs/defaults_measured.md.

    python scripts/measure_defaults.py [--states 16] [--out docs/defaults_measured.md]

(drcc_torch.studies.defaults: initial weights, learning rate, step size and horizon, DESIGN §7.9.)
"""

from drcc_torch.studies.defaults import main

if __name__ == "__main__":
    main()
