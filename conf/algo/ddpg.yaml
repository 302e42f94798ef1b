# DDPG (Lillicrap et al. 2016), actor pi(x) -> R^k. ddpg_sep and ddpg_ad inherit these values.
name: ddpg
actor_lr: 1.0e-4        # (DDPG) Adam
critic_lr: 1.0e-3       # (DDPG) Adam
gamma: 0.99             # (DDPG)
tau: 1.0e-3             # (DDPG) soft target update
batch_size: 64          # (DDPG)
buffer_size: 1000000    # (DDPG) > a 200 x 50 run: nothing is evicted (storage = min(this, run))
updates_per_step: 1.0   # (DDPG) gradient updates per env step
warmup_episodes: 1      # (ours) episodes of uniform random actions before learning
reward_scale: 1.0       # (ours) the loss sees reward * reward_scale (metrics keep the env's)
noise:                  # (ours) in units of the action half-range, linearly annealed
  kind: gaussian        # gaussian | ou (Ornstein-Uhlenbeck, restarts each episode)
  sigma_init: 0.5
  sigma_end: 0.05
  anneal_episodes: 50   # episodes (after warm-up) from sigma_init to sigma_end
  ou_theta: 0.15        # (DDPG) OU mean reversion
  ou_dt: 0.01
  correlation_length: 0.0  # (ours) gaussian only: noise correlation length over the actuator
                           # centres (unit square); 0 = i.i.d. per actuator
