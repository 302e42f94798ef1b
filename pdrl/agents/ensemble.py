"""``k`` independent small MLPs on one shared input, computed as one batched ensemble."""

from __future__ import annotations

import math

import torch
from torch import nn

OUTPUT_INIT = 3e-3  # DDPG (Lillicrap et al. 2016): final layers start in U(-3e-3, 3e-3)


class SharedInputEnsemble(nn.Module):
    """``k`` one-hidden-layer networks ``R^h -> R`` evaluated on the same features at once.

    Network ``i`` computes ``y_i = w2[i] . relu(W1[:, i, :]^T x + b1[i]) + b2[i]``. Its
    parameters are the slices ``weight1[:, i]``, ``bias1[i]``, ``weight2[i]``, ``bias2[i]``
    and nothing else touches ``y_i``, so the gradient of ``y_i`` with respect to network
    ``j != i`` is exactly zero. The first layers of all ``k`` networks are ONE GEMM
    ``(N, h) @ (h, k*m)`` (weights stored as ``(h, k, m)`` so no transpose is needed); the
    output layers are an elementwise product and a sum over ``m``. This is the same function
    as a Python loop over ``k`` ``nn.Sequential(Linear(h, m), ReLU(), Linear(m, 1))``
    (:meth:`member` builds such a copy), without the loop's ``k`` small kernel calls per layer
    (``benchmarks/bench_train.py`` times the two, forward and backward).

    Shapes: ``forward(x: (N, h)) -> (N, k)``. Initialisation: hidden layer like ``nn.Linear``
    (``U(+-1/sqrt(h))``), output layer ``U(+-3e-3)``.
    """

    def __init__(self, in_features: int, hidden: int, n_members: int) -> None:
        super().__init__()
        self.in_features, self.hidden, self.n_members = in_features, hidden, n_members
        b1 = 1.0 / math.sqrt(in_features)
        self.weight1 = nn.Parameter(torch.empty(in_features, n_members, hidden).uniform_(-b1, b1))
        self.bias1 = nn.Parameter(torch.empty(n_members, hidden).uniform_(-b1, b1))
        self.weight2 = nn.Parameter(
            torch.empty(n_members, hidden).uniform_(-OUTPUT_INIT, OUTPUT_INIT)
        )
        self.bias2 = nn.Parameter(torch.empty(n_members).uniform_(-OUTPUT_INIT, OUTPUT_INIT))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """``x``: ``(N, h)`` -> ``(N, k)``."""
        k, m = self.n_members, self.hidden
        z = torch.addmm(self.bias1.reshape(-1), x, self.weight1.reshape(self.in_features, k * m))
        return (torch.relu(z).view(-1, k, m) * self.weight2).sum(-1) + self.bias2

    @torch.no_grad()
    def member(self, i: int) -> nn.Sequential:
        """A standalone copy of network ``i`` as ``Linear(h, m) -> ReLU -> Linear(m, 1)``."""
        net = nn.Sequential(nn.Linear(self.in_features, self.hidden), nn.ReLU())
        net.append(nn.Linear(self.hidden, 1))
        net[0].weight.copy_(self.weight1[:, i, :].T)
        net[0].bias.copy_(self.bias1[i])
        net[2].weight.copy_(self.weight2[i].unsqueeze(0))
        net[2].bias.copy_(self.bias2[i : i + 1])
        return net
