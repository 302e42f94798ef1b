"""Encoders, the actors (joint, separate, descriptor: see :mod:`pdrl.algorithms`), the critics
and the exploration noise."""

from pdrl.agents.actors import DDPGActor, DescriptorActor, SeparateActor
from pdrl.agents.critic import ConcatCritic, FieldCritic
from pdrl.agents.encoders import CNNEncoder, MLPEncoder, make_encoder
from pdrl.agents.ensemble import SharedInputEnsemble
from pdrl.agents.exploration import PopulationNoise
from pdrl.agents.factory import ACTORS, action_bounds, make_actor, make_critic
from pdrl.names import CRITIC_KINDS
from pdrl.schema import ModelConfig, NoiseConfig

__all__ = [
    "ACTORS",
    "CNNEncoder",
    "CRITIC_KINDS",
    "ConcatCritic",
    "FieldCritic",
    "DDPGActor",
    "DescriptorActor",
    "MLPEncoder",
    "ModelConfig",
    "NoiseConfig",
    "PopulationNoise",
    "SeparateActor",
    "SharedInputEnsemble",
    "action_bounds",
    "make_actor",
    "make_critic",
    "make_encoder",
]
