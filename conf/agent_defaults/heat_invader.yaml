# @package _global_
# Agent settings for Heat Invader, the same for ddpg, ddpg_sep and ddpg_ad (chosen by env in
# conf/config.yaml's defaults; a CLI override such as algo.tau=... still wins). Ablations behind
# each value: docs/results/learning.md.
algo:
  tau: 0.005            # (ours) 10,000 updates at DDPG's 1e-3 allow ~10 target time constants
  reward_scale: 0.1     # (ours) Q ~ -4 instead of ~ -40 at gamma 0.99
  warmup_episodes: 5    # (ours) random-action episodes before learning
model:
  initial_action: -0.05 # (ours) start with weak cooling, far from the fan threshold (-0.25)
