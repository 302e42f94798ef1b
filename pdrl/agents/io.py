"""The ``actor.pt`` payload (weights + how to rebuild the actor), and loading it back."""

from __future__ import annotations

import dataclasses
import os

import torch
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded

from pdrl.agents.factory import ModelConfig, action_bounds, make_actor


def actor_payload(
    actor: TensorDictModule,
    algo: str,
    field_shape: tuple[int, int],
    action_spec: Bounded,
    model: ModelConfig,
    descriptor_dim: int = 2,
) -> dict:
    """The ``actor.pt`` content: weights (CPU) + the arguments of :func:`make_actor`."""
    low, high = action_bounds(action_spec)
    return {
        "algo": algo,
        "field_shape": list(field_shape),
        "action_low": low,
        "action_high": high,
        "descriptor_dim": descriptor_dim,
        "model": dataclasses.asdict(model),
        # copies: the weights may be views of a population's stacked tensors (torch.save
        # would write the whole stack)
        "state_dict": {k: v.detach().cpu().clone() for k, v in actor.module.state_dict().items()},
    }


def load_actor(path: str | os.PathLike, device: str = "cpu") -> TensorDictModule:
    """Rebuild the deterministic actor from a saved :func:`actor_payload` (no env needed)."""
    payload = torch.load(path, map_location=device, weights_only=True)
    return actor_from_payload(payload, device)


def actor_from_payload(payload: dict, device: str = "cpu") -> TensorDictModule:
    """The actor of an :func:`actor_payload` already in memory, on ``device``."""
    # payloads written before the local read-out existed hold the paper's head
    model = {"local_channels": 0, **payload["model"]}
    spec = Bounded(payload["action_low"], payload["action_high"], shape=payload["action_low"].shape)
    actor = make_actor(
        payload["algo"],
        tuple(payload["field_shape"]),
        spec,
        ModelConfig(**model),
        payload["descriptor_dim"],
    )
    actor.module.load_state_dict(payload["state_dict"])
    return actor.to(device)
