"""Encoders, the paper's three actors (ddpg, ddpg_sep, ddpg_ad), the critic and noise."""

from pdrl.agents.actors import DDPGActor, DescriptorActor, SeparateActor
from pdrl.agents.critic import ConcatCritic, FieldCritic
from pdrl.agents.encoders import CNNEncoder, MLPEncoder, make_encoder
from pdrl.agents.ensemble import SharedInputEnsemble
from pdrl.agents.exploration import NoiseConfig, PopulationNoise
from pdrl.agents.factory import ModelConfig, action_bounds, make_actor, make_critic
from pdrl.names import ALGO_NAMES, CRITIC_KINDS

__all__ = [
    "ALGO_NAMES",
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
