# @package _global_
# Figure 2 of Pan et al. (2018): Heat Invader, 25/50/100/200 air conditioners (5x5, 5x10,
# 10x10, 10x20 layouts), the three algorithms, 50 seeds, 200 episodes each: 600 runs.
#   python -m pdrl.run -m +experiment=fig2                          # this machine, joblib
#   python -m pdrl.run -m +experiment=fig2 device=cuda hydra.launcher.n_jobs=8   # one GPU
#   python -m pdrl.run -m +experiment=fig2 hydra/launcher=slurm hydra.launcher.partition=P
#   python -m pdrl.analysis.plot sweeps/fig2_<date>_<time>           # figure + table
# See docs/sweeps.md.
defaults:
  - override /env: heat_invader
  - override /hydra/launcher: local

seed: 0               # members seed .. seed + population - 1
population: 50

train:
  episodes: 200
  progress: false     # no tqdm bars from parallel workers

hydra:
  job:
    env_set:
      WANDB_JOB_TYPE: fig2  # wandb job_type of every run of this sweep
  sweep:
    dir: sweeps/fig2_${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:             # one population of 50 seeds per cell: 12 processes, 600 runs
      action_dim: 25,50,100,200
      algo: ddpg,ddpg_sep,ddpg_ad
