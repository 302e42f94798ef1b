# DDPG with a separate network per action dimension (paper sec. 6): shared state encoder,
# k head networks Linear(h, sep_hidden) -> ReLU -> Linear(sep_hidden, 1), one batched ensemble.
defaults:
  - ddpg
  - _self_

name: ddpg_sep
sep_hidden: 8           # (ours) hidden width of each of the k head networks
