# TD3 (Fujimoto et al. 2018), actor pi(x) -> R^k: twin critics, target policy smoothing,
# delayed actor and target updates (TorchRL's TD3Loss). Settings: pdrl/algorithms.py TD3Config.
defaults:
  - ddpg
  - _self_

name: td3
policy_noise: 0.2         # (TD3)
noise_clip: 0.5           # (TD3)
policy_delay: 2           # (TD3)
