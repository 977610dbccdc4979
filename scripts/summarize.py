"""Summarise a Hydra multirun: one row per job (overrides, final metrics, diverged); writes summary.csv.

    python scripts/summarize.py multirun/2026-12-14/12-00-00

The same as `drcc-summarize ...` (drcc_torch.commands.summarize, which answers --help before importing
torch, then drcc_torch.workflow.cli.summarize_main).
"""

from drcc_torch.commands import summarize

if __name__ == "__main__":
    summarize()
