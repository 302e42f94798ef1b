"""The pieces of a run: a seed population of ``N`` agents trained in lockstep in one process.

A single run is a population of one. Member ``i`` (seed ``s_i``) is the same experiment as the
single run ``seed=s_i``:

- its actor and critic(s) are initialised from torch's global RNG seeded with ``s_i`` just
  before they are built (:func:`make_member`);
- every later draw of the member (warm-up actions, exploration noise, replay indices) comes
  from its own ``torch.Generator`` (:func:`member_generator`), so no member's draws depend on
  another's;
- its ``E = train.num_envs`` envs are rows ``[i E, (i + 1) E)`` of one batched env whose groups
  are seeded per member (``set_group_seeds``), and row ``j`` of a group is env ``j`` of a
  single run's batch.

What is batched: the env (one solver call per step for all ``N E`` envs), the evaluation (one
rollout of ``N x eval_episodes`` envs on the same episodes), replay sampling (one gather of
``(N, B)`` per-member indices) and, in the learners, Adam (one fused step over every member's
parameters; Adam is elementwise, so it equals ``N`` Adams). The networks: every member keeps
its own modules, whose parameters are views of ``(N, *shape)`` stacked tensors
(:class:`StackedWeights`), and ``train.member_batching`` picks how they run, where the
algorithm's learner supports both. ``loop``: each member's modules, one member after the
other. ``vmap``: one ``torch.func.vmap`` of ``functional_call`` over the stacked weights, so
``N`` small kernels become one larger one (the GPU's choice: there an update is bound by
kernel launches). On CPU at batch 64 the field critic's update is bound by arithmetic, and
vmap's batched matmuls and grouped convolutions cost more than ``N`` plain calls
(``benchmarks/bench_population.py``), so ``auto`` picks ``loop`` there. Both give the same
numbers up to float round-off.

The learning update belongs to the algorithm (:mod:`pdrl.train.learners`, chosen through the
registry :mod:`pdrl.algorithms`): it owns the critics' optimiser, the targets and the losses;
this module owns what every algorithm shares.

A member whose loss, action, field or reward turns non-finite is marked failed
(:meth:`Population.fail`) and drops out: its actions become the mid-action, its losses are no
longer computed (so its parameters get no gradient) and the other members go on unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torch.func import functional_call, vmap
from torchrl.envs import EnvBase

from pdrl.agents import PopulationNoise, action_bounds, make_actor, make_critic
from pdrl.agents.factory import ACTION_KEY, DESCRIPTOR_KEY, OBS_KEY
from pdrl.algorithms import Algorithm
from pdrl.config import RunSpec
from pdrl.envs import make_env

REPLAY_KEYS = (
    "observation",
    "action",
    ("next", "observation"),
    ("next", "reward"),
    ("next", "terminated"),
)
"""What a transition keeps (the replay, the journal). DDPG bootstraps through truncation, so
``terminated`` is the only flag the update reads."""


def member_generator(seed: int, device: str) -> torch.Generator:
    """Member ``seed``'s RNG for noise, warm-up actions and replay indices, on ``device``.

    Seeded from ``SeedSequence([seed, 1])``, so its stream is unrelated to the global RNG that
    ``torch.manual_seed(seed)`` gives the member's network initialisation.
    """
    generator = torch.Generator(device=device)
    state = np.random.SeedSequence([seed, 1]).generate_state(1, dtype=np.uint64)
    generator.manual_seed(int(state[0]))
    return generator


class PopulationReplay:
    """Per-member transitions stored as ``(N, capacity, ...)`` tensors (a FIFO ring each).

    TorchRL's ``ReplayBuffer`` draws one set of indices for its whole storage; a population
    needs ``N`` independent index sets, drawn from the members' own generators, and one gather
    for all of them, so this is a plain tensor store. Storage is allocated on the first
    :meth:`extend` (never more slots than the run has transitions: see :func:`build_population`).
    """

    def __init__(self, members: int, capacity: int, device: str) -> None:
        self.members, self.capacity, self.device = members, int(capacity), device
        self.data: dict[object, torch.Tensor] = {}
        self.size = 0
        self.cursor = 0

    def __len__(self) -> int:
        return self.size

    def extend(self, batch: dict[object, torch.Tensor]) -> None:
        """Add ``M`` transitions per member: every value ``(N, M, ...)``."""
        m = next(iter(batch.values())).shape[1]
        if not self.data:
            self.data = {
                key: torch.empty(
                    (self.members, self.capacity, *v.shape[2:]), dtype=v.dtype, device=self.device
                )
                for key, v in batch.items()
            }
        slots = (self.cursor + torch.arange(m, device=self.device)) % self.capacity
        for key, value in batch.items():
            self.data[key][:, slots] = value.to(self.device)
        self.cursor = (self.cursor + m) % self.capacity
        self.size = min(self.capacity, self.size + m)

    def sample(self, generators: list[torch.Generator], count: int) -> dict[object, torch.Tensor]:
        """``count`` transitions per member, ``(N, count, ...)``: i.i.d. uniform over the
        member's stored ones, its indices drawn from ``generators[i]``."""
        idx = torch.stack(
            [
                torch.randint(self.size, (count,), generator=g, device=self.device)
                for g in generators
            ]
        )
        rows = torch.arange(self.members, device=self.device).unsqueeze(1)
        return {key: value[rows, idx] for key, value in self.data.items()}


class StackedWeights:
    """The parameters of ``N`` modules of one architecture as ``(N, *shape)`` tensors.

    Each module's parameter is a view of its slice (``module_i.p.data is tensors[p][i]``), so
    the modules always hold the current weights (for checkpoints, ``actor.pt``, diagnostics)
    whichever side an optimiser steps. ``trainable``: the stacked tensors require grad (the
    ``vmap`` path optimises them; the ``loop`` path optimises the modules' parameters).
    ``forward(*batched, shared=(), params=None)`` evaluates all ``N`` at once with ``vmap``:
    each ``batched`` argument is ``(N, ...)``, each ``shared`` one goes to every member as it
    is; ``params`` replaces :attr:`tensors` (e.g. detached views).
    """

    def __init__(self, modules: list[nn.Module], trainable: bool) -> None:
        self.modules = modules
        self.template = modules[0]
        self.tensors: dict[str, torch.Tensor] = {}
        for name, _ in modules[0].named_parameters():
            data = torch.stack([m.get_parameter(name).detach() for m in modules])
            for i, m in enumerate(modules):
                m.get_parameter(name).data = data[i]
            self.tensors[name] = data.requires_grad_(trainable)
        # shared by every member and never reassigned (bounds, coordinates, region labels)
        self.buffers = dict(self.template.named_buffers())

    def __call__(
        self, *batched: torch.Tensor, shared: tuple = (), params: dict | None = None
    ) -> torch.Tensor:
        buffers = self.buffers

        def one(weights, *args):
            return functional_call(self.template, (weights, buffers), args)

        dims = (0, *([0] * len(batched)), *([None] * len(shared)))
        weights = self.tensors if params is None else params
        return vmap(one, in_dims=dims)(weights, *batched, *shared)


@dataclass
class Population:
    """The live objects of ``N`` members (see :func:`build_population`).

    ``env``: ``N * envs_per_member`` rows, member ``i`` = rows ``[i E, (i + 1) E)``;
    ``eval_env``: ``N * eval_episodes`` rows (every member on the same episodes);
    ``actors``/``critics``: one module each per member (``critics[i]``: its first critic, the
    one the diagnostics read; ``twins[i]``: its further critics, TD3's second); ``actor_weights``:
    the actors' :class:`StackedWeights`; ``batching``: ``loop`` | ``vmap`` (module docstring);
    ``alive[i]``: member ``i`` has not failed; ``failures[i]``: why it failed.
    """

    seeds: list[int]
    algorithm: Algorithm
    env: EnvBase
    eval_env: EnvBase
    actors: list[TensorDictModule]
    critics: list[TensorDictModule]
    twins: list[list[TensorDictModule]]
    actor_weights: StackedWeights
    batching: str
    noise: PopulationNoise
    generators: list[torch.Generator]
    replay: PopulationReplay
    descriptors: torch.Tensor
    low: torch.Tensor
    high: torch.Tensor
    field_shape: tuple[int, int]
    descriptor_dim: int
    envs_per_member: int
    frames_per_episode: int
    device: str
    alive: list[bool] = field(default_factory=list)
    failures: dict[int, str] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(self.seeds)

    def fail(self, i: int, message: str) -> None:
        """Mark member ``i`` failed (once; the first reason is kept)."""
        if self.alive[i]:
            self.alive[i] = False
            self.failures[i] = message

    def actor_inputs(self, observation: torch.Tensor) -> tuple[torch.Tensor, ...]:
        """The actor's arguments for fields ``observation``: the descriptors too where the
        algorithm's actor reads them."""
        if self.algorithm.reads_descriptors:
            return observation, self.descriptors
        return (observation,)

    def act(self, i: int, observation: torch.Tensor, net: nn.Module | None = None) -> torch.Tensor:
        """Member ``i``'s deterministic action ``(B, k)`` for fields ``(B, H, W)`` (``net``:
        another module of its actor's architecture, e.g. its target)."""
        return (net or self.actors[i].module)(*self.actor_inputs(observation))

    def act_all(self, observation: torch.Tensor, weights: StackedWeights | None = None):
        """Every member's deterministic action ``(N, B, k)`` for fields ``(N, B, H, W)``, in
        one vmap call (``weights``: other stacked actors, e.g. the targets)."""
        shared = (self.descriptors,) if self.algorithm.reads_descriptors else ()
        return (weights or self.actor_weights)(observation, shared=shared)

    def mid_action(self, rows: int) -> torch.Tensor:
        return ((self.low + self.high) / 2).expand(rows, -1)

    def state_dict(self, i: int) -> dict:
        """Member ``i``'s part of the population: its actor (owned copies: the weights are
        views of the stacked tensors), its generator, and the shared noise schedule."""
        actor = self.actors[i].module.state_dict()
        return {
            "actor": {k: t.detach().clone() for k, t in actor.items()},
            "generator": self.generators[i].get_state(),
            "noise": self.noise.state_dict(),
        }

    def load_state_dict(self, i: int, state: dict) -> None:
        self.actors[i].module.load_state_dict(state["actor"])
        self.generators[i].set_state(state["generator"])
        self.noise.load_state_dict(state["noise"])


def make_envs(spec: RunSpec) -> tuple[EnvBase, EnvBase]:
    """The training env (``train.num_envs`` rows per member, member ``i``'s first) and the
    evaluation env (``train.eval_episodes`` rows per member, every member on the same
    episodes)."""
    n, common = spec.population, dict(device=spec.device, **spec.env_constants)
    env = make_env(
        spec.env_name,
        spec.action_dim,
        num_envs=n * spec.train.num_envs,
        seed=spec.seed,
        **common,
    )
    eval_env = make_env(
        spec.env_name,
        spec.action_dim,
        num_envs=n * spec.train.eval_episodes,
        seed=spec.train.eval_seed,
        **common,
    )
    eval_env.set_episode_period(spec.train.eval_episodes)
    return env, eval_env


def make_member(spec: RunSpec, env: EnvBase, seed: int):
    """Member ``seed``'s actor and its critics (the algorithm's count), initialised in that
    order from the global RNG seeded with ``seed``."""
    field_shape = tuple(env.observation_spec[OBS_KEY].shape[-2:])
    descriptor_dim = env.observation_spec[DESCRIPTOR_KEY].shape[-1]
    torch.manual_seed(seed)
    actor = make_actor(
        spec.algorithm.actor,
        field_shape,
        env.action_spec,
        spec.model,
        descriptor_dim,
        **spec.algo.actor_settings(),
    )
    critics = [
        make_critic(field_shape, env.action_spec, spec.model, action_field=env.adapter)
        for _ in range(spec.algorithm.critics)
    ]
    return actor.to(spec.device), [c.to(spec.device) for c in critics]


def make_replay(spec: RunSpec) -> PopulationReplay:
    """The members' replay: never more slots than the run has transitions (the same content
    as ``algo.buffer_size`` slots, without reserving them)."""
    run = spec.train.episodes * spec.horizon * spec.train.num_envs
    return PopulationReplay(spec.population, min(spec.algo.buffer_size, run), spec.device)


def build_population(spec: RunSpec) -> Population:
    """Every shared piece for the members ``spec.seeds`` (their order is the member order);
    the algorithm's learner is built on it (:func:`make_learner`)."""
    env, eval_env = make_envs(spec)
    actors, critics = zip(*(make_member(spec, env, s) for s in spec.seeds), strict=True)
    frames = spec.horizon * spec.train.num_envs
    low, high = (b.to(spec.device) for b in action_bounds(env.action_spec))
    return Population(
        seeds=spec.seeds,
        algorithm=spec.algorithm,
        env=env,
        eval_env=eval_env,
        actors=list(actors),
        critics=[c[0] for c in critics],
        twins=[c[1:] for c in critics],
        actor_weights=StackedWeights(
            [a.module for a in actors], trainable=spec.train.member_batching == "vmap"
        ),
        batching=spec.train.member_batching,
        noise=PopulationNoise(spec.algo.noise, frames, low, high, centres=env.layout.centres),
        generators=[member_generator(s, spec.device) for s in spec.seeds],
        replay=make_replay(spec),
        descriptors=env.layout.centres.to(spec.device, torch.float32),
        low=low,
        high=high,
        field_shape=tuple(env.observation_spec[OBS_KEY].shape[-2:]),
        descriptor_dim=env.observation_spec[DESCRIPTOR_KEY].shape[-1],
        envs_per_member=spec.train.num_envs,
        frames_per_episode=frames,
        device=spec.device,
        alive=[True] * spec.population,
    )


def make_learner(spec: RunSpec, population: Population):
    """The learner of ``spec``'s algorithm (:attr:`pdrl.algorithms.Algorithm.learner`) for
    ``population``."""
    return spec.algorithm.learner_class()(population, spec.algo)


class PopulationPolicy(TensorDictModuleBase):
    """The population's behaviour as one TorchRL policy for its batched env.

    ``mode``: ``random`` (uniform actions from each member's generator: the warm-up),
    ``explore`` (each member's actor plus its noise) or ``greedy`` (the actors alone, for
    evaluation). A member whose action is non-finite is marked failed with the episode and
    step; failed members act with the mid-action, so the batch stays finite.
    """

    def __init__(self, population: Population, mode: str = "explore") -> None:
        super().__init__()
        self.pop = population
        self.mode = mode
        self.in_keys = [OBS_KEY, DESCRIPTOR_KEY]
        self.out_keys = [ACTION_KEY]
        self.episode = 0
        self.step = 0

    def start_episode(self, episode: int) -> None:
        """Restart the step count (for failure messages) and the OU noise."""
        self.episode, self.step = episode, 0
        self.pop.noise.start_episode()

    @torch.no_grad()
    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        pop = self.pop
        obs = tensordict.get(OBS_KEY)
        n, k = pop.size, pop.low.shape[-1]
        obs = obs.reshape(n, -1, *obs.shape[1:])
        rows = obs.shape[1]
        self.step += 1
        if self.mode == "random":
            span = pop.high - pop.low
            action = torch.stack(
                [
                    pop.low + span * torch.rand((rows, k), generator=g, device=obs.device)
                    for g in pop.generators
                ]
            )
        else:
            if pop.batching == "vmap":
                action = pop.act_all(obs)
            else:
                action = torch.stack(
                    [pop.act(i, obs[i]) if pop.alive[i] else pop.mid_action(rows) for i in range(n)]
                )
            if self.mode == "explore":
                action = pop.noise(action, pop.generators)
        finite = torch.isfinite(action).flatten(1).all(1)
        if not bool(finite.all()):
            for i in (~finite).nonzero().flatten().tolist():
                bad = int((~torch.isfinite(action[i])).sum())
                where = f"episode {self.episode}, step {self.step}"
                if self.mode == "greedy":
                    where = f"step {self.step} of the evaluation after episode {self.episode}"
                pop.fail(
                    i,
                    f"non-finite action at {where}: {bad} of {action[i].numel()} entries of "
                    "'action' are NaN/inf (the actor's weights or its input field diverged)",
                )
        if not all(pop.alive):
            dead = torch.tensor([not a for a in pop.alive], device=obs.device)
            action = torch.where(dead[:, None, None], pop.mid_action(1), action)
        tensordict.set(ACTION_KEY, action.reshape(n * rows, k))
        return tensordict
