"""The critics ``Q(x, u)`` shared by all three algorithms.

* :class:`FieldCritic` (``model.critic=field``, default): the action enters as the function it
  stands for. The env's adapter maps the ``k`` actuator values onto the grid, ``A(u) (H, W)``,
  and the critic reads the stacked field ``[T, A(u), T A(u)]`` with convolutions (the product
  channel hands it the bilinear "cooling here x hot here" term directly), so the weights
  that relate "cooling here" to "hot here" are shared across space, for any ``k`` and layout.
  ``Q`` is the mean over the feature map's cells of a local value plus a global value of the
  pooled features (the reward is a spatial mean of local terms plus Heat Invader's fan, a
  function of the mean action).
* :class:`ConcatCritic` (``model.critic=concat``): the paper-literal DDPG critic, the flat
  action concatenated after the state encoder.

Both normalise the action box to ``[-1, 1]^k`` first (``u_norm = (u - mid) / half_range``), so
both envs (``[-1, 1]`` and ``[-0.5, 0]``) feed the network on the same scale, and both map
``forward(observation (*B, H, W), action (*B, k)) -> (*B, 1)``.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from pdrl.agents.actors import init_output_layer
from pdrl.agents.encoders import FieldFeatureMap, _FieldEncoder


class _ActionNormaliser(nn.Module):
    """``u -> (u - mid) / half_range`` for the box ``[low, high]`` (``()`` or ``(k,)``)."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        low = torch.as_tensor(low, dtype=torch.float32)
        high = torch.as_tensor(high, dtype=torch.float32)
        self.register_buffer("mid", (high + low) / 2)
        self.register_buffer("half_range", (high - low) / 2)

    def forward(self, action: torch.Tensor) -> torch.Tensor:
        return (action - self.mid) / self.half_range


class ConcatCritic(nn.Module):
    """``[encoder(x), u_norm] -> Linear(h + k, h) -> ReLU -> Linear(h, 1)`` (DDPG's critic)."""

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
        self.normalise = _ActionNormaliser(low, high)
        self.hidden = nn.Linear(encoder.out_features + action_dim, hidden)
        self.out = init_output_layer(nn.Linear(hidden, 1))

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        z = torch.cat([self.encoder(observation), self.normalise(action)], dim=-1)
        return self.out(torch.relu(self.hidden(z)))


class FieldCritic(nn.Module):
    """``Q(x, u)`` on the stacked field ``[T, A(u_norm), T A(u_norm)]`` (see module docstring).

    ``action_field`` maps ``(N, k) -> (N, H, W)`` (a copy of the env's adapter, owned by the
    critic so it moves with it). Features: :class:`~pdrl.agents.encoders.FieldFeatureMap`
    ``(N, h, w, C)``; ``Q = mean_cells(Linear(F)) + MLP(mean_cells(F))``.
    """

    def __init__(
        self,
        field_shape: tuple[int, int],
        action_field: nn.Module,
        low: torch.Tensor,
        high: torch.Tensor,
        channels: int,
        hidden: int,
    ) -> None:
        super().__init__()
        self.field_shape = tuple(field_shape)
        self.action_field = copy.deepcopy(action_field)
        self.normalise = _ActionNormaliser(low, high)
        self.features = FieldFeatureMap(field_shape, in_channels=3, channels=channels)
        self.local_value = init_output_layer(nn.Linear(channels, 1))
        self.global_value = nn.Sequential(
            nn.Linear(channels, hidden), nn.ReLU(), init_output_layer(nn.Linear(hidden, 1))
        )

    def forward(self, observation: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        lead = observation.shape[:-2]
        T = observation.reshape(-1, *self.field_shape)
        a = self.action_field(self.normalise(action).reshape(T.shape[0], -1))
        feats = self.features(torch.stack([T, a, T * a], dim=1))  # (N, h, w, C)
        local = self.local_value(feats).mean(dim=(1, 2))  # (N, 1)
        q = local + self.global_value(feats.mean(dim=(1, 2)))
        return q.reshape(*lead, 1)
