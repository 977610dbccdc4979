"""Reproduce the paper's simulation (Sec. IV) and study where its method breaks; writes DIR/REPORT.md and figures.

    python scripts/reproduce_paper.py --out reports/paper          # the full study (about 10 minutes, 2 cores)
    python scripts/reproduce_paper.py --out /tmp/quick --quick     # short horizons and batches, for tests

Every number in REPORT.md is written by this script; the study itself is ``drcc_torch.studies.paper``.
The same as ``drcc-reproduce ...`` (``drcc_torch.commands.reproduce``: --help without importing torch).
"""

from drcc_torch.commands import reproduce

if __name__ == "__main__":
    reproduce()
