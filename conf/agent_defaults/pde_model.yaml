# @package _global_
# Agent settings for PDE Model, the same for ddpg, ddpg_sep and ddpg_ad (chosen by env in
# conf/config.yaml's defaults; a CLI override such as algo.tau=... still wins). Ablations behind
# each value: docs/results/learning.md.
algo:
  tau: 0.005            # (ours) 10,000 updates at DDPG's 1e-3 allow ~10 target time constants
  reward_scale: 10.0    # (ours) rewards are ~1e-3 per step; Q ~ -1 after scaling
  warmup_episodes: 5    # (ours) random-action episodes before learning
model:
  initial_action: null  # the mid-action u = 0 is already neutral
