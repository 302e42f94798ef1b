# @package _global_
# `make demo`: a short Heat Invader run with action descriptors, 25 air conditioners (5x5).
#   python -m pdrl.run +experiment=demo
defaults:
  - override /env: heat_invader
  - override /algo: ddpg_ad
  - override /logger: wandb

action_dim: 25
train:
  episodes: 20
  eval_every: 5
logger:
  mode: offline
