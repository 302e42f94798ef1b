"""The paper's three deterministic actors (sec. 4, 6). All map a field ``x`` to ``k`` scalars.

Shared architecture (paper sec. 7: "the same architecture, with the exception of the output
layer"): ``encoder(x) -> f (h)`` -> first head layer (width ``m``, ReLU) -> output layer ->
``tanh`` scaled to the action bounds.

* :class:`DDPGActor` (``ddpg``): ``Linear(h, m)`` -> ``Linear(m, k)``.
* :class:`DescriptorActor` (``ddpg_ad``): ``pi(x, c) -> R`` evaluated at every descriptor ``c``;
  the first head layer reads ``[f, phi(c)]`` and the output layer is ``Linear(m, 1)``.
* :class:`SeparateActor` (``ddpg_sep``): ``k`` separate head networks
  ``Linear(h, m_sep) -> ReLU -> Linear(m_sep, 1)``, one per action dimension, as one batched
  ensemble (:class:`~pdrl.agents.ensemble.SharedInputEnsemble`).

**Choice for ddpg_sep** (documented, measured): the ``k`` networks SHARE the state encoder
and own everything after it. Giving each of ``k = 256`` networks its own copy of the encoder
would cost ``k`` times the encoder (about 0.5 G multiply-adds per 64-sample batch for the
PDE Model's MLP, far worse for the 50x50 CNN) and cannot fit one update per env step on a
CPU; what distinguishes ``ddpg_sep`` from ``ddpg`` (whose head hidden layer is shared by all
actions) is that no parameter after the encoder is shared between action dimensions, so the
gradient of action ``i`` with respect to head network ``j != i`` is zero. The per-network
width ``m_sep`` (default 16) is smaller than ``m``: the ensemble has ``k * m_sep`` hidden
units in total (4096 at ``k = 256``), and its cost grows as ``k * h * m_sep``.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pdrl.agents.encoders import _FieldEncoder
from pdrl.agents.ensemble import OUTPUT_INIT, SharedInputEnsemble

DESCRIPTOR_FEATURES = ("raw", "fourier")


def init_output_layer(layer: nn.Linear) -> nn.Linear:
    """DDPG's final-layer initialisation ``U(-3e-3, 3e-3)`` (outputs start near the mid-action)."""
    nn.init.uniform_(layer.weight, -OUTPUT_INIT, OUTPUT_INIT)
    nn.init.uniform_(layer.bias, -OUTPUT_INIT, OUTPUT_INIT)
    return layer


class ActionScaler(nn.Module):
    """``z -> low + (tanh(z) + 1) / 2 * (high - low)``; ``low``/``high`` are ``()`` or ``(k,)``."""

    def __init__(self, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        low = torch.as_tensor(low, dtype=torch.float32)
        high = torch.as_tensor(high, dtype=torch.float32)
        if low.shape != high.shape or not bool((high > low).all()):
            raise ValueError(f"action bounds need low < high of one shape, got {low} and {high}")
        self.register_buffer("low", low.clone())
        self.register_buffer("high", high.clone())

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.low + (torch.tanh(z) + 1.0) * 0.5 * (self.high - self.low)


class _FieldActor(nn.Module):
    """Base: holds the encoder and the scaler; accepts any leading batch dims ``(*B, H, W)``."""

    def __init__(self, encoder: _FieldEncoder, low: torch.Tensor, high: torch.Tensor) -> None:
        super().__init__()
        self.encoder = encoder
        self.scale = ActionScaler(low, high)


class DDPGActor(_FieldActor):
    """``ddpg``: ``(*B, H, W) -> (*B, k)`` through ``Linear(h, m) -> ReLU -> Linear(m, k)``."""

    def __init__(
        self,
        encoder: _FieldEncoder,
        action_dim: int,
        head_hidden: int,
        low: torch.Tensor,
        high: torch.Tensor,
    ) -> None:
        super().__init__(encoder, low, high)
        self.first = nn.Linear(encoder.out_features, head_hidden)
        self.out = init_output_layer(nn.Linear(head_hidden, action_dim))

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.scale(self.out(torch.relu(self.first(self.encoder(observation)))))


class SeparateActor(_FieldActor):
    """``ddpg_sep``: shared encoder, then ``k`` separate head networks (one ensemble GEMM)."""

    def __init__(
        self,
        encoder: _FieldEncoder,
        action_dim: int,
        sep_hidden: int,
        low: torch.Tensor,
        high: torch.Tensor,
    ) -> None:
        super().__init__(encoder, low, high)
        self.heads = SharedInputEnsemble(encoder.out_features, sep_hidden, action_dim)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(observation)
        lead = feats.shape[:-1]
        out = self.heads(feats.reshape(-1, feats.shape[-1]))
        return self.scale(out.reshape(*lead, -1))


class DescriptorFeatures(nn.Module):
    """``phi(c)``: ``raw`` -> ``c``; ``fourier`` -> ``[c, sin(pi n c), cos(pi n c)]``, n=1..F.

    ``(..., p) -> (..., out_features)``; ``out_features = p`` (raw) or ``p (1 + 2F)``.
    """

    def __init__(self, descriptor_dim: int, kind: str = "raw", n_freq: int = 4) -> None:
        super().__init__()
        if kind not in DESCRIPTOR_FEATURES:
            raise ValueError(f"descriptor_features={kind!r} is not one of {DESCRIPTOR_FEATURES}")
        self.kind = kind
        self.register_buffer("freqs", math.pi * torch.arange(1, n_freq + 1, dtype=torch.float32))
        self.out_features = descriptor_dim * (1 if kind == "raw" else 1 + 2 * n_freq)

    def forward(self, c: torch.Tensor) -> torch.Tensor:
        if self.kind == "raw":
            return c
        arg = (c.unsqueeze(-1) * self.freqs).flatten(-2)
        return torch.cat([c, torch.sin(arg), torch.cos(arg)], dim=-1)


class DescriptorActor(_FieldActor):
    """``ddpg_ad``: ``pi(x, c) -> R`` at each of the ``k`` descriptors; any ``k`` at run time.

    ``forward(observation (*B, H, W), action_descriptors (*B, k, p) or (k, p)) -> (*B, k)``.
    ``x`` is encoded once; the first head layer is split into its state part ``A f + b``
    ``(B, 1, m)`` and descriptor part ``C phi(c)`` ``(1 or B, k, m)`` and the two are broadcast
    over the descriptor dim. When every batch element carries the same descriptors (always
    so within one env layout), ``C phi(c)`` is computed once, so the per-``k`` cost is one
    ``(B, k, m)`` ReLU and dot product. The action bounds must be the same for every dim.
    """

    def __init__(
        self,
        encoder: _FieldEncoder,
        descriptor_dim: int,
        head_hidden: int,
        low: torch.Tensor,
        high: torch.Tensor,
        descriptor_features: str = "raw",
        fourier_freqs: int = 4,
    ) -> None:
        low, high = torch.as_tensor(low).float(), torch.as_tensor(high).float()
        if low.numel() > 1 and not (
            bool((low == low.flatten()[0]).all()) and bool((high == high.flatten()[0]).all())
        ):
            raise ValueError(
                "ddpg_ad needs the same action bounds for every action dim, "
                f"got low={low.tolist()} high={high.tolist()}"
            )
        super().__init__(encoder, low.flatten()[0], high.flatten()[0])
        self.phi = DescriptorFeatures(descriptor_dim, descriptor_features, fourier_freqs)
        self.first_state = nn.Linear(encoder.out_features, head_hidden)
        self.first_descriptor = nn.Linear(self.phi.out_features, head_hidden, bias=False)
        self.out = init_output_layer(nn.Linear(head_hidden, 1))

    def forward(self, observation: torch.Tensor, action_descriptors: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(observation)  # (*B, h)
        lead = feats.shape[:-1]
        a = self.first_state(feats.reshape(-1, feats.shape[-1])).unsqueeze(-2)  # (N, 1, m)
        c = _dedupe_batch(action_descriptors.reshape(-1, *action_descriptors.shape[-2:]))
        g = self.first_descriptor(self.phi(c))  # (1 or N, k, m)
        z = self.out((a + g).relu_()).squeeze(-1)  # (N, k); in-place ReLU: one pass less
        return self.scale(z.reshape(*lead, -1))


def _dedupe_batch(c: torch.Tensor) -> torch.Tensor:
    """``(N, k, p)`` -> ``(1, k, p)`` when all ``N`` descriptor sets are equal, else unchanged."""
    if c.shape[0] > 1 and torch.equal(c, c[:1].expand_as(c)):
        return c[:1]
    return c
