# @package _global_
# Figure 1 of Pan et al. (2018): PDE Model, action_dim 36/100/256 (d x d grids), the three
# algorithms, 30 seeds, 200 episodes each: 270 runs.
#   python -m pdrl.run -m +experiment=fig1                          # this machine, joblib
#   python -m pdrl.run -m +experiment=fig1 hydra/launcher=slurm hydra.launcher.partition=P
#   python -m pdrl.analysis.plot sweeps/fig1_<date>_<time>           # figure + table
# See docs/sweeps.md.
defaults:
  - override /env: pde_model
  - override /hydra/launcher: local

seed: 0               # members seed .. seed + population - 1
population: 30

train:
  episodes: 200
  progress: false     # no tqdm bars from parallel workers

hydra:
  job:
    env_set:
      WANDB_JOB_TYPE: fig1  # wandb job_type of every run of this sweep
  sweep:
    dir: sweeps/fig1_${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:             # one population of 30 seeds per cell: 9 processes, 270 runs
      action_dim: 36,100,256
      algo: ddpg,ddpg_sep,ddpg_ad
