"""The critic ``Q(x, u)`` shared by all three algorithms."""

from __future__ import annotations

import torch
from torch import nn

from pdrl.agents.actors import init_output_layer
from pdrl.agents.encoders import _FieldEncoder


class Critic(nn.Module):
    """``Q(x, u)``: ``[encoder(x), u_norm] -> Linear(h + k, h) -> ReLU -> Linear(h, 1)``.

    ``u_norm = (u - mid) / half_range`` maps the action box to ``[-1, 1]^k`` so both envs
    (``[-1, 1]`` and ``[-0.5, 0]``) feed the network on the same scale. As in DDPG the action
    enters after the state encoder. ``forward(observation (*B, H, W), action (*B, k)) ->
    (*B, 1)``.
    """

    def __init__(
        self,
        encoder: _FieldEncoder,
        action_dim: int,
        hidden: int,
        low: torch.Tensor,
        high: torch.Tensor,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        low = torch.as_tensor(low, dtype=torch.float32)
        high = torch.as_tensor(high, dtype=torch.float32)
        self.register_buffer("mid", (high + low) / 2)
        self.register_buffer("half_range", (high - low) / 2)
        self.hidden = nn.Linear(encoder.out_features + action_dim, hidden)
        self.out = init_output_layer(nn.Linear(hidden, 1))

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        u = (action - self.mid) / self.half_range
        z = torch.cat([self.encoder(observation), u], dim=-1)
        return self.out(torch.relu(self.hidden(z)))
