# pdrl run config. `python -m pdrl.run env=heat_invader action_dim=200 algo=ddpg_ad seed=3`.
# Values marked (DDPG) are Lillicrap et al. 2016's; (ours) are this project's choices (the
# paper's supplement with its network sizes is unavailable). Every key is validated at start-up
# by pdrl/config.py.
defaults:
  - env: pde_model      # pde_model | heat_invader (conf/env/*.yaml: name + physical constants)
  - algo: ddpg_ad       # ddpg | ddpg_sep | ddpg_ad
  - logger: wandb       # wandb (offline by default) | csv | none
  - _self_
  - agent_defaults: ${env}  # per-env agent settings (conf/agent_defaults/<env>.yaml)

action_dim: 36          # k: pde_model d*d (36, 100, 256); heat_invader 25, 50, 100, 200
seed: 0                 # seeds networks, noise, replay sampling and the training episodes
population: 1           # train seeds seed .. seed+population-1 as one batched process; each
                        # member writes <run dir>/seed<s>/ (population=1: the run dir itself)
device: cpu             # cpu | cuda | cuda:N | mps
num_threads: 1          # torch intra-op threads for this run (null = torch's default)
plot: true              # write <run dir>/learning_curve.png after training

model:                  # (ours) shared by the three actors and the critic (paper sec. 7)
  encoder: auto         # auto (mlp for <= 32x32 fields, else cnn) | mlp | cnn
  hidden: 128           # encoder width h, critic hidden width
  encoder_layers: 2     # depth of the MLP encoder
  head_hidden: 32       # first head layer of ddpg / ddpg_ad (ddpg_sep: algo.sep_hidden)
  critic: field         # field: Q on [T, A(u), T A(u)], shared across space | concat: DDPG's
  critic_channels: 16   # feature channels of the field critic
  initial_action: null  # action the actors start near (action units); null = the mid-action

train:
  episodes: 200         # paper: 200 episodes of 50 steps
  num_envs: 1           # parallel envs; one metrics row = one episode of each
  eval_every: 10        # deterministic evaluation every N episodes (and at the end); 0 = never
  eval_episodes: 5      # fixed-seed evaluation episodes (run as one batch)
  eval_seed: 1000003    # the same evaluation episodes for every run, seed and algorithm
  checkpoint_every: 1   # episodes between checkpoints (resume recomputes the ones after it)
  restart: false        # true: start the run over instead of resuming it (deletes its metrics)
  eval_frames: true     # each evaluation: <run dir>/eval_frame.png + wandb image (field, action)
  member_batching: auto # a population's networks: loop (one member after the other) | vmap
                        # (one torch.func.vmap over stacked weights) | auto (vmap on cuda)
  progress: true        # tqdm bar over episodes

hydra:
  callbacks:
    validate_sweep:     # a multirun checks every job's config before the first one starts
      _target_: pdrl.sweep_check.ValidateSweep
  run:
    dir: runs/${env.name}/k${action_dim}/${algo.name}${pdrl_seed_dir:${seed},${population}}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${env.name}/k${action_dim}/${algo.name}${pdrl_seed_dir:${seed},${population}}
