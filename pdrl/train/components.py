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
elementwise, so it equals ``N`` Adams) and the soft target update (one ``foreach`` lerp over
the stacked weights). The networks: every member keeps its own modules, whose parameters are
views of ``(N, *shape)`` stacked tensors (:class:`StackedWeights`), and
``train.member_batching`` picks how they run. ``loop``: each member's modules, one member
after the other. ``vmap``: one ``torch.func.vmap`` of ``functional_call`` over the stacked
weights, so ``N`` small kernels become one larger one (the GPU's choice: there an update is
bound by kernel launches). On CPU at batch 64 the field critic's update is bound by
arithmetic, and vmap's batched matmuls and grouped convolutions cost more than ``N`` plain
calls (``benchmarks/bench_population.py``), so ``auto`` picks ``loop`` there. Both give the
same numbers up to float round-off.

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
from torch.func import functional_call, vmap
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
    ``actors``/``critics`` and their targets: one module per member; ``weights``: their
    :class:`StackedWeights` (``actor``, ``critic``, ``target_actor``, ``target_critic``);
    ``batching``: ``loop`` | ``vmap`` (module docstring); ``alive[i]``: member ``i`` has not
    failed; ``failures[i]``: why it failed.
    """

    seeds: list[int]
    algo: str
    env: EnvBase
    eval_env: EnvBase
    actors: list[TensorDictModule]
    critics: list[TensorDictModule]
    target_actors: list[nn.Module]
    target_critics: list[nn.Module]
    weights: dict[str, StackedWeights]
    batching: str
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

    def act_all(self, observation: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Every member's deterministic action ``(N, B, k)`` for fields ``(N, B, H, W)``, in
        one vmap call."""
        net = self.weights["target_actor" if target else "actor"]
        return net(observation, shared=(self.descriptors,) if self.uses_descriptors else ())

    def _optimised(self, which: str, i: int) -> tuple[torch.optim.Optimizer, list]:
        optim = self.actor_optim if which == "actor" else self.critic_optim
        w = self.weights[which]
        if self.batching == "vmap":
            return optim, list(w.tensors.values())
        return optim, list(w.modules[i].parameters())

    def optim_state(self, which: str, i: int) -> list[dict[str, torch.Tensor]]:
        """Member ``i``'s slice of the Adam state of its ``actor`` or ``critic`` (``which``):
        one dict per parameter, in module order, copied (the same under both batchings)."""
        optim, tensors = self._optimised(which, i)
        stacked = self.batching == "vmap"
        return [
            {
                k: (v if k == "step" or not stacked else v[i]).detach().clone()
                for k, v in optim.state[t].items()
            }
            for t in tensors
        ]

    def load_optim_state(self, which: str, i: int, state: list[dict[str, torch.Tensor]]) -> None:
        """Put an :meth:`optim_state` back as member ``i``'s slice (``step`` is shared)."""
        optim, tensors = self._optimised(which, i)
        if len(state) != len(tensors):
            raise ValueError(f"optimiser state of {len(state)} parameters, expected {len(tensors)}")
        for t, entry in zip(tensors, state, strict=True):
            if not entry:
                continue
            if self.batching != "vmap":
                optim.state[t] = {k: v.to(t.device).clone() for k, v in entry.items()}
                continue
            slot = optim.state[t]
            for k, v in entry.items():
                if k == "step":
                    slot[k] = v.to(t.device).clone()
                else:
                    slot.setdefault(k, torch.zeros_like(t))[i].copy_(v)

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
    stacked = spec.train.member_batching == "vmap"
    weights = {
        "actor": StackedWeights([a.module for a in actors], trainable=stacked),
        "critic": StackedWeights([c.module for c in critics], trainable=stacked),
        "target_actor": StackedWeights(target_actors, trainable=False),
        "target_critic": StackedWeights(target_critics, trainable=False),
    }

    def trained(name: str) -> list[torch.Tensor]:
        """What the optimiser steps: the stacked tensors (vmap) or the modules' parameters."""
        if stacked:
            return list(weights[name].tensors.values())
        return [p for m in weights[name].modules for p in m.parameters()]

    fused = torch.device(spec.device).type in ("cpu", "cuda")
    actor_optim = torch.optim.Adam(trained("actor"), lr=spec.algo.actor_lr, fused=fused)
    critic_optim = torch.optim.Adam(trained("critic"), lr=spec.algo.critic_lr, fused=fused)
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
        weights=weights,
        batching=spec.train.member_batching,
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
        pop, w = self.pop, self.pop.weights
        # detached views of the critics' weights (they follow the in-place optimiser steps):
        # the actor loss differentiates Q through the action only
        self._frozen = [
            {name: p.detach() for name, p in c.module.named_parameters()} for c in pop.critics
        ]
        self._frozen_stacked = {name: t.detach() for name, t in w["critic"].tensors.items()}
        self._online = [t.detach() for k in ("actor", "critic") for t in w[k].tensors.values()]
        self._targets = [
            t for k in ("target_actor", "target_critic") for t in w[k].tensors.values()
        ]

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
        """Member ``i``'s critic and actor losses on its slice of ``batch`` (scalars), through
        its own modules (``loop``)."""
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

    def _stacked_losses(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """Every member's critic and actor losses ``(N,)`` in one vmap call each (``vmap``)."""
        pop, critic = self.pop, self.pop.weights["critic"]
        obs, action = batch["observation"], batch["action"]
        next_obs = batch[("next", "observation")]
        alive = 1.0 - batch[("next", "terminated")].float()
        with torch.no_grad():
            next_q = pop.weights["target_critic"](next_obs, pop.act_all(next_obs, target=True))
            target = batch[("next", "reward")] + pop.gamma * alive * next_q
        loss_value = (critic(obs, action) - target).square().mean(dim=(1, 2))
        q_policy = critic(obs, pop.act_all(obs), params=self._frozen_stacked)
        return loss_value, -q_policy.mean(dim=(1, 2))

    def _all_losses(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N,)`` critic and actor losses; a failed member's are 0 under ``loop`` (not
        computed) and whatever they are under ``vmap`` (masked by the caller)."""
        pop = self.pop
        if pop.batching == "vmap":
            return self._stacked_losses(batch)
        zero = torch.zeros((), device=pop.device)
        pairs = [self._losses(i, batch) if pop.alive[i] else (zero, zero) for i in range(pop.size)]
        return torch.stack([v for v, _ in pairs]), torch.stack([a for _, a in pairs])

    def update(self, n: int, episode: int) -> tuple[list[float | None], list[float | None]]:
        """Run ``n`` updates; return each member's mean critic and actor loss (``None`` for a
        member that is failed at the end).

        A member whose loss is non-finite is marked failed (message naming the loss, the
        episode and the update) before the optimiser step, and leaves the sum.
        """
        pop, tm = self.pop, self.timings
        critic_sum = torch.zeros(pop.size, device=pop.device)
        actor_sum = torch.zeros(pop.size, device=pop.device)
        clock = time.perf_counter
        samples = self._samples(n)
        live = torch.tensor(pop.alive, device=pop.device)  # rebuilt only when a member fails
        for _ in range(n):
            t0 = clock()
            batch = next(samples)
            t1 = clock()
            if not any(pop.alive):
                break
            values, actors = self._all_losses(batch)
            per_member = values + actors
            bad = live & ~torch.isfinite(per_member)
            if bool(bad.any()):
                for j in bad.nonzero().flatten().tolist():
                    try:
                        check_losses(
                            {"critic loss": values[j], "actor loss": actors[j]},
                            episode,
                            self.updates + 1,
                        )
                    except Divergence as err:
                        pop.fail(j, str(err))
                live = live & ~bad
            pop.critic_optim.zero_grad(set_to_none=True)
            pop.actor_optim.zero_grad(set_to_none=True)
            if any(pop.alive):
                torch.where(live, per_member, 0.0).sum().backward()
            t2 = clock()
            pop.critic_optim.step()
            pop.actor_optim.step()
            t3 = clock()
            torch._foreach_lerp_(self._targets, self._online, pop.tau)
            t4 = clock()
            self.updates += 1
            critic_sum += torch.where(live, values.detach(), 0.0)
            actor_sum += torch.where(live, actors.detach(), 0.0)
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
