"""The Hydra configs (the repository's top-level ``conf/``), shipped inside the package as ``drcc_torch.conf``."""
