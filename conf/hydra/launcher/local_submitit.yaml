# submitit's local executor: the SLURM code path (pickled jobs, .submitit/ logs) without a
# cluster. Used by the tests on the smoke grid; handy to debug a SLURM sweep on a laptop.
defaults:
  - submitit_local

timeout_min: 30
cpus_per_task: 1
gpus_per_node: 0
