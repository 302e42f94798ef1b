# DDPG with action descriptors (paper Algorithm 1): one actor pi(x, c) -> R evaluated at each
# actuator centre c in "action_descriptors"; works for any number of actuators.
# Settings: pdrl/algorithms.py DescriptorConfig.
defaults:
  - ddpg
  - _self_

name: ddpg_ad
descriptor_features: raw  # the paper's
fourier_freqs: 4          # (ours)
local_channels: 8         # (ours)
