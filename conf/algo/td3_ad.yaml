# TD3 with action descriptors (ours): TD3's update with the ddpg_ad actor pi(x, c) -> R.
# Settings: pdrl/algorithms.py TD3DescriptorConfig.
defaults:
  - ddpg_ad
  - td3
  - _self_

name: td3_ad
