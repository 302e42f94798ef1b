# DDPG (Lillicrap et al. 2016), actor pi(x) -> R^k. The other algorithms inherit these values.
# Settings: pdrl/schema.py AlgoConfig and NoiseConfig (`python -m pdrl.config`).
name: ddpg
actor_lr: 1.0e-4        # (DDPG)
critic_lr: 1.0e-3       # (DDPG)
gamma: 0.99             # (DDPG)
tau: 1.0e-3             # (DDPG)
batch_size: 64          # (DDPG)
buffer_size: 1000000    # (DDPG)
updates_per_step: 1.0   # (DDPG)
warmup_episodes: 1      # (ours)
reward_scale: 1.0       # (ours)
noise:                  # (ours)
  kind: gaussian
  sigma_init: 0.5
  sigma_end: 0.05
  anneal_episodes: 50
  ou_theta: 0.15        # (DDPG)
  ou_dt: 0.01
  correlation_length: 0.0
