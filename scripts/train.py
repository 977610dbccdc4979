"""Train the DRCC critics online and write results, trajectory, checkpoint, TensorBoard logs and figures.

    python scripts/train.py                          # the paper's experiment (Sec. IV)
    python scripts/train.py experiment=vl2010        # the known-solution check
    python scripts/train.py -m critic=quadratic seed=0,1,2 hydra/launcher=joblib
    python scripts/train.py resume=outputs/DATE/TIME sim.t_final=60   # continue a run

The same as `drcc-train ...` and `python -m drcc_torch ...` (drcc_torch.workflow.cli.train_main).
"""

from drcc_torch.workflow.cli import train_main

if __name__ == "__main__":
    train_main()
