"""The ``actor.pt`` payload (weights + how to rebuild the actor), and loading it back."""

from __future__ import annotations

import dataclasses
import os
from typing import TYPE_CHECKING

import torch
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded

from pdrl.agents.factory import action_bounds, make_actor
from pdrl.schema import ModelConfig

if TYPE_CHECKING:
    from pdrl.config import RunSpec


def actor_payload(
    actor: TensorDictModule,
    spec: RunSpec,
    field_shape: tuple[int, int],
    action_spec: Bounded,
    descriptor_dim: int = 2,
) -> dict:
    """The ``actor.pt`` content of a run of ``spec``: weights (CPU), the algorithm's name and
    the arguments of :func:`~pdrl.agents.factory.make_actor` (actor kind, model, settings)."""
    low, high = action_bounds(action_spec)
    return {
        "algo": spec.algo.name,
        "actor": spec.algorithm.actor,
        "settings": spec.algo.actor_settings(),
        "field_shape": list(field_shape),
        "action_low": low,
        "action_high": high,
        "descriptor_dim": descriptor_dim,
        "model": dataclasses.asdict(spec.model),
        # copies: the weights may be views of a population's stacked tensors (torch.save
        # would write the whole stack)
        "state_dict": {k: v.detach().cpu().clone() for k, v in actor.module.state_dict().items()},
    }


def load_actor(path: str | os.PathLike, device: str = "cpu") -> TensorDictModule:
    """Rebuild the deterministic actor from a saved :func:`actor_payload` (no env needed)."""
    return actor_from_payload(torch.load(path, map_location=device, weights_only=True), device)


def actor_from_payload(payload: dict, device: str = "cpu") -> TensorDictModule:
    """The actor of an :func:`actor_payload` already in memory, on ``device``."""
    if "actor" not in payload:
        raise ValueError(
            "this actor.pt was written by an older pdrl (no 'actor' entry); rerun its "
            "training to write a current one"
        )
    spec = Bounded(payload["action_low"], payload["action_high"], shape=payload["action_low"].shape)
    actor = make_actor(
        payload["actor"],
        tuple(payload["field_shape"]),
        spec,
        ModelConfig(**payload["model"]),
        payload["descriptor_dim"],
        **payload["settings"],
    )
    actor.module.load_state_dict(payload["state_dict"])
    return actor.to(device)
