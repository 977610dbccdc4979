# A SLURM cluster: `python scripts/train.py -m hydra/launcher=slurm critic=quadratic seed=0,1,2`.
# The same sweep runs locally with hydra/launcher=submitit_local or joblib. Edit partition and limits
# (or override them: hydra.launcher.partition=gpu) for your cluster.
defaults:
  - submitit_slurm

timeout_min: 120
cpus_per_task: 1
tasks_per_node: 1
mem_gb: 4
nodes: 1
partition: null
# gpus_per_node: 1     # with device=cuda
array_parallelism: 64
