"""``python -m drcc_torch ...`` = ``drcc-train ...`` = ``python scripts/train.py ...``."""

from drcc_torch.workflow.cli import train_main

if __name__ == "__main__":
    train_main()
