# DDPG with a separate network per action dimension (paper sec. 6): shared state encoder,
# k head networks, one batched ensemble. Settings: pdrl/algorithms.py SeparateConfig.
defaults:
  - ddpg
  - _self_

name: ddpg_sep
sep_hidden: 8           # (ours)
