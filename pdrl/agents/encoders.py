"""State encoders: a temperature field ``(..., H, W)`` -> a feature vector ``(..., hidden)``.

One family is shared by every actor and by the ``concat`` critic (paper sec. 7: the three
actors differ only in their output layer), so a comparison between algorithms never hinges on
the encoder. The ``field`` critic reads the field through :class:`FieldFeatureMap` instead.

* ``mlp``: flatten -> ``layers`` x (Linear, ReLU). Cheap and sufficient for the PDE Model's
  small ``d x d`` grids (36..256 cells).
* ``cnn``: a patchify convolution (kernel = stride = ``patch``) mapping 50x50 to a 10x10 map
  of ``channels`` features, then the same ``layers`` x (Linear, ReLU) on the flattened map: one
  small layer before the MLP, so one update per env step stays affordable on one CPU thread
  (``benchmarks/bench_train.py`` times the updates on Heat Invader's 50x50 fields).
* ``auto``: ``mlp`` when ``H * W <= MLP_MAX_CELLS`` (up to 32x32), else ``cnn``.

:class:`FieldFeatureMap` is the spatial trunk of the field critic and of the descriptor actor's
local read-out: a map of features that keeps the field's geometry, so one set of weights
serves every place (and every actuator layout).
"""

from __future__ import annotations

import math

import torch
from torch import nn

from pdrl.names import ENCODER_KINDS

MLP_MAX_CELLS = 1024


def resolve_encoder_kind(kind: str, field_shape: tuple[int, int]) -> str:
    """``"mlp"`` or ``"cnn"`` for ``kind`` in :data:`ENCODER_KINDS` and a ``(H, W)`` field."""
    if kind not in ENCODER_KINDS:
        raise ValueError(f"model.encoder={kind!r} is not one of {ENCODER_KINDS}")
    if kind != "auto":
        return kind
    return "mlp" if field_shape[0] * field_shape[1] <= MLP_MAX_CELLS else "cnn"


def relu_mlp(n_in: int, hidden: int, layers: int) -> nn.Sequential:
    """``layers`` x (Linear, ReLU): ``n_in -> hidden -> ... -> hidden``."""
    sizes = [n_in] + [hidden] * layers
    mods: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        mods += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*mods)


class _FieldEncoder(nn.Module):
    """Base: accepts any leading batch dims; subclasses map ``(N, H, W) -> (N, hidden)``."""

    def __init__(self, field_shape: tuple[int, int], hidden: int) -> None:
        super().__init__()
        self.field_shape = (int(field_shape[0]), int(field_shape[1]))
        self.out_features = int(hidden)

    def forward(self, field: torch.Tensor) -> torch.Tensor:
        """``field``: ``(..., H, W)`` -> features ``(..., hidden)``."""
        if tuple(field.shape[-2:]) != self.field_shape:
            raise ValueError(
                f"observation has spatial shape {tuple(field.shape[-2:])}, "
                f"the encoder was built for {self.field_shape}"
            )
        lead = field.shape[:-2]
        out = self._encode(field.reshape(-1, *self.field_shape))
        return out.reshape(*lead, self.out_features)

    def _encode(self, field: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError


class MLPEncoder(_FieldEncoder):
    """Flatten ``(N, H, W)`` then ``layers`` x (Linear, ReLU) of width ``hidden``."""

    def __init__(self, field_shape: tuple[int, int], hidden: int, layers: int = 2) -> None:
        super().__init__(field_shape, hidden)
        self.net = relu_mlp(self.field_shape[0] * self.field_shape[1], hidden, layers)

    def _encode(self, field: torch.Tensor) -> torch.Tensor:
        return self.net(field.flatten(-2))


class CNNEncoder(_FieldEncoder):
    """Patchify convolution (kernel = stride = ``patch``), ReLU, then the MLP on the patches.

    ``patch`` defaults to ``ceil(min(H, W) / 10)`` (5 for 50x50: a 10x10 map of ``channels``
    learned patch features, each patch 0.1 x 0.1 of the floor, the size of an actuator region
    of the paper's 10x10 layout; the 10x20 layout's regions are half as wide). One strided
    layer instead of a stack of 3x3 convolutions keeps the backward pass of a DDPG update cheap
    on a CPU.
    """

    def __init__(
        self,
        field_shape: tuple[int, int],
        hidden: int,
        layers: int = 2,
        channels: int = 8,
        patch: int | None = None,
    ) -> None:
        super().__init__(field_shape, hidden)
        h, w = self.field_shape
        p = patch if patch is not None else default_patch(self.field_shape)
        self.conv = nn.Conv2d(1, channels, kernel_size=p, stride=p)
        n_flat = channels * (h // p) * (w // p)
        self.mlp = relu_mlp(n_flat, hidden, layers)

    def _encode(self, field: torch.Tensor) -> torch.Tensor:
        return self.mlp(torch.relu(self.conv(field.unsqueeze(1))).flatten(1))


def default_patch(field_shape: tuple[int, int]) -> int:
    """Patch size ``ceil(min(H, W) / 10)``: 5 for 50x50 (0.1 x 0.1 of the floor), 1 up to 10x10."""
    return max(1, math.ceil(min(field_shape) / 10))


class FieldFeatureMap(nn.Module):
    """``(N, C_in, H, W) -> (N, h, w, channels)`` (channels last): a spatially shared feature map.

    The inputs are patchified (non-overlapping ``p x p`` patches, see :func:`default_patch`;
    ``h = H // p``, ``w = W // p``, a remainder is cropped) and each patch goes through one
    linear map plus a linear term in its centre's coordinates ``(x, y) in (0, 1)`` (so walls and
    the fan's circulation can be told apart), then ``depth`` ``3x3`` convolutions (zero padding)
    widen each cell's view to ``(2 depth + 1)^2`` patches. Every layer is followed by a ReLU.
    The patchify layer is a reshape and a matrix product rather than a strided ``nn.Conv2d``,
    whose backward pass (needed for ``dQ/du``) is the more expensive one on CPU;
    ``benchmarks/bench_critic.py`` times the field critic's whole update (against the
    ``concat`` critic), not this choice alone.
    """

    def __init__(
        self, field_shape: tuple[int, int], in_channels: int, channels: int, depth: int = 2
    ) -> None:
        super().__init__()
        self.field_shape = (int(field_shape[0]), int(field_shape[1]))
        self.patch = p = default_patch(self.field_shape)
        h, w = self.field_shape[0] // p, self.field_shape[1] // p
        self.map_shape = (h, w)
        self.channels = channels
        ys = (torch.arange(h, dtype=torch.float32) + 0.5) / h
        xs = (torch.arange(w, dtype=torch.float32) + 0.5) / w
        self.register_buffer("coords", torch.stack(torch.broadcast_tensors(xs, ys[:, None]), -1))
        self.patch_layer = nn.Linear(in_channels * p * p, channels)
        self.coord_layer = nn.Linear(2, channels, bias=False)
        self.neighbour_layers = nn.ModuleList(
            nn.Conv2d(channels, channels, kernel_size=3, padding=1) for _ in range(depth)
        )

    def forward(self, fields: torch.Tensor) -> torch.Tensor:
        n, c = fields.shape[:2]
        (h, w), p = self.map_shape, self.patch
        patches = fields[..., : h * p, : w * p].reshape(n, c, h, p, w, p)
        patches = patches.permute(0, 2, 4, 1, 3, 5).reshape(n, h, w, c * p * p)
        z = torch.relu(self.patch_layer(patches) + self.coord_layer(self.coords))
        z = z.permute(0, 3, 1, 2)  # (N, C, h, w) for the convolutions
        for layer in self.neighbour_layers:
            z = torch.relu(layer(z))
        return z.permute(0, 2, 3, 1)


def make_encoder(
    kind: str, field_shape: tuple[int, int], hidden: int, layers: int = 2
) -> _FieldEncoder:
    """Build the encoder named by ``kind`` (see :func:`resolve_encoder_kind`)."""
    if resolve_encoder_kind(kind, field_shape) == "mlp":
        return MLPEncoder(field_shape, hidden, layers=layers)
    return CNNEncoder(field_shape, hidden, layers=layers)
