# @package _global_
# Smoke test of the sweep machinery (CI, notebook): Figure 1's grid shape at toy size:
# PDE Model on 2x2 and 3x3 grids, every algorithm of the registry, 2 seeds (one population
# of 2 per cell: 10 processes, 20 runs), 3 episodes of 10 steps.
#   python -m pdrl.run -m +experiment=smoke && make figures
defaults:
  - override /env: pde_model
  - override /hydra/launcher: local

env:
  horizon: 10

algo:
  warmup_episodes: 1  # of 3 episodes (the per-env default, 5, is for 200-episode runs)

seed: 0
population: 2

train:
  episodes: 3
  progress: false     # no tqdm bars from parallel workers

hydra:
  job:
    env_set:
      WANDB_JOB_TYPE: smoke  # wandb job_type of every run of this sweep
  sweep:
    dir: sweeps/smoke_${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      action_dim: 4,9
      algo: glob(*)          # every algorithm of conf/algo (the registry)
