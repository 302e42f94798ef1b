"""The paper's three deterministic actors (sec. 4, 6). All map a field ``x`` to ``k`` scalars.

Shared architecture (paper sec. 7: "the same architecture, with the exception of the output
layer"): ``encoder(x) -> f (h)`` -> first head layer (width ``m``, ReLU) -> output layer ->
``tanh`` scaled to the action bounds.

* :class:`DDPGActor` (``ddpg``): ``Linear(h, m)`` -> ``Linear(m, k)``.
* :class:`DescriptorActor` (``ddpg_ad``): ``pi(x, c) -> R`` evaluated at every descriptor ``c``;
  the first head layer reads ``[f, phi(c), F(x)(c)]`` and the output layer is ``Linear(m, 1)``.
  ``F(x)(c)`` (``algo.local_channels`` channels, 0 = none) is a spatial feature map of the field
  read at ``c``, so the actor can express local feedback ("cool where it is hot"), which a
  global code plus a term in ``c`` can hardly compute.
* :class:`SeparateActor` (``ddpg_sep``): ``k`` separate head networks
  ``Linear(h, m_sep) -> ReLU -> Linear(m_sep, 1)``, one per action dimension, as one batched
  ensemble (:class:`~pdrl.agents.ensemble.SharedInputEnsemble`).

**Choice for ddpg_sep** (ours): the ``k`` networks SHARE the state encoder and own everything
after it. Giving each of the ``k`` networks its own copy of the encoder would multiply the
encoder's cost (forward and backward) by ``k``, too much for one update per env step on a CPU
(``benchmarks/bench_train.py`` times ``ddpg_sep``'s updates with the shared encoder). What
distinguishes ``ddpg_sep`` from ``ddpg`` (whose head hidden layer is shared by all actions) is
that no parameter after the encoder is shared between action dimensions, so the gradient of
action ``i`` with respect to head network ``j != i`` is zero. The per-network width ``m_sep``
is the config field ``algo.sep_hidden`` (its value: ``conf/algo/ddpg_sep.yaml``); the
ensemble has ``k * m_sep`` hidden units in total, and its cost grows as ``k * h * m_sep``.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pdrl.agents.encoders import FieldFeatureMap, _FieldEncoder
from pdrl.agents.ensemble import OUTPUT_INIT, SharedInputEnsemble
from pdrl.names import DESCRIPTOR_FEATURES


def init_output_layer(layer: nn.Linear) -> nn.Linear:
    """DDPG's final-layer initialisation ``U(-3e-3, 3e-3)`` (outputs start near the mid-action)."""
    nn.init.uniform_(layer.weight, -OUTPUT_INIT, OUTPUT_INIT)
    nn.init.uniform_(layer.bias, -OUTPUT_INIT, OUTPUT_INIT)
    return layer


class ActionScaler(nn.Module):
    """``z -> low + (tanh(z + z0) + 1) / 2 * (high - low)``; ``low``, ``high``: ``()`` or ``(k,)``.

    ``initial_action`` (action units, strictly inside the bounds; ``None`` = the mid-action)
    sets the offset ``z0``, so a network whose output starts near 0 starts at that action.
    """

    def __init__(
        self, low: torch.Tensor, high: torch.Tensor, initial_action: float | None = None
    ) -> None:
        super().__init__()
        low = torch.as_tensor(low, dtype=torch.float32)
        high = torch.as_tensor(high, dtype=torch.float32)
        if low.shape != high.shape or not bool((high > low).all()):
            raise ValueError(f"action bounds need low < high of one shape, got {low} and {high}")
        self.register_buffer("low", low.clone())
        self.register_buffer("high", high.clone())
        z0 = torch.zeros_like(low)
        if initial_action is not None:
            if not bool(((initial_action > low) & (initial_action < high)).all()):
                raise ValueError(
                    f"model.initial_action={initial_action!r} is invalid: must lie strictly "
                    f"inside the action bounds ({low.min().item()}, {high.max().item()})"
                )
            z0 = torch.atanh(2.0 * (initial_action - low) / (high - low) - 1.0)
        self.register_buffer("z0", z0)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        return self.low + (torch.tanh(z + self.z0) + 1.0) * 0.5 * (self.high - self.low)


class _FieldActor(nn.Module):
    """Base: holds the encoder and the scaler; accepts any leading batch dims ``(*B, H, W)``."""

    def __init__(
        self,
        encoder: _FieldEncoder,
        low: torch.Tensor,
        high: torch.Tensor,
        initial_action: float | None = None,
    ) -> None:
        super().__init__()
        self.encoder = encoder
        self.scale = ActionScaler(low, high, initial_action)


class DDPGActor(_FieldActor):
    """``ddpg``: ``(*B, H, W) -> (*B, k)`` through ``Linear(h, m) -> ReLU -> Linear(m, k)``."""

    def __init__(
        self,
        encoder: _FieldEncoder,
        action_dim: int,
        head_hidden: int,
        low: torch.Tensor,
        high: torch.Tensor,
        initial_action: float | None = None,
    ) -> None:
        super().__init__(encoder, low, high, initial_action)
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
        initial_action: float | None = None,
    ) -> None:
        super().__init__(encoder, low, high, initial_action)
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
    ``pi(x, c) = out(relu(A f(x) + C phi(c) + L F(x)(c)))``: ``f`` is the global code of the
    encoder ``(N, h)``, ``phi`` the descriptor features, and, when ``local_channels`` is set,
    ``F(x)(c)`` the :class:`~pdrl.agents.encoders.FieldFeatureMap` of ``x`` (one ``3x3`` layer:
    each cell sees its ``3 x 3`` patch neighbourhood) bilinearly sampled
    at the descriptor's position (its first two coordinates, normalised ``(x, y)``), ``(N, k,
    local_channels)``. The three terms are broadcast over the descriptor dim; when every batch
    element carries the same descriptors (always so within one env layout), ``C phi(c)`` is
    computed once. The action bounds must be the same for every dim.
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
        local_channels: int | None = None,
        initial_action: float | None = None,
    ) -> None:
        low, high = torch.as_tensor(low).float(), torch.as_tensor(high).float()
        if low.numel() > 1 and not (
            bool((low == low.flatten()[0]).all()) and bool((high == high.flatten()[0]).all())
        ):
            raise ValueError(
                "ddpg_ad needs the same action bounds for every action dim, "
                f"got low={low.tolist()} high={high.tolist()}"
            )
        super().__init__(encoder, low.flatten()[0], high.flatten()[0], initial_action)
        self.phi = DescriptorFeatures(descriptor_dim, descriptor_features, fourier_freqs)
        self.first_state = nn.Linear(encoder.out_features, head_hidden)
        self.first_descriptor = nn.Linear(self.phi.out_features, head_hidden, bias=False)
        self.local = None
        if local_channels is not None:
            self.local = FieldFeatureMap(encoder.field_shape, 1, local_channels, depth=1)
            self.first_local = nn.Linear(local_channels, head_hidden, bias=False)
        self.out = init_output_layer(nn.Linear(head_hidden, 1))

    def forward(self, observation: torch.Tensor, action_descriptors: torch.Tensor) -> torch.Tensor:
        feats = self.encoder(observation)  # (*B, h)
        lead = feats.shape[:-1]
        a = self.first_state(feats.reshape(-1, feats.shape[-1])).unsqueeze(-2)  # (N, 1, m)
        c = _dedupe_batch(action_descriptors.reshape(-1, *action_descriptors.shape[-2:]))
        z = a + self.first_descriptor(self.phi(c))  # (N, k, m)
        if self.local is not None:
            fields = observation.reshape(-1, 1, *self.encoder.field_shape)
            # first_local is linear, so it is applied on the map (h*w cells) before the
            # read-out at the k descriptors: the same result, fewer products when k > h*w
            z = z + _sample_at(self.first_local(self.local(fields)), c)  # (N, k, m)
        z = self.out(z.relu_()).squeeze(-1)  # (N, k); in-place ReLU: one pass less
        return self.scale(z.reshape(*lead, -1))


def _sample_at(feature_map: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
    """Bilinear read of ``feature_map`` ``(N, h, w, C)`` at the normalised positions ``c[..., :2]``
    ``(1 or N, k, p)`` -> ``(N, k, C)``, as one (broadcast) product with the interpolation
    weights, which leaves the result contiguous for the head's sums.

    When one layout serves the batch and every position is a cell centre (the actuator centres
    of a layout whose regions tile the map's cells), the read is that cell's features: a gather,
    or the map itself when the layout lists every cell in order.
    """
    n, h, w, channels = feature_map.shape
    cells = feature_map.reshape(n, h * w, channels)
    if c.shape[0] == 1:
        index = centre_cells(c[0, :, :2], (h, w))
        if index is not None:
            if torch.equal(index, torch.arange(h * w, device=index.device)):
                return cells
            return cells.index_select(1, index)
    return torch.matmul(bilinear_weights(c[..., :2], (h, w)), cells)  # (1 or N, k, h*w) @ cells


CENTRE_TOLERANCE = 1e-4  # cell widths: float32 round-off of (j + 0.5) / w is far below it


def centre_cells(xy: torch.Tensor, map_shape: tuple[int, int]) -> torch.Tensor | None:
    """Flat cell indices ``(k,)`` of the positions ``xy`` ``(k, 2)`` when each lies within
    :data:`CENTRE_TOLERANCE` of a cell centre of the ``(h, w)`` map (see :func:`bilinear_weights`
    for the convention), else ``None``."""
    h, w = map_shape
    pos = torch.stack((xy[:, 1] * h, xy[:, 0] * w), dim=-1) - 0.5  # (row, col) in cells
    nearest = pos.round()
    inside = (nearest >= 0).all() & (nearest[:, 0] < h).all() & (nearest[:, 1] < w).all()
    if not bool(inside & ((pos - nearest).abs() <= CENTRE_TOLERANCE).all()):
        return None
    rows, cols = nearest.long().unbind(-1)
    return rows * w + cols


def bilinear_weights(xy: torch.Tensor, map_shape: tuple[int, int]) -> torch.Tensor:
    """Weights ``(..., k, h*w)`` of the bilinear interpolation at ``xy`` ``(..., k, 2)``.

    ``x`` runs along ``w`` and ``y`` along ``h``, in normalised coordinates: cell ``(i, j)``'s
    centre is ``((j + 0.5) / w, (i + 0.5) / h)``. Positions beyond the outer cell centres read
    the border cells (weights still sum to 1).
    """
    h, w = map_shape
    out = xy.new_zeros(*xy.shape[:-1], h * w)
    corners = []
    for coord, size in ((xy[..., 1], h), (xy[..., 0], w)):
        pos = (coord * size - 0.5).clamp(0, size - 1)
        lo = pos.floor().clamp(max=max(size - 2, 0))
        frac = pos - lo
        lo = lo.long()
        hi = (lo + 1).clamp(max=size - 1)
        corners.append(((lo, 1.0 - frac), (hi, frac)))
    for row, wy in corners[0]:
        for col, wx in corners[1]:
            out.scatter_add_(-1, (row * w + col).unsqueeze(-1), (wy * wx).unsqueeze(-1))
    return out


def _dedupe_batch(c: torch.Tensor) -> torch.Tensor:
    """``(N, k, p)`` -> ``(1, k, p)`` when all ``N`` descriptor sets are equal, else unchanged."""
    if c.shape[0] > 1 and torch.equal(c, c[:1].expand_as(c)):
        return c[:1]
    return c
