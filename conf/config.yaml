# pdrl run config. `python -m pdrl.run env=heat_invader action_dim=200 algo=ddpg_ad seed=3`.
# The values here are the defaults; every key is declared, documented and checked once in its
# schema dataclass (pdrl/schema.py, pdrl/algorithms.py, pdrl/config.py TopLevel):
# `python -m pdrl.config` lists them. (DDPG) = Lillicrap et al. 2016's value, (ours) = this
# project's choice (the paper's supplement with its network sizes is unavailable).
defaults:
  - env: pde_model      # conf/env/*.yaml
  - algo: ddpg_ad       # conf/algo/*.yaml (the registry pdrl/algorithms.py)
  - logger: wandb       # conf/logger/*.yaml
  - _self_
  - agent_defaults: ${env}  # per-env agent settings (conf/agent_defaults/<env>.yaml)

action_dim: 36
seed: 0
population: 1
device: cpu
num_threads: 1
plot: true

model:                  # (ours)
  encoder: auto
  hidden: 128
  encoder_layers: 2
  head_hidden: 32
  critic: field
  critic_channels: 16
  initial_action: null

train:
  episodes: 200         # the paper's
  num_envs: 1
  eval_every: 10
  eval_episodes: 5
  eval_seed: 1000003
  checkpoint_every: 1
  restart: false
  eval_frames: true
  member_batching: auto
  progress: true

hydra:
  callbacks:
    validate_sweep:     # a multirun checks every job's config before the first one starts
      _target_: pdrl.sweep_check.ValidateSweep
  run:
    dir: runs/${env.name}/k${action_dim}/${algo.name}${pdrl_seed_dir:${seed},${population}}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${env.name}/k${action_dim}/${algo.name}${pdrl_seed_dir:${seed},${population}}
