# hydra/launcher=batched_joblib: the batched launcher's groups (drcc_torch/workflow/batched.py) as joblib jobs,
# in parallel on this machine's cores (a sweep over critic=quadratic,mlp x seeds: one batched group per critic,
# both at once). Each group job's own log is in the sweep folder's .groups/K/.
defaults:
  - batched
  - joblib@groups_on
