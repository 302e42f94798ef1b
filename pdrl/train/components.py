"""The pieces of a run: a seed population of ``N`` DDPG agents trained in lockstep in one process.

A single run is a population of one. Member ``i`` (seed ``s_i``) is the same experiment as the
single run ``seed=s_i``:

- its actor and critic are initialised from torch's global RNG seeded with ``s_i`` just before
  they are built (:func:`build_population`);
- every later draw of the member (warm-up actions, exploration noise, replay indices) comes
  from its own ``torch.Generator`` (:func:`member_generator`), so no member's draws depend on
  another's;
- its ``E = train.num_envs`` envs are rows ``[i E, (i + 1) E)`` of one batched env whose groups
  are seeded per member (``set_group_seeds``), and row ``j`` of a group is env ``j`` of a
  single run's batch.

What is batched: the env (one solver call per step for all ``N E`` envs), the evaluation (one
rollout of ``N x eval_episodes`` envs on the same episodes), replay sampling (one gather of
``(N, B)`` per-member indices), Adam (one fused step over every member's parameters; Adam is
elementwise, so it equals ``N`` Adams) and the soft target update (one ``foreach`` lerp). What
is not: each member's networks run as their own modules, one after the other. Stacking their
weights (``torch.func.stack_module_state`` + ``vmap`` of ``functional_call``) gives the same
numbers but was measured slower on CPU (``benchmarks/bench_population.py``): at batch 64 the
field critic's update is arithmetic-bound, and vmap's grouped convolutions and batched matmuls
cost more than ``N`` plain calls.

The DDPG update is written out (:class:`PopulationUpdater`) instead of TorchRL's ``DDPGLoss``:
that loss owns one actor-critic pair and its own functional parameter copies, so ``N`` of them
would be ``N`` losses and ``N`` optimiser steps. The maths is DDPGLoss's with the TD(0) value
estimator: ``y = r + gamma (1 - terminated) Q'(x', mu'(x'))``, critic loss
``mean (Q(x, u) - y)^2``, actor loss ``-mean Q(x, mu(x))`` with the critic's parameters detached;
the ``N`` members' losses are summed, so one backward pass gives each member its own gradient.

A member whose loss, action, field or reward turns non-finite is marked failed
(:meth:`Population.fail`) and drops out: its actions become the mid-action, its losses are no
longer computed (so its parameters get no gradient) and the other members go on unchanged.
"""

from __future__ import annotations

import copy
import time
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase
from torch import nn
from torch.func import functional_call
from torchrl.envs import EnvBase

from pdrl.agents import NoiseConfig, PopulationNoise, action_bounds, make_actor, make_critic
from pdrl.agents.factory import ACTION_KEY, DESCRIPTOR_KEY, OBS_KEY
from pdrl.config import RunSpec
from pdrl.envs import make_env
from pdrl.train.guards import Divergence, check_losses

SAMPLE_CHUNK = 16  # minibatches per replay gather (see PopulationUpdater._samples)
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


@dataclass
class Population:
    """The live objects of ``N`` members (see :func:`build_population`).

    ``env``: ``N * envs_per_member`` rows, member ``i`` = rows ``[i E, (i + 1) E)``;
    ``eval_env``: ``N * eval_episodes`` rows (every member on the same episodes);
    ``actors``/``critics`` and their targets: one TensorDict module per member;
    ``alive[i]``: member ``i`` has not failed; ``failures[i]``: why it failed.
    """

    seeds: list[int]
    algo: str
    env: EnvBase
    eval_env: EnvBase
    actors: list[TensorDictModule]
    critics: list[TensorDictModule]
    target_actors: list[nn.Module]
    target_critics: list[nn.Module]
    actor_optim: torch.optim.Optimizer
    critic_optim: torch.optim.Optimizer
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
    batch_size: int
    reward_scale: float
    gamma: float
    tau: float
    device: str
    alive: list[bool] = field(default_factory=list)
    failures: dict[int, str] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(self.seeds)

    @property
    def uses_descriptors(self) -> bool:
        return self.algo == "ddpg_ad"

    def fail(self, i: int, message: str) -> None:
        """Mark member ``i`` failed (once; the first reason is kept)."""
        if self.alive[i]:
            self.alive[i] = False
            self.failures[i] = message

    def act(self, i: int, observation: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Member ``i``'s deterministic action ``(B, k)`` for fields ``(B, H, W)``."""
        net = self.target_actors[i] if target else self.actors[i].module
        if self.uses_descriptors:
            return net(observation, self.descriptors)
        return net(observation)

    def mid_action(self, rows: int) -> torch.Tensor:
        return ((self.low + self.high) / 2).expand(rows, -1)


def _member_nets(spec: RunSpec, env: EnvBase, seed: int):
    """Member ``seed``'s actor and critic, initialised from the global RNG seeded with ``seed``."""
    field_shape = tuple(env.observation_spec[OBS_KEY].shape[-2:])
    descriptor_dim = env.observation_spec[DESCRIPTOR_KEY].shape[-1]
    torch.manual_seed(seed)
    actor = make_actor(spec.algo.name, field_shape, env.action_spec, spec.model, descriptor_dim)
    critic = make_critic(field_shape, env.action_spec, spec.model, action_field=env.adapter)
    return actor.to(spec.device), critic.to(spec.device)


def build_population(spec: RunSpec) -> Population:
    """Build every piece for the members ``spec.seeds`` (their order is the member order)."""
    seeds, per = spec.seeds, spec.train.num_envs
    n = len(seeds)
    common = dict(device=spec.device, **spec.env_constants)
    env = make_env(spec.env_name, spec.action_dim, num_envs=n * per, seed=seeds[0], **common)
    eval_env = make_env(
        spec.env_name,
        spec.action_dim,
        num_envs=n * spec.train.eval_episodes,
        seed=spec.train.eval_seed,
        **common,
    )
    eval_env.set_episode_period(spec.train.eval_episodes)
    actors, critics = zip(*(_member_nets(spec, env, s) for s in seeds), strict=True)
    target_actors = [copy.deepcopy(a.module).requires_grad_(False) for a in actors]
    target_critics = [copy.deepcopy(c.module).requires_grad_(False) for c in critics]
    fused = torch.device(spec.device).type in ("cpu", "cuda")
    actor_optim = torch.optim.Adam(
        [p for a in actors for p in a.parameters()], lr=spec.algo.actor_lr, fused=fused
    )
    critic_optim = torch.optim.Adam(
        [p for c in critics for p in c.parameters()], lr=spec.algo.critic_lr, fused=fused
    )
    frames = spec.horizon * per
    low, high = (b.to(spec.device) for b in action_bounds(env.action_spec))
    noise = spec.algo.noise
    exploration = PopulationNoise(
        NoiseConfig(
            kind=noise.kind,
            sigma_init=noise.sigma_init,
            sigma_end=noise.sigma_end,
            anneal_frames=noise.anneal_episodes * frames,
            ou_theta=noise.ou_theta,
            ou_dt=noise.ou_dt,
            correlation_length=noise.correlation_length,
        ),
        low,
        high,
        centres=env.layout.centres,
    )
    # Never more slots than the run has transitions: same content, no 20 GB reservation
    # for a 1e6-transition buffer of 50x50 fields.
    capacity = min(spec.algo.buffer_size, spec.train.episodes * frames)
    return Population(
        seeds=list(seeds),
        algo=spec.algo.name,
        env=env,
        eval_env=eval_env,
        actors=list(actors),
        critics=list(critics),
        target_actors=target_actors,
        target_critics=target_critics,
        actor_optim=actor_optim,
        critic_optim=critic_optim,
        noise=exploration,
        generators=[member_generator(s, spec.device) for s in seeds],
        replay=PopulationReplay(n, capacity, spec.device),
        descriptors=env.layout.centres.to(spec.device, torch.float32),
        low=low,
        high=high,
        field_shape=tuple(env.observation_spec[OBS_KEY].shape[-2:]),
        descriptor_dim=env.observation_spec[DESCRIPTOR_KEY].shape[-1],
        envs_per_member=per,
        frames_per_episode=frames,
        batch_size=spec.algo.batch_size,
        reward_scale=spec.algo.reward_scale,
        gamma=spec.algo.gamma,
        tau=spec.algo.tau,
        device=spec.device,
        alive=[True] * n,
    )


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


@dataclass
class PopulationUpdater:
    """Gradient updates of every live member: sample -> losses + backward -> Adam -> targets.

    The replay keeps the env's rewards; the losses see them times ``reward_scale`` (so ``Q`` is
    in scaled units). ``timings`` accumulates seconds per phase: ``sample``,
    ``loss_backward``, ``optimizer``, ``target_update``.
    """

    pop: Population
    timings: dict[str, float] = field(default_factory=lambda: defaultdict(float))
    updates: int = 0

    def __post_init__(self) -> None:
        pop = self.pop
        # detached views of each critic's weights (they follow the in-place optimiser steps):
        # the actor loss differentiates Q through the action only
        self._frozen = [
            {name: p.detach() for name, p in c.module.named_parameters()} for c in pop.critics
        ]
        online = [*pop.actors, *pop.critics]
        targets = [*pop.target_actors, *pop.target_critics]
        self._online = [p.data for m in online for p in m.parameters()]
        self._targets = [p.data for m in targets for p in m.parameters()]

    def _samples(self, n: int):
        """Yield ``n`` minibatches ``{key: (N, B, ...)}``, drawn ``SAMPLE_CHUNK`` at a time.

        The buffer does not change during an episode's updates, so drawing ``c`` batches of
        ``B`` i.i.d. indices at once is the same distribution as ``c`` separate draws.
        """
        pop, size = self.pop, self.pop.batch_size
        for first in range(0, n, SAMPLE_CHUNK):
            c = min(SAMPLE_CHUNK, n - first)
            big = pop.replay.sample(pop.generators, c * size)
            if pop.reward_scale != 1.0:
                big[("next", "reward")] = big[("next", "reward")] * pop.reward_scale
            for i in range(c):
                yield {key: v[:, i * size : (i + 1) * size] for key, v in big.items()}

    def _losses(self, i: int, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Member ``i``'s critic and actor losses on its slice of ``batch`` (scalars)."""
        pop = self.pop
        obs, action = batch["observation"][i], batch["action"][i]
        next_obs = batch[("next", "observation")][i]
        reward = batch[("next", "reward")][i]
        alive = 1.0 - batch[("next", "terminated")][i].float()
        with torch.no_grad():
            next_q = pop.target_critics[i](next_obs, pop.act(i, next_obs, target=True))
            target = reward + pop.gamma * alive * next_q
        critic = pop.critics[i].module
        loss_value = (critic(obs, action) - target).square().mean()
        q_policy = functional_call(critic, self._frozen[i], (obs, pop.act(i, obs)))
        return loss_value, -q_policy.mean()

    def update(self, n: int, episode: int) -> tuple[list[float | None], list[float | None]]:
        """Run ``n`` updates; return each member's mean critic and actor loss (``None`` for a
        member that is failed at the end).

        A member whose loss is non-finite is marked failed (message naming the loss, the
        episode and the update) before the optimiser step, and leaves the sum.
        """
        pop, tm = self.pop, self.timings
        size = pop.size
        critic_sum = torch.zeros(size, device=pop.device)
        actor_sum = torch.zeros(size, device=pop.device)
        clock = time.perf_counter
        samples = self._samples(n)
        for _ in range(n):
            t0 = clock()
            batch = next(samples)
            t1 = clock()
            live = [i for i in range(size) if pop.alive[i]]
            if not live:
                break
            pairs = [self._losses(i, batch) for i in live]
            values = torch.stack([v for v, _ in pairs])
            actors = torch.stack([a for _, a in pairs])
            per_member = values + actors
            finite = torch.isfinite(per_member)
            if not bool(finite.all()):
                for j in (~finite).nonzero().flatten().tolist():
                    try:
                        check_losses(
                            {"critic loss": values[j], "actor loss": actors[j]},
                            episode,
                            self.updates + 1,
                        )
                    except Divergence as err:
                        pop.fail(live[j], str(err))
                per_member = torch.where(finite, per_member, torch.zeros_like(per_member))
            pop.critic_optim.zero_grad(set_to_none=True)
            pop.actor_optim.zero_grad(set_to_none=True)
            if bool(finite.any()):
                per_member.sum().backward()
            t2 = clock()
            pop.critic_optim.step()
            pop.actor_optim.step()
            t3 = clock()
            torch._foreach_lerp_(self._targets, self._online, pop.tau)
            t4 = clock()
            self.updates += 1
            index = torch.tensor(live, device=pop.device)
            critic_sum.index_add_(0, index, values.detach())
            actor_sum.index_add_(0, index, actors.detach())
            tm["sample"] += t1 - t0
            tm["loss_backward"] += t2 - t1
            tm["optimizer"] += t3 - t2
            tm["target_update"] += t4 - t3
        scale = 1.0 / max(n, 1)
        critic = (critic_sum * scale).tolist()
        actor = (actor_sum * scale).tolist()
        return (
            [c if pop.alive[i] else None for i, c in enumerate(critic)],
            [a if pop.alive[i] else None for i, a in enumerate(actor)],
        )
