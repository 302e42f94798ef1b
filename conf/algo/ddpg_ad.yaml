# DDPG with action descriptors (paper Algorithm 1): one actor pi(x, c) -> R evaluated at each
# actuator centre c in "action_descriptors"; works for any number of actuators.
defaults:
  - ddpg
  - _self_

name: ddpg_ad
descriptor_features: raw  # raw: c itself (paper) | fourier: [c, sin(pi n c), cos(pi n c)]
fourier_freqs: 4          # n = 1..fourier_freqs when descriptor_features=fourier
local_channels: 8         # (ours) channels of the field features read at each c; 0 = the paper's head
