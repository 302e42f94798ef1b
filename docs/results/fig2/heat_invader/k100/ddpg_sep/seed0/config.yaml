env:
  name: heat_invader
  grid_size: 50
  diffusivity: 0.01
  dt: 0.1
  horizon: 50
  comfort_threshold: 0.5
  energy_cost: 0.1
  fan_cost: 0.05
  fan_peak_speed: 0.5
  fan_threshold: 0.5
  invader_amplitude: 3.0
  invader_width: 0.12
  invader_speed: 0.1
  min_invaders: 1
  max_invaders: 2
  invader_margin: 0.15
  adapter: partition
  adapter_sigma: null
  solver_method: exponential
algo:
  name: ddpg_sep
  actor_lr: 0.0001
  critic_lr: 0.001
  gamma: 0.99
  tau: 0.005
  batch_size: 64
  buffer_size: 1000000
  updates_per_step: 1.0
  warmup_episodes: 5
  reward_scale: 0.1
  noise:
    kind: gaussian
    sigma_init: 0.5
    sigma_end: 0.05
    anneal_episodes: 50
    ou_theta: 0.15
    ou_dt: 0.01
    correlation_length: 0.0
  sep_hidden: 8
logger:
  name: csv
action_dim: 100
seed: 0
population: 5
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
  initial_action: -0.05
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
