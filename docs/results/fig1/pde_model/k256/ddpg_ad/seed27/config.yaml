env:
  name: pde_model
  grid_size: null
  diffusivity: 0.1
  dt: 0.05
  horizon: 50
  action_cost: 0.01
  num_bumps: 3
  bump_amplitude: 1.0
  bump_width_min: 0.1
  bump_width_max: 0.2
  bump_margin: 0.2
  adapter: partition
  adapter_sigma: null
  solver_method: exponential
algo:
  name: ddpg_ad
  actor_lr: 0.0001
  critic_lr: 0.001
  gamma: 0.99
  tau: 0.005
  batch_size: 64
  buffer_size: 1000000
  updates_per_step: 1.0
  warmup_episodes: 5
  reward_scale: 10.0
  noise:
    kind: gaussian
    sigma_init: 0.5
    sigma_end: 0.05
    anneal_episodes: 50
    ou_theta: 0.15
    ou_dt: 0.01
    correlation_length: 0.0
  descriptor_features: raw
  fourier_freqs: 4
  local_channels: 8
logger:
  name: csv
action_dim: 256
seed: 27
population: 25
device: cpu
num_threads: 1
plot: true
model:
  encoder: auto
  hidden: 128
  encoder_layers: 2
  head_hidden: 32
  critic: field
  critic_channels: 16
  initial_action: null
train:
  episodes: 200
  num_envs: 1
  eval_every: 10
  eval_episodes: 5
  eval_seed: 1000003
  checkpoint_every: 1
  restart: false
  eval_frames: true
  member_batching: auto
  progress: false
