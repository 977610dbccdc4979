"""Evaluate a learned policy frozen (learning off) on a new batch and report mean, p95 and max of each metric.

    python scripts/evaluate.py run_dir=outputs/DATE/TIME batch.size=256 init.state=[-1,1] uncertainty.scale=2

The run's own overrides are applied first, then these; the critic parameters are the run's final ones
(of batch element `element=K`, default 0) for every new element. Writes `evaluation.json` to the run folder
(or to `out=FILE`). The same as `drcc-evaluate ...` (drcc_torch.commands.evaluate, which answers --help before importing
torch, then drcc_torch.workflow.cli.evaluate_main).
"""

from drcc_torch.commands import evaluate

if __name__ == "__main__":
    evaluate()
